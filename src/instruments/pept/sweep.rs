//! Error against run time: `spoutlab pept sweep` locates the same LoRs
//! with a grid of sample sizes and f_opt values and writes the table and
//! plots of location error versus tracking (CPU) time and versus temporal
//! resolution; `spoutlab pept bench` times the locator per thread count.
//! Timing lives here, never in `cargo test`.

use super::birmingham::{locate_all, Fopt, Line, LocateOpts, Located};
use super::scoring::{score_locations, LocationScore};
use super::track::Trajectory;
use crate::io::atomic::write_atomic;
use crate::plot::{chart, Axes, Series};
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use crate::runtime::clock::process_cpu_s as cpu_time_s;

/// One timed locate: result, median wall seconds and mean CPU seconds per
/// run. Runs are repeated at least `repeat` times and until 0.5 s of wall
/// time has passed, because the kernel's CPU accounting may be tick-based
/// (4 ms here), coarser than one run.
pub fn timed_locate(lines: &[Line], o: &LocateOpts, repeat: usize) -> (Located, f64, f64) {
    let mut res = locate_all(lines, o); // warm-up
    let mut w = Vec::new();
    let c0 = cpu_time_s();
    let t_all = Instant::now();
    while w.len() < repeat.max(1) || t_all.elapsed().as_secs_f64() < 0.5 {
        let t0 = Instant::now();
        res = locate_all(lines, o);
        w.push(t0.elapsed().as_secs_f64());
    }
    let cpu = (cpu_time_s() - c0) / w.len() as f64;
    w.sort_by(|a, b| a.total_cmp(b));
    (res, w[w.len() / 2], cpu)
}

#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub sample: usize,
    pub fopt: String,
    pub fopt_used: f64,
    pub locations: usize,
    pub score: LocationScore,
    /// Mean duration of a sample (temporal resolution), ms.
    pub sample_duration_ms: f64,
    pub wall_s: f64,
    pub cpu_s: f64,
    pub locations_per_cpu_s: f64,
}

#[allow(clippy::too_many_arguments)]
pub fn sweep(
    lines: &[Line],
    truth: &Trajectory,
    samples: &[usize],
    fopts: &[Fopt],
    overlap: usize,
    threads: usize,
    repeat: usize,
    out: &Path,
) -> Result<Vec<SweepRow>> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build()?;
    let mut rows = Vec::new();
    for &n in samples {
        for &f in fopts {
            let o = LocateOpts { sample: n, overlap: overlap.min(n.saturating_sub(1)), fopt: f, max_error: None };
            let (res, wall, cpu) = pool.install(|| timed_locate(lines, &o, repeat));
            let sc = score_locations(&res.locations, truth, false);
            let dur = res.locations.iter().map(|l| l.t_last - l.t_first).sum::<f64>() / res.locations.len().max(1) as f64 * 1e3;
            let label = match f {
                Fopt::Auto => "auto".to_string(),
                Fopt::Fixed(v) => format!("{v}"),
            };
            println!(
                "sample {n:5} fopt {label:>5} (used {:.3}): {:6} locations, 3D RMS {:.3} mm, p95 {:.3} mm, {:.1} ms/sample, CPU {:.4} s -> {:.0} locations/CPU-s",
                res.fopt,
                res.locations.len(),
                sc.rms_3d_mm,
                sc.p95_3d_mm,
                dur,
                cpu,
                res.locations.len() as f64 / cpu
            );
            rows.push(SweepRow {
                sample: n,
                fopt: label,
                fopt_used: res.fopt,
                locations: res.locations.len(),
                score: sc,
                sample_duration_ms: dur,
                wall_s: wall,
                cpu_s: cpu,
                locations_per_cpu_s: res.locations.len() as f64 / cpu,
            });
        }
    }
    let mut s = String::from("sample,fopt,fopt_used,locations,rms_x_mm,rms_y_mm,rms_z_mm,rms_3d_mm,p95_3d_mm,bias_x_mm,bias_y_mm,bias_z_mm,sample_duration_ms,wall_s,cpu_s,cpu_per_location_us,locations_per_cpu_s\n");
    for r in &rows {
        let _ = writeln!(
            s,
            "{},{},{:.4},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{:.5},{:.5},{:.3},{:.0}",
            r.sample,
            r.fopt,
            r.fopt_used,
            r.locations,
            r.score.rms_mm[0],
            r.score.rms_mm[1],
            r.score.rms_mm[2],
            r.score.rms_3d_mm,
            r.score.p95_3d_mm,
            r.score.bias_mm[0],
            r.score.bias_mm[1],
            r.score.bias_mm[2],
            r.sample_duration_ms,
            r.wall_s,
            r.cpu_s,
            r.cpu_s / r.locations.max(1) as f64 * 1e6,
            r.locations_per_cpu_s
        );
    }
    write_atomic(&out.join("pept_sweep.csv"), s.as_bytes())?;
    let mut labels: Vec<String> = rows.iter().map(|r| r.fopt.clone()).collect();
    labels.dedup();
    labels.sort();
    labels.dedup();
    let by = |f: &dyn Fn(&SweepRow) -> f64| -> Vec<Series> {
        labels.iter().map(|l| Series::line(format!("f_opt {l}"), rows.iter().filter(|r| &r.fopt == l).map(|r| (f(r), r.score.rms_3d_mm)).collect())).collect()
    };
    chart(
        &out.join("pept_sweep_error_vs_cpu.png"),
        "Location error vs tracking time (sample sizes along each line)",
        "tracking CPU time for the whole file [s]",
        "3D RMS location error [mm]",
        &by(&|r| r.cpu_s),
        Axes { log_x: true, log_y: true },
    )?;
    chart(
        &out.join("pept_sweep_error_vs_resolution.png"),
        "Location error vs temporal resolution",
        "sample duration [ms]",
        "3D RMS location error [mm]",
        &by(&|r| r.sample_duration_ms),
        Axes { log_x: true, log_y: true },
    )?;
    write_atomic(&out.join("pept_sweep.json"), serde_json::to_string_pretty(&rows)?.as_bytes())?;
    Ok(rows)
}
