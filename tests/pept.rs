//! PEPT instrument tests (docs/pept.md, Validation): analytic location
//! error of a static tracer, robustness to random coincidences with the
//! automatic f_opt, 6-point regression velocity on a circle, occupancy
//! [6.7], flagging of random-only samples, malformed LoR files, smoothing
//! spline, emulator fractions, the run instrument and the CLI chain.

use spoutlab::instruments::pept::birmingham::{locate_all, prepare, Fopt, LocateOpts, Location};
use spoutlab::instruments::pept::camera::{load_camera, Camera};
use spoutlab::instruments::pept::emulate::{activity_for_rate, emulate, EmuParams};
use spoutlab::instruments::pept::lor::Lor;
use spoutlab::instruments::pept::maps::{occupancy, Grid, Plane};
use spoutlab::instruments::pept::post::{build_track, TrackOpts};
use spoutlab::instruments::pept::score::{score_locations, score_velocities};
use spoutlab::instruments::pept::spline;
use spoutlab::instruments::pept::track::AnalyticPath;
use std::process::Command;

fn camera() -> Camera {
    let def = load_camera("pept_forte", None, "camera").expect("built-in camera");
    Camera::centred(def, [0.0; 3])
}

/// Ideal emulator settings: no positron range, no acollinearity, no corruption.
fn ideal(seed: u64, activity: f64) -> EmuParams {
    EmuParams { activity_mbq: activity, positron_range_rms_mm: 0.0, acollinearity_fwhm_deg: 0.0, seed, ..Default::default() }
}

fn lors_of(path: &AnalyticPath, duration: f64, p: &EmuParams, cam: &Camera) -> Vec<Lor> {
    emulate(&path.sample(duration, 1e-4), cam, p).lors
}

/// Expected covariance of the untrimmed least-squares location of a point
/// source at the centre from N lines, derived a priori:
/// x_hat - x0 = A^-1 sum_i P_i delta_i with A = sum_i P_i and delta_i the
/// line's offset in the mid plane y = 0, which is (e1 + e2)/2 in (x, z) for
/// the two hits' blur e1, e2 ~ N(0, sigma^2) per face axis, so
/// C_delta = sigma^2 / 2 diag(1, 0, 1). For N lines with isotropic emission
/// accepted by both heads, Cov = E[P]^-1 E[P C P] E[P]^-1 / N, the
/// expectations taken over directions with the solid-angle weight
/// dOmega = Y / r^3 dA of the head-1 hit (quadrature on a 1 mm grid; the
/// centred source sees the mirror point on head 2, so every such line is
/// accepted).
fn analytic_cov(cam: &Camera, n: usize) -> [[f64; 3]; 3] {
    let sigma = cam.sigma_m();
    let c = [0.5 * sigma * sigma, 0.0, 0.5 * sigma * sigma];
    let y = -cam.y1;
    let (mut ep, mut epcp, mut wsum) = ([[0.0f64; 3]; 3], [[0.0f64; 3]; 3], 0.0);
    let h = 1e-3;
    let nx = ((cam.x_range[1] - cam.x_range[0]) / h).round() as usize;
    let nz = ((cam.z_range[1] - cam.z_range[0]) / h).round() as usize;
    for i in 0..nx {
        for k in 0..nz {
            let x = cam.x_range[0] + (i as f64 + 0.5) * h;
            let z = cam.z_range[0] + (k as f64 + 0.5) * h;
            let r = (x * x + y * y + z * z).sqrt();
            let w = y / (r * r * r);
            let u = [x / r, -y / r, z / r];
            let mut p = [[0.0; 3]; 3];
            for a in 0..3 {
                for b in 0..3 {
                    p[a][b] = if a == b { 1.0 } else { 0.0 } - u[a] * u[b];
                }
            }
            for a in 0..3 {
                for b in 0..3 {
                    ep[a][b] += w * p[a][b];
                    let mut s = 0.0;
                    for m in 0..3 {
                        s += p[a][m] * c[m] * p[m][b];
                    }
                    epcp[a][b] += w * s;
                }
            }
            wsum += w;
        }
    }
    for a in 0..3 {
        for b in 0..3 {
            ep[a][b] /= wsum;
            epcp[a][b] /= wsum;
        }
    }
    let m = nalgebra::Matrix3::from_fn(|a, b| ep[a][b]);
    let inv = m.try_inverse().expect("E[P] invertible");
    let k = nalgebra::Matrix3::from_fn(|a, b| epcp[a][b]);
    let cov = inv * k * inv / n as f64;
    [[cov[(0, 0)], cov[(0, 1)], cov[(0, 2)]], [cov[(1, 0)], cov[(1, 1)], cov[(1, 2)]], [cov[(2, 0)], cov[(2, 1)], cov[(2, 2)]]]
}

#[test]
fn static_tracer_rms_matches_analytic_expectation() {
    let cam = camera();
    let n = 200;
    // 1,000 samples: the RMS of each axis is then known to 1/sqrt(2 x 1000) = 2.2 %,
    // well inside the 10 % bound; the finite-N corrections (E[A^-1]
    // vs E[A]^-1, blur of the directions) are O(1/N) = 0.5 %.
    let act = activity_for_rate(&cam, [0.0; 3], 20_000.0);
    let lors = lors_of(&AnalyticPath::Static { at: [0.0; 3] }, 10.2, &ideal(11, act), &cam);
    let lines = prepare(&lors);
    let res = locate_all(&lines, &LocateOpts { sample: n, overlap: 0, fopt: Fopt::Fixed(1.0), max_error: None });
    assert!(res.locations.len() >= 1000, "{} locations", res.locations.len());
    let cov = analytic_cov(&cam, n);
    let mut s2 = [0.0; 3];
    let mut mean = [0.0; 3];
    for l in &res.locations {
        for a in 0..3 {
            s2[a] += l.pos[a] * l.pos[a];
            mean[a] += l.pos[a];
        }
    }
    let m = res.locations.len() as f64;
    let rms: Vec<f64> = s2.iter().map(|s| (s / m).sqrt()).collect();
    let expect: Vec<f64> = (0..3).map(|a| cov[a][a].sqrt()).collect();
    let rms3 = (rms.iter().map(|r| r * r).sum::<f64>()).sqrt();
    let exp3 = (expect.iter().map(|r| r * r).sum::<f64>()).sqrt();
    println!(
        "RMS x/y/z {:?} mm, expected {:?} mm; 3D {:.4} vs {:.4} mm",
        rms.iter().map(|r| r * 1e3).collect::<Vec<_>>(),
        expect.iter().map(|r| r * 1e3).collect::<Vec<_>>(),
        rms3 * 1e3,
        exp3 * 1e3
    );
    for a in 0..3 {
        assert!((rms[a] / expect[a] - 1.0).abs() < 0.10, "axis {a}: RMS {} vs expected {}", rms[a], expect[a]);
        // bias below 0.05 mm (the standard error of the mean is RMS/sqrt(1000) < 0.02 mm)
        assert!((mean[a] / m).abs() < 0.05e-3, "axis {a}: bias {} m", mean[a] / m);
    }
    assert!((rms3 / exp3 - 1.0).abs() < 0.10);
    // the error estimate is calibrated: its mean within 20 % of the 3D RMS
    let est = res.locations.iter().map(|l| l.error).sum::<f64>() / m;
    assert!((est / rms3 - 1.0).abs() < 0.2, "error estimate {est} vs RMS {rms3}");
}

fn static_rms(rf: f64, fopt: Fopt, seed: u64) -> (f64, f64) {
    let cam = camera();
    let act = activity_for_rate(&cam, [0.01, 0.02, 0.03], 20_000.0);
    let mut p = ideal(seed, act);
    p.random_fraction = rf;
    let path = AnalyticPath::Static { at: [0.01, 0.02, 0.03] };
    let lors = lors_of(&path, 3.05, &p, &cam);
    let res = locate_all(&prepare(&lors), &LocateOpts { sample: 200, overlap: 0, fopt, max_error: None });
    let sc = score_locations(&res.locations, &path.sample(3.1, 1e-3), false);
    (sc.rms_3d_mm, res.fopt)
}

#[test]
fn random_coincidences_at_auto_fopt_stay_within_1_5x_of_clean() {
    // 300 locations each: RMS known to ~4 %; the bound is 1.5x.
    let (clean, f0) = static_rms(0.0, Fopt::Auto, 21);
    let (dirty, f20) = static_rms(0.2, Fopt::Auto, 22);
    println!("auto f_opt: clean {clean:.3} mm (f {f0:.3}), 20 % randoms {dirty:.3} mm (f {f20:.3})");
    assert!(dirty < 1.5 * clean, "{dirty} vs {clean}");
    // the estimated good fraction sees the randoms: f_opt near 0.95 x 0.8 - 2 sqrt(200 x 0.8 x 0.2) / 200 = 0.70
    assert!((f20 - 0.70).abs() < 0.05, "auto f_opt {f20}");
    assert!(f0 > 0.9, "auto f_opt {f0}");
}

#[test]
fn regression_velocity_on_a_circle_matches_true_speed() {
    // R = 50 mm at 1 rev/s (314 mm/s); 200-line samples at 20 000 LoRs/s last
    // 10 ms, so omega tau = 0.063 and the 6-point chord bias is
    // 0.84 (omega tau)^2 = 0.3 %; noise adds < 0.1 % to the mean speed and the
    // mean over ~300 windows has ~0.5 % scatter: 2 % is a safe bound.
    let cam = camera();
    let path = AnalyticPath::Circle { centre: [0.0; 3], radius: 0.05, freq: 1.0 };
    let act = activity_for_rate(&cam, [0.05, 0.0, 0.0], 20_000.0);
    let lors = lors_of(&path, 2.0, &ideal(31, act), &cam);
    let res = locate_all(&prepare(&lors), &LocateOpts { sample: 200, overlap: 0, fopt: Fopt::Auto, max_error: None });
    let tr = build_track(&res.locations, &TrackOpts { spline: false, ..Default::default() });
    assert!(tr.velocities.len() > 150);
    let truth = path.sample(2.0, 1e-3);
    let vs = score_velocities(&tr.velocities, &truth);
    let speed = 2.0 * std::f64::consts::PI * 0.05;
    let mean: f64 = tr.velocities.iter().map(|v| (v.vel[0].powi(2) + v.vel[1].powi(2) + v.vel[2].powi(2)).sqrt()).sum::<f64>() / tr.velocities.len() as f64;
    println!("mean speed {:.2} mm/s vs {:.2}; velocity RMS 3D {:.1} mm/s", mean * 1e3, speed * 1e3, vs.rms_3d_mm_s);
    assert!((mean / speed - 1.0).abs() < 0.02, "mean speed {mean} vs {speed}");
    // with the spline the track is smoother and the speed still right
    let tr2 = build_track(&res.locations, &TrackOpts::default());
    let vs2 = score_velocities(&tr2.velocities, &truth);
    assert!(vs2.rms_3d_mm_s < vs.rms_3d_mm_s, "spline {} vs raw {}", vs2.rms_3d_mm_s, vs.rms_3d_mm_s);
    assert!(vs2.mean_speed_rel_error.abs() < 0.02);
}

fn loc(t: f64, p: [f64; 3]) -> Location {
    Location { t, pos: p, error: 1e-4, n_used: 100, t_first: t - 1e-3, t_last: t + 1e-3, valid: true }
}

#[test]
fn occupancy_uniform_is_one_and_single_cell_is_n_cell() {
    let grid = Grid { plane: Plane::Xz, lo: [0.0, 0.0], cell: [0.01, 0.01], n: [4, 5] };
    let dt = 0.002;
    let mut locs = Vec::new();
    let mut t = 0.0;
    for j in 0..5 {
        for i in 0..4 {
            for _ in 0..7 {
                let c = grid.centre(i, j);
                locs.push(loc(t, [c[0], 0.0, c[1]]));
                t += dt;
            }
        }
    }
    let opts = TrackOpts { spline: false, gap_factor: 1e9, ..Default::default() };
    let tr = build_track(&locs, &opts);
    let occ = occupancy(&grid, &tr.points);
    for (k, o) in occ.iter().enumerate() {
        assert!((o - 1.0).abs() < 1e-9, "cell {k}: {o}");
    }
    let one: Vec<Location> = (0..50).map(|k| loc(k as f64 * dt, [0.025, 0.0, 0.035])).collect();
    let occ = occupancy(&grid, &build_track(&one, &opts).points);
    let k = grid.index([0.025, 0.0, 0.035]).unwrap();
    for (c, o) in occ.iter().enumerate() {
        let want = if c == k { 20.0 } else { 0.0 };
        assert!((o - want).abs() < 1e-9, "cell {c}: {o}");
    }
}

#[test]
fn random_only_sample_is_flagged() {
    let cam = camera();
    let act = activity_for_rate(&cam, [0.0; 3], 20_000.0);
    let path = AnalyticPath::Static { at: [0.0; 3] };
    let mut lors = lors_of(&path, 1.0, &ideal(41, act), &cam);
    let n_good = (lors.len() / 200) * 200;
    lors.truncate(n_good);
    let mut p = ideal(42, act);
    p.random_fraction = 1.0;
    let randoms = lors_of(&path, 0.05, &p, &cam);
    let t_end = lors.last().unwrap().t;
    lors.extend(randoms.iter().take(200).map(|l| Lor { t: l.t + t_end + 1e-3, ..*l }));
    let res = locate_all(&prepare(&lors), &LocateOpts::default());
    let last = res.locations.last().unwrap();
    let mut errs: Vec<f64> = res.locations[..res.locations.len() - 1].iter().map(|l| l.error).collect();
    errs.sort_by(|a, b| a.total_cmp(b));
    let med = errs[errs.len() / 2];
    println!("random-only sample: error {:.2} mm, valid {}; median good error {:.3} mm", last.error * 1e3, last.valid, med * 1e3);
    assert!(!last.valid, "random-only sample not rejected");
    assert!(last.error > 5.0 * med);
    assert!(res.locations[..res.locations.len() - 1].iter().all(|l| l.valid));
}

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("spoutlab_pept_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn malformed_lor_files_exit_2_with_line_number() {
    let good = "t,x1,y1,z1,x2,y2,z2\n0.1,1,-300,2,3,300,4\n0.2,1,-300,2,3,300,4\n";
    let cases = [
        ("short.csv", format!("{good}0.3,1,-300,2,3,300\n"), "line 4"),
        ("text.csv", format!("{good}0.3,1,-300,abc,3,300,4\n"), "line 4, column 4"),
        ("nan.csv", format!("{good}0.3,NaN,-300,2,3,300,4\n"), "line 4, column 2"),
        ("ws.csv", "0.1 1 -300 2 3 300 4\n0.2 1 -300 2 3 300\n".to_string(), "line 2"),
    ];
    for (name, text, want) in cases {
        let p = write(name, &text);
        let out = p.with_extension("out.csv");
        let o = Command::new(env!("CARGO_BIN_EXE_spoutlab")).args(["pept", "locate"]).arg(&p).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(want), "{name}: stderr `{err}` lacks `{want}`");
        assert_eq!(err.trim().lines().count(), 1, "{name}: one line on stderr");
        assert!(!out.exists(), "{name}: output written");
    }
}

#[test]
fn locate_cli_writes_interface_header_and_is_thread_independent() {
    let cam = camera();
    let act = activity_for_rate(&cam, [0.0; 3], 20_000.0);
    let lors = lors_of(&AnalyticPath::Circle { centre: [0.0; 3], radius: 0.05, freq: 1.0 }, 0.3, &ideal(51, act), &cam);
    let dir = std::env::temp_dir().join(format!("spoutlab_pept_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let lp = dir.join("lors.csv");
    spoutlab::instruments::pept::lor::write_lors(&lp, &lors).unwrap();
    let mut outs = Vec::new();
    for t in ["1", "2"] {
        let out = dir.join(format!("loc{t}.csv"));
        let o = Command::new(env!("CARGO_BIN_EXE_spoutlab"))
            .args(["pept", "locate"])
            .arg(&lp)
            .arg("--out")
            .arg(&out)
            .args(["--sample", "100", "--fopt", "auto", "--threads", t])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        outs.push(std::fs::read_to_string(&out).unwrap());
    }
    assert!(outs[0].starts_with("t_ms,x_mm,y_mm,z_mm,error_mm"));
    assert_eq!(outs[0], outs[1], "results depend on the thread count");
}

#[test]
fn smoothing_spline_is_exact_on_lines_and_reduces_noise() {
    // a straight line has zero curvature: the spline reproduces it for any S
    let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.01 + 0.001 * (k % 3) as f64).collect();
    let y: Vec<f64> = t.iter().map(|t| 2.0 - 3.0 * t).collect();
    let sp = spline::smooth(&t, &y, &vec![0.1; t.len()], t.len() as f64);
    for (a, b) in sp.g.iter().zip(&y) {
        assert!((a - b).abs() < 1e-9);
    }
    // noisy sine sampled finely: the smoothed curve is closer to the truth
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
    let nd = Normal::new(0.0, 0.05).unwrap();
    let t: Vec<f64> = (0..400).map(|k| k as f64 * 0.005).collect();
    let truth: Vec<f64> = t.iter().map(|t| (2.0 * t).sin()).collect();
    let y: Vec<f64> = truth.iter().map(|v| v + nd.sample(&mut rng)).collect();
    let sig = spline::noise_sigma(&y);
    // the third-difference noise estimate is unbiased for white noise: 0.05 within 15 %
    assert!((sig / 0.05 - 1.0).abs() < 0.15, "sigma {sig}");
    let sp = spline::smooth(&t, &y, &vec![sig; t.len()], t.len() as f64);
    let rms = |a: &[f64]| (a.iter().zip(&truth).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
    assert!(rms(&sp.g) < 0.4 * rms(&y), "smoothed {} raw {}", rms(&sp.g), rms(&y));
    // its derivative is far better than finite differences of the raw data
    // (noise 0.05 sqrt(2) / 0.005 = 14 per step): at least 20x smaller RMS error
    let dtrue = |t: f64| 2.0 * (2.0 * t).cos();
    let inner: Vec<usize> = (20..380).collect();
    let e_sp = (inner.iter().map(|&k| (sp.deriv(t[k]) - dtrue(t[k])).powi(2)).sum::<f64>() / inner.len() as f64).sqrt();
    let e_fd = (inner.iter().map(|&k| ((y[k + 1] - y[k]) / (t[k + 1] - t[k]) - dtrue(t[k] + 0.0025)).powi(2)).sum::<f64>() / inner.len() as f64).sqrt();
    println!("derivative RMS error: spline {e_sp:.3}, finite differences {e_fd:.3}");
    assert!(e_sp < e_fd / 20.0, "spline derivative error {e_sp} vs finite differences {e_fd}");
}

#[test]
fn corrupted_fractions_and_geometry_follow_the_settings() {
    // 10 % randoms and 10 % scatter of ~60 000 lines: binomial sd 0.12 %, bound 0.6 %.
    use spoutlab::instruments::pept::emulate::LorKind;
    let cam = camera();
    let x = [0.0, 0.0, 0.0];
    let act = activity_for_rate(&cam, x, 20_000.0);
    let mut p = ideal(61, act);
    p.random_fraction = 0.1;
    p.scatter_fraction = 0.1;
    let em = emulate(&AnalyticPath::Static { at: x }.sample(3.0, 1e-3), &cam, &p);
    let n = em.lors.len() as f64;
    // recorded rate matches the activity set for 20 000 lines/s within 2 %
    assert!((n / 3.0 / 20_000.0 - 1.0).abs() < 0.02, "rate {}", n / 3.0);
    let frac = |k: LorKind| em.kind.iter().filter(|x| **x == k).count() as f64 / n;
    assert!((frac(LorKind::Random) - 0.1).abs() < 0.006);
    assert!((frac(LorKind::Scattered) - 0.1).abs() < 0.006);
    // every line joins the two heads; true lines pass within a few blur widths of the
    // tracer (sigma_t = 1.5 mm), scattered ones mostly further out
    let lines = prepare(&em.lors);
    let mut dt = Vec::new();
    let mut ds = Vec::new();
    for ((l, raw), k) in lines.iter().zip(&em.lors).zip(&em.kind) {
        assert!((raw.p1[1] - cam.y1).abs() < 1e-12 && (raw.p2[1] - cam.y2).abs() < 1e-12);
        let d = l.dist2(&x).sqrt();
        match k {
            LorKind::True => dt.push(d),
            LorKind::Scattered => ds.push(d),
            _ => {}
        }
    }
    dt.sort_by(|a, b| a.total_cmp(b));
    ds.sort_by(|a, b| a.total_cmp(b));
    // the mid-plane offset is Rayleigh with median 1.177 sigma_t = 1.77 mm; the
    // perpendicular distance is that offset shortened by the line's obliquity
    // (a factor between cos(theta) and 1, theta <= 45 deg for these heads)
    let med_t = dt[dt.len() / 2];
    assert!(med_t < 1.77e-3 * 1.03 && med_t > 1.77e-3 * 0.8, "true-line median distance {med_t}");
    assert!(ds[ds.len() / 2] > 5.0 * med_t);
}

#[test]
fn run_with_pept_instrument_writes_lors_locations_maps_and_metrics() {
    let dir = std::env::temp_dir().join(format!("spoutlab_pept_run_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("tiny.toml");
    std::fs::write(
        &case,
        r#"
name = "pept_tiny"
seed = 2
[domain]
shape = "cylinder"
diameter_m = 0.06
height_m = 0.15
[[species]]
name = "glass"
diameter_m = 4.0e-3
density_kg_m3 = 2500.0
[contact.pp]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[contact.pw]
e_n = 0.9
e_t = 0.33
mu = 0.2
k_n = 1.0e4
[[placement]]
species = "glass"
count = 150
velocity_m_s = [0.0, 0.0, 0.8]
[time]
dt_coll_s = 2.0e-5
end_s = 0.1
[instruments.pept]
tracers = 4
activity_mbq = 5.0
sample_size = 100
random_fraction = 0.05
"#,
    )
    .unwrap();
    let out = dir.join("run");
    let opts = spoutlab::run::RunOptions { case_path: case.clone(), out: Some(out.clone()), threads: Some(2), quiet: true, ..Default::default() };
    let res = spoutlab::run::run(&opts).expect("run");
    let metrics = &res.report.instruments["pept"].metrics;
    let m = |k: &str| metrics[k].as_f64().unwrap_or_else(|| panic!("metric {k} missing: {metrics:?}"));
    for f in ["lors.csv", "locations.csv", "truth_trajectory.csv", "velocities.csv", "map_xz.csv", "map_rz.csv", "meta.json"] {
        assert!(out.join("pept").join(f).is_file(), "{f} missing");
    }
    assert!(out.join("plots/pept_map_rz_vz.png").is_file());
    assert!(m("lors") > 1000.0 && m("locations") > 10.0, "{metrics:?}");
    // 5 mm FWHM heads, 100-line samples: locations are good to about a millimetre
    assert!(m("location_rms_3d_mm") < 2.0, "{metrics:?}");
    assert_eq!(m("segments"), 4.0);
    let meta = std::fs::read_to_string(out.join("pept/meta.json")).unwrap();
    assert!(meta.contains("\"chained\": true"));
    // a typo in the table is bad input
    let bad = std::fs::read_to_string(&case).unwrap().replace("tracers = 4", "tracerz = 4");
    std::fs::write(dir.join("bad.toml"), bad).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_spoutlab")).arg("check").arg(dir.join("bad.toml")).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("instruments.pept"));
    let o = Command::new(env!("CARGO_BIN_EXE_spoutlab")).arg("run").arg(dir.join("bad.toml")).arg("--out").arg(dir.join("bad_run")).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("instruments.pept"));
}

#[test]
#[allow(clippy::needless_range_loop)]
fn readings_around_field_of_view_exits_are_removed() {
    // 100 locations every 5 ms, the tracer out of view for 200 ms, 100 more:
    // the gap (40 median steps) is an exit/return; 2 readings are dropped on
    // each side and no track segment or regression window spans it.
    let mut locs: Vec<Location> = (0..100).map(|k| loc(k as f64 * 0.005, [0.001 * k as f64, 0.0, 0.0])).collect();
    locs.extend((0..100).map(|k| loc(0.7 + k as f64 * 0.005, [0.0, 0.0, 0.001 * k as f64])));
    let tr = build_track(&locs, &TrackOpts { spline: false, ..Default::default() });
    assert_eq!(tr.exits, 1);
    assert_eq!(tr.removed_fov, 4);
    assert_eq!(tr.points.len(), 196);
    // kept: up to t = 0.485 s and from 0.710 s (0.490, 0.495, 0.700, 0.705 dropped)
    assert!(tr.points.iter().all(|p| !(p.t > 0.486 && p.t < 0.709)));
    assert!(tr.velocities.iter().all(|v| v.t < 0.5 || v.t > 0.7));
    // straight segments at 0.2 m/s: the regression is exact
    for v in &tr.velocities {
        let want = if v.t < 0.5 { [0.2, 0.0, 0.0] } else { [0.0, 0.0, 0.2] };
        for a in 0..3 {
            assert!((v.vel[a] - want[a]).abs() < 1e-9);
        }
    }
}

#[test]
fn cli_synth_locate_score_track_sweep_chain() {
    let dir = std::env::temp_dir().join(format!("spoutlab_pept_chain_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bin = env!("CARGO_BIN_EXE_spoutlab");
    let run = |args: &[&str]| {
        let o = Command::new(bin).args(args).current_dir(&dir).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    run(&["pept", "synth", "--path", "helix", "--duration-s", "0.5", "--rate", "20000", "--random-fraction", "0.1", "--out", "h", "--time-unit", "s"]);
    let head = std::fs::read_to_string(dir.join("h_lors.csv")).unwrap();
    assert!(head.starts_with("t_s,x1_mm,y1_mm,z1_mm,x2_mm,y2_mm,z2_mm"));
    let out = run(&["pept", "locate", "h_lors.csv", "--out", "h_loc.csv", "--fopt", "auto", "--truth", "h_truth.csv"]);
    assert!(out.contains("3-D RMS"));
    run(&["pept", "score", "h_loc.csv", "--truth", "h_truth.csv", "--json", "score.json"]);
    let sc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("score.json")).unwrap()).unwrap();
    // helix R 50 mm at 1 rev/s with 10 % randoms, 200-line samples: sub-millimetre
    assert!(sc["rms_3d_mm"].as_f64().unwrap() < 1.0, "{sc}");
    run(&["pept", "track", "h_loc.csv", "--out", "trk", "--truth", "h_truth.csv"]);
    for f in ["track.csv", "velocities.csv", "map_xz.csv", "map_rz.csv", "map_rz_vz.png", "map_xz_occupancy.png", "positions_z.png", "velocity_score.json"] {
        assert!(dir.join("trk").join(f).is_file(), "{f}");
    }
    run(&["pept", "sweep", "h_lors.csv", "--truth", "h_truth.csv", "--out", "sw", "--samples", "100,200", "--fopts", "0.5,auto", "--repeat", "1"]);
    let table = std::fs::read_to_string(dir.join("sw/pept_sweep.csv")).unwrap();
    assert_eq!(table.lines().count(), 5);
    assert!(dir.join("sw/pept_sweep_error_vs_cpu.png").is_file());
}
