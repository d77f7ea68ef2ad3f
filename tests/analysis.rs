//! The on-line bed analysis against synthetic input with known answers:
//! a sine pressure gives its frequency and RMS, a solid-body rotation its
//! averaged field, a bed with a known surface its height; and a short
//! coupled run writes the analysis into truth.h5 and report.json.

use spoutlab::config::parse_case;
use spoutlab::sim::analysis::Analysis;
use spoutlab::sim::spectrum::{dominant_frequency, mean_rms, power_spectrum};
use std::f64::consts::PI;
use std::path::Path;

const BASE: &str = r#"
name = "analysis_test"
[domain]
shape = "box"
size_m = [0.1, 0.02, 0.3]
[[species]]
name = "glass"
diameter_m = 3.0e-3
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[contact.pw]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[[placement]]
species = "glass"
count = 10
[time]
dt_coll_s = 1.0e-5
end_s = 0.01
"#;

/// A pure-DEM analysis on 10 x 2 x 10 averaging cells of 1 x 1 x 3 cm.
fn analysis(extra: &str) -> Analysis {
    let text = format!("{BASE}\n[analysis]\nstart_s = 0.0\nevery_s = 0.004\ncells = [10, 2, 10]\n{extra}");
    let case = parse_case(Path::new("t.toml"), &text, &[]).unwrap();
    Analysis::build(Path::new("t.toml"), &case, case.analysis.as_ref().unwrap(), None, 1).unwrap()
}

#[test]
fn sine_signal_gives_its_frequency_rms_and_parseval() {
    // 5 s at 250 Hz of 1500 + 120 sin(2 pi 7.37 t + 0.4): bins 0.2 Hz apart.
    let (fs, f0, amp) = (250.0, 7.37, 120.0);
    let x: Vec<f64> = (0..1250).map(|n| 1500.0 + amp * (2.0 * PI * f0 * n as f64 / fs + 0.4).sin()).collect();
    let (m, rms) = mean_rms(&x);
    assert!((m - 1500.0).abs() < 0.01 * amp, "mean {m}");
    assert!((rms - amp / 2f64.sqrt()).abs() < 0.01 * amp / 2f64.sqrt(), "rms {rms}");
    let s = power_spectrum(&x, fs);
    let df = fs / x.len() as f64;
    assert!((dominant_frequency(&s) - f0).abs() <= 0.5 * df + 1e-12, "dominant {}", dominant_frequency(&s));
    let power: f64 = s.psd.iter().sum::<f64>() * df;
    assert!((power - rms * rms).abs() < 1e-9 * rms * rms, "Parseval: {power} vs {}", rms * rms);
}

#[test]
fn sine_series_through_the_analysis_report() {
    // The same known answer through Analysis::record and its report: one
    // particle whose height is 0.2 m + A sin(2 pi f t), 775 samples (odd
    // count) at the analysis' 250 Hz.
    let mut a = analysis("");
    assert!((a.rate_hz() - 250.0).abs() < 1e-9);
    let (f0, amp) = (11.3, 0.04);
    for n in 0..775 {
        let t = n as f64 / 250.0;
        a.record(t, &[[0.05, 0.01, 0.2 + amp * (2.0 * PI * f0 * t).sin()]], &[[0.0; 3]], &[1e-3], &[], &[]);
    }
    let st = a.report().bed_height_m;
    assert_eq!(st.samples, 775);
    assert!((st.mean - 0.2).abs() < 1e-3 * amp, "mean {}", st.mean);
    assert!((st.rms - amp / 2f64.sqrt()).abs() < 0.01 * amp / 2f64.sqrt(), "rms {}", st.rms);
    assert!((st.dominant_frequency_hz - f0).abs() <= 0.5 * 250.0 / 775.0 + 1e-12, "f {}", st.dominant_frequency_hz);
}

/// Four particles at (x_c +- a, y_c, z_c +- a) around each cell centre.
fn cross(grid_n: [usize; 3], h: [f64; 3], a: f64) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for k in 0..grid_n[2] {
        for j in 0..grid_n[1] {
            for i in 0..grid_n[0] {
                let c = [(i as f64 + 0.5) * h[0], (j as f64 + 0.5) * h[1], (k as f64 + 0.5) * h[2]];
                for (dx, dz) in [(a, a), (a, -a), (-a, a), (-a, -a)] {
                    out.push([c[0] + dx, c[1], c[2] + dz]);
                }
            }
        }
    }
    out
}

#[test]
fn solid_body_rotation_gives_its_averaged_field() {
    // v = w x (x - x0), w = (0, w, 0): v = (w (z - z0), 0, -w (x - x0)). With
    // four particles symmetric about every cell centre the cell average is
    // the field at the centre and the RMS of v_x (and v_z) is w a; the
    // solids fraction is 4 V_p / V_cell, the flux that times the mean.
    let (w, x0, z0, a, r) = (3.7, 0.043, 0.121, 2.0e-3, 1.1e-3);
    let mut an = analysis("");
    let pos = cross([10, 2, 10], [0.01, 0.01, 0.03], a);
    let vel: Vec<[f64; 3]> = pos.iter().map(|x| [w * (x[2] - z0), 0.0, -w * (x[0] - x0)]).collect();
    let rad = vec![r; pos.len()];
    for n in 0..7 {
        an.record(n as f64 * 0.004, &pos, &vel, &rad, &[], &[]);
    }
    let f = an.cell_fields().unwrap();
    let grid = &an.fields.as_ref().unwrap().grid;
    let eps = 4.0 * 4.0 / 3.0 * PI * r.powi(3) / grid.cell_volume();
    for c in 0..grid.ncell() {
        let x = grid.centre(c);
        let want = [w * (x[2] - z0), 0.0, -w * (x[0] - x0)];
        for d in 0..3 {
            assert!((f.mean_v[c][d] - want[d]).abs() < 1e-12, "cell {c} v[{d}] {} vs {}", f.mean_v[c][d], want[d]);
            assert!((f.solids_flux[c][d] - eps * want[d]).abs() < 1e-12);
        }
        assert!((f.rms_v[c][0] - w * a).abs() < 1e-9 && (f.rms_v[c][2] - w * a).abs() < 1e-9 && f.rms_v[c][1].abs() < 1e-12);
        assert!((f.solids_fraction[c] - eps).abs() < 1e-12 * eps);
        assert_eq!(f.count[c], 28);
    }
}

#[test]
fn rotating_ring_averages_to_the_rotation_field() {
    // A rigid ring of 720 particles turning about (x0, z0) at w: particles
    // move through the cells over 25 samples; every visited cell's mean
    // velocity is w x (mean visiting position - centre), exactly, and the
    // spatial average over a revolution is zero.
    let (w, x0, z0, rr) = (2.3, 0.05, 0.15, 0.037);
    let mut an = analysis("");
    let n = 720;
    let mut visits = vec![[0.0f64; 3]; 200];
    let mut cnt = vec![0u64; 200];
    for s in 0..25 {
        let t = s as f64 * 0.004;
        let pos: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let th = 2.0 * PI * (i as f64 + 0.3) / n as f64 + w * t;
                [x0 + rr * th.cos(), 0.005, z0 + rr * th.sin()]
            })
            .collect();
        let vel: Vec<[f64; 3]> = pos.iter().map(|x| [w * (x[2] - z0), 0.0, -w * (x[0] - x0)]).collect();
        let grid = an.fields.as_ref().unwrap().grid.clone();
        for x in &pos {
            let c = grid.locate(*x);
            cnt[c] += 1;
            for d in 0..3 {
                visits[c][d] += x[d];
            }
        }
        an.record(t, &pos, &vel, &vec![1e-3; n], &[], &[]);
    }
    let f = an.cell_fields().unwrap();
    let mut visited = 0;
    for c in 0..200 {
        if cnt[c] == 0 {
            assert!(f.mean_v[c][0].is_nan());
            continue;
        }
        visited += 1;
        let xm = visits[c].map(|s| s / cnt[c] as f64);
        let want = [w * (xm[2] - z0), 0.0, -w * (xm[0] - x0)];
        for d in 0..3 {
            assert!((f.mean_v[c][d] - want[d]).abs() < 1e-9, "cell {c}: {:?} vs {want:?}", f.mean_v[c]);
        }
        assert_eq!(f.count[c], cnt[c]);
    }
    assert!(visited >= 12, "ring crossed only {visited} cells");
}

#[test]
fn bed_with_a_known_surface_gives_its_height() {
    // Particles evenly filling 0 < z < H (midpoints of 400 layers): the mean
    // particle height [4.19] is H/2; the surface oscillating as
    // H + B sin(2 pi f t) (the whole bed stretched) gives mean H/2 and RMS
    // of B/2 / sqrt(2).
    let (hh, b, f0) = (0.137, 0.011, 3.1);
    let mut an = analysis("");
    for s in 0..1000 {
        let t = s as f64 * 0.004;
        let surf = hh + b * (2.0 * PI * f0 * t).sin();
        let pos: Vec<[f64; 3]> = (0..400).map(|k| [0.031, 0.007, surf * (k as f64 + 0.5) / 400.0]).collect();
        an.record(t, &pos, &vec![[0.0; 3]; 400], &vec![1e-3; 400], &[], &[]);
    }
    let st = an.report().bed_height_m;
    assert!((st.mean - hh / 2.0).abs() < 1e-3 * hh, "mean {}", st.mean);
    assert!((st.rms - 0.5 * b / 2f64.sqrt()).abs() < 0.01 * 0.5 * b / 2f64.sqrt(), "rms {}", st.rms);
    assert!((st.dominant_frequency_hz - f0).abs() <= 0.5 * 250.0 / 1000.0 + 1e-12);
}

#[test]
fn bad_analysis_settings_are_input_errors() {
    let bad = |extra: &str, field: &str| {
        let text = format!("{BASE}\n[analysis]\n{extra}");
        let case = parse_case(Path::new("t.toml"), &text, &[]).unwrap();
        let e = Analysis::build(Path::new("t.toml"), &case, case.analysis.as_ref().unwrap(), None, 1).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    };
    bad("every_s = 0.0\ncells = [2, 2, 2]", "analysis.every_s");
    bad("fields = true", "analysis.cells");
    bad("cells = [2, 2, 2]\n[[analysis.probe]]\nname = \"p\"\nposition_m = [0.01, 0.01, 0.01]", "analysis.probe");
    bad("cells = [2, 2, 2]\n[[analysis.profile]]\nname = \"l\"\nfrom_m = [0.0, 0.0, 0.0]\nto_m = [0.2, 0.0, 0.0]\npoints = 3", "analysis.profile[0].to_m");
    bad("cells = [2, 2, 2]\n[[analysis.profile]]\nname = \"l\"\nfrom_m = [0.0, 0.0, 0.0]\nto_m = [0.1, 0.0, 0.0]\npoints = 1", "analysis.profile[0].points");
}

const GAS_CASE: &str = r#"
name = "analysis_run"
[domain]
shape = "box"
size_m = [0.04, 0.01, 0.12]
[[species]]
name = "glass"
diameter_m = 3.0e-3
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.97
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[contact.pw]
e_n = 0.97
e_t = 0.33
mu = 0.3
k_n = 1.0e4
[[placement]]
species = "glass"
count = 300
region_max_m = [0.04, 0.01, 0.05]
[time]
dt_coll_s = 1.0e-5
end_s = 0.0123
snapshot_every_s = 0.005
[gas]
cells = [8, 1, 24]
dt_flow_s = 1.0e-4
background_velocity_m_s = 1.5
[[gas.inlet]]
name = "spout"
min_m = [0.015, 0.0]
max_m = [0.025, 0.01]
velocity_m_s = 20.0
[analysis]
start_s = 0.002
every_s = 0.001
[[analysis.probe]]
name = "low"
position_m = [0.02, 0.005, 0.0025]
[[analysis.pressure_drop]]
name = "all"
heights_m = [0.0, 0.12]
[[analysis.profile]]
name = "mid"
from_m = [0.0025, 0.005, 0.02]
to_m = [0.0375, 0.005, 0.02]
points = 8
"#;

fn run_gas(threads: usize) -> (spoutlab::report::Report, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("spoutlab-analysis-{}-{threads}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("case.toml");
    std::fs::write(&case, GAS_CASE).unwrap();
    let opts = spoutlab::run::RunOptions { case_path: case, out: Some(dir.join("out")), threads: Some(threads), quiet: true, ..Default::default() };
    let r = spoutlab::run::run(&opts).unwrap();
    (r.report, r.out_dir)
}

#[test]
fn a_run_writes_the_analysis_the_same_for_any_thread_count() {
    let (r1, out) = run_gas(1);
    let (r2, _) = run_gas(2);
    let a = r1.analysis.as_ref().expect("report.json has analysis");
    // Samples at 2, 3, ..., 12 ms: 11, at 1 kHz.
    assert_eq!(a.samples, 11);
    assert!((a.sample_rate_hz - 1000.0).abs() < 1e-9);
    assert!(a.pressure_drops_pa["all"].mean > 0.0);
    assert!(a.probes_pa["low"].mean > 0.0);
    assert_eq!(serde_json::to_string(&r1.analysis).unwrap(), serde_json::to_string(&r2.analysis).unwrap());
    let f = hdf5::File::open(out.join("truth.h5")).unwrap();
    let mv = f.dataset("analysis/fields/mean_velocity").unwrap();
    assert_eq!(mv.shape(), vec![24, 1, 8, 3]);
    let count: Vec<f64> = f.dataset("analysis/fields/count").unwrap().read_raw().unwrap();
    assert_eq!(count.iter().sum::<f64>(), 300.0 * 11.0, "every particle in one cell per sample");
    let eps: Vec<f64> = f.dataset("analysis/fields/solids_fraction").unwrap().read_raw().unwrap();
    let vol: f64 = eps.iter().sum::<f64>() * (0.005 * 0.01 * 0.005);
    let want = 300.0 * PI / 6.0 * 27e-9;
    assert!((vol - want).abs() < 1e-9 * want, "solids volume {vol} vs {want}");
    assert_eq!(f.dataset("analysis/profiles/mid/solids_fraction").unwrap().shape(), vec![8]);
    assert_eq!(f.dataset("analysis/series/drop_all").unwrap().shape(), vec![11]);
    assert!(f.dataset("analysis/spectra/probe_low/psd").is_ok());
    // The plate-to-outlet drop is sampled at the flow step of its time: at
    // the times the gas stage's own pressure-drop series (every 4 ms, same
    // heights) was taken, the two agree.
    let read = |n: &str| -> Vec<f64> { f.dataset(n).unwrap().read_raw().unwrap() };
    let (ta, pa, tg, pg) = (read("analysis/series/time_s"), read("analysis/series/drop_all"), read("series/pressure_time_s"), read("series/pressure_drop_pa"));
    let mut common = 0;
    for (t, p) in tg.iter().zip(&pg) {
        if let Some(k) = ta.iter().position(|x| (x - t).abs() < 1e-9) {
            assert!((pa[k] - p).abs() <= 1e-9 * p.abs(), "t = {t}: {} vs {p}", pa[k]);
            common += 1;
        }
    }
    assert_eq!(common, 3, "4, 8 and 12 ms");
    for png in ["bed_vz", "analysis_pressure", "analysis_spectrum", "avg_solids_fraction", "avg_velocity_z", "avg_velocity_vectors", "profile_mid"] {
        assert!(out.join("plots").join(format!("{png}.png")).is_file(), "plots/{png}.png");
    }
    // one v_z figure per truth snapshot, on one colour scale
    let snaps = spoutlab::io::truth::read_snapshots(&out.join("truth.h5")).unwrap().len();
    assert_eq!(snaps, 4, "0, 5 and 10 ms and the end");
    let mut frames: Vec<String> = std::fs::read_dir(out.join("plots/bed_vz")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    frames.sort();
    assert_eq!(frames, (0..snaps).map(|k| format!("bed_vz_{k:04}.png")).collect::<Vec<_>>());
}
