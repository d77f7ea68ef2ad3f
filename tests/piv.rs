//! PIV analysis, generator and renderer against independent truth
//! (docs/piv.md, "Validation"). Frames come from the analytic generator,
//! whose convention (displacement defined at the pair's midpoint,
//! pixel-integrated Gaussian particles) is the one the analysis reports in.

use spoutlab::instruments::piv::analyse::analyse;
use spoutlab::instruments::piv::camera::CameraDef;
use spoutlab::instruments::piv::emulate::{render, Bead, RenderMode};
use spoutlab::instruments::piv::image::Img;
use spoutlab::instruments::piv::settings::Settings;
use spoutlab::instruments::piv::synth::{generate, Field, SynthParams};
use spoutlab::instruments::piv::validate::{median_test, replace_flagged};

fn pair(w: usize, h: usize, ppp: f64, field: Field, seed: u64) -> (Img, Img) {
    let p = SynthParams { width: w, height: h, ppp, field, seed, ..SynthParams::default() };
    let pr = generate(&p);
    (pr.a, pr.b)
}

/// (bias_u, bias_v, rms_total) over vectors at least `border` px inside.
fn errors(a: &Img, b: &Img, set: &Settings, field: Field, border: f64) -> (f64, f64, f64, usize) {
    let vf = analyse(a, b, set).expect("analysis");
    let (mut su, mut sv, mut s2, mut n) = (0.0, 0.0, 0.0, 0usize);
    for k in 0..vf.x.len() {
        let (x, y) = (vf.x[k], vf.y[k]);
        if x < border || y < border || x > a.w as f64 - border || y > a.h as f64 - border {
            continue;
        }
        let (tu, tv) = field.at(x, y, a.w, a.h);
        let (eu, ev) = (vf.u[k] - tu, vf.v[k] - tv);
        assert!(eu.is_finite() && ev.is_finite());
        su += eu;
        sv += ev;
        s2 += eu * eu + ev * ev;
        n += 1;
    }
    (su / n as f64, sv / n as f64, (s2 / n as f64).sqrt(), n)
}

#[test]
fn subpixel_uniform_shifts_bias_and_rms_below_0p02px() {
    // Well seeded (ppp 0.05: ~50 particles per 32 px window), 3 px images,
    // no noise. The bound 0.02 px (docs/piv.md, "Validation") is well above the expected
    // random error of deformed 32 px windows (~0.005 px, Raffel et al.
    // 2018 Fig. 6.x) and the quintic-interpolation bias (< 0.005 px).
    let set = Settings::default();
    for (k, s) in [0.1, 0.3, 0.5, 0.7, 1.0, 1.25, 1.5, 1.8, 2.0].iter().enumerate() {
        let field = Field::Uniform { dx: *s, dy: -0.6 * s };
        let (a, b) = pair(384, 256, 0.05, field, 100 + k as u64);
        let (bu, bv, rms, n) = errors(&a, &b, &set, field, 32.0);
        assert!(n > 50);
        assert!(bu.abs() < 0.02 && bv.abs() < 0.02, "s = {s}: bias ({bu}, {bv})");
        assert!(rms < 0.02, "s = {s}: rms {rms}");
    }
}

#[test]
fn integer_shift_is_exact_to_1e_3px() {
    // Integer shifts move every particle by whole pixels. Window offset
    // reproduces frame B's content exactly (any integer): every vector is
    // exact. Symmetric deformation does too when each frame moves by whole
    // pixels (even shifts), up to the residual of the iteration: its mean
    // and RMS must be within 1e-3 px.
    for (dx, dy, deform) in [(1.0, -3.0, false), (2.0, 1.0, false), (2.0, -2.0, true), (4.0, 0.0, true)] {
        let field = Field::Uniform { dx, dy };
        let (a, b) = pair(320, 256, 0.05, field, 7);
        let set = Settings { deform, ..Settings::default() };
        let vf = analyse(&a, &b, &set).unwrap();
        let (mut su, mut sv, mut s2, mut n) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..vf.x.len() {
            let (x, y) = (vf.x[k], vf.y[k]);
            if x < 32.0 || y < 32.0 || x > 288.0 || y > 224.0 {
                continue;
            }
            let (eu, ev) = (vf.u[k] - dx, vf.v[k] - dy);
            if !deform {
                assert!(eu.abs() < 1e-3 && ev.abs() < 1e-3, "({dx},{dy}) offset: ({}, {})", vf.u[k], vf.v[k]);
            }
            su += eu;
            sv += ev;
            s2 += eu * eu + ev * ev;
            n += 1.0;
        }
        assert!(
            (su / n).abs() < 1e-3 && (sv / n).abs() < 1e-3 && (s2 / n).sqrt() < 1e-3,
            "({dx},{dy}) deform {deform}: bias ({}, {}) rms {}",
            su / n,
            sv / n,
            (s2 / n).sqrt()
        );
    }
}

#[test]
fn empty_window_gives_invalid_vector_not_nan() {
    let field = Field::Uniform { dx: 0.7, dy: 0.2 };
    let (mut a, mut b) = pair(256, 192, 0.05, field, 3);
    // blank the right half in both frames: no particles there
    for img in [&mut a, &mut b] {
        for r in 0..img.h {
            for c in 128..img.w {
                img.data[r * img.w + c] = 0.0;
            }
        }
    }
    let vf = analyse(&a, &b, &Settings::default()).unwrap();
    let mut n_empty = 0;
    for k in 0..vf.x.len() {
        assert!(vf.u[k].is_finite() && vf.v[k].is_finite());
        if vf.x[k] - 15.5 >= 128.0 {
            n_empty += 1;
            assert!(!vf.valid[k], "window at x = {} has no particles but is valid", vf.x[k]);
        }
    }
    assert!(n_empty > 10);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.csv");
    vf.write_csv(&path).unwrap();
    let csv = std::fs::read_to_string(&path).unwrap();
    assert!(csv.starts_with("x_px,y_px,dx_px,dy_px,valid\n"));
    assert!(!csv.to_lowercase().contains("nan"));
}

#[test]
fn lamb_oseen_rms_below_0p05px_at_32px() {
    // Same core gradient as the peer's case (vmax / rc = 0.05 per px) on a
    // smaller frame. Bound 0.05 px (docs/piv.md, "Validation"): a 32 px window's
    // spatial filtering of this vortex alone is ~0.02 px.
    let field = Field::Lamb { rc: 80.0, vmax: 4.0, dx: 0.0, dy: 0.0 };
    let (a, b) = pair(448, 384, 0.05, field, 11);
    let (bu, bv, rms, _) = errors(&a, &b, &Settings::default(), field, 32.0);
    assert!(rms < 0.05, "rms {rms}");
    assert!(bu.abs() < 0.01 && bv.abs() < 0.01);
}

#[test]
fn median_test_replaces_planted_outliers_and_keeps_good_vectors() {
    // smooth field (linear), two planted outliers
    let (nx, ny) = (12, 9);
    let mut u: Vec<f64> = (0..nx * ny).map(|k| 0.05 * (k % nx) as f64 + 1.0).collect();
    let mut v: Vec<f64> = (0..nx * ny).map(|k| -0.03 * (k / nx) as f64).collect();
    let truth_u = u.clone();
    let truth_v = v.clone();
    let bad = [3 * nx + 4, 6 * nx + 9];
    u[bad[0]] += 5.0;
    v[bad[1]] -= 3.0;
    let flags = median_test(&u, &v, nx, ny, &vec![false; nx * ny], 0.1, 2.0);
    for (k, f) in flags.iter().enumerate() {
        assert_eq!(*f, bad.contains(&k), "vector {k}");
    }
    replace_flagged(&mut u, &mut v, nx, ny, &flags);
    for k in 0..nx * ny {
        if bad.contains(&k) {
            // median of a linear field's neighbours = the centre value
            assert!((u[k] - truth_u[k]).abs() < 1e-9 && (v[k] - truth_v[k]).abs() < 1e-9);
        } else {
            assert_eq!((u[k], v[k]), (truth_u[k], truth_v[k]));
        }
    }
}

fn test_camera() -> CameraDef {
    CameraDef {
        name: "t".into(),
        width_px: 64,
        height_px: 64,
        bits: 12,
        frame_rate_hz: 625.0,
        exposure_s: 4e-4,
        magnification_px_per_m: 10000.0,
        fov_origin_m: [0.0, 0.0],
        front_brightness: 0.8,
        back_brightness: 0.25,
        illumination_gradient: [0.0, 0.0],
        vignetting: 0.0,
        background: 0.0,
        read_noise_dn: 0.0,
        gain_e_per_dn: 0.0,
    }
}

#[test]
fn front_bead_hides_back_bead_and_brightness_falls_linearly_with_depth() {
    let cam = test_camera();
    let depth = 0.015;
    let r = 1.0e-3; // 10 px radius
    let fs = cam.full_scale();
    // pixel (32, 32) has its centre at x = z = 32.5 px / M from the FOV corner
    let (xc, zc) = (32.5 / 1e4, (64.0 - 32.5) / 1e4);
    let front = Bead { x: xc, y: r, z: zc, r, vel: [0.0; 3], index: 0, shade: 1.0 };
    let back = Bead { x: xc + 0.3e-3, y: depth - r, z: zc, r, vel: [0.0; 3], index: 1, shade: 1.0 };
    // order of the list must not matter: occlusion is by depth
    for beads in [vec![front, back], vec![back, front]] {
        let out = render(&cam, &beads, depth, RenderMode::Occlusion, 1);
        let o = 32 * 64 + 32;
        assert_eq!(out.visible[o], 0, "the front bead must hide the back one");
        // centre of the front bead: its peak, the front brightness
        assert!((out.img.data[o] as f64 - 0.8 * fs).abs() < 1e-3 * fs);
        // the back bead shows only where the front one does not cover
        let o2 = 32 * 64 + 32 + 12; // 12 px right: outside the front disc, inside the back one
        assert_eq!(out.visible[o2], 1);
    }
    // depth law: a lone bead at mid-depth peaks at f - (f - b f) / 2
    let mid = Bead { x: xc, y: depth / 2.0, z: zc, r, vel: [0.0; 3], index: 0, shade: 1.0 };
    let out = render(&cam, &[mid], depth, RenderMode::Occlusion, 1);
    let expect = fs * (0.8 - (0.8 - 0.25 * 0.8) * 0.5);
    assert!((out.img.data[32 * 64 + 32] as f64 - expect).abs() < 1e-3 * fs);
    // back bead alone at the back wall: b f
    let out = render(&cam, &[back], depth, RenderMode::Occlusion, 1);
    let ob = 32 * 64 + 35; // the back bead's centre column is 32 + 3
    assert!((out.img.data[ob] as f64 - 0.25 * 0.8 * fs).abs() < 1e-3 * fs);
    // the chord through a lone bead's centre is its diameter
    assert!((out.chord_m[ob] as f64 - 2.0 * r).abs() < 1e-6);
}

#[test]
fn cli_analyze_writes_the_interface_csv_and_rejects_bad_input() {
    let dir = std::env::temp_dir().join(format!("spoutlab_piv_cli_{}", std::process::id()));
    let bin = env!("CARGO_BIN_EXE_spoutlab");
    let st = std::process::Command::new(bin)
        .args(["piv", "synth", "--width", "256", "--height", "128", "--ppp", "0.05", "--dx", "1.5", "--dy", "-0.5", "--prefix", "p", "--out-dir"])
        .arg(&dir)
        .status()
        .unwrap();
    assert!(st.success());
    let out = dir.join("v.csv");
    let st = std::process::Command::new(bin)
        .args(["piv", "analyze"])
        .arg(dir.join("p_a.tif"))
        .arg(dir.join("p_b.tif"))
        .arg("--out")
        .arg(&out)
        .arg("--truth")
        .arg(dir.join("p_truth.npy"))
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "x_px,y_px,dx_px,dy_px,valid");
    let first: Vec<f64> = lines.next().unwrap().split(',').map(|s| s.parse().unwrap()).collect();
    // first window covers columns/rows 0..31 (grid centred: 256 and 128 fit exactly)
    assert_eq!((first[0], first[1]), (15.5, 15.5));
    let o = std::process::Command::new(bin).args(["piv", "analyze", "/nonexistent_a.tif", "/nonexistent_b.tif", "--out"]).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&o.stderr).trim().lines().count(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn direct_correlation_matches_the_fft_path() {
    // The deformed passes evaluate the circular correlation directly at the
    // few lags the peak search needs; the FFT path computes the same
    // circular correlation at every lag. Same estimator, two algorithms:
    // they may differ only by f32 rounding of the correlation sums
    // (relative ~1e-6 on values ~1e6, moving a three-point fit by far
    // less than 1e-3 px) and by the median test reacting to that.
    let field = Field::Lamb { rc: 80.0, vmax: 4.0, dx: 0.7, dy: -0.4 };
    let (a, b) = pair(384, 256, 0.03, field, 5);
    let d = analyse(&a, &b, &Settings::default()).unwrap();
    let f = analyse(&a, &b, &Settings { direct: false, ..Settings::default() }).unwrap();
    assert_eq!(d.x.len(), f.x.len());
    let mut worst = 0f64;
    for k in 0..d.x.len() {
        worst = worst.max((d.u[k] - f.u[k]).abs()).max((d.v[k] - f.v[k]).abs());
    }
    assert!(worst < 1e-3, "largest direct-vs-FFT difference {worst} px");
}

#[test]
fn binned_first_pass_meets_the_same_bounds() {
    // `first_bin = 2` runs the first (64 px) pass on 2 x 2-binned frames;
    // the two full-resolution deformed passes after it must meet the same
    // a-priori bounds as the default (sub-pixel shifts 0.02 px, the vortex
    // 0.05 px; see the two tests above for their justification). Checked
    // for every variant of the binned first pass: refined at full
    // resolution (the default, binned on every or every second window)
    // and the plain binned estimate, and the full-resolution first pass.
    let variants = [
        Settings { first_bin: 2, ..Settings::default() },
        Settings { first_bin: 2, first_locate_stride: 1, ..Settings::default() },
        Settings { first_bin: 2, first_refine: false, ..Settings::default() },
        Settings { first_bin: 1, ..Settings::default() },
    ];
    for set in &variants {
        for (k, s) in [0.3, 0.5, 1.0, 1.5].iter().enumerate() {
            let field = Field::Uniform { dx: *s, dy: -0.6 * s };
            let (a, b) = pair(384, 256, 0.05, field, 200 + k as u64);
            let (bu, bv, rms, n) = errors(&a, &b, set, field, 32.0);
            assert!(n > 50);
            assert!(bu.abs() < 0.02 && bv.abs() < 0.02 && rms < 0.02, "{set:?} s = {s}: bias ({bu}, {bv}) rms {rms}");
        }
        let field = Field::Lamb { rc: 80.0, vmax: 4.0, dx: 0.0, dy: 0.0 };
        let (a, b) = pair(448, 384, 0.05, field, 11);
        let (bu, bv, rms, _) = errors(&a, &b, set, field, 32.0);
        assert!(rms < 0.05 && bu.abs() < 0.01 && bv.abs() < 0.01, "{set:?} vortex: bias ({bu}, {bv}) rms {rms}");
    }
}

#[test]
fn integer_shift_is_exact_with_the_full_resolution_first_pass_too() {
    // The default's first pass is binned and refined (first_bin 2); the
    // full-resolution first pass (first_bin 1) must meet the same bound
    // as `integer_shift_is_exact_to_1e_3px` (same justification).
    for (dx, dy) in [(2.0, -2.0), (4.0, 0.0)] {
        let field = Field::Uniform { dx, dy };
        let (a, b) = pair(320, 256, 0.05, field, 7);
        let set = Settings { first_bin: 1, ..Settings::default() };
        let (bu, bv, rms, _) = errors(&a, &b, &set, field, 32.0);
        assert!(bu.abs() < 1e-3 && bv.abs() < 1e-3 && rms < 1e-3, "({dx},{dy}): bias ({bu}, {bv}) rms {rms}");
    }
}

#[test]
fn overlap_corrected_fit_removes_the_single_pass_bias() {
    // One pass of 32 px windows on a uniform 0.2 px shift (no predictor).
    // Only the overlapping part of two windows correlates, so the expected
    // correlation is weighted by (1 - |l| / 32) per axis; the plain
    // three-point Gaussian fit then returns d / (1 - 2 sigma^2 ln(1 - 1/32))
    // ~ 0.92 d for sigma^2 ~ 1.3 px^2 (3 px particles, pixel-integrated):
    // a bias of about -0.016 px at d = 0.2. Dividing the three values by
    // their overlap fractions removes it in expectation; what is left is
    // the mean of ~300 random errors of ~0.01 px (std of the mean ~0.001
    // px), so |bias| < 0.004 px with the correction and < -0.01 px without.
    let field = Field::Uniform { dx: 0.2, dy: 0.0 };
    let (a, b) = pair(640, 384, 0.05, field, 9);
    let plain = Settings { passes: 1, ..Settings::default() };
    let corrected = Settings { unbias: true, ..plain.clone() };
    let (bu0, _, _, n) = errors(&a, &b, &plain, field, 32.0);
    let (bu1, bv1, _, _) = errors(&a, &b, &corrected, field, 32.0);
    assert!(n > 200);
    assert!(bu0 < -0.01, "plain fit bias {bu0}: expected ~ -0.016 px");
    assert!(bu1.abs() < 0.004 && bv1.abs() < 0.004, "corrected fit bias ({bu1}, {bv1})");
}

#[test]
fn vectors_are_bit_identical_with_simd_on_and_off() {
    // The SIMD kernels (extraction, direct correlation, deformation,
    // prefilter, FFT transposes) perform the scalar path's operations in
    // the same order: the whole analysis must give the same bits either
    // way, for the default and for the full-resolution FFT first pass, the
    // 3 x 3 climb and a window that is not a multiple of 8.
    let field = Field::Lamb { rc: 60.0, vmax: 3.0, dx: 0.4, dy: -0.7 };
    let (a, b) = pair(256, 192, 0.03, field, 31);
    let variants = [
        Settings::default(),
        Settings { first_bin: 1, direct_plus: false, ..Settings::default() },
        Settings { window: 20, passes: 2, direct: false, ..Settings::default() },
    ];
    for set in &variants {
        let on = spoutlab::simd::with_enabled(true, || analyse(&a, &b, set).unwrap());
        let off = spoutlab::simd::with_enabled(false, || analyse(&a, &b, set).unwrap());
        assert_eq!(on.x.len(), off.x.len());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&on.u), bits(&off.u), "{set:?}: u");
        assert_eq!(bits(&on.v), bits(&off.v), "{set:?}: v");
        assert_eq!(on.valid, off.valid, "{set:?}: valid");
    }
}
