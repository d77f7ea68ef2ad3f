//! The run summary page (`report.html`): written by every run, listed in
//! the report's files, self-contained, and rendered by a headless browser
//! (Debian's Chromium, installed by `scripts/setup.sh`) with every plot
//! decoded and each instrument's scores shown.

mod common_box;
use common_box::small_box_case;
use std::path::{Path, PathBuf};
use std::process::Command;

/// 60 beads settling for 0.023 s, watched by a PEPT camera on 4 of them.
fn case_text() -> String {
    let pept = "[instruments.pept]\ncamera = \"pept_forte\"\ntracers = 4\nactivity_mbq = 2.0\nrecord_interval_s = 1.0e-3\nrandom_fraction = 0.05\nscatter_fraction = 0.10\nsample_size = 100\nfopt = \"auto\"\ncell_mm = 10.0\n";
    format!("seed = 3\n{}{pept}", small_box_case("summary_page_probe", 60, 0.023, 0.01))
}

fn scratch() -> PathBuf {
    let d = std::env::temp_dir().join(format!("spoutlab-summary-page-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn chromium() -> PathBuf {
    let found = ["chromium", "chromium-browser", "google-chrome"].iter().map(|n| Path::new("/usr/bin").join(n)).find(|p| p.exists());
    found.expect("a headless browser is needed for this test: run scripts/setup.sh (installs Debian's chromium)")
}

/// The DOM after the page's load event, as a headless Chromium serialises it.
fn rendered_dom(page: &Path) -> String {
    let profile = page.parent().unwrap().join("chromium-profile");
    let url = format!("file://{}", page.display());
    let out = Command::new(chromium())
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--virtual-time-budget=10000", "--dump-dom"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(&url)
        .output()
        .unwrap();
    assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn attr(dom: &str, name: &str) -> usize {
    let key = format!("{name}=\"");
    let at = dom.find(&key).unwrap_or_else(|| panic!("{name} not set: the page's load script did not run"));
    let rest = &dom[at + key.len()..];
    rest[..rest.find('"').unwrap()].parse().unwrap()
}

#[test]
fn every_run_writes_a_self_contained_page_that_a_browser_renders() {
    let d = scratch();
    let case = d.join("case.toml");
    std::fs::write(&case, case_text()).unwrap();
    let out = d.join("run");
    let st = Command::new(env!("CARGO_BIN_EXE_spoutlab")).args(["run", "--threads", "2", "--out"]).arg(&out).arg(&case).status().unwrap();
    assert_eq!(st.code(), Some(0));

    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let files: Vec<&str> = report["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    assert!(files.contains(&"report.html"), "the page is one of the run's files: {files:?}");
    let pngs = files.iter().filter(|f| f.ends_with(".png")).count();
    assert!(pngs >= 2, "the run drew its plots: {files:?}");

    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for outside in ["src=\"http", "href=\"http", "src=\"/", "src=\"file:", "<link"] {
        assert!(!html.contains(outside), "the page loads nothing from outside ({outside})");
    }
    assert_eq!(html.matches("<img ").count(), pngs, "every plot embedded once");

    let dom = rendered_dom(&out.join("report.html"));
    assert_eq!(attr(&dom, "data-images-total"), pngs);
    assert_eq!(attr(&dom, "data-images-loaded"), pngs, "every embedded plot decoded");
    assert!(dom.contains("id=\"instrument-pept\""), "the PEPT section is shown");
    let metrics = report["instruments"]["pept"]["metrics"].as_object().unwrap();
    let in_sample: Vec<&str> = report["instruments"]["pept"]["in_sample"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert!(metrics.len() > 3, "PEPT scored the run: {metrics:?}");
    for key in metrics.keys() {
        assert!(dom.contains(&format!("<th>{key}</th>")), "metric {key} shown");
    }
    let headline = dom.find("Scores against the truth").unwrap();
    for key in metrics.keys().filter(|k| !in_sample.contains(&k.as_str())) {
        let at = dom.find(&format!("<th>{key}</th>")).unwrap();
        assert!(at > headline, "{key} is under the scores");
    }
    assert!(dom.contains("summary_page_probe") && dom.contains(report["started_at"].as_str().unwrap()), "provenance shown");
    let _ = std::fs::remove_dir_all(&d);
}
