//! `spoutlab bench`: DEM throughput in particle-steps per second, release
//! build, per thread count, on any case (e.g. cases/bench/settle_pseudo2d.toml,
//! the LIGGGHTS peer deck). Timing lives here, never in `cargo test`.

use crate::config::load_case;
use crate::dem;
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

/// Process CPU time (user + system), s, from /proc/self/stat.
pub fn cpu_time_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    let Some(rest) = stat.rsplit(')').next() else { return f64::NAN };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = 100.0; // USER_HZ on Linux
    let ut: f64 = f.get(11).and_then(|s| s.parse().ok()).unwrap_or(f64::NAN);
    let st: f64 = f.get(12).and_then(|s| s.parse().ok()).unwrap_or(f64::NAN);
    (ut + st) / tick
}

/// Save particle positions, velocities and angular velocities (raw
/// little-endian f64), e.g. a settled bed to time the dense phase alone.
/// Contact histories are not saved (as with LIGGGHTS' dump -> data file).
pub fn save_state(path: &Path, sim: &dem::DemSystem) -> Result<()> {
    let mut bytes = Vec::with_capacity(sim.p.len() * 72);
    for v in sim.p.pos.iter().chain(&sim.p.vel).chain(&sim.p.omega) {
        for x in v.iter() {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    crate::io::atomic::write_atomic(path, &bytes)
}

/// Load a state written by [`save_state`] into a system of the same size.
/// A `.h5` path is read as a truth file (its last particle snapshot).
pub fn load_state(path: &Path, sim: &mut dem::DemSystem) -> Result<()> {
    let n = sim.p.len();
    if path.extension().is_some_and(|e| e == "h5") {
        let snaps = crate::io::truth::read_snapshots(path)?;
        let last = snaps.last().ok_or_else(|| anyhow::anyhow!("{}: no particle snapshot", path.display()))?;
        anyhow::ensure!(last.id.len() == n, "{}: {} particles, the case has {n}", path.display(), last.id.len());
        for (k, &id) in last.id.iter().enumerate() {
            let i = id as usize;
            anyhow::ensure!(i < n, "{}: particle id {id} out of range", path.display());
            sim.p.pos[i] = last.position[k].into();
            sim.p.vel[i] = last.velocity[k].into();
            sim.p.omega[i] = last.angular_velocity[k].into();
        }
        return Ok(());
    }
    let bytes = std::fs::read(path)?;
    anyhow::ensure!(bytes.len() == n * 72, "{}: holds {} bytes, expected {} for {n} particles", path.display(), bytes.len(), n * 72);
    let f = |k: usize| f64::from_le_bytes(bytes[8 * k..8 * k + 8].try_into().unwrap());
    for i in 0..n {
        for c in 0..3 {
            sim.p.pos[i][c] = f(3 * i + c);
            sim.p.vel[i][c] = f(3 * n + 3 * i + c);
            sim.p.omega[i][c] = f(6 * n + 3 * i + c);
        }
    }
    Ok(())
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

/// `spoutlab bench CASE --gas-solvers`: time one flow step of the gas phase
/// alone (no particles) with each pressure solver on the case's grid,
/// after 20 warm-up steps; prints wall and CPU ms per step and CG iterations.
pub fn bench_gas_solvers(path: &Path, set: &[String], steps: u64) -> Result<()> {
    use crate::gas::grid::Grid;
    use crate::gas::solver::{GasParams, GasSystem};
    for solver in ["pcg", "mgpcg", "mgpcg_rb", "cholesky"] {
        let mut ov = set.to_vec();
        ov.push(format!("gas.pressure_solver=\"{solver}\""));
        let case = load_case(path, &ov)?;
        let g = case.gas.as_ref().ok_or_else(|| anyhow::anyhow!("{}: the case has no [gas] section", path.display()))?;
        let mut gas = GasSystem::new(Grid::from_case(&case, g), GasParams::from_case(g, case.gravity_m_s2));
        for _ in 0..20 {
            gas.step()?;
        }
        let c0 = cpu_time_s();
        let t0 = Instant::now();
        let mut its = 0;
        let mut sweeps = 0;
        let mut ph = [0.0f64; 4];
        for _ in 0..steps {
            let st = gas.step()?;
            its += st.solve.iterations;
            sweeps += st.sweeps;
            for k in 0..4 {
                ph[k] += st.phase_s[k];
            }
        }
        let n = steps.max(1) as f64;
        let tot: f64 = ph.iter().sum::<f64>().max(1e-300);
        println!(
            "{solver}: {:.2} ms wall, {:.2} ms CPU per flow step (whole gas step), {:.1} iterations per solve, {:.1} momentum sweeps; wall shares: momentum {:.0}%, pressure assembly {:.0}%, solve {:.0}%, correction {:.0}%",
            1e3 * t0.elapsed().as_secs_f64() / n,
            1e3 * (cpu_time_s() - c0) / n,
            its as f64 / n,
            sweeps as f64 / n,
            100.0 * ph[0] / tot,
            100.0 * ph[1] / tot,
            100.0 * ph[2] / tot,
            100.0 * ph[3] / tot
        );
    }
    Ok(())
}
