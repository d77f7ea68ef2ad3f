//! `spoutlab pept bench`: throughput of the Birmingham locator
//! (docs/pept.md, Birmingham method) on a LoR file, per thread count, in
//! locations per second of wall and of CPU time, excluding file I/O.

use crate::instruments::pept::birmingham::{locate_all, prepare, Line, LocateOpts, Located};
use crate::instruments::pept::cli::BenchArgs;
use crate::instruments::pept::lor::read_lors;
use crate::instruments::pept::score::{score_locations, LocationScore};
use crate::instruments::pept::track::read_truth;
use crate::io::atomic::write_atomic;
use crate::runtime::clock::Stopwatch;
use crate::runtime::threads::with_pool;
use anyhow::Result;
use serde::Serialize;

/// One timed locate: the result, the median wall seconds and the mean CPU
/// seconds per run. Runs are repeated at least `repeat` times and until
/// 0.5 s of wall time has passed (after one warm-up run), so that a coarse
/// CPU clock still resolves a fast run.
pub fn timed_locate(lines: &[Line], o: &LocateOpts, repeat: usize) -> (Located, f64, f64) {
    let mut res = locate_all(lines, o);
    let mut w = Vec::new();
    let all = Stopwatch::start();
    while w.len() < repeat.max(1) || all.elapsed().wall_s < 0.5 {
        let one = Stopwatch::start();
        res = locate_all(lines, o);
        w.push(one.elapsed().wall_s);
    }
    let cpu = all.elapsed().cpu_s / w.len() as f64;
    w.sort_by(|a, b| a.total_cmp(b));
    (res, w[w.len() / 2], cpu)
}

/// One line of `--json` output.
#[derive(Debug, Clone, Serialize)]
struct BenchRecord {
    lors: String,
    sample: usize,
    overlap: usize,
    fopt: f64,
    threads: usize,
    locations: usize,
    wall_s: f64,
    cpu_s: f64,
    locations_per_s: f64,
    locations_per_cpu_s: f64,
    score: Option<LocationScore>,
}

/// Time the locator on `args.lors` for each thread count; print a line per
/// count and append JSON lines to `--json`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let data = read_lors(&args.lors, args.time_unit)?;
    let truth = args.truth.as_ref().map(|p| read_truth(p, args.truth_time_unit)).transpose()?;
    let lines = prepare(&data);
    let o = LocateOpts { sample: args.sample, overlap: args.overlap, fopt: args.fopt, max_error: None };
    for &t in &args.threads {
        let (res, wall, cpu) = with_pool(t.max(1), || timed_locate(&lines, &o, args.repeat))?;
        let n = res.locations.len() as f64;
        let score = truth.as_ref().map(|tr| score_locations(&res.locations, tr, false));
        println!(
            "threads {t}: {} locations, f_opt {:.3}, wall {:.2} ms ({:.0} locations/s), CPU {:.2} ms ({:.0} locations/CPU-s){}",
            res.locations.len(),
            res.fopt,
            wall * 1e3,
            n / wall,
            cpu * 1e3,
            n / cpu,
            score.map(|s| format!(", 3D RMS {:.3} mm", s.rms_3d_mm)).unwrap_or_default()
        );
        if let Some(j) = &args.json {
            let rec = BenchRecord {
                lors: args.lors.display().to_string(),
                sample: args.sample,
                overlap: args.overlap,
                fopt: res.fopt,
                threads: t,
                locations: res.locations.len(),
                wall_s: wall,
                cpu_s: cpu,
                locations_per_s: n / wall,
                locations_per_cpu_s: n / cpu,
                score,
            };
            let mut text = std::fs::read_to_string(j).unwrap_or_default();
            text.push_str(&serde_json::to_string(&rec)?);
            text.push('\n');
            write_atomic(j, text.as_bytes())?;
        }
    }
    Ok(())
}
