//! `spoutlab piv ...` commands.

use super::analyze::{analyze_with, Settings, Workspace};
use super::image::{read_grey, read_npy_field, write_npy_field, write_u16};
use super::interp::Interp;
use super::metrics::score_against_field;
use super::synth::{generate, generate_into, truth_field, Field, SynthParams};
use crate::error::InputError;
use anyhow::Result;
use clap::Subcommand;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Subcommand)]
pub enum Command {
    /// Cross-correlation PIV on a pair of 8/16-bit grey TIFF/PNG frames.
    /// Writes VECTORS.csv: x_px,y_px,dx_px,dy_px,valid (pixel-centre
    /// origin, x right, y down; valid 0 = replaced after the median test or
    /// an empty window).
    Analyze {
        frame_a: PathBuf,
        frame_b: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Final interrogation window, px.
        #[arg(long, default_value_t = 32)]
        window: usize,
        /// Window overlap fraction.
        #[arg(long, default_value_t = 0.5)]
        overlap: f64,
        /// Passes: the first at 2 x window (see --first-window), the rest at window.
        #[arg(long, default_value_t = 3)]
        passes: usize,
        /// First-pass window, px (default 2 x window).
        #[arg(long)]
        first_window: Option<usize>,
        /// Image interpolation for window deformation: quintic, cubic or linear.
        #[arg(long, default_value = "quintic")]
        interp: Interp,
        /// Intermediate passes (all but the last): deformation with cubic,
        /// quintic or linear interpolation, or `offset` (integer window
        /// offset, no deformation). The last pass uses --interp.
        #[arg(long, default_value = "cubic")]
        interp_intermediate: String,
        /// Integer window offset only (no image deformation).
        #[arg(long)]
        no_deform: bool,
        /// FFT correlation in every deformed / offset pass (default: they
        /// use the direct correlation around the predictor, FFT as
        /// fallback; the refinement of the binned first pass is direct
        /// either way).
        #[arg(long)]
        fft_only: bool,
        /// First pass on frames binned N x N (window and step / N), then
        /// refined at full resolution around the binned peak (see
        /// --no-first-refine); 1 = the first pass's FFT at full resolution.
        #[arg(long, default_value_t = 2)]
        first_bin: usize,
        /// With --first-bin > 1: keep the binned estimate as the first pass
        /// (no full-resolution refinement; faster, ~0.001 px more error at
        /// integer shifts).
        #[arg(long)]
        no_first_refine: bool,
        /// Overlap-corrected three-point Gaussian fit (each correlation
        /// value divided by the overlap fraction of its lag; the plain fit
        /// is biased ~8% toward zero at 32 px).
        #[arg(long)]
        unbias: bool,
        /// With the refined binned first pass: bin-locate every Nth window
        /// in x and y (1 = every window).
        #[arg(long, default_value_t = 2)]
        first_locate_stride: usize,
        /// Deformed passes: climb over the 3 x 3 lag neighbourhood (default:
        /// the four edge neighbours).
        #[arg(long)]
        direct_3x3: bool,
        /// Normalised median test threshold (Westerweel & Scarano 2005).
        #[arg(long, default_value_t = 2.0)]
        median_threshold: f64,
        /// Flag windows whose grey-level standard deviation in either frame
        /// is below this (grey levels: ~5 x the camera noise; 0 = off):
        /// particle-free windows (signal.rs).
        #[arg(long, default_value_t = 0.0)]
        min_std: f64,
        /// Ground truth (.npy, float (H, W, 2), px at pixel centres): print bias and RMS.
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Border excluded from scoring, px (default: the final window).
        #[arg(long)]
        border: Option<f64>,
        /// Time the analysis: 1 warm-up and this many timed runs.
        #[arg(long, default_value_t = 0)]
        repeat: usize,
        /// Worker threads (default all cores); the vectors do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Append a JSON line with timings (and scores) to this file.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Generate synthetic tracer-image pairs with exact truth: PREFIX_a.tif,
    /// PREFIX_b.tif (16-bit), PREFIX_truth.npy (float64 (H, W, 2), px at
    /// pixel centres) and PREFIX_meta.json.
    Synth {
        #[arg(long, default_value = "runs/piv_synth")]
        out_dir: PathBuf,
        #[arg(long, default_value = "pair")]
        prefix: String,
        #[arg(long, default_value_t = 1280)]
        width: usize,
        #[arg(long, default_value_t = 608)]
        height: usize,
        /// Particles per pixel.
        #[arg(long, default_value_t = 0.02)]
        ppp: f64,
        /// Particle image e^-2 diameter, px.
        #[arg(long, default_value_t = 3.0)]
        diameter: f64,
        /// uniform | lamb | shear
        #[arg(long, default_value = "uniform")]
        field: String,
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        dx: f64,
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        dy: f64,
        /// Lamb-Oseen core radius, px.
        #[arg(long, default_value_t = 120.0)]
        rc: f64,
        /// Lamb-Oseen peak tangential displacement, px.
        #[arg(long, default_value_t = 6.0, allow_hyphen_values = true)]
        vmax: f64,
        /// Shear amplitude, px.
        #[arg(long, default_value_t = 4.0, allow_hyphen_values = true)]
        amp: f64,
        /// Shear wavelength, px.
        #[arg(long, default_value_t = 256.0)]
        wavelength: f64,
        /// Bit depth of the data (8, 12 or 16); written as 16-bit TIFF (or PNG with --format png).
        #[arg(long, default_value_t = 16)]
        bits: u32,
        /// Peak intensity, fraction of full scale.
        #[arg(long, default_value_t = 0.7)]
        imax: f64,
        /// Read-noise std, fraction of full scale.
        #[arg(long, default_value_t = 0.0)]
        noise: f64,
        /// Background, fraction of full scale.
        #[arg(long, default_value_t = 0.0)]
        background: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// tif or png
        #[arg(long, default_value = "tif")]
        format: String,
        /// Throughput benchmark: generate this many pairs in memory (seeds
        /// seed, seed+1, ...), in parallel, print pairs/s; writes nothing.
        #[arg(long)]
        bench: Option<usize>,
        /// With --bench: also write each pair as 16-bit TIFFs into this
        /// directory (e.g. a tmpfs) and report that rate too.
        #[arg(long)]
        bench_write: Option<PathBuf>,
    },
    /// Error-versus-run-time sweep over final window and passes on synthetic pairs.
    /// Known-motion phantom of a real bed: frame A = the snapshot of a
    /// finished run's truth.h5 nearest --time, frame B = the same beads
    /// moved by --motion (shift, rotate, jet, ballistic); both go through
    /// the case's [instruments.piv] emulator. Writes OUT/piv (frames,
    /// ia_truth.csv, phantom_truth.csv with the exact truth), OUT/plots,
    /// OUT/report.json.
    Phantom {
        /// The case whose [instruments.piv] table (camera, window, ...) is used.
        #[arg(long)]
        case: PathBuf,
        /// truth.h5 of a finished run of that case.
        #[arg(long)]
        truth: PathBuf,
        /// Snapshot time, s (the nearest stored snapshot is used).
        #[arg(long, default_value_t = 0.3)]
        time: f64,
        /// shift | rotate | jet | ballistic.
        #[arg(long, default_value = "shift")]
        motion: String,
        /// shift: displacement, px per pair (image axes, y down).
        #[arg(long, default_value_t = 2.3)]
        dx: f64,
        #[arg(long, default_value_t = -1.6)]
        dy: f64,
        /// rotate: angle per pair, degrees, about (cx, cy) px (default image centre).
        #[arg(long, default_value_t = 0.5)]
        angle_deg: f64,
        #[arg(long)]
        cx: Option<f64>,
        #[arg(long)]
        cy: Option<f64>,
        /// jet: peak upward displacement (px), centre column (px), e-fold half-width (px).
        #[arg(long, default_value_t = 10.0)]
        amp: f64,
        #[arg(long, default_value_t = 262.0)]
        xc: f64,
        #[arg(long, default_value_t = 30.0)]
        width: f64,
        /// Case overrides, as for `spoutlab run` (e.g. 'instruments.piv.window=64').
        #[arg(long = "set")]
        set: Vec<String>,
        #[arg(long)]
        out: PathBuf,
    },
    Sweep {
        #[arg(long, default_value = "runs/piv_sweep")]
        out: PathBuf,
        /// Fewer cases (smoke test).
        #[arg(long)]
        quick: bool,
    },
}

fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new().num_threads(crate::runtime::threads::thread_count(threads)).build()?)
}

pub fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Analyze {
            frame_a,
            frame_b,
            out,
            window,
            overlap,
            passes,
            first_window,
            interp,
            interp_intermediate,
            no_deform,
            fft_only,
            first_bin,
            no_first_refine,
            unbias,
            first_locate_stride,
            direct_3x3,
            median_threshold,
            min_std,
            truth,
            border,
            repeat,
            threads,
            json,
        } => {
            let a = read_grey(&frame_a)?;
            let b = read_grey(&frame_b)?;
            if a.w != b.w || a.h != b.h {
                return Err(InputError::new(&frame_b, "size", format!("{} x {} px differs from FRAME_A's {} x {} px", b.w, b.h, a.w, a.h)).into());
            }
            let set = Settings {
                window,
                overlap,
                passes,
                first_window,
                deform: !no_deform,
                interp,
                interp_intermediate: Some(if interp_intermediate == "offset" {
                    Interp::Cubic
                } else {
                    interp_intermediate.parse().map_err(|m: String| InputError::new(Path::new("spoutlab piv analyze"), "--interp-intermediate", m))?
                }),
                offset_intermediate: interp_intermediate == "offset",
                direct: !fft_only,
                first_bin,
                first_refine: !no_first_refine,
                unbias,
                first_locate_stride,
                direct_plus: !direct_3x3,
                median_threshold,
                min_window_std: min_std,
                ..Settings::default()
            };
            set.check(a.w, a.h).map_err(|m| InputError::new(&frame_a, "--window/--overlap/--passes", m))?;
            let pool = pool(threads)?;
            let truth = match &truth {
                Some(t) => {
                    let f = read_npy_field(t)?;
                    if f.w != a.w || f.h != a.h {
                        return Err(InputError::new(t, "shape", format!("{} x {} differs from the frames' {} x {}", f.w, f.h, a.w, a.h)).into());
                    }
                    Some(f)
                }
                None => None,
            };
            // one workspace for all repeats, as for a sequence of pairs
            let mut ws = Workspace::default();
            let mut run_once = || pool.install(|| analyze_with(&mut ws, &a, &b, &set)).map_err(|m| anyhow::anyhow!("PIV analysis failed: {m}"));
            let (mut times, mut cpus) = (Vec::new(), Vec::new());
            let mut vf = run_once()?;
            for _ in 0..repeat {
                let c0 = crate::runtime::clock::process_cpu_s();
                let t0 = Instant::now();
                vf = run_once()?;
                times.push(t0.elapsed().as_secs_f64());
                cpus.push(crate::runtime::clock::process_cpu_s() - c0);
            }
            crate::io::atomic::write_atomic(&out, vf.to_csv().as_bytes())?;
            let nvec = vf.x.len();
            let nvalid = vf.valid.iter().filter(|v| **v).count();
            println!(
                "{} vectors ({} x {}), {:.2}% replaced, window {} px, {} passes -> {}",
                nvec,
                vf.grid.nx,
                vf.grid.ny,
                100.0 * (nvec - nvalid) as f64 / nvec as f64,
                window,
                passes,
                out.display()
            );
            let mut rec = serde_json::json!({
                "frame_a": frame_a, "window": window, "overlap": overlap, "passes": passes,
                "interp": format!("{interp:?}"), "interp_intermediate": interp_intermediate, "direct": !fft_only,
                "first_bin": first_bin, "fft_fallback": vf.fft_fallback, "vectors": nvec, "replaced_fraction": (nvec - nvalid) as f64 / nvec as f64,
            });
            if !times.is_empty() {
                let med = |v: &mut Vec<f64>| {
                    v.sort_by(|x, y| x.partial_cmp(y).unwrap());
                    v[v.len() / 2]
                };
                let (tw, tc) = (med(&mut times.clone()), med(&mut cpus.clone()));
                let cpu_mean = cpus.iter().sum::<f64>() / cpus.len() as f64;
                println!(
                    "  time per pair: wall median {:.1} ms (min {:.1}), CPU median {:.1} ms, CPU mean {:.1} ms, {} runs; {:.0} vectors/CPU-s",
                    tw * 1e3,
                    times.iter().cloned().fold(f64::INFINITY, f64::min) * 1e3,
                    tc * 1e3,
                    cpu_mean * 1e3,
                    times.len(),
                    nvec as f64 / cpu_mean
                );
                rec["cpu_mean_s"] = cpu_mean.into();
                rec["wall_median_s"] = tw.into();
                rec["cpu_median_s"] = tc.into();
                rec["cpu_times_s"] = cpus.clone().into();
                rec["wall_times_s"] = times.clone().into();
            }
            if let Some(t) = &truth {
                let bd = border.unwrap_or(window as f64);
                let s = score_against_field(&vf, t, bd);
                println!(
                    "  scored {} vectors (border {} px): bias u {:+.4} v {:+.4} px | RMS u {:.4} v {:.4} total {:.4} px | |err|>0.5px {:.2}%",
                    s.n,
                    bd,
                    s.bias_u,
                    s.bias_v,
                    s.rms_u,
                    s.rms_v,
                    s.rms_total,
                    100.0 * s.frac_gt_0p5
                );
                rec["score"] = serde_json::to_value(s)?;
            }
            if let Some(j) = json {
                use std::io::Write;
                let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&j)?;
                writeln!(f, "{}", rec)?;
            }
            Ok(())
        }
        Command::Synth {
            out_dir,
            prefix,
            width,
            height,
            ppp,
            diameter,
            field,
            dx,
            dy,
            rc,
            vmax,
            amp,
            wavelength,
            bits,
            imax,
            noise,
            background,
            seed,
            format,
            bench,
            bench_write,
        } => {
            let cli = Path::new("spoutlab piv synth");
            let field = match field.as_str() {
                "uniform" => Field::Uniform { dx, dy },
                "lamb" => Field::Lamb { rc, vmax, dx, dy },
                "shear" => Field::Shear { amp, wavelength, dx, dy },
                o => return Err(InputError::new(cli, "--field", format!("unknown field `{o}`, expected uniform, lamb or shear")).into()),
            };
            if matches!(field, Field::Lamb { rc, .. } if !(rc > 0.0)) {
                return Err(InputError::new(cli, "--rc", "must be > 0").into());
            }
            if matches!(field, Field::Shear { wavelength, .. } if !(wavelength > 0.0)) {
                return Err(InputError::new(cli, "--wavelength", "must be > 0").into());
            }
            let ext = match format.as_str() {
                "tif" | "tiff" => "tif",
                "png" => "png",
                o => return Err(InputError::new(cli, "--format", format!("`{o}`: expected tif or png")).into()),
            };
            let p = SynthParams { width, height, ppp, diameter, field, bits, imax, noise, background, sheet: true, seed };
            p.check().map_err(|m| InputError::new(cli, "parameters", m))?;
            if let Some(n) = bench {
                use rayon::prelude::*;
                let n = n.max(1);
                let _ = generate(&p); // warm-up
                let c0 = crate::runtime::clock::process_cpu_s();
                let t0 = Instant::now();
                let total: usize = (0..n)
                    .into_par_iter()
                    .map_init(
                        || generate(&p),
                        |pr, k| {
                            let mut q = p.clone();
                            q.seed = seed + k as u64;
                            generate_into(&q, pr);
                            pr.a.data.len() + pr.b.data.len()
                        },
                    )
                    .sum();
                let wall = t0.elapsed().as_secs_f64();
                let cpu = crate::runtime::clock::process_cpu_s() - c0;
                println!(
                    "synth bench (in memory): {n} pairs {width} x {height} ppp {ppp} noise {noise} on {} threads: {:.1} pairs/s wall, {:.2} ms CPU per pair ({} px)",
                    rayon::current_num_threads(),
                    n as f64 / wall,
                    cpu / n as f64 * 1e3,
                    total
                );
                if let Some(dir) = &bench_write {
                    std::fs::create_dir_all(dir)?;
                    let c0 = crate::runtime::clock::process_cpu_s();
                    let t0 = Instant::now();
                    (0..n).into_par_iter().try_for_each(|k| -> Result<()> {
                        let mut q = p.clone();
                        q.seed = seed + k as u64;
                        let pr = generate(&q);
                        write_u16(&dir.join(format!("{prefix}{k:05}_a.tif")), &pr.a)?;
                        write_u16(&dir.join(format!("{prefix}{k:05}_b.tif")), &pr.b)?;
                        Ok(())
                    })?;
                    let wall = t0.elapsed().as_secs_f64();
                    let cpu = crate::runtime::clock::process_cpu_s() - c0;
                    println!(
                        "synth bench (generate + write 16-bit TIFF to {}): {:.1} pairs/s wall, {:.2} ms CPU per pair",
                        dir.display(),
                        n as f64 / wall,
                        cpu / n as f64 * 1e3
                    );
                }
                return Ok(());
            }
            let t0 = Instant::now();
            let pair = generate(&p);
            let tgen = t0.elapsed().as_secs_f64();
            let base = out_dir.join(&prefix);
            let name = |s: &str| PathBuf::from(format!("{}_{s}", base.display()));
            write_u16(&name(&format!("a.{ext}")), &pair.a)?;
            write_u16(&name(&format!("b.{ext}")), &pair.b)?;
            write_npy_field(&name("truth.npy"), width, height, &truth_field(&p))?;
            let meta = serde_json::json!({
                "generator": "spoutlab piv synth", "version": env!("CARGO_PKG_VERSION"), "params": p,
                "particles_incl_margin": pair.particles,
                "convention": "pixel (r,c) centred at (x=c,y=r), x right, y down; particle at midpoint X drawn at X-d/2 in A and X+d/2 in B; truth = d at the midpoint, px per pair",
            });
            crate::io::atomic::write_atomic(&name("meta.json"), serde_json::to_string_pretty(&meta)?.as_bytes())?;
            println!(
                "wrote {}_a.{ext}, _b.{ext}, _truth.npy, _meta.json ({} particles incl. margin, generated in {:.1} ms)",
                base.display(),
                pair.particles,
                tgen * 1e3
            );
            Ok(())
        }
        Command::Phantom { case, truth, time, motion, dx, dy, angle_deg, cx, cy, amp, xc, width, set, out } => {
            use super::phantom::{run_phantom, Motion};
            let m = match motion.as_str() {
                "shift" => Motion::Shift { dx, dy },
                // default centre: the centre of a 608 x 1280 px frame
                "rotate" => Motion::Rotate { angle_deg, cx: cx.unwrap_or(303.5), cy: cy.unwrap_or(639.5) },
                "jet" => Motion::Jet { amp, xc, width },
                "ballistic" => Motion::Ballistic,
                o => return Err(InputError::new("--motion", "", format!("`{o}`: expected shift, rotate, jet or ballistic")).into()),
            };
            let rep = run_phantom(&case, &set, &truth, time, m, &out)?;
            for k in ["piv_rms_px", "piv_bias_u_px", "piv_bias_v_px", "piv_frac_within_0p1px", "piv_frac_within_0p5px", "piv_valid_fraction"] {
                println!("{k} {:.4}", rep.metrics.get(k).copied().unwrap_or(f64::NAN));
            }
            println!("wrote {}/piv, {}/report.json", out.display(), out.display());
            Ok(())
        }
        Command::Sweep { out, quick } => super::sweep::sweep(&out, quick),
    }
}
