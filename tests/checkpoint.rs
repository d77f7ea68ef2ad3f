//! Checkpoint and resume (`docs/architecture.md`, Checkpoints): a short
//! coupled CFD-DEM run watched by ECT and PEPT, with the on-line analysis,
//! killed at three moments (right after a checkpoint, between two, after
//! the last step before the run finished), resumed, and compared byte for
//! byte with the same run uninterrupted: truth.h5, every instrument and
//! plot file, and report.json without its timings and provenance times.
//! The same for a pure-DEM run filmed by PIV. A truncated, a damaged and a
//! foreign checkpoint are refused (exit 2).

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// 300 beads of 4 mm in a 6 cm round column with a central spout, 0.03 s.
/// Collision step 1e-5 s, flow step 1e-4 s: 3000 collision steps;
/// checkpoints every 0.0071 s (710 steps, rounded up to whole flow steps).
const CASE: &str = r#"
name = "checkpoint_probe"
seed = 3
[domain]
shape = "cylinder"
diameter_m = 0.06
height_m = 0.3
[[species]]
name = "glass"
diameter_m = 4.0e-3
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
method = "lattice"
jitter = 0.2
region_max_m = [0.06, 0.06, 0.05]
[time]
dt_coll_s = 1.0e-5
end_s = 0.03
snapshot_every_s = 0.0037
[gas]
cells = [9, 9, 45]
dt_flow_s = 1.0e-4
background_velocity_m_s = 1.5
[[gas.inlet]]
name = "spout"
min_m = [0.02667, 0.02667]
max_m = [0.03333, 0.03333]
velocity_m_s = 55.0
[analysis]
start_s = 0.002
every_s = 0.0013
cells = [3, 3, 6]
[[analysis.probe]]
name = "low"
position_m = [0.03, 0.03, 0.01]
[[analysis.pressure_drop]]
name = "bed"
heights_m = [0.0, 0.1]
[instruments.ect]
sensor = "ect_small"
planes_m = [0.015, 0.035]
frame_rate_hz = 700.0
start_s = 0.004
noise = 0.005
method = "landweber"
iterations = 40
tomograms = 2
concentration_model = "maxwell-garnett"
calibration_dir = "CALDIR"
[instruments.pept]
camera = "pept_forte"
tracers = 3
activity_mbq = 2.0
record_interval_s = 1.0e-3
sample_size = 50
overlap = 25
cell_mm = 10.0
"#;

const EVERY: &str = "0.0071";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh folder for one test with the case file in it.
fn setup(tag: &str) -> (PathBuf, PathBuf) {
    let d = std::env::temp_dir().join(format!("spoutlab-checkpoint-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let case = d.join("case.toml");
    std::fs::write(&case, CASE.replace("CALDIR", &root().join("calibration").display().to_string())).unwrap();
    (d, case)
}

/// `spoutlab run CASE --out OUT` with `extra` flags, aborting after step
/// `abort_at` when given.
fn run(case: &Path, out: &Path, extra: &[&str], abort_at: Option<u64>) -> Output {
    run_every(case, out, EVERY, extra, abort_at)
}

fn run_every(case: &Path, out: &Path, every: &str, extra: &[&str], abort_at: Option<u64>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spoutlab"));
    c.current_dir(root()).arg("run").arg(case).arg("--out").arg(out).args(["--threads", "2", "--checkpoint-every", every]).args(extra);
    c.env_remove("SPOUTLAB_TEST_ABORT_AT_STEP");
    if let Some(s) = abort_at {
        c.env("SPOUTLAB_TEST_ABORT_AT_STEP", s.to_string());
    }
    c.output().unwrap()
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(p.strip_prefix(root).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Keys that hold wall or CPU times or rates, or when and from where a run
/// started (everything else of report.json must match).
const TIMINGS: [&str; 17] = [
    "wall_time_s",
    "stages_s",
    "started_at",
    "resumed_from_s",
    "runtime_s",
    "cpu_gas_s",
    "cpu_coupling_s",
    "cpu_dem_s",
    "particle_steps_per_s",
    "forward_solve_ms_per_frame",
    "frames_per_s",
    "setup_s",
    "emulate_s",
    "locate_s",
    "locations_per_s",
    "piv_analysis_s",
    "piv_vectors_per_s",
];

fn strip(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.retain(|k, _| !TIMINGS.contains(&k.as_str()));
            m.values_mut().for_each(strip);
        }
        Value::Array(a) => a.iter_mut().for_each(strip),
        _ => {}
    }
}

fn report(dir: &Path) -> Value {
    let mut v: Value = serde_json::from_str(&String::from_utf8(files(dir)["report.json"].clone()).unwrap()).unwrap();
    strip(&mut v);
    v
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Compare a resumed folder with the uninterrupted one.
fn assert_same(reference: &Path, resumed: &Path, tag: &str) {
    let (a, b) = (files(reference), files(resumed));
    let names = |m: &BTreeMap<String, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "{tag}: the folders hold different files");
    for (name, bytes) in &a {
        // The report (compared below without its timings) and its page,
        // which shows the timings, differ by wall times alone.
        if name != "report.json" && name != "report.html" {
            assert!(*bytes == b[name], "{tag}: {name} differs ({} vs {} bytes)", bytes.len(), b[name].len());
        }
    }
    assert_eq!(report(reference), report(resumed), "{tag}: report.json differs beyond timings");
}

#[test]
fn a_killed_run_resumed_gives_the_same_outputs_as_the_run_uninterrupted() {
    let (d, case) = setup("kill");
    let reference = d.join("reference");
    let o = run(&case, &reference, &[], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let files_ref = files(&reference);
    assert!(!files_ref.contains_key("checkpoint.bin") && !files_ref.contains_key("truth.spool"), "a finished run leaves no checkpoint");
    for needed in ["truth.h5", "ect/caps_plane1.csv", "pept/lors.csv"] {
        assert!(files_ref.contains_key(needed), "{needed} missing: {:?}", files_ref.keys());
    }
    let r = report(&reference);
    assert_eq!(r["dem"]["collision_steps"].as_u64(), Some(3000), "{r}");
    // 1420: right after the second checkpoint; 1930: between the second and
    // the third (the run goes back to 1420); 3000: after the last step and
    // its checkpoint, before the truth and the instruments are written.
    for abort_at in [1420u64, 1930, 3000] {
        let out = d.join(format!("killed_{abort_at}"));
        let o = run(&case, &out, &[], Some(abort_at));
        assert!(!o.status.success() && o.status.code().is_none(), "abort at {abort_at}: {:?} {}", o.status, stderr(&o));
        assert!(out.join("checkpoint.bin").is_file() && !out.join("report.json").exists(), "abort at {abort_at}");
        let o = run(&case, &out, &["--resume"], None);
        assert!(o.status.success(), "resume after {abort_at}: {}", stderr(&o));
        let resumed: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        let from = resumed["resumed_from_s"].as_f64().unwrap();
        let expect = if abort_at == 1930 { 0.0142 } else { abort_at as f64 * 1e-5 };
        assert!((from - expect).abs() < 1e-9, "abort at {abort_at}: resumed from {from} s, expected {expect} s");
        assert_same(&reference, &out, &format!("abort at {abort_at}"));
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// A pure-DEM pseudo-2D box filmed by the PIV/DIA camera (frames 1.6 ms
/// apart): pairs start at 2, 5.7 and 9.4 ms; 2400 collision steps,
/// checkpoints every 660 steps (3.3 ms).
const PIV_CASE: &str = r#"
name = "checkpoint_piv"
seed = 5
[domain]
shape = "box"
size_m = [0.087, 0.015, 0.3]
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
count = 500
method = "lattice"
jitter = 0.3
[time]
dt_coll_s = 5.0e-6
end_s = 0.012
snapshot_every_s = 0.0029
[instruments.piv]
camera = "camera_608x1280"
start_s = 0.002
pairs = 3
pair_every_s = 0.0037
window = 32
overlap = 0.5
passes = 2
mode = "occlusion"
blur_samples = 1
"#;

#[test]
fn a_killed_pure_dem_run_with_piv_resumes_to_the_same_outputs() {
    let (d, _) = setup("piv");
    let case = d.join("piv.toml");
    std::fs::write(&case, PIV_CASE).unwrap();
    let reference = d.join("reference");
    let o = run_every(&case, &reference, "0.0033", &[], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(files(&reference).keys().any(|k| k.starts_with("piv/")), "no PIV output");
    // Step 1500 (7.5 ms) lies between the checkpoints at 6.6 and 9.9 ms;
    // the one at 6.6 ms holds the second pair's first frame only, and the
    // third pair is filmed after the resume.
    let out = d.join("killed");
    let o = run_every(&case, &out, "0.0033", &[], Some(1500));
    assert!(o.status.code().is_none(), "{:?} {}", o.status, stderr(&o));
    let o = run_every(&case, &out, "0.0033", &["--resume"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same(&reference, &out, "piv, abort at 1500");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn damaged_and_foreign_checkpoints_are_refused() {
    let (d, case) = setup("bad");
    let out = d.join("run");
    let o = run(&case, &out, &["--resume"], None);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("checkpoint.bin"), "{}", stderr(&o));
    let o = run(&case, &out, &["--set", "time.end_s=0.012"], Some(900));
    assert!(o.status.code().is_none(), "{}", stderr(&o));
    let ckpt = out.join("checkpoint.bin");
    let good = std::fs::read(&ckpt).unwrap();
    let one_line = |o: &Output, what: &str| {
        let e = stderr(o);
        assert_eq!(o.status.code(), Some(2), "{what}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{what}: {e}");
        assert!(e.starts_with(&ckpt.display().to_string()), "{what}: {e}");
        e
    };
    std::fs::write(&ckpt, &good[..good.len() - 100]).unwrap();
    let e = one_line(&run(&case, &out, &["--resume", "--set", "time.end_s=0.012"], None), "truncated");
    assert!(e.contains("truncated"), "{e}");
    let mut flipped = good.clone();
    flipped[good.len() / 3] ^= 0x04;
    std::fs::write(&ckpt, &flipped).unwrap();
    let e = one_line(&run(&case, &out, &["--resume", "--set", "time.end_s=0.012"], None), "flipped");
    assert!(e.contains("checksum"), "{e}");
    std::fs::write(&ckpt, &good).unwrap();
    let e = one_line(&run(&case, &out, &["--resume", "--set", "time.end_s=0.012", "--seed", "4"], None), "seed");
    assert!(e.contains("seed 3") && e.contains("seed 4"), "{e}");
    let e = one_line(&run(&case, &out, &["--resume"], None), "another case");
    assert!(e.contains("another case"), "{e}");
    // The refused resumes left the folder as the killed run did.
    assert!(out.join("truth.spool").is_file() && std::fs::read(&ckpt).unwrap() == good);
    let o = run(&case, &out, &["--resume", "--set", "time.end_s=0.012"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}
