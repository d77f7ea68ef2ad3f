//! DIA conversion [3.3], A/B calibration and the bed-mass B search
//! [3.4]-[3.5] (docs/piv.md, "DIA"); the calibration command's provenance.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use spoutlab::instruments::dia::analyse::{bed_mass_error, eps3d, fit_ab, search_b, FitError, EPS_CAP};
use spoutlab::instruments::dia::calibration::{calibrate, read_samples, Calibration, RunSource};

#[test]
fn conversion_and_cap() {
    let (a, b) = (0.8, 1.1);
    // plain [3.3]
    let e2: f64 = 0.3;
    assert!((eps3d(e2, a, b) - a * e2 / (b - e2)).abs() < 1e-15);
    // the cap starts where [3.3] reaches 0.6: e2* = 0.6 B / (A + 0.6)
    let e2s = EPS_CAP * b / (a + EPS_CAP);
    assert!((a * e2s / (b - e2s) - EPS_CAP).abs() < 1e-12);
    assert_eq!(eps3d(e2s, a, b), EPS_CAP);
    assert_eq!(eps3d(0.99, a, b), EPS_CAP);
    assert!(eps3d(e2s - 1e-6, a, b) < EPS_CAP);
    assert_eq!(eps3d(0.0, a, b), 0.0);
}

#[test]
fn fit_recovers_known_a_b() {
    let (a, b) = (1.7, 1.9);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let (mut e2, mut e3) = (Vec::new(), Vec::new());
    for _ in 0..2000 {
        let x = rng.random::<f64>() * 0.45;
        // noise of 0.005 in eps_3D: with 2000 samples the fit error on
        // A, B is ~ 0.005 / sqrt(2000) times O(10) sensitivity < 0.01
        let noise = 0.005 * (rng.random::<f64>() - 0.5) * 12f64.sqrt();
        e2.push(x);
        e3.push(eps3d(x, a, b) + noise);
    }
    let (fa, fb, rms) = fit_ab(&e2, &e3).unwrap();
    assert!((fa - a).abs() < 0.02 && (fb - b).abs() < 0.02, "A {fa} B {fb}");
    assert!(rms < 0.01);
    // exact data: exact recovery
    let e3x: Vec<f64> = e2.iter().map(|x| eps3d(*x, a, b)).collect();
    let (fa, fb, _) = fit_ab(&e2, &e3x).unwrap();
    assert!((fa - a).abs() < 1e-6 && (fb - b).abs() < 1e-6, "A {fa} B {fb}");
}

#[test]
fn b_search_finds_the_bed_mass_minimum() {
    let a = 1.2;
    let e2: Vec<f64> = (0..500).map(|k| 0.4 * ((k * 37) % 500) as f64 / 500.0).collect();
    let (rho, vbed) = (2500.0, 1e-4);
    // the real mass corresponds to B = 1.35
    let mean = e2.iter().map(|x| eps3d(*x, a, 1.35)).sum::<f64>() / e2.len() as f64;
    let m_real = rho * vbed * mean;
    let b = search_b(&e2, a, rho, vbed, m_real, 0.41, 10.0);
    assert!((b - 1.35).abs() < 1e-6, "B {b}");
    assert!(bed_mass_error(&e2, a, b, rho, vbed, m_real) < 1e-9);
    // brute force: no B on a fine scan does better
    let best = (0..20000).map(|k| 0.41 + k as f64 * 0.0005).map(|bb| bed_mass_error(&e2, a, bb, rho, vbed, m_real)).fold(f64::INFINITY, f64::min);
    assert!(bed_mass_error(&e2, a, b, rho, vbed, m_real) <= best + 1e-12);
}

#[test]
fn too_few_samples_is_a_fit_error() {
    assert_eq!(fit_ab(&[0.1, 0.2], &[0.1, 0.2]), Err(FitError::TooFewSamples(2)));
    // samples at the cap do not count
    assert_eq!(fit_ab(&[0.1, 0.2, 0.9, 0.95], &[0.1, 0.2, 0.6, 0.6]).unwrap_err(), FitError::TooFewSamples(2));
}

#[test]
fn calibrate_fits_the_runs_and_records_their_cases_and_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (0.6, 0.9);
    let mut runs = Vec::new();
    for (k, seed) in [(0usize, 2u64), (1, 3)] {
        let run = dir.path().join(format!("run{k}"));
        std::fs::create_dir_all(run.join("piv")).unwrap();
        std::fs::write(run.join("report.json"), format!("{{\"case\": \"quickstart\", \"seed\": {seed}, \"threads\": 1}}")).unwrap();
        // the emulator's layout: the two columns among others, empty fields allowed
        let mut csv = String::from("pair,t_s,x_px,eps2d,eps3d_true,vis_dx_px\n");
        for i in 0..40 {
            let e2 = 0.01 + 0.0095 * (i + 40 * k) as f64 / 2.0;
            csv += &format!("0,0.300000,{i}.50,{e2:.6},{:.6},\n", eps3d(e2, a, b));
        }
        std::fs::write(run.join("piv").join("ia_truth.csv"), csv).unwrap();
        runs.push(run);
    }
    let (e2, _) = read_samples(&runs[0].join("piv").join("ia_truth.csv")).unwrap();
    assert_eq!(e2.len(), 40);
    let out = dir.path().join("cal.toml");
    let cmd = "spoutlab dia calibrate runs/qs2 runs/qs3 --out calibration/x.toml";
    let cal = calibrate(&runs, &out, cmd).unwrap();
    // 6-decimal samples of the exact curve: A, B to ~1e-4
    assert!((cal.a - a).abs() < 1e-3 && (cal.b - b).abs() < 1e-3, "A {} B {}", cal.a, cal.b);
    assert_eq!(cal.samples, 80);
    let back = Calibration::load(&out).unwrap();
    assert_eq!(back, cal);
    assert_eq!(back.runs, vec![RunSource { case: "quickstart".into(), seed: 2 }, RunSource { case: "quickstart".into(), seed: 3 }]);
    assert_eq!(back.command, cmd);
    // a run folder without its report is bad input naming the file
    std::fs::remove_file(runs[1].join("report.json")).unwrap();
    let e = calibrate(&runs, &out, cmd).unwrap_err();
    let ie = e.downcast_ref::<spoutlab::error::InputError>().expect("an input error");
    assert!(ie.file.ends_with("run1/report.json"), "{ie}");
}
