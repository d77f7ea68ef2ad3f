//! A run's PIV exchange files (`docs/interface.md`, VECTORS.csv and its
//! exchange files): beside each pair's px table, the same vectors in m and
//! m/s, in OpenPIV's text layout and a JSON sidecar whose scale and frame
//! interval are the camera's (instruments/camera_608x1280.toml: 6988.5 px/m,
//! 625 Hz).

use spoutlab::run::{run, RunOptions};
use std::path::PathBuf;

fn rows(text: &str, sep: char) -> Vec<Vec<f64>> {
    text.lines().filter(|l| !l.starts_with('#') && !l.starts_with('x')).map(|l| l.split(sep).map(|v| v.trim().parse().unwrap()).collect()).collect()
}

#[test]
fn a_run_writes_its_vectors_in_m_s_and_in_openpiv_layout() {
    let out = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        case_path: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("cases/piv_settling.toml"),
        out: Some(out.path().to_path_buf()),
        threads: Some(1),
        until: Some(0.06),
        overrides: vec!["instruments.piv.pairs=1".into(), "output.plots=false".into()],
        force: true,
        quiet: true,
        ..RunOptions::default()
    };
    run(&opts).unwrap();
    let v = out.path().join("piv/vectors");
    let side: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(v.join("pair_000.json")).unwrap()).unwrap();
    let (m, dt) = (side["px_per_m"].as_f64().unwrap(), side["frame_interval_s"].as_f64().unwrap());
    assert_eq!(m, 6988.5);
    assert!((dt - 1.0 / 625.0).abs() < 1e-12, "frame interval {dt} s");
    let h = side["height_px"].as_f64().unwrap();
    let o = [side["fov_origin_m"][0].as_f64().unwrap(), side["fov_origin_m"][1].as_f64().unwrap()];
    let px = rows(&std::fs::read_to_string(v.join("pair_000.csv")).unwrap(), ',');
    let si = rows(&std::fs::read_to_string(v.join("pair_000_m_s.csv")).unwrap(), ',');
    let op = rows(&std::fs::read_to_string(v.join("pair_000.openpiv.txt")).unwrap(), '\t');
    assert!(px.len() > 100 && si.len() == px.len() && op.len() == px.len());
    assert_eq!(side["vectors"].as_u64().unwrap() as usize, px.len());
    let mut falling = 0;
    for ((p, s), q) in px.iter().zip(&si).zip(&op) {
        let expect = [o[0] + (p[0] + 0.5) / m, o[1] + (h - p[1] - 0.5) / m, p[2] / (m * dt), -p[3] / (m * dt)];
        for k in 0..4 {
            // px table: 2 and 5 decimals; m/s table: 6 decimals; OpenPIV: 5 significant digits
            assert!((s[k] - expect[k]).abs() < 2e-6 + 1e-5 * expect[k].abs(), "m/s column {k}: {} vs {}", s[k], expect[k]);
            assert!((q[k] - expect[k]).abs() <= 2e-6 + 1e-4 * expect[k].abs(), "OpenPIV column {k}: {} vs {}", q[k], expect[k]);
        }
        assert_eq!(s[4], p[4]);
        assert_eq!(q[4], 1.0 - p[4]);
        assert_eq!(q[5], 0.0);
        falling += (p[4] == 1.0 && s[3] < 0.0) as usize;
    }
    // beads settling in the field of view: most measured vectors point down (w < 0, z up)
    let measured = px.iter().filter(|p| p[4] == 1.0).count();
    assert!(measured > 0 && falling * 2 > measured, "{falling} of {measured} measured vectors fall");
}
