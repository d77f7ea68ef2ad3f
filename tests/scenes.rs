//! The seed's scenes as cases (`docs/scenes.md`): every case file under
//! cases/ passes `spoutlab check`, and every short variant of a scene
//! starts: its stages (analysis and instruments included) build and one
//! flow step runs with the particles and the gas finite.

use spoutlab::config::load_case;
use spoutlab::sim::Simulation;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cases")
}

/// Case files under `dir` (instrument definition folders skipped).
fn cases(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n != "instruments") {
                cases(&p, out);
            }
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p);
        }
    }
}

fn scene_cases() -> Vec<PathBuf> {
    let mut all = Vec::new();
    cases(&root(), &mut all);
    all
}

#[test]
fn every_case_file_passes_check() {
    let all = scene_cases();
    assert!(all.len() >= 60, "only {} case files", all.len());
    for p in &all {
        if is_study(p) {
            // A study file: it expands, and every variant's case loads.
            let spec = spoutlab::study::spec::load(p).unwrap_or_else(|e| panic!("{e}"));
            let plan = spoutlab::study::plan::Plan::expand(p, &spec).unwrap_or_else(|e| panic!("{e}"));
            for i in 0..plan.variants.len() {
                load_case(&plan.base, &plan.overrides(i)).unwrap_or_else(|e| panic!("{} variant {i}: {e}", p.display()));
            }
            continue;
        }
        let out = Command::new(env!("CARGO_BIN_EXE_spoutlab")).arg("check").arg(p).output().unwrap();
        assert!(out.status.success(), "{}: {}", p.display(), String::from_utf8_lossy(&out.stderr));
    }
}

/// A study file (`docs/studies.md`) names a base case at its top level.
fn is_study(p: &Path) -> bool {
    let t: toml::Table = std::fs::read_to_string(p).unwrap().parse().unwrap();
    t.contains_key("base")
}

#[test]
fn every_scene_has_a_short_variant_that_starts() {
    let all = scene_cases();
    let scenes: Vec<&PathBuf> =
        all.iter().filter(|p| p.parent().and_then(|d| d.file_name()).is_some_and(|n| n.to_string_lossy().starts_with("scene_"))).collect();
    let full: Vec<&&PathBuf> = scenes.iter().filter(|p| !p.to_string_lossy().ends_with("_short.toml")).collect();
    assert_eq!(full.len(), 3 + 12 + 3 + 11, "scene A 3, B 12, C 3, D 11 cases");
    let mut failed = Vec::new();
    for p in full {
        let short = PathBuf::from(p.to_string_lossy().replace(".toml", "_short.toml"));
        let case = load_case(&short, &[]).unwrap_or_else(|e| panic!("{}: {e}", short.display()));
        let long = load_case(p, &[]).unwrap();
        assert!((case.time.end_s - 0.5).abs() < 1e-12, "{}", short.display());
        assert_eq!(case.placement[0].count, long.placement[0].count, "{}: the short variant is the same scene", short.display());
        let a = case.analysis.as_ref().expect("every scene has [analysis]");
        assert!(a.start_s < case.time.end_s);
        let mut sim = Simulation::build(&short, &case).unwrap();
        spoutlab::instruments::build_all(&short, &case).unwrap();
        let k = sim.granularity();
        if let Err(e) = sim.advance(k) {
            failed.push(format!("{}: {e}", short.display()));
            continue;
        }
        assert!((sim.time() - k as f64 * case.time.dt_coll_s).abs() < 1e-12);
        assert!(sim.dem.p.pos.iter().all(|x| x.iter().all(|v| v.is_finite())));
        let f = sim.flow.as_ref().expect("every dry scene has gas");
        assert!(f.gas.p.iter().all(|v| v.is_finite()), "{}", short.display());
        assert!(f.report.mass_balance_error.abs() < 1e-6, "{}: mass balance {}", short.display(), f.report.mass_balance_error);
    }
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}
