//! PIV timings (docs/piv.md, "Speed"): `spoutlab piv analyze ... --repeat N`
//! (one warm-up, then N timed analyses of the same pair with one reused
//! workspace, as for a sequence of pairs) and `spoutlab piv synth --bench N`
//! (throughput of the synthetic pair generator). Wall and process CPU time
//! from `crate::runtime::clock`.

use crate::instruments::piv::analyse::{FilesJob, Workspace};
use crate::instruments::piv::image::write_u16;
use crate::instruments::piv::synth::{generate, generate_into, SynthBench};
use crate::runtime::clock::Stopwatch;
use anyhow::Result;
use rayon::prelude::*;

/// Median of a sample (the upper one of an even count).
fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(|x, y| x.partial_cmp(y).unwrap());
    v[v.len() / 2]
}

/// `piv analyze --repeat N`: the job's analysis timed N times after a
/// warm-up; prints the time per pair and adds the timings to the JSON line.
pub fn timed_analyse(job: &FilesJob) -> Result<()> {
    let input = job.load()?;
    let pool = job.pool()?;
    let mut ws = Workspace::default();
    let mut vf = job.analyse(&pool, &mut ws, &input)?;
    let (mut wall, mut cpu) = (Vec::with_capacity(job.repeat), Vec::with_capacity(job.repeat));
    for _ in 0..job.repeat {
        let sw = Stopwatch::start();
        vf = job.analyse(&pool, &mut ws, &input)?;
        let e = sw.elapsed();
        wall.push(e.wall_s);
        cpu.push(e.cpu_s);
    }
    let (tw, tc) = (median(&wall), median(&cpu));
    let cpu_mean = cpu.iter().sum::<f64>() / cpu.len() as f64;
    let line = format!(
        "  time per pair: wall median {:.1} ms (min {:.1}), CPU median {:.1} ms, CPU mean {:.1} ms, {} runs; {:.0} vectors/CPU-s",
        tw * 1e3,
        wall.iter().cloned().fold(f64::INFINITY, f64::min) * 1e3,
        tc * 1e3,
        cpu_mean * 1e3,
        wall.len(),
        vf.x.len() as f64 / cpu_mean
    );
    let mut fields = serde_json::Map::new();
    fields.insert("cpu_mean_s".into(), cpu_mean.into());
    fields.insert("wall_median_s".into(), tw.into());
    fields.insert("cpu_median_s".into(), tc.into());
    fields.insert("cpu_times_s".into(), cpu.into());
    fields.insert("wall_times_s".into(), wall.into());
    job.report(&input, &vf, Some((line, fields)))
}

/// `piv synth --bench N`: N pairs generated in memory in parallel (seeds
/// seed, seed + 1, ...; one warm-up), pairs/s; with a directory, also
/// generated and written as 16-bit TIFFs there.
pub fn synth(b: &SynthBench) -> Result<()> {
    let p = &b.params;
    let n = b.pairs;
    let _ = generate(p); // warm-up
    let sw = Stopwatch::start();
    let total: usize = (0..n)
        .into_par_iter()
        .map_init(
            || generate(p),
            |pr, k| {
                let mut q = p.clone();
                q.seed = p.seed + k as u64;
                generate_into(&q, pr);
                pr.a.data.len() + pr.b.data.len()
            },
        )
        .sum();
    let e = sw.elapsed();
    println!(
        "synth bench (in memory): {n} pairs {} x {} ppp {} noise {} on {} threads: {:.1} pairs/s wall, {:.2} ms CPU per pair ({} px)",
        p.width,
        p.height,
        p.ppp,
        p.noise,
        rayon::current_num_threads(),
        n as f64 / e.wall_s,
        e.cpu_s / n as f64 * 1e3,
        total
    );
    if let Some(dir) = &b.write_dir {
        std::fs::create_dir_all(dir)?;
        let sw = Stopwatch::start();
        (0..n).into_par_iter().try_for_each(|k| -> Result<()> {
            let mut q = p.clone();
            q.seed = p.seed + k as u64;
            let pr = generate(&q);
            write_u16(&dir.join(format!("{}{k:05}_a.tif", b.prefix)), &pr.a)?;
            write_u16(&dir.join(format!("{}{k:05}_b.tif", b.prefix)), &pr.b)?;
            Ok(())
        })?;
        let e = sw.elapsed();
        println!(
            "synth bench (generate + write 16-bit TIFF to {}): {:.1} pairs/s wall, {:.2} ms CPU per pair",
            dir.display(),
            n as f64 / e.wall_s,
            e.cpu_s / n as f64 * 1e3
        );
    }
    Ok(())
}
