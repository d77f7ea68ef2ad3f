//! `spoutlab ect sweep` (docs/ect.md, "Validation"): image error against
//! reconstruction time over method and iteration count, and the stopping
//! rules, on the five standard phantoms through the nonlinear field model,
//! each with `REPS` noise realisations (noise 0.005 x (full - empty) per
//! pair). Image error e = |K - g| / |g| and correlation over the active
//! pixels on the normalised image K clipped to [0, 1], averaged over the
//! realisations. Writes `ect_sweep.csv`, `ect_sweep.png`, `ect_stopping.csv`
//! and the mean/RMS maps of the centred-disc batch.

use crate::instruments::ect::analyse::{analyse, best, default_candidates, normalise_frames, select};
use crate::instruments::ect::cli::SweepArgs;
use crate::instruments::ect::concentration::Concentration;
use crate::instruments::ect::fem::Fem;
use crate::instruments::ect::phantoms::phantom_caps;
use crate::instruments::ect::recon::{Method, Recon};
use crate::instruments::ect::sensitivity::load_or_compute;
use crate::instruments::ect::sensor::Sensor;
use crate::instruments::ect::series::{write_series, ImageGeometry};
use crate::io::table::TableWriter;
use crate::plot::{chart, Axes, Series};
use crate::runtime::clock::Stopwatch;
use crate::score::{correlation, relative_error};
use anyhow::Result;
use faer::{Mat, MatRef};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

/// Noise realisations per phantom (timings are per frame of a batch of
/// 5 x REPS frames).
const REPS: usize = 200;
/// Noise std on lambda (fraction of full - empty per pair).
const NOISE: f64 = 0.005;

/// The sweep's frames: per phantom REPS noisy copies, and their true images.
struct Batch {
    recon: Recon,
    names: Vec<String>,
    frames: Vec<Vec<f64>>,
    truth: Vec<Vec<f64>>,
    empty: Vec<f64>,
    full: Vec<f64>,
}

impl Batch {
    /// Mean image error and correlation per phantom of reconstructed K
    /// (n_act x frames), K clipped to [0, 1], accumulated over the
    /// realisations.
    fn score(&self, k: MatRef<'_, f64>) -> Vec<(f64, f64)> {
        let recon = &self.recon;
        (0..self.names.len())
            .map(|pi| {
                let (mut e, mut cc) = (0.0, 0.0);
                for r in 0..REPS {
                    let j = pi * REPS + r;
                    let g: Vec<f64> = recon.active.iter().map(|&p| self.truth[j][p]).collect();
                    let kk: Vec<f64> = (0..recon.active.len()).map(|a| k[(a, j)].clamp(0.0, 1.0)).collect();
                    e += relative_error(&kk, &g) / REPS as f64;
                    cc += correlation(&kk, &g) / REPS as f64;
                }
                (e, cc)
            })
            .collect()
    }

    /// Mean image error per phantom of reconstructed K (the mean of the
    /// realisations' errors), K clipped to [0, 1].
    fn errors(&self, k: &Mat<f64>) -> Vec<f64> {
        let recon = &self.recon;
        (0..self.names.len())
            .map(|pi| {
                (0..REPS)
                    .map(|r| {
                        let j = pi * REPS + r;
                        let g: Vec<f64> = recon.active.iter().map(|&p| self.truth[j][p]).collect();
                        let kk: Vec<f64> = (0..recon.active.len()).map(|a| k[(a, j)].clamp(0.0, 1.0)).collect();
                        relative_error(&kk, &g)
                    })
                    .sum::<f64>()
                    / REPS as f64
            })
            .collect()
    }
}

/// The methods of the sweep with their table names.
fn methods(sigma2: f64) -> Vec<(String, Method)> {
    let mut methods: Vec<(String, Method)> = vec![("lbp".into(), Method::Lbp)];
    for &mu in &[1e-4, 1e-3, 1e-2] {
        methods.push((format!("tikhonov_mu{mu:.0e}"), Method::Tikhonov { mu: mu * sigma2 }));
    }
    for &it in &[1usize, 5, 10, 20, 50, 110, 200, 500, 1000] {
        for &f in &[1.0, 1.8] {
            methods.push((format!("landweber_{it}_a{f}"), Method::Landweber { iterations: it, alpha: f / sigma2, project: true }));
        }
    }
    methods
}

/// Run the sweep.
pub fn run(args: &SweepArgs) -> Result<()> {
    let (sensor, out) = (&args.sensor, &args.out);
    let s = Sensor::load(sensor)?;
    std::fs::create_dir_all(out)?;
    let fem = Fem::new(&s, s.mesh_h())?;
    let (model, _) = load_or_compute(&args.cache_dir, &s)?;
    let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
    let (empty, full, ph) = phantom_caps(&s, &fem, s.eps_high())?;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(12345);
    let mut frames = Vec::new();
    let mut truth = Vec::new();
    for p in &ph {
        for _ in 0..REPS {
            frames.push(
                p.caps
                    .iter()
                    .zip(empty.iter().zip(&full))
                    .map(|(c, (l, h))| c + Normal::new(0.0, NOISE * (h - l)).unwrap().sample(&mut rng))
                    .collect::<Vec<f64>>(),
            );
            truth.push(p.image.clone());
        }
    }
    let names: Vec<String> = ph.iter().map(|p| p.name.clone()).collect();
    let batch = Batch { recon, names, frames, truth, empty, full };
    let landweber_per = error_vs_time(&s, &batch, out)?;
    stopping(&batch, &landweber_per, out)?;
    // Mean/RMS maps of the centred-disc batch, as a demonstration of the series output.
    let recon = &batch.recon;
    let m = Method::Landweber { iterations: 110, alpha: recon.default_alpha(), project: true };
    let an = analyse(recon, &s, &batch.frames[..REPS], &batch.empty, &batch.full, m, Concentration::Maxwell)?;
    let g = ImageGeometry { n: s.pixels, r: s.inner_radius_m, active: &model.grid.active };
    write_series(out, out, "sweep_centre_disc", g, &an.eps, None, s.packed_fraction)?;
    println!("wrote {}", out.join("ect_sweep.csv").display());
    Ok(())
}

/// One Landweber count of the error-vs-time table (alpha 1.8/sigma^2):
/// iterations, error per phantom, mean error.
struct LandweberPoint {
    iterations: usize,
    per_phantom: Vec<f64>,
    mean: f64,
}

/// Every method on the whole batch: `ect_sweep.csv` and `ect_sweep.png`.
fn error_vs_time(s: &Sensor, b: &Batch, out: &Path) -> Result<Vec<LandweberPoint>> {
    let recon = &b.recon;
    let mut w = TableWriter::create(&out.join("ect_sweep.csv"))?;
    let mut header: Vec<String> =
        ["method", "iterations", "alpha_sigma2", "ms_per_frame", "frames_per_s", "mean_image_error", "mean_correlation", "mean_residual_percent"]
            .map(String::from)
            .to_vec();
    for name in &b.names {
        header.extend([format!("e_{name}"), format!("cc_{name}")]);
    }
    w.header(&header)?;
    let (mut pts_lw, mut pts_other, mut lw_per) = (Vec::new(), Vec::new(), Vec::new());
    for (name, m) in methods(recon.sigma2) {
        let clock = Stopwatch::start();
        let an = analyse(recon, s, &b.frames, &b.empty, &b.full, m, Concentration::Parallel)?;
        let dt = clock.elapsed().wall_s;
        let per = b.score(an.k.as_ref());
        let me = per.iter().map(|p| p.0).sum::<f64>() / per.len() as f64;
        let mc = per.iter().map(|p| p.1).sum::<f64>() / per.len() as f64;
        let mres = an.residual.iter().sum::<f64>() / an.residual.len() as f64;
        let (it, a2) = match m {
            Method::Landweber { iterations, alpha, .. } => (iterations, alpha * recon.sigma2),
            _ => (0, 0.0),
        };
        let ms = 1e3 * dt / b.frames.len() as f64;
        let mut row = vec![
            name.clone(),
            it.to_string(),
            format!("{a2:.3}"),
            format!("{ms:.5}"),
            format!("{:.0}", b.frames.len() as f64 / dt),
            format!("{me:.4}"),
            format!("{mc:.4}"),
            format!("{mres:.3}"),
        ];
        for (e, c) in &per {
            row.extend([format!("{e:.4}"), format!("{c:.4}")]);
        }
        w.fields(&row)?;
        println!("{name:<24} {ms:9.5} ms/frame  error {me:.4}  cc {mc:.4}  residual {mres:.3} %");
        if name.starts_with("landweber") && name.ends_with("a1.8") {
            pts_lw.push((ms, me));
            lw_per.push(LandweberPoint { iterations: it, per_phantom: per.iter().map(|p| p.0).collect(), mean: me });
        } else if !name.starts_with("landweber") {
            pts_other.push((ms, me));
        }
    }
    w.finish()?;
    chart(
        &out.join("ect_sweep.png"),
        "ECT: mean image error (5 phantoms, noise 0.005) vs reconstruction time",
        "ms per frame (batched)",
        "relative image error",
        &[Series::line("projected Landweber, alpha = 1.8/sigma^2 (1..1000 it)", pts_lw), Series::markers("LBP, Tikhonov", pts_other)],
        Axes { log_x: true, log_y: false },
    )?;
    Ok(lw_per)
}

/// Stopping rules on the sweep's frames (noise known): image error of the
/// discrepancy principle (tau x delta, delta = 0.005 sqrt(n_pairs)) and of
/// the residual selection (`--select`) against the best fixed iteration
/// count per phantom -> `ect_stopping.csv`.
fn stopping(b: &Batch, lw_per: &[LandweberPoint], out: &Path) -> Result<()> {
    let recon = &b.recon;
    let lam = normalise_frames(recon, &b.frames, &b.empty, &b.full);
    let errors = |k: &Mat<f64>| b.errors(k);
    let mut w = TableWriter::create(&out.join("ect_stopping.csv"))?;
    let mut header: Vec<String> = ["rule", "mean_image_error", "mean_stop_iteration"].map(String::from).to_vec();
    for n in &b.names {
        header.extend([format!("e_{n}"), format!("it_{n}")]);
    }
    w.header(&header)?;
    // Best fixed iteration count (alpha 1.8/sigma^2), overall and per phantom.
    if let Some(best_mean) = lw_per.iter().min_by(|a, b| a.mean.partial_cmp(&b.mean).unwrap()) {
        let mut row = vec!["best_fixed_count_overall".to_string(), format!("{:.4}", best_mean.mean), best_mean.iterations.to_string()];
        for e in &best_mean.per_phantom {
            row.extend([format!("{e:.4}"), best_mean.iterations.to_string()]);
        }
        w.fields(&row)?;
        let per: Vec<(f64, usize)> = (0..b.names.len())
            .map(|pi| {
                let x = lw_per.iter().min_by(|a, b| a.per_phantom[pi].partial_cmp(&b.per_phantom[pi]).unwrap()).unwrap();
                (x.per_phantom[pi], x.iterations)
            })
            .collect();
        let me = per.iter().map(|p| p.0).sum::<f64>() / per.len() as f64;
        let mut row = vec!["best_fixed_count_per_phantom".to_string(), format!("{me:.4}"), String::new()];
        for (e, it) in &per {
            row.extend([format!("{e:.4}"), it.to_string()]);
        }
        w.fields(&row)?;
        println!("stopping: best fixed count overall {} it (error {:.4}); per phantom (oracle) error {me:.4}", best_mean.iterations, best_mean.mean);
    }
    let delta = NOISE * (recon.n_pairs as f64).sqrt();
    for &tau in &[1.0, 1.5, 2.0, 3.0] {
        let thr = vec![tau * delta; lam.ncols()];
        let (k, stops) = recon.reconstruct_discrepancy(lam.as_ref(), 1000, recon.default_alpha(), &thr)?;
        let e = errors(&k);
        let me = e.iter().sum::<f64>() / e.len() as f64;
        let ms = stops.iter().sum::<usize>() as f64 / stops.len() as f64;
        let mut row = vec![format!("discrepancy_tau{tau}"), format!("{me:.4}"), format!("{ms:.1}")];
        for (pi, ei) in e.iter().enumerate() {
            let mi = stops[pi * REPS..(pi + 1) * REPS].iter().sum::<usize>() as f64 / REPS as f64;
            row.extend([format!("{ei:.4}"), format!("{mi:.1}")]);
        }
        w.fields(&row)?;
        println!("stopping: discrepancy tau {tau}: error {me:.4}, mean stop iteration {ms:.1}");
    }
    // Residual selection (--select), per phantom batch as the command would do it.
    let mut per = Vec::new();
    for pi in 0..b.names.len() {
        let l = lam.subcols(pi * REPS, REPS);
        let chosen = best(&select(recon, l, &default_candidates(recon.sigma2), 0.02)).unwrap_or(Method::Lbp);
        let k = recon.reconstruct(l, chosen, true)?;
        let mut full_k = Mat::<f64>::zeros(k.nrows(), lam.ncols());
        full_k.as_mut().subcols_mut(pi * REPS, REPS).copy_from(k.as_ref());
        let it = match chosen {
            Method::Landweber { iterations, .. } => iterations,
            _ => 0,
        };
        per.push((errors(&full_k)[pi], it));
    }
    let me = per.iter().map(|p| p.0).sum::<f64>() / per.len() as f64;
    let mut row = vec!["residual_select".to_string(), format!("{me:.4}"), String::new()];
    for (e, it) in &per {
        row.extend([format!("{e:.4}"), it.to_string()]);
    }
    w.fields(&row)?;
    println!("stopping: residual selection: error {me:.4} (iterations {:?})", per.iter().map(|p| p.1).collect::<Vec<_>>());
    w.finish()
}
