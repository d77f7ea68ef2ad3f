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
