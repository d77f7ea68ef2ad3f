//! `spoutlab bench dem`: DEM throughput in particle-steps per second, release
//! build, per thread count, on any case (e.g. cases/bench/settle_pseudo2d.toml,
//! the LIGGGHTS peer deck).

use crate::config::load_case;
use crate::dem;
use crate::runtime::clock::process_cpu_s as cpu_time_s;
use crate::sim::state::{load_state, save_state};
use anyhow::Result;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub threads: usize,
    pub particles: usize,
    pub warmup_steps: u64,
    pub steps: u64,
    pub wall_s: f64,
    pub cpu_s: f64,
    pub particle_steps_per_s: f64,
    pub particle_steps_per_cpu_s: f64,
    pub neighbor_builds: u64,
    pub pair_contacts: usize,
    pub listed_pairs: usize,
    pub max_overlap_over_d: f64,
}

#[allow(clippy::too_many_arguments)]
pub fn bench_one(path: &Path, set: &[String], steps: u64, warmup: u64, threads: usize, from: Option<&Path>, save: Option<&Path>) -> Result<BenchRow> {
    let case = load_case(path, set)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    pool.install(|| {
        let mut sim = dem::build(path, &case)?;
        if let Some(f) = from {
            load_state(f, &mut sim)?;
        }
        for _ in 0..warmup {
            sim.step()?;
        }
        if let Some(s) = save {
            save_state(s, &sim)?;
        }
        let b0 = sim.nl.builds;
        let c0 = cpu_time_s();
        let t0 = Instant::now();
        for _ in 0..steps {
            sim.step()?;
        }
        let wall = t0.elapsed().as_secs_f64();
        let cpu = cpu_time_s() - c0;
        let ps = sim.p.len() as f64 * steps as f64;
        Ok(BenchRow {
            threads,
            particles: sim.p.len(),
            warmup_steps: warmup,
            steps,
            wall_s: wall,
            cpu_s: cpu,
            particle_steps_per_s: ps / wall,
            particle_steps_per_cpu_s: ps / cpu,
            neighbor_builds: sim.nl.builds - b0,
            pair_contacts: sim.pair_contacts(),
            listed_pairs: sim.nl.pairs(),
            max_overlap_over_d: sim.stats.max_overlap_over_d,
        })
    })
}

#[allow(clippy::too_many_arguments)]
pub fn bench_cli(
    path: &Path,
    set: &[String],
    steps: u64,
    warmup: u64,
    threads: &[usize],
    out: Option<&Path>,
    from: Option<&Path>,
    save: Option<&Path>,
) -> Result<()> {
    let mut rows = Vec::new();
    println!("threads  particles  steps  wall_s  particle-steps/s  per-CPU-s  builds  contacts  listed");
    for &t in threads {
        let r = bench_one(path, set, steps, warmup, t, from, save)?;
        println!(
            "{:7}  {:9}  {:5}  {:6.2}  {:16.3e}  {:9.3e}  {:6}  {:8}  {:6}",
            r.threads, r.particles, r.steps, r.wall_s, r.particle_steps_per_s, r.particle_steps_per_cpu_s, r.neighbor_builds, r.pair_contacts, r.listed_pairs
        );
        rows.push(r);
    }
    if rows.len() > 1 {
        println!(
            "speed-up {} -> {} threads: {:.2}",
            rows[0].threads,
            rows[rows.len() - 1].threads,
            rows[rows.len() - 1].particle_steps_per_s / rows[0].particle_steps_per_s
        );
    }
    if let Some(o) = out {
        crate::io::atomic::write_atomic(o, serde_json::to_string_pretty(&rows)?.as_bytes())?;
    }
    Ok(())
}
