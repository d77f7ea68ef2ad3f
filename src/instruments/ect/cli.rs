//! `spoutlab ect ...` (interface.md): sensitivity, reconstruct, plus
//! convergence (grid-convergence report), phantoms (forward capacitances of
//! test objects), sweep (error vs run time over method and iterations) and
//! bench (batched reconstruction throughput).

use super::caps;
use super::fem::{pair_vector, reciprocity_error, Fem};
use super::pixels::standard_phantoms;
use super::recon::{default_candidates, select, Concentration, Method, Recon, DEFAULT_RELAXATION_FACTOR, DEFAULT_TAU, DEFAULT_TIKHONOV_REL};
use super::sensitivity::{load_or_compute, write_csv};
use super::sensor::Sensor;
use super::series::{analyse, write_image_csv, write_series};
use crate::error::InputError;
use crate::io::atomic::write_atomic;
use crate::plot::{chart, Axes, Series};
use crate::score::{correlation, relative_error};
use anyhow::Result;
use clap::Subcommand;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::path::{Path, PathBuf};

#[derive(Subcommand)]
pub enum Command {
    /// Sensitivity matrix S (normalised, lambda ~ S g) -> S.csv (66 x 1024).
    Sensitivity {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Cache folder for S (content-addressed ect_S_<hash>.csv).
        #[arg(long, default_value = "calibration")]
        cache_dir: PathBuf,
    },
    /// Reconstruct images from CAPS.csv (rows `empty`, `full`, then frames).
    ///
    /// Relaxation: absolute, in the scaling of our normalised S (lambda ~ S g);
    /// the default is 1.8 / sigma_max(S)^2 (Landweber converges below
    /// 2 / sigma_max^2; steps at or above it are refused with exit 2). The
    /// seed's 0.01 is its vendor's scaling: with ours it is about
    /// 0.002 / sigma_max^2 and barely moves the image in 110 iterations.
    Reconstruct {
        caps: PathBuf,
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// landweber | lbp | tikhonov
        #[arg(long, default_value = "landweber")]
        method: String,
        #[arg(long, default_value_t = 110)]
        iterations: usize,
        /// Landweber step (absolute; default 1.8 / sigma_max^2).
        #[arg(long)]
        relaxation: Option<f64>,
        /// Tikhonov mu in units of sigma_max^2.
        #[arg(long, default_value_t = DEFAULT_TIKHONOV_REL)]
        mu_rel: f64,
        /// maxwell ([6.3]) | maxwell-garnett | parallel
        #[arg(long, default_value = "maxwell")]
        concentration: String,
        /// Choose method, iterations and relaxation by the smallest residual
        /// [6.6] among images with 0 <= eps_p <= alpha (overrides --method).
        #[arg(long)]
        select: bool,
        /// Stop Landweber per frame by the discrepancy principle: at the first
        /// iteration (at most --iterations) whose residual |lambda - S K|
        /// reaches tau x the noise norm delta = sqrt(sum_m sigma_m^2).
        #[arg(long)]
        discrepancy: bool,
        /// Noise std of the normalised capacitance, per pair (fraction of
        /// full - empty), for --discrepancy; default: estimated from repeated
        /// `empty`/`full` rows in CAPS.csv.
        #[arg(long)]
        noise: Option<f64>,
        /// Discrepancy factor tau (> 1 allows for the error of the linear model).
        #[arg(long, default_value_t = DEFAULT_TAU)]
        tau: f64,
        /// Also write mean/RMS maps, the central-row profile and plots here.
        #[arg(long)]
        maps: Option<PathBuf>,
        #[arg(long, default_value = "calibration")]
        cache_dir: PathBuf,
    },
    /// Grid-convergence report of the field model (capacitances per mesh level).
    Convergence {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Mesh levels as cells per radius.
        #[arg(long, default_value = "20,40,80,160", value_delimiter = ',')]
        levels: Vec<f64>,
    },
    /// Forward capacitances (F/m x 1e12 = pF/m, 2D) of empty, full and the
    /// standard phantoms -> CAPS.csv; true images -> OUT.truth.csv.
    Phantoms {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Permittivity inside the phantoms and of the full frame (default: the sensor's full permittivity).
        #[arg(long)]
        eps_high: Option<f64>,
        /// Noise std on lambda (fraction of each pair's full - empty range).
        #[arg(long, default_value_t = 0.0)]
        noise: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Error vs run time over method and iteration count on the standard
    /// phantoms (nonlinear forward model, noise 0.005): table + plot.
    Sweep {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long, default_value = "runs/ect_sweep")]
        out: PathBuf,
        #[arg(long, default_value = "calibration")]
        cache_dir: PathBuf,
    },
    /// Compare our forward capacitances with a reference table
    /// (`i,j,empty,full,<phantom>...` in pF/m, the standard phantoms of
    /// `ect phantoms` at --eps-high): relative difference per pair and the
    /// difference of the normalised capacitances.
    Compare {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        reference: PathBuf,
        #[arg(long)]
        eps_high: Option<f64>,
        /// Write the per-pair table here (CSV).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Batched reconstruction throughput (frames/s) for Landweber.
    Bench {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long, default_value_t = 4096)]
        frames: usize,
        #[arg(long, default_value_t = 110)]
        iterations: usize,
        #[arg(long, default_value = "calibration")]
        cache_dir: PathBuf,
    },
}

pub fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Sensitivity { sensor, out, cache_dir } => {
            let s = Sensor::load(&sensor)?;
            let (model, cached) = load_or_compute(&cache_dir, &s)?;
            write_csv(&out, &model)?;
            let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
            println!(
                "S: {} pairs x {} pixels ({} active), sigma_max = {:.4} (2/sigma^2 = {:.3}){}; wrote {}",
                model.n_pairs,
                model.n_pix(),
                model.grid.active_idx.len(),
                recon.sigma2.sqrt(),
                2.0 / recon.sigma2,
                if cached { ", from cache" } else { "" },
                out.display()
            );
            Ok(())
        }
        Command::Reconstruct {
            caps: cpath,
            sensor,
            out,
            method,
            iterations,
            relaxation,
            mu_rel,
            concentration,
            select: sel,
            discrepancy,
            noise,
            tau,
            maps,
            cache_dir,
        } => {
            let s = Sensor::load(&sensor)?;
            let c = caps::read(&cpath, s.electrodes)?;
            let conc = parse_conc(&concentration)?;
            let (model, _) = load_or_compute(&cache_dir, &s)?;
            let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
            let mut m = parse_method(&method, iterations, relaxation, mu_rel, &recon)?;
            if sel {
                let lam = analyse(&recon, &s, &c.frames, &c.empty, &c.full, Method::Lbp, conc).map_err(|e| anyhow::anyhow!("{e}"))?.lam;
                let res = select(&recon, lam.as_ref(), &default_candidates(recon.sigma2), 0.02);
                let best = res.iter().filter(|r| r.2).min_by(|a, b| a.1.partial_cmp(&b.1).unwrap());
                for (mm, r, ok) in &res {
                    println!("  {:<60} residual {:7.3} %{}", mm.describe(recon.sigma2), r, if *ok { "" } else { "  (eps_p out of range)" });
                }
                match best {
                    Some(b) => m = b.0,
                    None => anyhow::bail!("no candidate keeps 0 <= eps_p <= alpha"),
                }
                println!("selected: {}", m.describe(recon.sigma2));
            }
            let map_err = |e: super::recon::ReconError| match e {
                super::recon::ReconError::UnstableStep { .. } => anyhow::Error::new(InputError::new(&cpath, "--relaxation", e.to_string())),
                other => anyhow::anyhow!("{other}"),
            };
            let an = if discrepancy {
                let alpha = match m {
                    Method::Landweber { alpha, .. } => alpha,
                    _ => return Err(InputError::new("", "--discrepancy", "applies to --method landweber only").into()),
                };
                if sel {
                    return Err(InputError::new("", "--discrepancy", "use either --select or --discrepancy").into());
                }
                if !(tau.is_finite() && tau > 0.0) {
                    return Err(InputError::new("", "--tau", "must be > 0").into());
                }
                let sig: Vec<f64> = match (noise, c.noise_lambda()) {
                    (Some(n), _) if n.is_finite() && n > 0.0 => vec![n; recon.n_pairs],
                    (Some(_), _) => return Err(InputError::new("", "--noise", "must be > 0").into()),
                    (None, Some(v)) => v,
                    (None, None) => {
                        return Err(InputError::new(
                            &cpath,
                            "--noise",
                            "not given and not estimable: CAPS.csv has a single `empty` and a single `full` row (repeat them, or give --noise)",
                        )
                        .into())
                    }
                };
                let delta = sig.iter().map(|x| x * x).sum::<f64>().sqrt();
                if !delta.is_finite() || delta <= 0.0 {
                    return Err(InputError::new(
                        &cpath,
                        "--noise",
                        format!("estimated noise norm {delta} is not positive (repeated calibration rows are identical)"),
                    )
                    .into());
                }
                let t0 = std::time::Instant::now();
                let lam = super::series::normalise_frames(&recon, &c.frames, &c.empty, &c.full);
                let thr = vec![tau * delta; lam.ncols()];
                let (k, stops) = recon.reconstruct_discrepancy(lam.as_ref(), iterations, alpha, &thr).map_err(map_err)?;
                let rs = t0.elapsed().as_secs_f64();
                let mut st = stops.clone();
                st.sort();
                let reached = stops.iter().filter(|&&x| x < iterations).count();
                println!(
                    "discrepancy principle: noise norm delta = {delta:.4e} ({}), tau = {tau}: stopping iteration median {} (min {}, max {}), {reached} of {} frames reached tau delta within {iterations}",
                    if noise.is_some() { "--noise" } else { "from repeated calibration rows" },
                    st[st.len() / 2],
                    st[0],
                    st[st.len() - 1],
                    st.len()
                );
                super::series::analysis_from(&recon, &s, lam, k, conc, rs)
            } else {
                analyse(&recon, &s, &c.frames, &c.empty, &c.full, m, conc).map_err(map_err)?
            };
            write_image_csv(&out, s.pixels, &recon, &c.labels, &an)?;
            if let Some(dir) = maps {
                write_series(&dir, &dir, "caps", s.pixels, s.inner_radius_m, &model.grid.active, &an.eps, None, s.packed_fraction)?;
                for j in 0..c.frames.len().min(8) {
                    super::series::plot_map(
                        &dir.join(format!("tomogram_{j:03}.png")),
                        &format!("{}: eps_p", c.labels[j]),
                        &an.eps[j],
                        s.pixels,
                        s.inner_radius_m,
                        &model.grid.active,
                        s.packed_fraction,
                    )?;
                }
            }
            let mr = an.residual.iter().sum::<f64>() / an.residual.len() as f64;
            println!(
                "{} frames, {} ({:.0} frames/s), mean residual {:.3} %; wrote {}",
                c.frames.len(),
                m.describe(recon.sigma2),
                c.frames.len() as f64 / an.recon_s.max(1e-9),
                mr,
                out.display()
            );
            Ok(())
        }
        Command::Convergence { sensor, out, levels } => convergence(&sensor, &out, &levels),
        Command::Phantoms { sensor, out, eps_high, noise, seed } => {
            let s = Sensor::load(&sensor)?;
            phantoms(&s, &out, eps_high, noise, seed)
        }
        Command::Sweep { sensor, out, cache_dir } => sweep(&sensor, &out, &cache_dir),
        Command::Compare { sensor, reference, eps_high, out } => compare(&sensor, &reference, eps_high, out.as_deref()),
        Command::Bench { sensor, frames, iterations, cache_dir } => {
            let s = Sensor::load(&sensor)?;
            let (model, _) = load_or_compute(&cache_dir, &s)?;
            let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
            let nd = Normal::new(0.1, 0.1).unwrap();
            let lam = faer::Mat::<f64>::from_fn(model.n_pairs, frames, |_, _| nd.sample(&mut rng));
            let m = Method::Landweber { iterations, alpha: recon.default_alpha(), project: true };
            let c0 = crate::runtime::clock::process_cpu_s();
            let t0 = std::time::Instant::now();
            let k = recon.reconstruct(lam.as_ref(), m, true).map_err(|e| anyhow::anyhow!("{e}"))?;
            let wall = t0.elapsed().as_secs_f64();
            let cpu = crate::runtime::clock::process_cpu_s() - c0;
            println!(
                "landweber {iterations} it, {frames} frames, {} threads: wall {:.3} s -> {:.0} frames/s; cpu {:.3} s -> {:.0} frames per cpu-s (checksum {:.6})",
                rayon::current_num_threads(),
                wall,
                frames as f64 / wall,
                cpu,
                frames as f64 / cpu.max(1e-9),
                k.norm_l2()
            );
            Ok(())
        }
    }
}

fn parse_conc(s: &str) -> Result<Concentration> {
    Ok(match s {
        "maxwell" => Concentration::Maxwell,
        "maxwell-garnett" => Concentration::MaxwellGarnett,
        "parallel" => Concentration::Parallel,
        other => return Err(InputError::new("", "--concentration", format!("`{other}`: expected maxwell, maxwell-garnett or parallel")).into()),
    })
}

fn parse_method(method: &str, iterations: usize, relaxation: Option<f64>, mu_rel: f64, recon: &Recon) -> Result<Method> {
    Ok(match method {
        "lbp" => Method::Lbp,
        "tikhonov" => {
            if !(mu_rel.is_finite() && mu_rel > 0.0) {
                return Err(InputError::new("", "--mu-rel", "must be > 0").into());
            }
            Method::Tikhonov { mu: mu_rel * recon.sigma2 }
        }
        "landweber" => {
            let alpha = relaxation.unwrap_or(DEFAULT_RELAXATION_FACTOR / recon.sigma2);
            let limit = 2.0 / recon.sigma2;
            if !(alpha.is_finite() && alpha > 0.0 && alpha < limit) {
                return Err(InputError::new(
                    "",
                    "--relaxation",
                    format!(
                        "{alpha} is not in (0, 2/sigma_max(S)^2 = {limit:.4}): Landweber would diverge (sigma_max = {:.4}; the default is {:.4})",
                        recon.sigma2.sqrt(),
                        DEFAULT_RELAXATION_FACTOR / recon.sigma2
                    ),
                )
                .into());
            }
            Method::Landweber { iterations, alpha, project: true }
        }
        other => return Err(InputError::new("", "--method", format!("`{other}`: expected landweber, lbp or tikhonov")).into()),
    })
}

/// Forward capacitances (F/m) of the phantoms at eps_high inside.
pub fn phantom_caps(s: &Sensor, fem: &Fem, eps_high: f64) -> Result<(Vec<f64>, Vec<f64>, Vec<(String, Vec<f64>, Vec<f64>)>)> {
    let el = s.eps_low();
    let n_int = fem.interior.len();
    let empty = pair_vector(&fem.solve(&fem.element_eps(&vec![el; n_int]))?.c);
    let full = pair_vector(&fem.solve(&fem.element_eps(&vec![eps_high; n_int]))?.c);
    let grid = super::pixels::PixelGrid::new(s.pixels, s.inner_radius_m);
    let mut out = Vec::new();
    for ph in standard_phantoms(s.inner_radius_m) {
        let fr = ph.element_fraction(fem);
        let eps: Vec<f64> = fr.iter().map(|f| el + f * (eps_high - el)).collect();
        let c = pair_vector(&fem.solve(&fem.element_eps(&eps))?.c);
        out.push((ph.name.clone(), c, ph.pixel_image(&grid)));
    }
    Ok((empty, full, out))
}

fn phantoms(s: &Sensor, out: &Path, eps_high: Option<f64>, noise: f64, seed: u64) -> Result<()> {
    let fem = Fem::new(s, s.mesh_h())?;
    let eh = eps_high.unwrap_or(s.eps_high());
    let (empty, full, ph) = phantom_caps(s, &fem, eh)?;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut labels = Vec::new();
    let mut frames = Vec::new();
    for (name, c, _) in &ph {
        labels.push(name.clone());
        frames.push(
            c.iter()
                .zip(empty.iter().zip(&full))
                .map(|(c, (l, h))| (c + if noise > 0.0 { Normal::new(0.0, noise * (h - l)).unwrap().sample(&mut rng) } else { 0.0 }) * 1e12)
                .collect::<Vec<f64>>(),
        );
    }
    let e12: Vec<f64> = empty.iter().map(|c| c * 1e12).collect();
    let f12: Vec<f64> = full.iter().map(|c| c * 1e12).collect();
    caps::write(out, s.electrodes, &e12, &f12, &labels, &frames)?;
    let n = s.pixels;
    let mut t = String::from("label,row,col,g\n");
    for (name, _, img) in &ph {
        for (p, v) in img.iter().enumerate() {
            let (row, col) = (p / n, p % n);
            let (x, y) = super::pixels::PixelGrid::new(n, s.inner_radius_m).center(row, col);
            if x * x + y * y < s.inner_radius_m.powi(2) {
                t.push_str(&format!("{},{row},{col},{v:.6}\n", name.replace(',', ";")));
            }
        }
    }
    let tp = out.with_extension("truth.csv");
    write_atomic(&tp, t.as_bytes())?;
    println!("{} nodes; wrote {} and {}", fem.n_nodes(), out.display(), tp.display());
    Ok(())
}

fn convergence(sensor: &Path, out: &Path, levels: &[f64]) -> Result<()> {
    let s0 = Sensor::load(sensor)?;
    std::fs::create_dir_all(out)?;
    let mut csv = String::from("cells_per_radius,h_mm,nodes,solve_s,c12_empty_pF_m,c13_empty,c17_empty,c11_self_empty,c12_full,c17_full,lambda12_disc,lambda17_disc,max_rel_change_empty,max_rel_change_full,max_abs_change_lambda,reciprocity\n");
    let mut prev: Option<(Vec<f64>, Vec<f64>, Vec<f64>)> = None;
    let ne = s0.electrodes;
    let opp = ne / 2; // index of the opposite electrode (0-based)
    for &lv in levels {
        let mut s = s0.clone();
        s.mesh_cells_per_radius = lv;
        let t0 = std::time::Instant::now();
        let fem = Fem::new(&s, s.mesh_h())?;
        let n_int = fem.interior.len();
        let se = fem.solve(&fem.element_eps(&vec![s.eps_low(); n_int]))?;
        let sf = fem.solve(&fem.element_eps(&vec![s.eps_high(); n_int]))?;
        let ph = &standard_phantoms(s.inner_radius_m)[0];
        let fr = ph.element_fraction(&fem);
        let sd = fem.solve(&fem.element_eps(&fr.iter().map(|f| s.eps_low() + f * (s.eps_high() - s.eps_low())).collect::<Vec<_>>()))?;
        let dt = t0.elapsed().as_secs_f64();
        let (ce, cf, cd) = (pair_vector(&se.c), pair_vector(&sf.c), pair_vector(&sd.c));
        let lam: Vec<f64> = super::recon::normalise(&cd, &ce, &cf);
        let (ch_e, ch_f, ch_l) = match &prev {
            Some((pe, pf, pl)) => (
                ce.iter().zip(pe).map(|(a, b)| ((a - b) / b).abs()).fold(0.0, f64::max),
                cf.iter().zip(pf).map(|(a, b)| ((a - b) / b).abs()).fold(0.0, f64::max),
                lam.iter().zip(pl).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max),
            ),
            None => (f64::NAN, f64::NAN, f64::NAN),
        };
        let p = |v: f64| v * 1e12;
        let line = format!(
            "{lv},{:.4},{},{:.3},{:.5},{:.6},{:.6},{:.5},{:.5},{:.6},{:.6},{:.6},{:.2e},{:.2e},{:.2e},{:.1e}\n",
            s.mesh_h() * 1e3,
            fem.n_nodes(),
            dt,
            p(se.c[0][1]),
            p(se.c[0][2]),
            p(se.c[0][opp]),
            p(se.c[0][0]),
            p(sf.c[0][1]),
            p(sf.c[0][opp]),
            lam[0],
            lam[opp - 1],
            ch_e,
            ch_f,
            ch_l,
            reciprocity_error(&se.c)
        );
        print!("{line}");
        csv.push_str(&line);
        prev = Some((ce, cf, lam));
    }
    write_atomic(&out.join("convergence.csv"), csv.as_bytes())?;
    println!("wrote {}", out.join("convergence.csv").display());
    Ok(())
}

fn sweep(sensor: &Path, out: &Path, cache_dir: &Path) -> Result<()> {
    let s = Sensor::load(sensor)?;
    std::fs::create_dir_all(out)?;
    let fem = Fem::new(&s, s.mesh_h())?;
    let (model, _) = load_or_compute(cache_dir, &s)?;
    let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
    let (empty, full, ph) = phantom_caps(&s, &fem, s.eps_high())?;
    // Many noisy frames per phantom, so timings are per frame of a batch.
    let reps = 200;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(12345);
    let mut frames = Vec::new();
    let mut truth = Vec::new();
    for (_, c, img) in &ph {
        for _ in 0..reps {
            frames.push(
                c.iter().zip(empty.iter().zip(&full)).map(|(c, (l, h))| c + Normal::new(0.0, 0.005 * (h - l)).unwrap().sample(&mut rng)).collect::<Vec<f64>>(),
            );
            truth.push(img.clone());
        }
    }
    let mut methods: Vec<(String, Method)> = vec![("lbp".into(), Method::Lbp)];
    for &mu in &[1e-4, 1e-3, 1e-2] {
        methods.push((format!("tikhonov_mu{mu:.0e}"), Method::Tikhonov { mu: mu * recon.sigma2 }));
    }
    for &it in &[1usize, 5, 10, 20, 50, 110, 200, 500, 1000] {
        for &f in &[1.0, 1.8] {
            methods.push((format!("landweber_{it}_a{f}"), Method::Landweber { iterations: it, alpha: f / recon.sigma2, project: true }));
        }
    }
    let mut csv = String::from("method,iterations,alpha_sigma2,ms_per_frame,frames_per_s,mean_image_error,mean_correlation,mean_residual_percent");
    for (name, _, _) in &ph {
        let nm = name.replace(',', ";");
        csv.push_str(&format!(",e_{nm},cc_{nm}"));
    }
    csv.push('\n');
    let mut pts_lw = Vec::new();
    let mut pts_other = Vec::new();
    let mut lw_per: Vec<(usize, Vec<f64>, f64)> = Vec::new();
    for (name, m) in &methods {
        let t0 = std::time::Instant::now();
        let an = analyse(&recon, &s, &frames, &empty, &full, *m, Concentration::Parallel).map_err(|e| anyhow::anyhow!("{e}"))?;
        let dt = t0.elapsed().as_secs_f64();
        let mut per = Vec::new();
        for (pi, _) in ph.iter().enumerate() {
            let (mut e, mut cc) = (0.0, 0.0);
            for r in 0..reps {
                let j = pi * reps + r;
                let g: Vec<f64> = recon.active.iter().map(|&p| truth[j][p]).collect();
                let kk: Vec<f64> = (0..recon.active.len()).map(|a| an.k[(a, j)].clamp(0.0, 1.0)).collect();
                e += relative_error(&kk, &g) / reps as f64;
                cc += correlation(&kk, &g) / reps as f64;
            }
            per.push((e, cc));
        }
        let me = per.iter().map(|p| p.0).sum::<f64>() / per.len() as f64;
        let mc = per.iter().map(|p| p.1).sum::<f64>() / per.len() as f64;
        let mres = an.residual.iter().sum::<f64>() / an.residual.len() as f64;
        let (it, a2) = match m {
            Method::Landweber { iterations, alpha, .. } => (*iterations, alpha * recon.sigma2),
            _ => (0, 0.0),
        };
        let ms = 1e3 * dt / frames.len() as f64;
        csv.push_str(&format!("{name},{it},{a2:.3},{ms:.5},{:.0},{me:.4},{mc:.4},{mres:.3}", frames.len() as f64 / dt));
        for (e, c) in &per {
            csv.push_str(&format!(",{e:.4},{c:.4}"));
        }
        csv.push('\n');
        println!("{name:<24} {ms:9.5} ms/frame  error {me:.4}  cc {mc:.4}  residual {mres:.3} %");
        if name.starts_with("landweber") && name.ends_with("a1.8") {
            pts_lw.push((ms, me));
            lw_per.push((it, per.iter().map(|p| p.0).collect::<Vec<f64>>(), me));
        } else if !name.starts_with("landweber") {
            pts_other.push((ms, me));
        }
    }
    write_atomic(&out.join("ect_sweep.csv"), csv.as_bytes())?;
    stopping(&recon, &frames, &truth, &empty, &full, &ph.iter().map(|p| p.0.clone()).collect::<Vec<_>>(), reps, &lw_per, out)?;
    chart(
        &out.join("ect_sweep.png"),
        "ECT: mean image error (5 phantoms, noise 0.005) vs reconstruction time",
        "ms per frame (batched)",
        "relative image error",
        &[Series::line("projected Landweber, alpha = 1.8/sigma^2 (1..1000 it)", pts_lw), Series::markers("LBP, Tikhonov", pts_other)],
        Axes { log_x: true, log_y: false },
    )?;
    // Mean/RMS maps of the whole batch, as a demonstration of the series output.
    let an = analyse(
        &recon,
        &s,
        &frames[..reps],
        &empty,
        &full,
        Method::Landweber { iterations: 110, alpha: recon.default_alpha(), project: true },
        Concentration::Maxwell,
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    write_series(out, out, "sweep_centre_disc", s.pixels, s.inner_radius_m, &model.grid.active, &an.eps, None, s.packed_fraction)?;
    println!("wrote {}", out.join("ect_sweep.csv").display());
    Ok(())
}

/// Stopping rules on the sweep's frames (noise 0.005 per pair on lambda,
/// known): image error of the discrepancy principle (tau x delta, delta =
/// 0.005 sqrt(66)) and of the residual selection (`--select`) against the
/// best fixed iteration count per phantom -> ect_stopping.csv.
#[allow(clippy::too_many_arguments)]
fn stopping(
    recon: &Recon,
    frames: &[Vec<f64>],
    truth: &[Vec<f64>],
    empty: &[f64],
    full: &[f64],
    names: &[String],
    reps: usize,
    lw_per: &[(usize, Vec<f64>, f64)],
    out: &Path,
) -> Result<()> {
    let lam = super::series::normalise_frames(recon, frames, empty, full);
    let score = |k: &faer::Mat<f64>| -> Vec<f64> {
        (0..names.len())
            .map(|pi| {
                (0..reps)
                    .map(|r| {
                        let j = pi * reps + r;
                        let g: Vec<f64> = recon.active.iter().map(|&p| truth[j][p]).collect();
                        let kk: Vec<f64> = (0..recon.active.len()).map(|a| k[(a, j)].clamp(0.0, 1.0)).collect();
                        relative_error(&kk, &g)
                    })
                    .sum::<f64>()
                    / reps as f64
            })
            .collect()
    };
    let mut csv = String::from("rule,mean_image_error,mean_stop_iteration");
    for n in names {
        csv.push_str(&format!(",e_{},it_{}", n.replace(',', ";"), n.replace(',', ";")));
    }
    csv.push('\n');
    // Best fixed iteration count (alpha 1.8/sigma^2), per phantom and overall.
    let best_mean = lw_per.iter().min_by(|a, b| a.2.partial_cmp(&b.2).unwrap());
    if let Some(b) = best_mean {
        csv.push_str(&format!("best_fixed_count_overall,{:.4},{}", b.2, b.0));
        for e in &b.1 {
            csv.push_str(&format!(",{e:.4},{}", b.0));
        }
        csv.push('\n');
        let mut per = Vec::new();
        for pi in 0..names.len() {
            let x = lw_per.iter().min_by(|a, b| a.1[pi].partial_cmp(&b.1[pi]).unwrap()).unwrap();
            per.push((x.1[pi], x.0));
        }
        let me = per.iter().map(|p| p.0).sum::<f64>() / per.len() as f64;
        csv.push_str(&format!("best_fixed_count_per_phantom,{me:.4},"));
        for (e, it) in &per {
            csv.push_str(&format!(",{e:.4},{it}"));
        }
        csv.push('\n');
        println!("stopping: best fixed count overall {} it (error {:.4}); per phantom (oracle) error {me:.4}", b.0, b.2);
    }
    let delta = 0.005 * (recon.n_pairs as f64).sqrt();
    for &tau in &[1.0, 1.5, 2.0, 3.0] {
        let thr = vec![tau * delta; lam.ncols()];
        let (k, stops) = recon.reconstruct_discrepancy(lam.as_ref(), 1000, recon.default_alpha(), &thr).map_err(|e| anyhow::anyhow!("{e}"))?;
        let e = score(&k);
        let me = e.iter().sum::<f64>() / e.len() as f64;
        let ms = stops.iter().sum::<usize>() as f64 / stops.len() as f64;
        csv.push_str(&format!("discrepancy_tau{tau},{me:.4},{ms:.1}"));
        for (pi, ei) in e.iter().enumerate() {
            let mi = stops[pi * reps..(pi + 1) * reps].iter().sum::<usize>() as f64 / reps as f64;
            csv.push_str(&format!(",{ei:.4},{mi:.1}"));
        }
        csv.push('\n');
        println!("stopping: discrepancy tau {tau}: error {me:.4}, mean stop iteration {ms:.1}");
    }
    // Residual selection (--select), per phantom batch as the CLI would do it.
    let mut per = Vec::new();
    for pi in 0..names.len() {
        let l = lam.subcols(pi * reps, reps);
        let res = select(recon, l, &default_candidates(recon.sigma2), 0.02);
        let best = res.iter().filter(|r| r.2).min_by(|a, b| a.1.partial_cmp(&b.1).unwrap()).map(|r| r.0).unwrap_or(Method::Lbp);
        let k = recon.reconstruct(l, best, true).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut full_k = faer::Mat::<f64>::zeros(k.nrows(), lam.ncols());
        full_k.as_mut().subcols_mut(pi * reps, reps).copy_from(k.as_ref());
        let e = score(&full_k)[pi];
        let it = match best {
            Method::Landweber { iterations, .. } => iterations,
            _ => 0,
        };
        per.push((e, it));
    }
    let me = per.iter().map(|p| p.0).sum::<f64>() / per.len() as f64;
    csv.push_str(&format!("residual_select,{me:.4},"));
    for (e, it) in &per {
        csv.push_str(&format!(",{e:.4},{it}"));
    }
    csv.push('\n');
    println!("stopping: residual selection: error {me:.4} (iterations {:?})", per.iter().map(|p| p.1).collect::<Vec<_>>());
    write_atomic(&out.join("ect_stopping.csv"), csv.as_bytes())
}

fn compare(sensor: &Path, reference: &Path, eps_high: Option<f64>, out: Option<&Path>) -> Result<()> {
    let s = Sensor::load(sensor)?;
    let fem = Fem::new(&s, s.mesh_h())?;
    let eh = eps_high.unwrap_or(s.eps_high());
    let (empty, full, ph) = phantom_caps(&s, &fem, eh)?;
    let text = std::fs::read_to_string(reference).map_err(|e| InputError::new(reference, "", format!("cannot read: {e}")))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let h0 = lines.next().unwrap_or("");
    if !h0.replace(' ', "").starts_with("i,j,empty,full") {
        return Err(InputError::new(reference, "line 1", "header must start with i,j,empty,full").into());
    }
    // Phantom names contain commas: the columns are empty, full and the standard phantoms in order.
    let mut header: Vec<String> = vec!["i".into(), "j".into(), "empty".into(), "full".into()];
    header.extend(standard_phantoms(1.0).into_iter().map(|p| p.name));
    let mut cols: Vec<(String, Vec<f64>)> = vec![("empty".into(), empty.clone()), ("full".into(), full.clone())];
    for (n, c, _) in &ph {
        cols.push((n.clone(), c.clone()));
    }
    let pairs = s.pairs();
    let mut refv: Vec<Vec<f64>> = vec![vec![f64::NAN; pairs.len()]; header.len()];
    for (ln, l) in lines.enumerate() {
        let v: Vec<&str> = l.split(',').collect();
        if v.len() != header.len() {
            return Err(InputError::new(reference, format!("line {}", ln + 2), format!("expected {} columns, found {}", header.len(), v.len())).into());
        }
        let i: usize = v[0].trim().parse().map_err(|_| InputError::new(reference, format!("line {}, column 1", ln + 2), "not an electrode number"))?;
        let j: usize = v[1].trim().parse().map_err(|_| InputError::new(reference, format!("line {}, column 2", ln + 2), "not an electrode number"))?;
        let Some(m) = pairs.iter().position(|&(a, b)| a + 1 == i && b + 1 == j) else { continue };
        for (k, x) in v.iter().enumerate().skip(2) {
            refv[k][m] =
                x.trim().parse().map_err(|_| InputError::new(reference, format!("line {}, column {}", ln + 2, k + 1), format!("not a number: `{x}`")))?;
        }
    }
    let find = |name: &str| header.iter().position(|h| h == name);
    let (Some(ie), Some(ifu)) = (find("empty"), find("full")) else {
        return Err(InputError::new(reference, "header", "needs columns `empty` and `full`").into());
    };
    let mut table = String::from("column,i,j,ours_pF_m,reference_pF_m,rel_diff,lambda_ours,lambda_reference,lambda_diff\n");
    println!("{:<34} {:>12} {:>12} {:>12} {:>14}", "column", "max |rel|", "median |rel|", "max |dlam|", "adjacent rel");
    for (name, ours) in &cols {
        let Some(k) = find(name) else { continue };
        let mut rel = Vec::new();
        let mut dl = Vec::new();
        for m in 0..pairs.len() {
            let (o, r) = (ours[m] * 1e12, refv[k][m]);
            let lo = (ours[m] - empty[m]) / (full[m] - empty[m]);
            let lr = (r - refv[ie][m]) / (refv[ifu][m] - refv[ie][m]);
            rel.push((o - r) / r);
            dl.push(lo - lr);
            table.push_str(&format!("{name},{},{},{o:.6},{r:.6},{:.3e},{lo:.6},{lr:.6},{:.3e}\n", pairs[m].0 + 1, pairs[m].1 + 1, (o - r) / r, lo - lr));
        }
        let mut a: Vec<f64> = rel.iter().map(|x| x.abs()).collect();
        a.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let maxl = dl.iter().map(|x| x.abs()).fold(0.0, f64::max);
        println!("{:<34} {:>12.3e} {:>12.3e} {:>12.3e} {:>14.3e}", name, a[a.len() - 1], a[a.len() / 2], maxl, rel[0]);
    }
    if let Some(o) = out {
        write_atomic(o, table.as_bytes())?;
    }
    Ok(())
}
