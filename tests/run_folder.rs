//! One run per folder (`docs/interface.md`, One run per folder): report.json
//! written last and listing the run's files, a folder with another run's
//! outputs refused without --force and cleared with it, an --out that is a
//! file refused; runs started from a saved state (`--from-state`,
//! `--save-state`).

mod common_box;
use common_box::small_box_case;
use std::path::{Path, PathBuf};
use std::process::Command;

/// 60 beads settling for 0.0013 s, snapshots every 0.5 ms.
fn case_text() -> String {
    small_box_case("run_folder_probe", 60, 0.0013, 0.0005)
}

fn dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spoutlab-run-folder-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn spoutlab(args: &[&std::ffi::OsStr]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab")).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn run(case: &Path, out: &Path, extra: &[&str]) -> (i32, String) {
    let mut a: Vec<&std::ffi::OsStr> = vec!["run".as_ref(), case.as_os_str(), "--out".as_ref(), out.as_os_str(), "--threads".as_ref(), "2".as_ref()];
    a.extend(extra.iter().map(|s| std::ffi::OsStr::new(*s)));
    spoutlab(&a)
}

fn one_line(err: &str) -> &str {
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one line: {err}");
    lines[0]
}

fn report(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

#[test]
fn a_folder_holds_one_run() {
    let d = dir("one");
    let case = d.join("case.toml");
    std::fs::write(&case, case_text()).unwrap();
    let out = d.join("out");
    let (code, err) = run(&case, &out, &[]);
    assert_eq!(code, 0, "{err}");
    let files: Vec<String> = report(&out)["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().to_string()).collect();
    assert!(files.contains(&"truth.h5".to_string()), "{files:?}");
    assert!(!files.contains(&"report.json".to_string()));
    for f in &files {
        assert!(out.join(f).is_file(), "listed {f} missing");
    }
    let mut sorted = files.clone();
    sorted.sort();
    assert_eq!(files, sorted);

    // A second run into the same folder is refused and changes nothing.
    let before = std::fs::read(out.join("truth.h5")).unwrap();
    let (code, err) = run(&case, &out, &["--seed", "7"]);
    assert_eq!(code, 2, "{err}");
    let line = one_line(&err);
    assert!(line.starts_with("<command line>: --out: ") && line.contains("another run") && line.contains("--force"), "{line}");
    assert_eq!(std::fs::read(out.join("truth.h5")).unwrap(), before);

    // --force replaces the old outputs (a file only the old report lists
    // included) and keeps files that are not a run's.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let listed = files.iter().find(|f| f.contains('/')).cloned().unwrap_or_else(|| "truth.h5".into());
    let (code, err) = run(&case, &out, &["--seed", "7", "--force", "--set", "output.plots=false"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("notes.txt").exists());
    let new_files: Vec<String> = report(&out)["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().to_string()).collect();
    assert_eq!(report(&out)["seed"].as_u64(), Some(7));
    if listed.starts_with("plots/") {
        assert!(!out.join(&listed).exists(), "{listed} of the old run left beside the new one");
    }
    assert!(!new_files.iter().any(|f| f.starts_with("plots/")), "{new_files:?}");
    assert_ne!(std::fs::read(out.join("truth.h5")).unwrap(), before);
}

#[test]
fn an_out_that_is_a_file_is_bad_input() {
    let d = dir("file");
    let case = d.join("case.toml");
    std::fs::write(&case, case_text()).unwrap();
    let out = d.join("not_a_folder");
    std::fs::write(&out, "x").unwrap();
    let (code, err) = run(&case, &out, &[]);
    assert_eq!(code, 2, "{err}");
    let line = one_line(&err);
    assert!(line.starts_with("<command line>: --out: ") && line.contains("not a folder"), "{line}");
}

#[test]
fn saved_states_start_a_run_and_bad_ones_are_named() {
    let d = dir("state");
    let case = d.join("case.toml");
    std::fs::write(&case, case_text()).unwrap();
    let state = d.join("state.bin");
    let (code, err) = run(&case, &d.join("settle"), &["--save-state", state.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let bytes = std::fs::read(&state).unwrap();
    assert_eq!(bytes.len(), 60 * 72);

    // The run from the state starts where the first ended: its first
    // snapshot is the saved state, bit for bit.
    let (code, err) = run(&case, &d.join("from"), &["--from-state", state.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let first = hdf5::File::open(d.join("from/truth.h5")).unwrap();
    let g = first.group("particles").unwrap();
    let s0 = g.group("snap_000000").unwrap();
    let pos: Vec<f64> = s0.dataset("position").unwrap().read_raw().unwrap();
    let ids: Vec<u32> = s0.dataset("id").unwrap().read_raw().unwrap();
    let f = |k: usize| f64::from_le_bytes(bytes[8 * k..8 * k + 8].try_into().unwrap());
    for (k, &id) in ids.iter().enumerate() {
        for c in 0..3 {
            assert_eq!(pos[3 * k + c].to_bits(), f(3 * id as usize + c).to_bits(), "particle {id}");
        }
    }

    // A missing file, a short file and a NaN are bad input naming the file.
    let missing = d.join("no_such_state.bin");
    let (code, err) = run(&case, &d.join("m"), &["--from-state", missing.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(one_line(&err).starts_with(&format!("{}: ", missing.display())), "{err}");
    let short = d.join("short.bin");
    std::fs::write(&short, &bytes[..100]).unwrap();
    let (code, err) = run(&case, &d.join("s"), &["--from-state", short.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(one_line(&err).starts_with(&format!("{}: ", short.display())) && err.contains("bytes"), "{err}");
    let mut nan = bytes.clone();
    nan[8 * 5..8 * 6].copy_from_slice(&f64::NAN.to_le_bytes());
    let bad = d.join("nan.bin");
    std::fs::write(&bad, &nan).unwrap();
    let (code, err) = run(&case, &d.join("n"), &["--from-state", bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(one_line(&err).contains("non-finite"), "{err}");
    for o in ["m", "s", "n"] {
        assert!(!d.join(o).join("report.json").exists());
    }
}
