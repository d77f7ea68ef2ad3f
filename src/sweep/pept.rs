//! `spoutlab pept sweep`: error against run time of the Birmingham
//! locator (docs/pept.md, Validation). The same LoRs are located with a
//! grid of sample sizes and f_opt values; the table and the plots give the
//! 3-D location error against the tracking CPU time and against the
//! temporal resolution (the mean duration of a sample).

use crate::bench::pept::timed_locate;
use crate::instruments::pept::birmingham::{prepare, Fopt, Line, LocateOpts};
use crate::instruments::pept::cli::SweepArgs;
use crate::instruments::pept::lor::read_lors;
use crate::instruments::pept::score::{score_locations, LocationScore};
use crate::instruments::pept::track::{read_truth, Trajectory};
use crate::io::atomic::write_atomic;
use crate::io::table::fmt::Fixed;
use crate::io::table::TableWriter;
use crate::plot::{chart, Axes, Series};
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

/// Read the files, sweep, and write `pept_sweep.csv`, `pept_sweep.json` and the plots into `--out`.
pub fn run(args: &SweepArgs) -> Result<()> {
    let data = read_lors(&args.lors, args.time_unit)?;
    let truth = read_truth(&args.truth, args.truth_time_unit)?;
    let lines = prepare(&data);
    std::fs::create_dir_all(&args.out)?;
    let grid = SweepGrid { samples: &args.samples, fopts: &args.fopts, overlap: args.overlap, threads: args.threads, repeat: args.repeat };
    sweep(&lines, &truth, &grid, &args.out)?;
    println!("wrote {}/pept_sweep.csv, pept_sweep_error_vs_cpu.png, pept_sweep_error_vs_resolution.png", args.out.display());
    Ok(())
}

/// The settings swept, and how each point is timed.
#[derive(Debug, Clone, Copy)]
pub struct SweepGrid<'a> {
    /// LoRs per sample.
    pub samples: &'a [usize],
    pub fopts: &'a [Fopt],
    /// LoRs shared by consecutive samples (capped below each sample size).
    pub overlap: usize,
    pub threads: usize,
    /// Timed runs per point (at least; see [`timed_locate`]).
    pub repeat: usize,
}

/// One point of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub sample: usize,
    /// f_opt as given (`auto` or the fraction).
    pub fopt: String,
    /// f_opt the locations used.
    pub fopt_used: f64,
    pub locations: usize,
    pub score: LocationScore,
    /// Mean duration of a sample (temporal resolution), ms.
    pub sample_duration_ms: f64,
    /// Median wall and mean CPU seconds of one locate of the whole file.
    pub wall_s: f64,
    pub cpu_s: f64,
    pub locations_per_cpu_s: f64,
}

/// Locate `lines` at every (sample, f_opt) of the grid, score against
/// `truth`, print a line per point, and write the table and plots into `out`.
pub fn sweep(lines: &[Line], truth: &Trajectory, grid: &SweepGrid, out: &Path) -> Result<Vec<SweepRow>> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(grid.threads.max(1)).build()?;
    let mut rows = Vec::new();
    for &n in grid.samples {
        for &f in grid.fopts {
            let o = LocateOpts { sample: n, overlap: grid.overlap.min(n.saturating_sub(1)), fopt: f, max_error: None };
            let (res, wall, cpu) = pool.install(|| timed_locate(lines, &o, grid.repeat));
            let sc = score_locations(&res.locations, truth, false);
            let dur = res.locations.iter().map(|l| l.t_last - l.t_first).sum::<f64>() / res.locations.len().max(1) as f64 * 1e3;
            let label = f.to_string();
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
    write_table(&out.join("pept_sweep.csv"), &rows)?;
    plot(out, &rows)?;
    write_atomic(&out.join("pept_sweep.json"), serde_json::to_string_pretty(&rows)?.as_bytes())?;
    Ok(rows)
}

const TABLE_HEADER: [&str; 17] = [
    "sample",
    "fopt",
    "fopt_used",
    "locations",
    "rms_x_mm",
    "rms_y_mm",
    "rms_z_mm",
    "rms_3d_mm",
    "p95_3d_mm",
    "bias_x_mm",
    "bias_y_mm",
    "bias_z_mm",
    "sample_duration_ms",
    "wall_s",
    "cpu_s",
    "cpu_per_location_us",
    "locations_per_cpu_s",
];

/// `pept_sweep.csv`: one row per point.
fn write_table(path: &Path, rows: &[SweepRow]) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    w.header(TABLE_HEADER)?;
    for r in rows {
        let (s, f4) = (&r.score, Fixed::<4>);
        w.row(&(
            r.sample,
            &r.fopt,
            f4(r.fopt_used),
            r.locations,
            (f4(s.rms_mm[0]), f4(s.rms_mm[1]), f4(s.rms_mm[2]), f4(s.rms_3d_mm), f4(s.p95_3d_mm)),
            (f4(s.bias_mm[0]), f4(s.bias_mm[1]), f4(s.bias_mm[2])),
            Fixed::<3>(r.sample_duration_ms),
            Fixed::<5>(r.wall_s),
            Fixed::<5>(r.cpu_s),
            Fixed::<3>(r.cpu_s / r.locations.max(1) as f64 * 1e6),
            Fixed::<0>(r.locations_per_cpu_s),
        ))?;
    }
    w.finish()
}

/// Error against CPU time and against temporal resolution, one line per f_opt.
fn plot(out: &Path, rows: &[SweepRow]) -> Result<()> {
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
    )
}
