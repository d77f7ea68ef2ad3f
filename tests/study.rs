//! Studies (`spoutlab study`): a grid of overrides run locally, gathered into
//! one table whose values are those of the runs themselves; an interrupted
//! study resumes only its unfinished variants; bad study input is exit 2.
//! (The same study through a real Slurm is `scripts/study_slurm_test.sh`,
//! run by `.ci/run`.)

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_spoutlab")
}

fn spoutlab(args: &[&str]) -> Output {
    Command::new(bin()).args(args).output().expect("spoutlab runs")
}

/// The tiny pure-DEM case of `cases/studies/` (400 beads at random
/// positions, so the seed matters, falling for 0.03 s).
const CASE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/studies/tiny.toml"));

fn setup(name: &str, study: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("spoutlab_study_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("tiny.toml"), CASE).unwrap();
    std::fs::write(dir.join("study.toml"), study).unwrap();
    (dir.join("study.toml"), dir.join("out"))
}

/// Three restitution variants, two at a time (`cases/studies/tiny_restitution.toml`).
const GRID: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/studies/tiny_restitution.toml"));

fn report(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn local_study_runs_every_variant_and_collects_their_reports() {
    let grid = GRID.replace("\"dem.bed_height_m\"]", "\"dem.bed_height_m\", \"dem.no_such_metric\"]");
    let (study, out) = setup("grid", &grid);
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = spoutlab(&["study", "collect", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = csv_rows(&out.join("collected.csv"));
    assert_eq!(rows[0], ["variant", "seed", "contact.pp.e_n", "dem.kinetic_energy_j", "dem.particles", "dem.bed_height_m", "dem.no_such_metric"]);
    assert_eq!(rows.len(), 4, "three variants");
    // The same variant run by hand gives the collected values bit for bit:
    // the overrides reached the run, and the table holds its report.
    let direct = out.parent().unwrap().join("direct");
    let o = spoutlab(&[
        "run",
        out.parent().unwrap().join("tiny.toml").to_str().unwrap(),
        "--out",
        direct.to_str().unwrap(),
        "--threads",
        "2",
        "--set",
        "contact.pp.e_n=0.62",
        "--set",
        "contact.pw.e_n=0.6",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = report(&direct.join("report.json"));
    let ke = r["dem"]["kinetic_energy_j"].as_f64().unwrap();
    assert_eq!(rows[2][0], "v0001");
    assert_eq!(rows[2][2], "0.62");
    assert_eq!(rows[2][3].parse::<f64>().unwrap(), ke, "collected kinetic energy is the run's");
    for row in &rows[1..] {
        assert_eq!(row[4].parse::<f64>().unwrap(), 400.0, "particles");
        assert_eq!(row[6], "", "a path absent from the report is an empty cell");
    }
    // Restitution matters: the three runs differ.
    let kes: Vec<f64> = rows[1..].iter().map(|r| r[3].parse().unwrap()).collect();
    assert!(kes[0] != kes[1] && kes[1] != kes[2], "{kes:?}");
    assert!(out.join("collected.h5").is_file());
    assert!(out.join("plots/dem_kinetic_energy_j.png").is_file());
    // Run again: nothing left to do, nothing rerun.
    let before = std::fs::metadata(out.join("runs/v0000/report.json")).unwrap().modified().unwrap();
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("3 variants, 0 to run"), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::metadata(out.join("runs/v0000/report.json")).unwrap().modified().unwrap(), before);
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn interrupted_study_resumes_only_unfinished_variants() {
    use std::os::unix::process::CommandExt;
    let study_text = GRID.replace("concurrent = 2", "concurrent = 1");
    let (study, out) = setup("resume", &study_text);
    // Start the study in its own process group and kill the whole group
    // (the study and its current run) once the first variant has finished.
    let mut child = Command::new(bin()).args(["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]).process_group(0).spawn().unwrap();
    let first = out.join("tasks/v0000.json");
    while !first.exists() {
        assert!(child.try_wait().unwrap().is_none(), "study ended before it was interrupted");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pgid = child.id() as i32;
    Command::new("kill").args(["-s", "KILL", "--", &format!("-{pgid}")]).status().unwrap();
    let _ = child.wait();
    let done: Vec<bool> = (0..3).map(|i| out.join(format!("tasks/v{i:04}.json")).exists()).collect();
    let n_done = done.iter().filter(|d| **d).count();
    assert!(n_done < 3, "the study finished before the kill; the test needs a longer case");
    let stamp = std::fs::metadata(&first).unwrap().modified().unwrap();
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("3 variants, {} to run", 3 - n_done)), "{err}");
    assert_eq!(std::fs::metadata(&first).unwrap().modified().unwrap(), stamp, "a finished variant ran again");
    let o = spoutlab(&["study", "status", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("3 done, 0 failed, 0 pending"), "{}", String::from_utf8_lossy(&o.stdout));
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn a_stop_signal_to_the_study_alone_stops_its_runs_and_leaves_them_pending() {
    // SIGINT to the study process only (as `kill -INT PID` or a batch
    // system that signals the top process): the running variants get it
    // passed on and stop as a stopped run does (report.json marked
    // interrupted) before the study exits 130; nothing runs on without it.
    use std::os::unix::process::CommandExt;
    // Two at a time, each long enough (0.3 s simulated, about 10 s of CPU)
    // to be running when the signal comes.
    let (study, out) = setup("sigint", &GRID.replace("base = \"tiny.toml\"", "base = \"tiny.toml\"\nset = [\"time.end_s=0.3\"]"));
    let mut child = Command::new(bin()).args(["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]).process_group(0).spawn().unwrap();
    let started = |i: usize| out.join(format!("runs/v{i:04}")).exists();
    while !(started(0) && started(1)) {
        assert!(child.try_wait().unwrap().is_none(), "study ended before it was interrupted");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    Command::new("kill").args(["-s", "INT", &child.id().to_string()]).status().unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    for i in 0..2 {
        let r = report(&out.join(format!("runs/v{i:04}/report.json")));
        assert_eq!(r["interrupted"]["signal"], "SIGINT", "variant {i} stopped by the passed-on signal before the study exited");
    }
    assert!(!started(2), "no variant starts after the signal");
    let o = spoutlab(&["study", "status", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("0 done, 0 failed, 3 pending"), "{}", String::from_utf8_lossy(&o.stdout));
    // The stopped variants wrote a checkpoint; running the study again
    // continues them from it (their reports say from when) and runs the third.
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for i in 0..2 {
        let r = report(&out.join(format!("runs/v{i:04}/report.json")));
        let from = r["resumed_from_s"].as_f64().unwrap_or_else(|| panic!("variant {i} resumed: {r}"));
        assert!(from > 0.0 && from < 0.3, "variant {i} resumed from {from} s");
        assert!(r["interrupted"].is_null());
    }
    assert!(report(&out.join("runs/v0002/report.json"))["resumed_from_s"].as_f64().is_none());
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn failed_variant_is_reported_and_rerun_on_request() {
    // e_n above 1 is bad input for the case: `study run` refuses before
    // running anything, naming the study file and the variant.
    let bad = GRID.replace("[0.91, 0.93]", "[1.5, 0.93]");
    let (study, out) = setup("badvariant", &bad);
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("study.toml") && err.contains("v0002") && err.contains("e_n"), "{err}");
    assert!(!out.join("runs/v0000").exists(), "nothing runs when a variant is bad");
    let _ = std::fs::remove_dir_all(out.parent().unwrap());

    // A variant that fails at run time (an overlap guard the falling beads
    // exceed, exit 1): the study ends with exit 1, status shows the exit
    // code and the last stderr line, a plain rerun leaves it, and
    // --rerun-failed runs it (and only it) again.
    let failing = format!("{GRID}\n[[variant]]\nset = {{ \"guard.max_overlap_over_d\" = 1.0e-4 }}\n");
    let (study, out) = setup("failing", &failing);
    let run = |extra: &[&str]| {
        let mut a = vec!["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        spoutlab(&a)
    };
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let status = String::from_utf8_lossy(&spoutlab(&["study", "status", out.to_str().unwrap()]).stdout).to_string();
    assert!(status.contains("v0003 guard.max_overlap_over_d=0.0001: failed (exit 1)") && status.contains("overlap"), "{status}");
    assert!(status.contains("3 done, 1 failed, 0 pending"), "{status}");
    let o = run(&[]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("4 variants, 0 to run"), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&["--rerun-failed"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("4 variants, 1 to run"), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn bad_study_files_are_one_line_exit_2() {
    for (name, text, field) in [
        ("unknown", "base = \"tiny.toml\"\nbogus = 1\n[[axis]]\nkeys = [\"seed\"]\nvalues = [1]\n", "bogus"),
        ("noaxis", "base = \"tiny.toml\"\n", "axis"),
        ("paired", "base = \"tiny.toml\"\n[[axis]]\nkeys = [\"contact.pp.e_n\", \"contact.pw.e_n\"]\nvalues = [0.5]\n", "axis[0].values[0]"),
        ("nobase", "base = \"missing.toml\"\n[[axis]]\nkeys = [\"seed\"]\nvalues = [1]\n", "base"),
    ] {
        let (study, out) = setup(name, text);
        let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        assert!(err.contains("study.toml") && err.contains(field), "{name}: {err}");
        let _ = std::fs::remove_dir_all(out.parent().unwrap());
    }
    // Another study into the same folder is refused.
    let (study, out) = setup("other", GRID);
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success());
    std::fs::write(&study, GRID.replace("0.35, 0.35", "0.4, 0.4")).unwrap();
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds another study"));
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn a_study_with_a_saved_state_starts_every_variant_from_it() {
    // The state: the tiny case run to its end, saved; the variants continue
    // from it, as `run --from-state` does by hand.
    let study_text = GRID.replace("threads = 1", "threads = 1\nfrom_state = \"state.bin\"\nuntil_s = 0.02");
    let (study, out) = setup("from_state", &study_text);
    let dir = out.parent().unwrap().to_path_buf();
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "a missing state stops before any run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("from_state") && err.contains("state.bin") && err.lines().count() == 1, "{err}");
    assert!(!out.join("runs").exists(), "nothing ran");

    let tiny = dir.join("tiny.toml");
    let state = dir.join("state.bin");
    let o = spoutlab(&["run", tiny.to_str().unwrap(), "--out", dir.join("settle").to_str().unwrap(), "--save-state", state.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = spoutlab(&["study", "run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = spoutlab(&["study", "collect", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = csv_rows(&out.join("collected.csv"));
    // The variant by hand, from the state and without it.
    let by_hand = |name: &str, from_state: bool| {
        let out = dir.join(name);
        let mut args = vec!["run", tiny.to_str().unwrap(), "--out", out.to_str().unwrap(), "--until", "0.02"];
        args.extend(["--set", "contact.pp.e_n=0.91", "--set", "contact.pw.e_n=0.93"]);
        if from_state {
            args.extend(["--from-state", state.to_str().unwrap()]);
        }
        let o = spoutlab(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        report(&out.join("report.json"))["dem"]["kinetic_energy_j"].as_f64().unwrap()
    };
    let ke = by_hand("direct", true);
    assert_eq!(rows[3][3].parse::<f64>().unwrap(), ke, "the variant ran from the state");
    assert_ne!(by_hand("fresh", false), ke, "without the state the same variant is another run");
    let _ = std::fs::remove_dir_all(&dir);
}
