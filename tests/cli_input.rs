//! Bad input gets exit status 2 and one line naming the file, the field and
//! the problem (`docs/interface.md`); never a panic.

use std::path::PathBuf;
use std::process::Command;

const GOOD: &str = r#"
name = "bad_input_probe"
[domain]
shape = "box"
size_m = [0.05, 0.015, 0.1]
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
count = 100
method = "lattice"
[time]
dt_coll_s = 5.0e-6
end_s = 0.001
"#;

fn write_case(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("spoutlab-cli-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Run `spoutlab check` and `spoutlab run` on a case; both must exit 2 with a
/// single stderr line that names the file and contains every `needles`.
fn expect_bad(name: &str, text: &str, needles: &[&str]) {
    let path = write_case(name, text);
    for sub in ["check", "run"] {
        let out_dir = path.with_extension("out");
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_spoutlab"));
        cmd.arg(sub).arg(&path);
        if sub == "run" {
            cmd.arg("--out").arg(&out_dir);
        }
        let out = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{sub} {name}: exit {:?}, stderr: {err}", out.status.code());
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{sub} {name}: expected one line, got {lines:?}");
        assert!(lines[0].contains(&*path.to_string_lossy()), "{sub} {name}: message does not name the file: {}", lines[0]);
        for n in needles {
            assert!(lines[0].contains(n), "{sub} {name}: message lacks `{n}`: {}", lines[0]);
        }
        assert!(!err.contains("panicked"), "{sub} {name} panicked");
        assert!(!out_dir.join("report.json").exists(), "{sub} {name}: wrote a report");
    }
}

#[test]
fn good_case_checks() {
    let path = write_case("good.toml", GOOD);
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab")).arg("check").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("steps per contact") && text.contains("memory estimate"), "{text}");
}

#[test]
fn missing_field() {
    expect_bad("missing.toml", &GOOD.replace("density_kg_m3 = 2505.0\n", ""), &["species[0]", "density_kg_m3", "missing"]);
}

#[test]
fn unknown_field() {
    expect_bad("unknown.toml", &GOOD.replace("mu = 0.1\n", "mu = 0.1\nfriction = 0.2\n"), &["contact.pp", "friction"]);
}

#[test]
fn negative_diameter() {
    expect_bad("negdiam.toml", &GOOD.replace("diameter_m = 3.0e-3", "diameter_m = -3.0e-3"), &["species[0].diameter_m", "positive"]);
}

#[test]
fn restitution_out_of_range() {
    expect_bad("en.toml", &GOOD.replace("e_n = 0.97\ne_t = 0.33\nmu = 0.3", "e_n = 1.2\ne_t = 0.33\nmu = 0.3"), &["contact.pw.e_n", "[0, 1]"]);
    expect_bad("en_neg.toml", &GOOD.replace("e_n = 0.97\ne_t = 0.33\nmu = 0.1", "e_n = -0.1\ne_t = 0.33\nmu = 0.1"), &["contact.pp.e_n"]);
}

#[test]
fn step_above_tenth_of_contact_time() {
    expect_bad("dt.toml", &GOOD.replace("dt_coll_s = 5.0e-6", "dt_coll_s = 2.0e-5"), &["time.dt_coll_s", "t_c/10"]);
}

#[test]
fn particles_that_cannot_be_placed() {
    expect_bad("lattice_full.toml", &GOOD.replace("count = 100", "count = 100000"), &["placement[0].count", "cannot place"]);
    let random = GOOD.replace("count = 100\nmethod = \"lattice\"", "count = 5000\nmethod = \"random\"");
    expect_bad("random_full.toml", &random, &["placement[0].count", "cannot place"]);
}

#[test]
fn syntax_error_and_unreadable_file() {
    expect_bad("syntax.toml", &GOOD.replace("[time]", "[time"), &["line", "TOML"]);
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab")).args(["check", "/nonexistent/case.toml"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
}

#[test]
fn bad_override() {
    let path = write_case("good2.toml", GOOD);
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab")).arg("check").arg(&path).args(["--set", "contact.pp.k_n=-5"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("contact.pp.k_n"));
}

/// Run `spoutlab ARGS` in `dir` (with a memory cap, so a bound that is not
/// checked shows as a failure, not as a machine out of memory); exit code
/// and stderr.
fn run_in(dir: &std::path::Path, args: &[&str]) -> (Option<i32>, String) {
    std::fs::create_dir_all(dir).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab"))
        .args(args)
        .current_dir(dir)
        .env("SPOUTLAB_MEMORY_LIMIT_GB", "4")
        .stdout(std::process::Stdio::null())
        .output()
        .unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Exit 2 with one line `<command line>: FLAG: ...` naming `flag` and
/// containing every needle; nothing written in `dir`.
fn expect_bad_flag(tag: &str, args: &[&str], flag: &str, needles: &[&str]) {
    let dir = std::env::temp_dir().join(format!("spoutlab-flags-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (code, err) = run_in(&dir, args);
    assert_eq!(code, Some(2), "{args:?}: exit {code:?}, stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: expected one line, got {lines:?}");
    let head = if flag.is_empty() { "<command line>: ".to_string() } else { format!("<command line>: {flag}: ") };
    assert!(lines[0].starts_with(&head), "{args:?}: not `{head}...`: {}", lines[0]);
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: message lacks `{n}`: {}", lines[0]);
    }
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.file_name()).collect();
    assert!(left.is_empty(), "{args:?} wrote {left:?}");
}

#[test]
fn thread_counts_beyond_the_limit_are_refused() {
    let case = write_case("threads.toml", GOOD);
    let case = case.to_str().unwrap();
    expect_bad_flag("thr_run", &["run", case, "--out", "o", "--threads", "1000000"], "--threads", &["1..=1024"]);
    expect_bad_flag("thr_big", &["run", case, "--out", "o", "--threads", "99999999999999999999999"], "--threads", &[]);
    expect_bad_flag("thr_zero", &["pept", "locate", "lors.csv", "--out", "l.csv", "--threads", "0"], "--threads", &["1..=1024"]);
    expect_bad_flag("thr_piv", &["piv", "analyze", "a.tif", "b.tif", "--out", "v.csv", "--threads", "4096"], "--threads", &["1..=1024"]);
}

#[test]
fn pept_synth_rate_and_duration_are_bounded_before_any_work() {
    expect_bad_flag("rate_neg", &["pept", "synth", "--out", "a", "--rate", "-5"], "--rate", &["> 0"]);
    expect_bad_flag("rate_eq", &["pept", "synth", "--out", "a", "--rate=-5"], "--rate", &["> 0"]);
    expect_bad_flag("rate_nan", &["pept", "synth", "--out", "a", "--rate", "NaN"], "--rate", &["finite"]);
    expect_bad_flag("rate_zero", &["pept", "synth", "--out", "a", "--rate", "0"], "--rate", &["> 0"]);
    expect_bad_flag(
        "dur_huge",
        &["pept", "synth", "--out", "a", "--duration-s", "1e9"],
        "--activity-mbq/--duration-s",
        &["needs about", "TB", "LoRs", "memory budget"],
    );
    expect_bad_flag(
        "rate_huge",
        &["pept", "synth", "--out", "a", "--rate", "1e12", "--duration-s", "10"],
        "--rate/--duration-s",
        &["needs about", "memory budget"],
    );
    expect_bad_flag("act_neg", &["pept", "synth", "--out", "a", "--activity-mbq", "-1"], "--activity-mbq", &["> 0"]);
}

#[test]
fn frame_sizes_and_counts_are_bounded_before_any_work() {
    expect_bad_flag("piv_huge", &["piv", "synth", "--out-dir", "p", "--width", "20000", "--height", "20000"], "--width/--height", &["needs about", "GB"]);
    expect_bad_flag("ect_frames", &["ect", "bench", "--sensor", "s.toml", "--frames", "1000000000000"], "--frames", &["needs about", "TB"]);
}

#[test]
fn nan_and_infinite_flags_are_refused_not_written() {
    expect_bad_flag("piv_dx", &["piv", "synth", "--out-dir", "p", "--dx", "NaN", "--width", "64", "--height", "64"], "--dx", &["finite"]);
    expect_bad_flag("pept_freq", &["pept", "synth", "--out", "a", "--freq", "NaN"], "--freq", &["finite"]);
    expect_bad_flag("pept_inf", &["pept", "synth", "--out", "a", "--radius-mm", "inf"], "--radius-mm", &["finite"]);
    expect_bad_flag("phantom_dx", &["piv", "phantom", "--case", "c.toml", "--truth", "t.h5", "--out", "q", "--dx", "NaN"], "--dx", &["finite"]);
    expect_bad_flag("until", &["run", "c.toml", "--until", "nan"], "--until", &["finite"]);
    expect_bad_flag("ect_noise", &["ect", "phantoms", "--sensor", "s.toml", "--out", "c.csv", "--noise", "NaN"], "--noise", &["finite"]);
    expect_bad_flag("ect_noise_neg", &["ect", "phantoms", "--sensor", "s.toml", "--out", "c.csv", "--noise", "-1"], "--noise", &[">= 0"]);
}

#[test]
fn values_that_would_spoil_an_analysis_are_refused() {
    expect_bad_flag("median", &["piv", "analyze", "a.tif", "b.tif", "--out", "v.csv", "--median-threshold", "-1"], "--median-threshold", &["> 0"]);
    expect_bad_flag("median0", &["piv", "analyze", "a.tif", "b.tif", "--out", "v.csv", "--median-threshold", "0"], "--median-threshold", &["> 0"]);
    expect_bad_flag("minstd", &["piv", "analyze", "a.tif", "b.tif", "--out", "v.csv", "--min-std", "-3"], "--min-std", &[">= 0"]);
    expect_bad_flag("maxerr", &["pept", "locate", "lors.csv", "--out", "l.csv", "--max-error-mm", "-1"], "--max-error-mm", &["> 0"]);
    expect_bad_flag("cell", &["pept", "track", "loc.csv", "--out", "t", "--cell-mm", "-10"], "--cell-mm", &["> 0"]);
}

#[test]
fn argument_errors_are_one_line_without_prefix() {
    expect_bad_flag("missing", &["pept", "synth"], "", &["--out", "required"]);
    expect_bad_flag("unknown", &["check", "x.toml", "--frobnicate"], "--frobnicate", &["unexpected argument"]);
    expect_bad_flag("value", &["piv", "synth", "--width", "wide"], "--width", &["invalid value"]);
}

#[test]
fn case_errors_have_no_prefix_and_a_file_part() {
    let path = write_case("prefix.toml", &GOOD.replace("count = 100", "count = 0"));
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab")).arg("check").arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.starts_with(&format!("{}: placement[0].count: ", path.display())), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_spoutlab")).args(["check", ""]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(!err.starts_with(':') && !err.starts_with("error"), "{err}");
}

#[test]
fn huge_domains_are_refused_with_the_estimate_before_allocating() {
    let random = GOOD.replace("size_m = [0.05, 0.015, 0.1]", "size_m = [1000.0, 1000.0, 1000.0]").replace("method = \"lattice\"", "method = \"random\"");
    expect_bad("huge_random.toml", &random, &["placement", "needs about", "TB", "random-placement grid", "memory budget"]);
    let gas = format!("{GOOD}\n[gas]\ncells = [4096, 4096, 4096]\ndt_flow_s = 5.0e-5\n");
    expect_bad("huge_gas.toml", &gas, &["gas.cells", "needs about", "gas cells", "memory budget"]);
    let many = GOOD.replace("size_m = [0.05, 0.015, 0.1]", "size_m = [1000.0, 1000.0, 1000.0]").replace("count = 100", "count = 10000000000000");
    expect_bad("huge_count.toml", &many, &["placement", "needs about", "particles"]);
    let snaps = GOOD.replace("end_s = 0.001", "end_s = 0.001\nsnapshot_every_s = 1e-12");
    expect_bad("snapshots.toml", &snaps, &["time.snapshot_every_s", "snapshots"]);
}

#[test]
fn check_refuses_what_run_refuses() {
    expect_bad("unknown_inst.toml", &format!("{GOOD}\n[instruments.sonar]\nrate = 1.0\n"), &["instruments.sonar", "unknown instrument"]);
    expect_bad("pept_field.toml", &format!("{GOOD}\n[instruments.pept]\nbogus_field = 1.0\n"), &["instruments.pept", "bogus_field"]);
}

#[test]
fn dot_dot_case_name_cannot_leave_runs() {
    expect_bad("dotdot.toml", &GOOD.replace("name = \"bad_input_probe\"", "name = \"..\""), &["name", "runs/"]);
}
