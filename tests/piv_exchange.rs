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
    // and the run's stack piv/vectors.h5 holds the same vectors (the px
    // table's 5 decimals), the pair's time and the grid
    let f = hdf5::File::open(out.path().join("piv/vectors.h5")).unwrap();
    let dx = f.dataset("dx_px").unwrap();
    assert_eq!(dx.shape(), vec![1, px.len()]);
    let (x, dx, valid): (Vec<f64>, Vec<f64>, Vec<u8>) =
        (f.dataset("x_px").unwrap().read_raw().unwrap(), dx.read_raw().unwrap(), f.dataset("valid").unwrap().read_raw().unwrap());
    for (k, p) in px.iter().enumerate() {
        assert!((x[k] - p[0]).abs() < 0.006 && (dx[k] - p[2]).abs() < 6e-6 && f64::from(valid[k]) == p[4], "vector {k}");
    }
    let t: Vec<f64> = f.dataset("time_s").unwrap().read_raw().unwrap();
    // frame A: the first camera frame (every 1/625 s) at or after start_s = 0.05 s
    assert!((t[0] - 32.0 / 625.0).abs() < 1e-9, "pair time {t:?}");
}

/// `piv analyze` on outside frames writes the same exchange files when it is
/// told the frames' scale and interval: a uniform shift of (dx, dy) px
/// between frames M px/m and dt s apart is (dx, -dy) / (M dt) m/s (y down in
/// the image, z up).
#[test]
fn piv_analyze_writes_exchange_files_for_frames_of_a_given_scale() {
    let bin = env!("CARGO_BIN_EXE_spoutlab");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (dx, dy, m, dt) = (2.37, -1.41, 3175.0, 0.00185);
    let synth = std::process::Command::new(bin)
        .args(["piv", "synth", "--out-dir", d.to_str().unwrap(), "--width", "256", "--height", "192", "--field", "uniform"])
        .args(["--dx", &dx.to_string(), "--dy", &dy.to_string(), "--seed", "3"])
        .output()
        .unwrap();
    assert!(synth.status.success(), "{}", String::from_utf8_lossy(&synth.stderr));
    let (a, b, out) = (d.join("pair_a.tif"), d.join("pair_b.tif"), d.join("vec.csv"));
    let analyze = |extra: &[&str]| {
        std::process::Command::new(bin)
            .args(["piv", "analyze", a.to_str().unwrap(), b.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = analyze(&["--px-per-m", &m.to_string(), "--dt-s", &dt.to_string(), "--origin-m", "0.01,-0.02"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let side: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("vec.json")).unwrap()).unwrap();
    assert_eq!(side["px_per_m"].as_f64(), Some(m));
    assert_eq!(side["frame_interval_s"].as_f64(), Some(dt));
    assert_eq!(side["height_px"].as_u64(), Some(192));
    let px = rows(&std::fs::read_to_string(&out).unwrap(), ',');
    let si = rows(&std::fs::read_to_string(d.join("vec_m_s.csv")).unwrap(), ',');
    let op = rows(&std::fs::read_to_string(d.join("vec.openpiv.txt")).unwrap(), '\t');
    assert!(px.len() > 20 && si.len() == px.len() && op.len() == px.len());
    let (mut su, mut sw, mut n) = (0.0, 0.0, 0.0);
    for (p, s) in px.iter().zip(&si) {
        // Position: lower-left origin, z up: x = 0.01 + (x_px + 0.5) / M, z = -0.02 + (H - y_px - 0.5) / M.
        assert!((s[0] - (0.01 + (p[0] + 0.5) / m)).abs() < 1e-6, "{s:?} {p:?}");
        assert!((s[1] - (-0.02 + (192.0 - p[1] - 0.5) / m)).abs() < 1e-6, "{s:?} {p:?}");
        if p[4] == 1.0 {
            su += s[2];
            sw += s[3];
            n += 1.0;
        }
    }
    let (u_true, w_true) = (dx / (m * dt), -dy / (m * dt));
    assert!(n > 10.0);
    assert!((su / n - u_true).abs() < 0.01 * u_true.abs(), "mean u {} m/s, true {u_true}", su / n);
    assert!((sw / n - w_true).abs() < 0.01 * w_true.abs(), "mean w {} m/s, true {w_true}", sw / n);
    // Half a scale, or a bad one, is refused.
    for (extra, flag) in [(vec!["--px-per-m", "3175"], "--dt-s"), (vec!["--px-per-m", "-1", "--dt-s", "0.001"], "--px-per-m")] {
        let o = analyze(&extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(flag), "{}", String::from_utf8_lossy(&o.stderr));
    }
}
