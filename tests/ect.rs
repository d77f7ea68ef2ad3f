//! ECT (docs/ect.md): field model, sensitivity, reconstruction and file
//! handling. Every tolerance is stated with its reason before the check.

use spoutlab::instruments::ect::caps;
use spoutlab::instruments::ect::concentration::{maxwell_eps_p, normalise};
use spoutlab::instruments::ect::fem::{pair_vector, reciprocity_error, Fem, EPS0};
use spoutlab::instruments::ect::phantoms::{phantom_caps, Phantom, Shape};
use spoutlab::instruments::ect::pixels::PixelGrid;
use spoutlab::instruments::ect::recon::{Method, Recon, ReconError};
use spoutlab::instruments::ect::sensitivity::compute_with;
use spoutlab::instruments::ect::sensor::{Gaps, Sensor};
use spoutlab::score::{correlation, relative_error};
use std::path::PathBuf;
use std::process::Command;

fn seed_sensor() -> Sensor {
    Sensor::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("instruments/ect_seed.toml")).expect("seed sensor")
}

/// Fourier integrals of an electrode arc [a, b]: (int cos n t, int sin n t).
fn arc_coeffs(a: f64, b: f64, n: f64) -> (f64, f64) {
    (((n * b).sin() - (n * a).sin()) / n, ((n * a).cos() - (n * b).cos()) / n)
}

/// Analytic mutual capacitance (F/m) between arcs i and j on the boundary
/// r = R of a disc with a concentric core (radius rho R, eps2) in eps1, the
/// rest of the boundary at 0 V: C_ij = -(eps0 eps1/pi) sum_n n f_n
/// (A_n^i A_n^j + B_n^i B_n^j), f_n = (1 + k rho^2n)/(1 - k rho^2n),
/// k = (eps2 - eps1)/(eps2 + eps1) (separation of variables).
fn analytic_concentric(arcs: &[(f64, f64)], i: usize, j: usize, eps1: f64, eps2: f64, rho: f64) -> f64 {
    let k = (eps2 - eps1) / (eps2 + eps1);
    let mut s = 0.0;
    // Homogeneous part in closed form (log formula), core correction as a fast series.
    let (a1, b1) = arcs[i];
    let (a2, b2) = arcs[j];
    // Two arcs a1 < b1 < a2 < b2 (conformal map of two segments on a line):
    // C = (eps0/pi) ln[sin((a2-a1)/2) sin((b2-b1)/2) / (sin((a2-b1)/2) sin((b2-a1)/2))].
    let hom = (((a2 - a1) / 2.0).sin() * ((b2 - b1) / 2.0).sin() / (((a2 - b1) / 2.0).sin() * ((b2 - a1) / 2.0).sin())).abs().ln() / std::f64::consts::PI;
    for n in 1..2000 {
        let nf = n as f64;
        let q = k * rho.powf(2.0 * nf);
        if q.abs() < 1e-18 {
            break;
        }
        let f = (1.0 + q) / (1.0 - q) - 1.0;
        let (ai, bi) = arc_coeffs(a1, b1, nf);
        let (aj, bj) = arc_coeffs(a2, b2, nf);
        s += nf * f * (ai * aj + bi * bj);
    }
    EPS0 * eps1 * (hom - s / std::f64::consts::PI)
}

#[test]
fn analytic_series_matches_log_formula_for_homogeneous_disc() {
    // Self-check of the reference: with eps2 = eps1 the core term vanishes;
    // the plain Fourier series (no closed form) must give the log formula.
    let arcs: Vec<(f64, f64)> = (0..12).map(|k| ((k as f64 * 30.0 - 13.0).to_radians(), (k as f64 * 30.0 + 13.0).to_radians())).collect();
    for j in [2usize, 3, 6] {
        let closed = analytic_concentric(&arcs, 0, j, 1.0, 1.0, 0.5);
        let mut s = 0.0;
        for n in 1..400000 {
            let nf = n as f64;
            let (ai, bi) = arc_coeffs(arcs[0].0, arcs[0].1, nf);
            let (aj, bj) = arc_coeffs(arcs[j].0, arcs[j].1, nf);
            s += nf * (ai * aj + bi * bj);
        }
        let series = -EPS0 * s / std::f64::consts::PI;
        // Truncation of the oscillating series at N terms: error ~ 1/N relative.
        assert!((series - closed).abs() < 1e-3 * closed.abs(), "pair 1-{}: series {series} vs closed {closed}", j + 1);
    }
}

#[test]
fn concentric_disc_matches_analytic_solution() {
    // Electrodes on r = R with grounded gaps: the interior is exactly the
    // Dirichlet disc problem. The exterior is a 1 mm air gap to the screen,
    // so coupling between electrodes through it is ~exp(-pi 4.9 mm / 1 mm)
    // ~ 2e-7, negligible. Core: radius 0.5 R, eps 3, on a conforming ring.
    let mut s = seed_sensor();
    s.electrode_radius_m = Some(s.inner_radius_m);
    s.wall_outer_radius_m = s.inner_radius_m + 0.0005;
    s.screen_radius_m = s.inner_radius_m + 0.001;
    s.wall_permittivity = 1.0;
    s.gaps = Gaps::Grounded;
    s.mesh_cells_per_radius = 40.0;
    s.mesh_edge_refine = 256.0;
    let rho = 0.5;
    let fem = Fem::with_rings(&s, s.mesh_h(), &[rho * s.inner_radius_m]).unwrap();
    let eps: Vec<f64> = fem
        .interior
        .iter()
        .map(|&e| {
            let c = fem.mesh.centroid(e);
            if (c[0] * c[0] + c[1] * c[1]).sqrt() < rho * s.inner_radius_m {
                3.0
            } else {
                1.0
            }
        })
        .collect();
    let sol = fem.solve(&fem.element_eps(&eps)).unwrap();
    let arcs: Vec<(f64, f64)> = (0..12).map(|k| ((k as f64 * 30.0 - 13.0).to_radians(), (k as f64 * 30.0 + 13.0).to_radians())).collect();
    for j in 1..12 {
        let exact = analytic_concentric(&arcs, 0, j, 1.0, 3.0, rho);
        let got = sol.c[0][j];
        // P1 on h = R/40 with h/256 at the electrode edges: the adjacent pair
        // carries the electrode/grounded-gap junction singularity (potential
        // jump 1 -> 0 at a point) across the 4 deg gap (an independent P1
        // solver's error at R/40 is 2.3e-3 on it): allow 1 %. The other pairs see a
        // smooth field: 0.3 % (O(h^2) with h/R = 1/40 is 6e-4, plus the
        // polygonal boundary).
        let tol = if j == 1 || j == 11 { 1e-2 } else { 3e-3 };
        eprintln!("pair 1-{}: rel err {:.3e}", j + 1, (got - exact) / exact);
        assert!(((got - exact) / exact).abs() < tol, "pair 1-{}: FEM {got:e} vs analytic {exact:e}", j + 1);
    }
    // The core must matter: the opposite pair with the core differs from the
    // homogeneous disc by far more than the tolerance.
    let hom = analytic_concentric(&arcs, 0, 6, 1.0, 1.0, rho);
    assert!((sol.c[0][6] - hom).abs() > 0.05 * hom);
}

#[test]
fn twelve_fold_symmetry_and_reciprocity() {
    let mut s = seed_sensor();
    s.mesh_cells_per_radius = 40.0;
    let fem = Fem::new(&s, s.mesh_h()).unwrap();
    let n_int = fem.interior.len();
    let r = s.inner_radius_m;
    let disc = Phantom { name: "disc".into(), shapes: vec![Shape::Disc { x: 0.0, y: 0.0, r: 0.3 * r }] };
    let fr = disc.element_fraction(&fem);
    let cases: Vec<(&str, Vec<f64>)> =
        vec![("empty", vec![1.0; n_int]), ("full", vec![2.5; n_int]), ("centred disc", fr.iter().map(|f| 1.0 + 2.4 * f).collect())];
    for (name, eps) in cases {
        let sol = fem.solve(&fem.element_eps(&eps)).unwrap();
        // The mesh is built from one half-sector by the 24 symmetry
        // operations, so symmetric pairs see congruent meshes and differ only
        // by round-off (~1e-12); 1e-6 is the required symmetry.
        for d in 1..=6 {
            let c0 = sol.c[0][d];
            for i in 0..12 {
                let j = (i + d) % 12;
                let c = sol.c[i][j];
                assert!(((c - c0) / c0).abs() < 1e-6, "{name}: C({},{}) = {c:e} vs C(1,{}) = {c0:e}", i + 1, j + 1, d + 1);
            }
        }
        // Reciprocity: charges from a direct solve with a symmetric matrix.
        assert!(reciprocity_error(&sol.c) < 1e-9, "{name}: reciprocity {:e}", reciprocity_error(&sol.c));
    }
    // An asymmetric object: reciprocity still holds, symmetry must not.
    let off = Phantom { name: "off".into(), shapes: vec![Shape::Disc { x: 0.5 * r, y: 0.1 * r, r: 0.2 * r }] };
    let fr = off.element_fraction(&fem);
    let sol = fem.solve(&fem.element_eps(&fr.iter().map(|f| 1.0 + 2.4 * f).collect::<Vec<_>>())).unwrap();
    assert!(reciprocity_error(&sol.c) < 1e-9);
    assert!(((sol.c[0][6] - sol.c[3][9]) / sol.c[0][6]).abs() > 1e-3);
}

#[test]
fn normalised_capacitance_full_is_one_empty_is_zero_and_s_is_consistent() {
    let s = seed_sensor();
    let fem = Fem::new(&s, s.mesh_h()).unwrap();
    let model = compute_with(&s, &fem).unwrap();
    let n_int = fem.interior.len();
    let ce = pair_vector(&fem.solve(&fem.element_eps(&vec![s.eps_low(); n_int])).unwrap().c);
    let cf = pair_vector(&fem.solve(&fem.element_eps(&vec![s.eps_high(); n_int])).unwrap().c);
    // Same solver, same inputs: exactly reproducible, so 0 and 1 to round-off.
    for (m, l) in normalise(&ce, &ce, &cf).iter().enumerate() {
        assert!(l.abs() < 1e-12, "pair {m}: empty lambda {l}");
    }
    for (m, l) in normalise(&cf, &ce, &cf).iter().enumerate() {
        assert!((l - 1.0).abs() < 1e-12, "pair {m}: full lambda {l}");
    }
    // S is 66 x 1024 with zeros outside the circle.
    assert_eq!(model.n_pairs, 66);
    assert_eq!(model.s.len(), 66 * 1024);
    let grid = PixelGrid::new(32, s.inner_radius_m);
    assert_eq!(grid.active_idx.len(), 812);
    for m in 0..66 {
        for p in 0..1024 {
            if !grid.active[p] {
                assert_eq!(model.s[m * 1024 + p], 0.0);
            }
        }
    }
    // Linearisation: a uniformly full image gives sum_p S[m,p] ~ 1 for the
    // non-adjacent pairs; an independent solver gives row sums 0.99-1.25 for
    // this geometry (nonlinearity + partly covered boundary pixels left
    // out): accept 0.8-1.4.
    for m in 0..66 {
        let rs: f64 = model.s[m * 1024..(m + 1) * 1024].iter().sum();
        assert!(rs > 0.8 && rs < 1.4, "pair {m}: row sum {rs}");
    }
    // Sensitivity is a derivative: a small permittivity step in one pixel
    // changes lambda by S[m,p] * (step / (eps_H - eps_L)) to first order.
    let p = 16 * 32 + 16;
    let w = spoutlab::instruments::ect::pixels::element_pixel_weights(&fem, &grid);
    let d = 0.01;
    let eps: Vec<f64> = w.iter().map(|v| s.eps_low() + d * v.iter().filter(|(q, _)| *q == p).map(|x| x.1).sum::<f64>()).collect();
    let cd = pair_vector(&fem.solve(&fem.element_eps(&eps)).unwrap().c);
    let ld = normalise(&cd, &ce, &cf);
    let g = d / (s.eps_high() - s.eps_low());
    let opp = 5; // pair 1-7
                 // Second-order term ~ d: relative difference below 2 %.
    assert!(((ld[opp] - model.s[opp * 1024 + p] * g) / (model.s[opp * 1024 + p] * g)).abs() < 0.02, "FD {} vs S {}", ld[opp], model.s[opp * 1024 + p] * g);
}

#[test]
fn landweber_refuses_unstable_step_and_detects_divergence() {
    let s = seed_sensor();
    let mut s2 = s.clone();
    s2.mesh_cells_per_radius = 30.0;
    let fem = Fem::new(&s2, s2.mesh_h()).unwrap();
    let model = compute_with(&s2, &fem).unwrap();
    let recon = Recon::new(&model.s, 66, 1024, &model.grid.active_idx);
    let lam = faer::Mat::<f64>::from_fn(66, 3, |m, j| 0.1 + 0.01 * (m as f64) + 0.05 * j as f64);
    let bad = Method::Landweber { iterations: 200, alpha: 2.5 / recon.sigma2, project: false };
    match recon.reconstruct(lam.as_ref(), bad, true) {
        Err(ReconError::UnstableStep { .. }) => {}
        other => panic!("step 2.5/sigma^2 was not refused: {:?}", other.map(|m| m.nrows())),
    }
    // Forced through without the check and without projection: the
    // component along the top singular vector grows by |1 - 2.5| = 1.5 per
    // iteration, so within 200 iterations the residual grows past 1e3.
    match recon.reconstruct(lam.as_ref(), bad, false) {
        Err(ReconError::Diverged { .. }) => {}
        other => panic!("divergence not detected: {:?}", other.map(|m| m.nrows())),
    }
    // A converging step returns a finite image in [0, 1].
    let k = recon.reconstruct(lam.as_ref(), Method::Landweber { iterations: 50, alpha: recon.default_alpha(), project: true }, true).unwrap();
    for j in 0..3 {
        for v in k.col(j).iter() {
            assert!((0.0..=1.0).contains(v));
        }
    }
    // The symmetry-adapted path (S block-diagonal under the two mirrors) is
    // the same iteration in an orthonormal basis: images equal to f32
    // round-off (1e-7 per operation, ~1e-5 after 110 iterations).
    // 70 frames: one full sub-block of 64 and a partial tile of 6 (padding lanes).
    let nf = 70;
    let lam2 = faer::Mat::<f64>::from_fn(66, nf, |m, j| 0.05 + 0.2 * (((m * 7 + j * 13) % 11) as f64 / 11.0));
    assert!(recon.uses_symmetry(), "seed sensor S should have the mirror symmetries");
    // Electrode 1 on +x, 12 electrodes: the layout is also symmetric under
    // the diagonal mirror x <-> y (electrode k -> 3 - k), so the full D4
    // split is active and the comparison below covers it.
    assert!(recon.uses_d4(), "seed sensor S should have the diagonal mirror symmetry");
    let m = Method::Landweber { iterations: 110, alpha: recon.default_alpha(), project: true };
    let ks = recon.reconstruct(lam2.as_ref(), m, true).unwrap();
    let mut plain = Recon::new(&model.s, 66, 1024, &model.grid.active_idx);
    plain.disable_symmetry();
    let kp = plain.reconstruct(lam2.as_ref(), m, true).unwrap();
    // SIMD switched off: the scalar kernel performs the same operations in
    // the same order as the AVX2 + FMA one (fused multiply-adds as
    // f32::mul_add), so the images are bit-identical.
    let kq = spoutlab::simd::with_enabled(false, || recon.reconstruct(lam2.as_ref(), m, true).unwrap());
    // A frame reconstructed alone equals the same frame inside the batch
    // (lanes are independent; the padding lanes do not leak).
    let k1 = recon.reconstruct(lam2.subcols(37, 1), m, true).unwrap();
    for j in 0..nf {
        for a in 0..ks.nrows() {
            assert!((ks[(a, j)] - kp[(a, j)]).abs() < 1e-4, "pixel {a} frame {j}: {} vs {}", ks[(a, j)], kp[(a, j)]);
            assert_eq!(ks[(a, j)].to_bits(), kq[(a, j)].to_bits(), "scalar kernel, pixel {a} frame {j}: {} vs {}", ks[(a, j)], kq[(a, j)]);
        }
    }
    for a in 0..ks.nrows() {
        assert_eq!(ks[(a, 37)], k1[(a, 0)], "pixel {a}: batched vs single frame");
    }
    // The CLI refuses with exit 2 naming --relaxation.
    let dir = tempdir("lw");
    let cpath = dir.join("caps.csv");
    write_caps(&cpath, &[("empty", 1.0), ("full", 2.0), ("f1", 1.3)]);
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab"))
        .args([
            "ect",
            "reconstruct",
            cpath.to_str().unwrap(),
            "--sensor",
            sensor_path().to_str().unwrap(),
            "--out",
            dir.join("img.csv").to_str().unwrap(),
            "--relaxation",
            "1000",
            "--cache-dir",
            dir.join("cal").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--relaxation"));
    assert!(!dir.join("img.csv").exists());
}

#[test]
fn phantoms_through_nonlinear_forward_model_with_noise() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let s = seed_sensor();
    let fem = Fem::new(&s, s.mesh_h()).unwrap();
    let model = compute_with(&s, &fem).unwrap();
    let recon = Recon::new(&model.s, 66, 1024, &model.grid.active_idx);
    let (ce, cf, ph) = phantom_caps(&s, &fem, s.eps_high()).unwrap();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(12345);
    // Bounds: the reference solver's projected Landweber (110 iterations,
    // alpha = 1/sigma^2, same geometry = its configuration B, FEM data with
    // noise 0.005 on lambda; docs/ect.md "Validation") reached
    // e / CC = 0.656/0.919 (centred disc), 0.559/0.953 (off-centre),
    // 0.285/0.931 (annulus), 0.712/0.866 (two discs). We must do at least as
    // well: e below its value, CC above its value minus 0.02 (the spread
    // between its noisy and noise-free CC is <= 0.006; 0.02 covers another
    // noise realisation). Our default step is 1.8/sigma^2, and our phantoms
    // use eps_H = 2.57 (glass 5 in air at 0.6), a milder nonlinearity than
    // its 3.4, so this is not a tighter test than the reference's own.
    let bounds = [
        ("centre_disc_r0.3R", 0.656, 0.919),
        ("offcentre_disc_r0.3R_at(0.5R,0)", 0.559, 0.953),
        ("annulus_0.7R-1.0R", 0.285, 0.931),
        ("two_discs_r0.2R_at(0,+-0.5R)", 0.712, 0.866),
    ];
    for (name, emax, ccmin) in bounds {
        let p = ph.iter().find(|p| p.name == name).unwrap();
        let (c, img) = (&p.caps, &p.image);
        let noisy: Vec<f64> = c.iter().zip(ce.iter().zip(&cf)).map(|(c, (l, h))| c + Normal::new(0.0, 0.005 * (h - l)).unwrap().sample(&mut rng)).collect();
        let lam = normalise(&noisy, &ce, &cf);
        let lm = faer::Mat::<f64>::from_fn(66, 1, |m, _| lam[m]);
        let k = recon.reconstruct(lm.as_ref(), Method::Landweber { iterations: 110, alpha: recon.default_alpha(), project: true }, true).unwrap();
        let g: Vec<f64> = recon.active.iter().map(|&p| img[p]).collect();
        let kk: Vec<f64> = (0..recon.active.len()).map(|a| k[(a, 0)]).collect();
        let (e, cc) = (relative_error(&kk, &g), correlation(&kk, &g));
        eprintln!("{name}: e {e:.3} (bound {emax}), CC {cc:.3} (bound {})", ccmin - 0.02);
        assert!(e <= emax, "{name}: image error {e:.3} > {emax}");
        assert!(cc >= ccmin - 0.02, "{name}: correlation {cc:.3} < {}", ccmin - 0.02);
    }
}

#[test]
fn inverted_maxwell_model_properties() {
    for &kp in &[1.5, 2.565, 3.4, 10.0] {
        let alpha = 0.6;
        assert_eq!(maxwell_eps_p(0.0, kp, alpha), 0.0);
        assert!((maxwell_eps_p(1.0, kp, alpha) - alpha).abs() < 1e-15);
        let mut prev = -1.0;
        for i in 0..=1000 {
            let v = maxwell_eps_p(i as f64 / 1000.0, kp, alpha);
            assert!(v > prev, "not increasing at K = {}", i as f64 / 1000.0);
            prev = v;
        }
        // [6.3] at K = 0.5, K_perm = x: 0.5 (2x + 1)/(3x + 0.5 - 0.5x) (by hand).
        let x = kp;
        assert!((maxwell_eps_p(0.5, x, 1.0) - 0.5 * (2.0 * x + 1.0) / (3.0 * x + 0.5 - 0.5 * x)).abs() < 1e-15);
    }
}

fn sensor_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("instruments/ect_seed.toml")
}

fn tempdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spoutlab_ect_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write_caps(path: &std::path::Path, rows: &[(&str, f64)]) {
    let mut s = String::new();
    for (l, v) in rows {
        s.push_str(l);
        for m in 0..66 {
            s.push_str(&format!(",{}", v * (1.0 + 0.01 * m as f64)));
        }
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

fn run_reconstruct(caps_text: &str, tag: &str) -> (Option<i32>, String) {
    let dir = tempdir(tag);
    let p = dir.join("caps.csv");
    std::fs::write(&p, caps_text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab"))
        .args([
            "ect",
            "reconstruct",
            p.to_str().unwrap(),
            "--sensor",
            sensor_path().to_str().unwrap(),
            "--out",
            dir.join("img.csv").to_str().unwrap(),
            "--cache-dir",
            dir.join("cal").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!dir.join("img.csv").exists(), "no output on bad input");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
}

fn row(label: &str, v: f64, n: usize) -> String {
    let mut s = label.to_string();
    for m in 0..n {
        s.push_str(&format!(",{}", v + 0.001 * m as f64));
    }
    s.push('\n');
    s
}

#[test]
fn malformed_capacitance_files_exit_2_naming_row_and_column() {
    let header = format!("label,{}\n", caps::pair_names(12).join(","));
    // Wrong column count on line 4 (header, empty, full, then a short frame).
    let text = format!("{header}{}{}{}", row("empty", 1.0, 66), row("full", 2.0, 66), row("f1", 1.5, 60));
    let (code, err) = run_reconstruct(&text, "cols");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("line 4, column 62") && err.contains("c_9_10"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    // Too many columns.
    let text = format!("{}{}{}", row("empty", 1.0, 66), row("full", 2.0, 66), row("f1", 1.5, 67));
    let (code, err) = run_reconstruct(&text, "cols2");
    assert_eq!(code, Some(2));
    assert!(err.contains("line 3, column 68"), "{err}");
    // Missing empty row.
    let text = format!("{header}{}{}", row("full", 2.0, 66), row("f1", 1.5, 66));
    let (code, err) = run_reconstruct(&text, "noempty");
    assert_eq!(code, Some(2));
    assert!(err.contains("row `empty`"), "{err}");
    // Missing full row.
    let text = format!("{}{}", row("empty", 1.0, 66), row("f1", 1.5, 66));
    let (code, err) = run_reconstruct(&text, "nofull");
    assert_eq!(code, Some(2));
    assert!(err.contains("row `full`"), "{err}");
    // Full equal to empty on pair 1-5 (column 5).
    let mut full = row("full", 2.0, 66);
    let mut cols: Vec<String> = full.trim().split(',').map(|s| s.to_string()).collect();
    cols[4] = format!("{}", 1.0 + 0.001 * 3.0);
    full = cols.join(",") + "\n";
    let text = format!("{}{}{}", row("empty", 1.0, 66), full, row("f1", 1.5, 66));
    let (code, err) = run_reconstruct(&text, "equal");
    assert_eq!(code, Some(2));
    assert!(err.contains("line 2 (full), column 5 (c_1_5)") && err.contains("equals empty"), "{err}");
    // A non-number.
    let text = format!("{}{}{}", row("empty", 1.0, 66), row("full", 2.0, 66), row("f1", 1.5, 66).replacen(",1.5,", ",abc,", 1));
    let (code, err) = run_reconstruct(&text, "nan");
    assert_eq!(code, Some(2));
    assert!(err.contains("line 3, column 2 (c_1_2)"), "{err}");
}

#[test]
fn reconstruct_cli_writes_image_csv_and_caches_s() {
    let dir = tempdir("cli");
    let p = dir.join("caps.csv");
    let text = format!("{}{}{}{}", row("empty", 1.0, 66), row("full", 2.0, 66), row("a", 1.5, 66), row("b", 1.2, 66));
    std::fs::write(&p, text).unwrap();
    let cal = dir.join("cal");
    for pass in 0..2 {
        let out = Command::new(env!("CARGO_BIN_EXE_spoutlab"))
            .args([
                "ect",
                "reconstruct",
                p.to_str().unwrap(),
                "--sensor",
                sensor_path().to_str().unwrap(),
                "--out",
                dir.join("img.csv").to_str().unwrap(),
                "--cache-dir",
                cal.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "pass {pass}: {}", String::from_utf8_lossy(&out.stderr));
    }
    let cached: Vec<_> = std::fs::read_dir(&cal).unwrap().flatten().map(|e| e.file_name().to_string_lossy().to_string()).collect();
    assert_eq!(cached.len(), 1);
    assert!(cached[0].starts_with("ect_S_") && cached[0].ends_with(".csv"));
    let img = std::fs::read_to_string(dir.join("img.csv")).unwrap();
    let mut lines = img.lines();
    assert_eq!(lines.next(), Some("label,row,col,eps_p,k_norm"));
    assert_eq!(lines.count(), 2 * 812);
    for l in img.lines().skip(1) {
        let v: Vec<&str> = l.split(',').collect();
        let (row, col): (usize, usize) = (v[1].parse().unwrap(), v[2].parse().unwrap());
        let (x, y) = PixelGrid::new(32, 0.07).center(row, col);
        assert!(x * x + y * y < 0.07 * 0.07);
        let e: f64 = v[3].parse().unwrap();
        assert!((0.0..=0.6 + 1e-9).contains(&e));
    }
}

#[test]
fn discrepancy_principle_stops_at_the_noise_level_and_noise_is_estimated_from_repeats() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let s = seed_sensor();
    let mut s2 = s.clone();
    s2.mesh_cells_per_radius = 30.0;
    let fem = Fem::new(&s2, s2.mesh_h()).unwrap();
    let model = compute_with(&s2, &fem).unwrap();
    let recon = Recon::new(&model.s, 66, 1024, &model.grid.active_idx);
    // Linear data lambda = S g + noise (sigma 0.005 per pair) for a centred
    // disc: here the residual can fall to the noise, so frames do stop.
    let grid = &model.grid;
    let na = recon.active.len();
    let g: Vec<f64> = recon
        .active
        .iter()
        .map(|&p| {
            let (x, y) = grid.center(p / 32, p % 32);
            if (x * x + y * y).sqrt() < 0.3 * 0.07 {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
    let nd = Normal::new(0.0, 0.005).unwrap();
    let nf = 40;
    let lam = faer::Mat::<f64>::from_fn(66, nf, |m, _| (0..na).map(|k| recon.s[(m, k)] * g[k]).sum::<f64>() + nd.sample(&mut rng));
    // tau = 1.5 (> 1, the regime where the principle provably stops for
    // linear data): thresholds 1.5 x the expected noise norm.
    let delta = 1.5 * 0.005 * 66f64.sqrt();
    let thr = vec![delta; nf];
    let (k, stops) = recon.reconstruct_discrepancy(lam.as_ref(), 2000, recon.default_alpha(), &thr).unwrap();
    let res = recon.residual(lam.as_ref(), k.as_ref());
    for j in 0..nf {
        assert!(stops[j] < 2000, "frame {j} never reached the noise level");
        // The stopped image's residual is at the threshold (f32 iteration:
        // 1e-4 relative slack), and one iteration earlier it was not: the
        // image equals a fixed-count run with stops[j] iterations.
        let lj: f64 = (0..66).map(|m| lam[(m, j)].powi(2)).sum::<f64>().sqrt();
        assert!(res[j] / 100.0 * lj <= delta * (1.0 + 1e-4), "frame {j}: residual {} > delta {delta}", res[j] / 100.0 * lj);
        let fixed =
            recon.reconstruct(lam.subcols(j, 1), Method::Landweber { iterations: stops[j], alpha: recon.default_alpha(), project: true }, true).unwrap();
        for a in 0..na {
            assert!((fixed[(a, 0)] - k[(a, j)]).abs() < 1e-5, "frame {j} pixel {a}");
        }
        if stops[j] > 0 {
            let before = recon
                .reconstruct(lam.subcols(j, 1), Method::Landweber { iterations: stops[j] - 1, alpha: recon.default_alpha(), project: true }, true)
                .unwrap();
            let rb = recon.residual(lam.subcols(j, 1), before.as_ref())[0] / 100.0 * lj;
            assert!(rb > delta * (1.0 - 1e-4), "frame {j}: already below delta one iteration earlier ({rb})");
        }
    }
    // Noise from repeated calibration rows: 50 empty + 50 full rows with
    // Gaussian noise sigma_C = 0.004 (C_H - C_L = 1): pooled variance with
    // 98 degrees of freedom, relative standard error of sigma per pair
    // 1/sqrt(196) = 7 %, of the mean over 66 pairs 0.9 %: 4 % bound.
    let nc = Normal::new(0.0, 0.004).unwrap();
    let mut text = String::new();
    for (lab, v, n) in [("empty", 1.0, 50), ("full", 2.0, 50), ("a", 1.3, 3)] {
        for _ in 0..n {
            text.push_str(lab);
            for _ in 0..66 {
                text.push_str(&format!(",{}", v + nc.sample(&mut rng)));
            }
            text.push('\n');
        }
    }
    let c = caps::parse(std::path::Path::new("caps.csv"), &text, 12).unwrap();
    assert_eq!((c.n_empty, c.n_full, c.frames.len()), (50, 50, 3));
    let sig = c.noise_lambda().unwrap();
    let ms = sig.iter().sum::<f64>() / 66.0;
    assert!((ms / 0.004 - 1.0).abs() < 0.04, "estimated noise {ms} vs 0.004");
    // The CLI: --discrepancy with repeated rows runs; with single rows and
    // no --noise it is refused naming --noise (exit 2).
    let dir = tempdir("disc");
    let p = dir.join("caps.csv");
    std::fs::write(&p, &text).unwrap();
    let run = |p: &std::path::Path| {
        Command::new(env!("CARGO_BIN_EXE_spoutlab"))
            .args([
                "ect",
                "reconstruct",
                p.to_str().unwrap(),
                "--sensor",
                sensor_path().to_str().unwrap(),
                "--out",
                dir.join("img.csv").to_str().unwrap(),
                "--discrepancy",
                "--cache-dir",
                dir.join("cal").to_str().unwrap(),
            ])
            .output()
            .unwrap()
    };
    let out = run(&p);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("from repeated calibration rows"));
    let p1 = dir.join("caps1.csv");
    std::fs::write(&p1, format!("{}{}{}", row("empty", 1.0, 66), row("full", 2.0, 66), row("a", 1.5, 66))).unwrap();
    std::fs::remove_file(dir.join("img.csv")).unwrap();
    let out = run(&p1);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--noise"));
    assert!(!dir.join("img.csv").exists());
}

#[test]
fn a_damaged_sensitivity_cache_is_recomputed_not_used() {
    // A cached S with a NaN (a half-written or edited cache file) is
    // refused by the reader, so the matrix is computed again, identical to
    // the first computation, and the cache rewritten.
    use spoutlab::instruments::ect::sensitivity::{cache_path, load_or_compute};
    let sensor = Sensor::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("instruments/ect_small.toml")).expect("small sensor");
    let dir = std::env::temp_dir().join(format!("spoutlab-ect-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (first, cached) = load_or_compute(&dir, &sensor).unwrap();
    assert!(!cached);
    let path = cache_path(&dir, &sensor);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let row = lines.len() / 2;
    let mut fields: Vec<&str> = lines[row].split(',').collect();
    let col = fields.len() / 3;
    fields[col] = "NaN";
    lines[row] = fields.join(",");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let (again, cached) = load_or_compute(&dir, &sensor).unwrap();
    assert!(!cached, "a damaged cache is not used");
    assert!(again.s.iter().all(|x| x.is_finite()));
    assert_eq!(again.s, first.s, "computed again, the same matrix");
    let (_, cached) = load_or_compute(&dir, &sensor).unwrap();
    assert!(cached, "the rewritten cache is good");
    let _ = std::fs::remove_dir_all(&dir);
}
