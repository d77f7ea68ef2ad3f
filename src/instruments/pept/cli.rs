//! `spoutlab pept ...` subcommands.

use super::birmingham::{locate_all, prepare, Fopt, LocateOpts};
use super::camera::{load_camera, Camera};
use super::emulate::{activity_for_rate, emulate, EmuParams};
use super::lor::{read_lors, write_lors, TimeUnit};
use super::maps::{occupancy, Grid, Plane, VelocityMap};
use super::post::{build_track, TrackOpts};
use super::scoring::{score_locations, score_velocities};
use super::track::{read_truth, AnalyticPath};
use super::{locations, plots, sweep};
use crate::error::InputError;
use crate::io::atomic::write_atomic;
use anyhow::Result;
use clap::{Subcommand, ValueEnum};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum PathKind {
    Circle,
    Line,
    Helix,
    Static,
}

#[derive(Subcommand)]
pub enum Command {
    /// Birmingham-method tracking of a LoR file (t,x1,y1,z1,x2,y2,z2; t in ms,
    /// positions in mm). Writes t_ms,x_mm,y_mm,z_mm,error_mm then the extra
    /// columns n_used,t_first_ms,t_last_ms,valid.
    Locate {
        lors: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// LoRs per sample.
        #[arg(long, default_value_t = 200)]
        sample: usize,
        /// LoRs shared by consecutive samples.
        #[arg(long, default_value_t = 0)]
        overlap: usize,
        /// Fraction of lines kept, or `auto` (estimated from the data's fraction of good lines).
        #[arg(long, default_value = "0.5")]
        fopt: Fopt,
        /// Worker threads (default: all cores); results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Time unit of the file when its header does not say (t_ms / t_s); the `pept` library and its peer scripts use s.
        #[arg(long, value_enum, default_value = "ms")]
        time_unit: TimeUnit,
        /// Reject (valid = 0) locations with a larger error estimate, mm (default: 5 x the median).
        #[arg(long)]
        max_error_mm: Option<f64>,
        /// Also score against this true trajectory (t,x,y,z).
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Time unit of the truth file when its header does not say.
        #[arg(long, value_enum, default_value = "ms")]
        truth_time_unit: TimeUnit,
    },
    /// Synthetic LoRs from an analytic tracer path (camera frame: origin at the
    /// centre of the field of view, y between the heads). Writes
    /// PREFIX_lors.csv, PREFIX_truth.csv, PREFIX_kind.csv, PREFIX_meta.json.
    Synth {
        #[arg(long, value_enum, default_value = "circle")]
        path: PathKind,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 3.0)]
        duration_s: f64,
        /// Circle / helix radius, mm.
        #[arg(long, default_value_t = 50.0)]
        radius_mm: f64,
        /// Revolutions per second (circle, helix).
        #[arg(long, default_value_t = 1.0)]
        freq: f64,
        /// Rise per revolution (helix), mm.
        #[arg(long, default_value_t = 50.0)]
        pitch_mm: f64,
        /// Centre of the circle / helix start, or the static point, mm.
        #[arg(long, num_args = 3, default_values_t = [0.0, 0.0, 0.0], allow_negative_numbers = true)]
        centre_mm: Vec<f64>,
        /// Line start and end, mm.
        #[arg(long, num_args = 3, default_values_t = [-50.0, 0.0, -100.0], allow_negative_numbers = true)]
        from_mm: Vec<f64>,
        #[arg(long, num_args = 3, default_values_t = [50.0, 50.0, 100.0], allow_negative_numbers = true)]
        to_mm: Vec<f64>,
        /// Detected LoRs per second at the path's start (sets the activity); overrides --activity-mbq.
        #[arg(long)]
        rate: Option<f64>,
        #[arg(long, default_value_t = 2.0)]
        activity_mbq: f64,
        #[arg(long, default_value_t = 0.0)]
        random_fraction: f64,
        #[arg(long, default_value_t = 0.0)]
        scatter_fraction: f64,
        #[arg(long, default_value_t = 0.2)]
        positron_range_mm: f64,
        #[arg(long, default_value_t = 0.5)]
        acollinearity_deg: f64,
        /// Camera definition (instruments/<name>.toml).
        #[arg(long, default_value = "pept_forte")]
        camera: String,
        /// Override the camera's hit blur FWHM, mm.
        #[arg(long)]
        fwhm_mm: Option<f64>,
        /// Time stamps in the LoR file: ms (interface) or s (pept library).
        #[arg(long, value_enum, default_value = "ms")]
        time_unit: TimeUnit,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Score locations against a true trajectory: bias and RMS per axis, 3D RMS.
    Score {
        locations: PathBuf,
        #[arg(long)]
        truth: PathBuf,
        #[arg(long, value_enum, default_value = "ms")]
        time_unit: TimeUnit,
        #[arg(long, value_enum, default_value = "ms")]
        truth_time_unit: TimeUnit,
        /// Only the locations flagged valid.
        #[arg(long)]
        valid_only: bool,
        /// Write the score as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Post-process locations: drop readings at field-of-view exits/returns,
    /// smoothing spline, 6-point regression velocity [5.1], Eulerian velocity
    /// map, axisymmetric (r, z) map, occupancy [6.7], plots.
    Track {
        locations: PathBuf,
        /// Output directory (track.csv, velocities.csv, map_*.csv, *.png).
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_enum, default_value = "ms")]
        time_unit: TimeUnit,
        #[arg(long, default_value_t = 3.0)]
        gap_factor: f64,
        #[arg(long, default_value_t = 2)]
        drop: usize,
        #[arg(long)]
        no_spline: bool,
        /// Map cell size, mm.
        #[arg(long, default_value_t = 10.0)]
        cell_mm: f64,
        /// Column axis (x, y) for the (r, z) map, mm; default the mean tracer position.
        #[arg(long, num_args = 2, allow_negative_numbers = true)]
        axis_mm: Option<Vec<f64>>,
        /// True trajectory to score velocities against.
        #[arg(long)]
        truth: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "ms")]
        truth_time_unit: TimeUnit,
    },
    /// Error against run time: locate one LoR file over a grid of sample
    /// sizes and f_opt values; writes pept_sweep.csv/json and plots.
    Sweep {
        lors: PathBuf,
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_delimiter = ',', default_value = "50,100,200,400,800")]
        samples: Vec<usize>,
        #[arg(long, value_delimiter = ',', default_value = "0.3,0.5,0.7,0.9,auto")]
        fopts: Vec<Fopt>,
        #[arg(long, default_value_t = 0)]
        overlap: usize,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        #[arg(long, value_enum, default_value = "ms")]
        time_unit: TimeUnit,
        #[arg(long, value_enum, default_value = "ms")]
        truth_time_unit: TimeUnit,
    },
    /// Time the locator (excluding file I/O) per thread count: locations per
    /// second and per CPU-second (median of --repeat runs after a warm-up).
    Bench {
        lors: PathBuf,
        #[arg(long, default_value_t = 200)]
        sample: usize,
        #[arg(long, default_value_t = 0)]
        overlap: usize,
        #[arg(long, default_value = "0.5")]
        fopt: Fopt,
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        #[arg(long, default_value_t = 7)]
        repeat: usize,
        #[arg(long, value_enum, default_value = "ms")]
        time_unit: TimeUnit,
        #[arg(long)]
        truth: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "ms")]
        truth_time_unit: TimeUnit,
        /// Append the results as JSON lines here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

fn v3(v: &[f64], scale: f64) -> [f64; 3] {
    [v[0] * scale, v[1] * scale, v[2] * scale]
}

fn check_fraction(name: &str, v: f64) -> Result<(), InputError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(InputError::new("<command line>", name, format!("must lie in [0, 1], got {v}")))
    }
}

pub fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Locate { lors, out, sample, overlap, fopt, threads, time_unit, max_error_mm, truth, truth_time_unit } => {
            if overlap >= sample || sample < 3 {
                return Err(InputError::new(
                    "<command line>",
                    "--overlap",
                    format!("need 3 <= sample and overlap < sample (sample {sample}, overlap {overlap})"),
                )
                .into());
            }
            let data = read_lors(&lors, time_unit)?;
            let truth = truth.map(|p| read_truth(&p, truth_time_unit)).transpose()?;
            let pool = rayon::ThreadPoolBuilder::new().num_threads(crate::runtime::threads::thread_count(threads)).build()?;
            let c0 = crate::runtime::clock::process_cpu_s();
            let t0 = Instant::now();
            let (lines, res) = pool.install(|| {
                let lines = prepare(&data);
                let res = locate_all(&lines, &LocateOpts { sample, overlap, fopt, max_error: max_error_mm.map(|e| e * 1e-3) });
                (lines, res)
            });
            let wall = t0.elapsed().as_secs_f64();
            let cpu = crate::runtime::clock::process_cpu_s() - c0;
            drop(lines);
            locations::write_locations(&out, &res.locations)?;
            let nv = res.locations.iter().filter(|l| l.valid).count();
            println!(
                "{} LoRs -> {} locations ({} valid) with sample {sample}, overlap {overlap}, f_opt {:.3}{}",
                data.len(),
                res.locations.len(),
                nv,
                res.fopt,
                res.auto.map(|a| format!(" (auto: good-line fraction {:.3}, sigma {:.2} mm)", a.good_fraction, a.sigma_m * 1e3)).unwrap_or_default()
            );
            println!(
                "  locate: wall {:.1} ms, CPU {:.1} ms -> {:.0} locations/s, {:.0} locations/CPU-s",
                wall * 1e3,
                cpu * 1e3,
                res.locations.len() as f64 / wall,
                res.locations.len() as f64 / cpu
            );
            if let Some(tr) = truth {
                print_score(&score_locations(&res.locations, &tr, false), "all");
            }
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Synth {
            path,
            out,
            duration_s,
            radius_mm,
            freq,
            pitch_mm,
            centre_mm,
            from_mm,
            to_mm,
            rate,
            activity_mbq,
            random_fraction,
            scatter_fraction,
            positron_range_mm,
            acollinearity_deg,
            camera,
            fwhm_mm,
            time_unit,
            seed,
        } => {
            check_fraction("--random-fraction", random_fraction)?;
            check_fraction("--scatter-fraction", scatter_fraction)?;
            if random_fraction + scatter_fraction > 1.0 {
                return Err(InputError::new("<command line>", "--scatter-fraction", "random + scatter fraction must not exceed 1").into());
            }
            if !(duration_s > 0.0 && duration_s.is_finite()) {
                return Err(InputError::new("<command line>", "--duration-s", "must be positive").into());
            }
            let (mut def, _) = load_camera(&camera, None)?;
            if let Some(f) = fwhm_mm {
                def.resolution_fwhm_mm = f;
                def.validate(Path::new("<command line>"))?;
            }
            let cam = Camera::centred(def, [0.0; 3]);
            let c = v3(&centre_mm, 1e-3);
            let ap = match path {
                PathKind::Circle => AnalyticPath::Circle { centre: c, radius: radius_mm * 1e-3, freq },
                PathKind::Helix => AnalyticPath::Helix { centre: c, radius: radius_mm * 1e-3, freq, pitch: pitch_mm * 1e-3 },
                PathKind::Line => AnalyticPath::Line { from: v3(&from_mm, 1e-3), to: v3(&to_mm, 1e-3), duration: duration_s },
                PathKind::Static => AnalyticPath::Static { at: c },
            };
            let traj = ap.sample(duration_s, 1e-4);
            let activity = match rate {
                Some(r) => activity_for_rate(&cam, traj.pos[0], r),
                None => activity_mbq,
            };
            let ep = EmuParams {
                activity_mbq: activity,
                positron_range_rms_mm: positron_range_mm,
                acollinearity_fwhm_deg: acollinearity_deg,
                random_fraction,
                scatter_fraction,
                seed,
                ..Default::default()
            };
            let em = emulate(&traj, &cam, &ep);
            let name = out.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "pept".into());
            let with = |suffix: &str| out.with_file_name(format!("{name}_{suffix}"));
            let mut l2 = em.lors.clone();
            if time_unit == TimeUnit::S {
                // write t in s: scale so that write_lors (ms) prints seconds, and name the header
                for l in l2.iter_mut() {
                    l.t *= 1e-3;
                }
            }
            write_lors(&with("lors.csv"), &l2)?;
            if time_unit == TimeUnit::S {
                let p = with("lors.csv");
                let text = std::fs::read_to_string(&p)?.replacen("t_ms,", "t_s,", 1);
                write_atomic(&p, text.as_bytes())?;
            }
            ap.sample(duration_s, 1e-3).write_csv(&with("truth.csv"))?;
            let kinds: String = std::iter::once("kind\n".to_string()).chain(em.kind.iter().map(|k| format!("{}\n", *k as u8))).collect();
            write_atomic(&with("kind.csv"), kinds.as_bytes())?;
            let nr = em.kind.iter().filter(|k| **k as u8 == 2).count();
            let ns = em.kind.iter().filter(|k| **k as u8 == 1).count();
            let meta = serde_json::json!({
                "path": format!("{path:?}"), "duration_s": duration_s, "camera": cam.def, "emulator": ep,
                "frame": "camera frame in mm: origin at the centre of the field of view, y between the heads (head 1 at -separation/2)",
                "lors": em.lors.len(), "random": nr, "scattered": ns, "decays": em.decays, "time_unit": format!("{time_unit:?}"),
            });
            write_atomic(&with("meta.json"), serde_json::to_string_pretty(&meta)?.as_bytes())?;
            println!(
                "wrote {} ({} LoRs over {duration_s} s, {:.1}% random, {:.1}% scattered, activity {:.3} MBq), {}, {}, {}",
                with("lors.csv").display(),
                em.lors.len(),
                100.0 * nr as f64 / em.lors.len().max(1) as f64,
                100.0 * ns as f64 / em.lors.len().max(1) as f64,
                activity,
                with("truth.csv").display(),
                with("kind.csv").display(),
                with("meta.json").display()
            );
            Ok(())
        }
        Command::Score { locations: lp, truth, time_unit, truth_time_unit, valid_only, json } => {
            let locs = locations::read_locations(&lp, time_unit)?;
            let tr = read_truth(&truth, truth_time_unit)?;
            let sc = score_locations(&locs, &tr, valid_only);
            print_score(&sc, if valid_only { "valid" } else { "all" });
            if let Some(j) = json {
                write_atomic(&j, serde_json::to_string_pretty(&sc)?.as_bytes())?;
            }
            Ok(())
        }
        Command::Track { locations: lp, out, time_unit, gap_factor, drop, no_spline, cell_mm, axis_mm, truth, truth_time_unit } => {
            let locs = locations::read_locations(&lp, time_unit)?;
            let track = build_track(&locs, &TrackOpts { gap_factor, drop, spline: !no_spline, ..Default::default() });
            std::fs::create_dir_all(&out)?;
            locations::write_track(&out.join("track.csv"), &track)?;
            locations::write_velocities(&out.join("velocities.csv"), &track.velocities)?;
            println!(
                "{} locations -> {} track points ({} rejected, {} removed at {} field-of-view exits), {} velocities; noise sigma x/y/z {:.3}/{:.3}/{:.3} mm",
                locs.len(),
                track.points.len(),
                track.removed_invalid,
                track.removed_fov,
                track.exits,
                track.velocities.len(),
                track.sigma[0] * 1e3,
                track.sigma[1] * 1e3,
                track.sigma[2] * 1e3
            );
            if track.points.is_empty() {
                return Ok(());
            }
            let c = cell_mm * 1e-3;
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for p in &track.points {
                for a in 0..3 {
                    lo[a] = lo[a].min(p.pos[a]);
                    hi[a] = hi[a].max(p.pos[a]);
                }
            }
            let snap = |v: f64| (v / c).floor() * c;
            let nx = (((hi[0] - snap(lo[0])) / c).floor() as usize + 1).max(1);
            let nz = (((hi[2] - snap(lo[2])) / c).floor() as usize + 1).max(1);
            let gxz = Grid { plane: Plane::Xz, lo: [snap(lo[0]), snap(lo[2])], cell: [c, c], n: [nx, nz] };
            let (xc, yc) = match &axis_mm {
                Some(a) => (a[0] * 1e-3, a[1] * 1e-3),
                None => {
                    let n = track.points.len() as f64;
                    (track.points.iter().map(|p| p.pos[0]).sum::<f64>() / n, track.points.iter().map(|p| p.pos[1]).sum::<f64>() / n)
                }
            };
            let rmax = track.points.iter().map(|p| ((p.pos[0] - xc).powi(2) + (p.pos[1] - yc).powi(2)).sqrt()).fold(0.0, f64::max);
            let grz = Grid { plane: Plane::Rz { xc, yc }, lo: [0.0, snap(lo[2])], cell: [c, c], n: [((rmax / c).floor() as usize + 1).max(1), nz] };
            for (g, stem) in [(gxz, "map_xz"), (grz, "map_rz")] {
                let vm = VelocityMap::from_velocities(g, &track.velocities);
                let occ = occupancy(&g, &track.points);
                vm.write_csv(&out.join(format!("{stem}.csv")), Some(&occ), 1)?;
                plots::maps(&out, stem, "PEPT", &vm, Some(&occ), 1)?;
            }
            let tr = truth.map(|p| read_truth(&p, truth_time_unit)).transpose()?;
            plots::positions(&out, "positions", &locs, Some(&track), tr.as_ref(), None)?;
            if let Some(tr) = tr {
                let vs = score_velocities(&track.velocities, &tr);
                println!(
                    "  velocity vs truth: {} samples, RMS x/y/z {:.1}/{:.1}/{:.1} mm/s, 3D {:.1} mm/s, mean speed error {:+.2}% (true mean speed {:.1} mm/s)",
                    vs.n,
                    vs.rms_mm_s[0],
                    vs.rms_mm_s[1],
                    vs.rms_mm_s[2],
                    vs.rms_3d_mm_s,
                    100.0 * vs.mean_speed_rel_error,
                    vs.mean_true_speed_mm_s
                );
                write_atomic(&out.join("velocity_score.json"), serde_json::to_string_pretty(&vs)?.as_bytes())?;
            }
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Sweep { lors, truth, out, samples, fopts, overlap, threads, repeat, time_unit, truth_time_unit } => {
            let data = read_lors(&lors, time_unit)?;
            let tr = read_truth(&truth, truth_time_unit)?;
            let lines = prepare(&data);
            std::fs::create_dir_all(&out)?;
            sweep::sweep(&lines, &tr, &samples, &fopts, overlap, threads, repeat, &out)?;
            println!("wrote {}/pept_sweep.csv, pept_sweep_error_vs_cpu.png, pept_sweep_error_vs_resolution.png", out.display());
            Ok(())
        }
        Command::Bench { lors, sample, overlap, fopt, threads, repeat, time_unit, truth, truth_time_unit, json } => {
            let data = read_lors(&lors, time_unit)?;
            let tr = truth.map(|p| read_truth(&p, truth_time_unit)).transpose()?;
            let lines = prepare(&data);
            let o = LocateOpts { sample, overlap, fopt, max_error: None };
            for &t in &threads {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(t.max(1)).build()?;
                let (res, wall, cpu) = pool.install(|| sweep::timed_locate(&lines, &o, repeat));
                let n = res.locations.len() as f64;
                let sc = tr.as_ref().map(|tr| score_locations(&res.locations, tr, false));
                println!(
                    "threads {t}: {} locations, f_opt {:.3}, wall {:.2} ms ({:.0} locations/s), CPU {:.2} ms ({:.0} locations/CPU-s){}",
                    res.locations.len(),
                    res.fopt,
                    wall * 1e3,
                    n / wall,
                    cpu * 1e3,
                    n / cpu,
                    sc.map(|s| format!(", 3D RMS {:.3} mm", s.rms_3d_mm)).unwrap_or_default()
                );
                if let Some(j) = &json {
                    let rec = serde_json::json!({"lors": lors.display().to_string(), "sample": sample, "overlap": overlap, "fopt": res.fopt,
                        "threads": t, "locations": res.locations.len(), "wall_s": wall, "cpu_s": cpu,
                        "locations_per_s": n / wall, "locations_per_cpu_s": n / cpu, "score": sc});
                    let mut text = std::fs::read_to_string(j).unwrap_or_default();
                    text.push_str(&rec.to_string());
                    text.push('\n');
                    write_atomic(j, text.as_bytes())?;
                }
            }
            Ok(())
        }
    }
}

fn print_score(s: &super::scoring::LocationScore, what: &str) {
    println!(
        "  error vs truth ({what}, {} scored, mm): bias x {:+.3} y {:+.3} z {:+.3} | RMS x {:.3} y {:.3} z {:.3} | 3-D RMS {:.3}, median {:.3}, p95 {:.3} | mean error estimate {:.3}",
        s.n, s.bias_mm[0], s.bias_mm[1], s.bias_mm[2], s.rms_mm[0], s.rms_mm[1], s.rms_mm[2], s.rms_3d_mm, s.median_3d_mm, s.p95_3d_mm, s.mean_error_estimate_mm
    );
}
