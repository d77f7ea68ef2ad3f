//! SIGINT and SIGTERM during a run (`docs/interface.md`, Interruption):
//! exit 130 / 143, a readable truth.h5 that ends where the run stopped, a
//! report.json marked interrupted, and no temporary file left.

mod common_box;
use common_box::small_box_case;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// A bed that takes far longer than the test to simulate.
/// 60 beads for 50 s simulated (far longer than any test waits).
fn case_text() -> String {
    small_box_case("signal_probe", 60, 50.0, 0.0013)
}

fn files_under(d: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(d).unwrap().flatten() {
        if e.path().is_dir() {
            files_under(&e.path(), out);
        } else {
            out.push(e.path());
        }
    }
}

/// Start a run, wait until it is stepping (its truth temporary exists and
/// a moment has passed), send `signal`, and return its exit code and folder.
fn interrupt(tag: &str, signal: &str) -> (Option<i32>, PathBuf) {
    let d = std::env::temp_dir().join(format!("spoutlab-signals-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let case = d.join("case.toml");
    std::fs::write(&case, case_text()).unwrap();
    let out = d.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_spoutlab"))
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .args(["--threads", "1", "--set", "output.plots=false"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The run is finite (50 s simulated), so a run that never starts
    // stepping ends and fails here instead of hanging the test.
    let stepping = || std::fs::read_dir(&out).map(|rd| rd.flatten().any(|e| e.file_name() == "truth.spool")).unwrap_or(false);
    while !stepping() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before the signal");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(400));
    let st = Command::new("sh").arg("-c").arg(format!("kill {signal} {}", child.id())).status().unwrap();
    assert!(st.success());
    // A run that ignored the signal ends at its end time with exit 0 (the
    // callers' exit-code check fails), so waiting cannot hang.
    let status = child.wait().unwrap();
    (status.code(), out)
}

fn check_outputs(out: &Path, name: &str) {
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["interrupted"]["signal"].as_str(), Some(name), "{r}");
    let t_stop = r["interrupted"]["time_s"].as_f64().unwrap();
    assert!(t_stop > 0.0 && t_stop < 50.0, "{t_stop}");
    assert!(r["files"].as_array().unwrap().iter().any(|f| f == "truth.h5"), "{r}");
    let f = hdf5::File::open(out.join("truth.h5")).unwrap();
    let t: Vec<f64> = f.dataset("particles/time_s").unwrap().read_raw().unwrap();
    assert!(t.len() >= 2, "{t:?}");
    assert_eq!(*t.last().unwrap(), t_stop, "the last snapshot is the state the run stopped in");
    assert!(t.windows(2).all(|w| w[0] < w[1]));
    let last = f.group(&format!("particles/snap_{:06}", t.len() - 1)).unwrap();
    let pos: Vec<f64> = last.dataset("position").unwrap().read_raw().unwrap();
    assert_eq!(pos.len(), 180);
    assert!(pos.iter().all(|x| x.is_finite()));
    let series: Vec<f64> = f.dataset("series/time_s").unwrap().read_raw().unwrap();
    assert!(series.last().is_some_and(|&s| s <= t_stop));
    let mut all = Vec::new();
    files_under(out.parent().unwrap(), &mut all);
    assert!(!all.iter().any(|p| p.to_string_lossy().ends_with(".tmp")), "temporary left: {all:?}");
}

#[test]
fn sigint_writes_a_consistent_truth_and_an_interrupted_report() {
    let (code, out) = interrupt("int", "-INT");
    assert_eq!(code, Some(130));
    check_outputs(&out, "SIGINT");
}

#[test]
fn sigterm_exits_143() {
    let (code, out) = interrupt("term", "-TERM");
    assert_eq!(code, Some(143));
    check_outputs(&out, "SIGTERM");
}
