//! The run summary page, `report.html` (`docs/interface.md`, Run folder):
//! one self-contained HTML file beside `report.json` that shows what the
//! run was (case, provenance, overrides), each instrument's scores against
//! the truth with their units and definitions from the metrics glossary
//! ([`crate::glossary`]; in-sample scores apart from the headline ones),
//! the DEM, gas and analysis summaries, the stage timings, every plot the
//! run drew (embedded as base64 PNG, so the page can be mailed or archived
//! on its own) and the resolved case.
//!
//! The page loads nothing from outside. A small inline script marks the
//! `<body>` with `data-images-loaded` (images the browser decoded) and
//! `data-images-total` once the page has loaded, so a headless browser can
//! tell that it rendered.

use crate::glossary::{self, Entry};
use crate::io::atomic::write_atomic;
use crate::report::Report;
use anyhow::Result;
use base64::Engine;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// File name of the page in the run folder.
pub use crate::sim::run_dir::PAGE;

/// `s` with the five HTML special characters escaped.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A JSON value as a table cell: numbers to 6 significant digits (integers
/// whole), strings as they are, arrays and objects as compact JSON.
fn cell(v: &Value) -> String {
    match v {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x != 0.0 && (x.abs() >= 1e6 || x.abs() < 1e-3) {
                format!("{x:.5e}")
            } else {
                let s = format!("{x:.6}");
                let s = s.trim_end_matches('0');
                s.trim_end_matches('.').to_string()
            }
        }
        Value::String(s) => s.clone(),
        Value::Null => "—".into(),
        v => v.to_string(),
    }
}

/// The glossary entry of an instrument metric (ECT per-plane keys
/// `plane<k>_NAME` under their generic name).
fn definition<'a>(glossary: &'a BTreeMap<String, Entry>, key: &str) -> Option<&'a Entry> {
    glossary.get(key).or_else(|| {
        let rest = key.strip_prefix("plane")?;
        let k = rest.find('_')?;
        rest[..k].parse::<usize>().ok()?;
        glossary.get(&format!("plane<k>_{}", &rest[k + 1..]))
    })
}

/// Every glossary entry by key.
fn glossary_map() -> BTreeMap<String, Entry> {
    glossary::sections().into_iter().flat_map(|s| s.entries).map(|e| (e.key.clone(), e)).collect()
}

/// Rows `key | value` of the scalar members of a JSON object; nested
/// objects become their own titled tables after it.
fn object_table(page: &mut String, title: &str, v: &Value) {
    let Value::Object(map) = v else { return };
    let _ = writeln!(page, "<h3>{}</h3>\n<table>", escape(title));
    let mut nested = Vec::new();
    for (k, x) in map {
        match x {
            Value::Object(_) => nested.push((k, x)),
            _ => {
                let _ = writeln!(page, "<tr><th>{}</th><td>{}</td></tr>", escape(k), escape(&cell(x)));
            }
        }
    }
    page.push_str("</table>\n");
    for (k, x) in nested {
        object_table(page, &format!("{title}: {k}"), x);
    }
}

/// One instrument's scores: headline metrics, then the in-sample ones.
fn instrument_section(page: &mut String, name: &str, inst: &Value, glossary: &BTreeMap<String, Entry>) {
    let _ = writeln!(page, "<section class=\"instrument\" id=\"instrument-{0}\">\n<h3>{0}</h3>", escape(name));
    if let Some(t) = inst.get("runtime_s").and_then(Value::as_f64) {
        let _ = writeln!(page, "<p>Emulation and analysis: {t:.2} s wall.</p>");
    }
    let in_sample: Vec<&str> = inst.get("in_sample").and_then(Value::as_array).map(|a| a.iter().filter_map(Value::as_str).collect()).unwrap_or_default();
    let Some(Value::Object(metrics)) = inst.get("metrics") else { return };
    for (heading, keep) in [("Scores against the truth", false), ("In-sample (fitted on the same data: not a score)", true)] {
        let rows: Vec<(&String, &Value)> = metrics.iter().filter(|(k, _)| in_sample.contains(&k.as_str()) == keep).collect();
        if rows.is_empty() {
            continue;
        }
        let class = if keep { "metrics in-sample" } else { "metrics" };
        let _ = writeln!(page, "<h4>{heading}</h4>\n<table class=\"{class}\">\n<tr><th>metric</th><th>value</th><th>unit</th><th>definition</th></tr>");
        for (k, v) in rows {
            let (unit, def) = definition(glossary, k).map_or(("", ""), |e| (e.unit, e.definition.as_str()));
            let _ = writeln!(page, "<tr><th>{}</th><td>{}</td><td>{}</td><td>{}</td></tr>", escape(k), escape(&cell(v)), escape(unit), escape(def));
        }
        page.push_str("</table>\n");
    }
    if let Some(Value::Object(outside)) = inst.get("analyses") {
        outside_table(page, metrics, outside);
    }
    page.push_str("</section>\n");
}

/// The outside analyses' scores beside the built-in analysis's, metric by
/// metric (the keys any of them reports).
fn outside_table(page: &mut String, builtin: &serde_json::Map<String, Value>, outside: &serde_json::Map<String, Value>) {
    let mut keys: Vec<&String> = outside.values().filter_map(Value::as_object).flat_map(|m| m.keys()).collect();
    keys.sort();
    keys.dedup();
    page.push_str("<h4>Outside analyses on the same raw data</h4>\n<table class=\"metrics outside\">\n<tr><th>metric</th><th>built-in</th>");
    for name in outside.keys() {
        let _ = write!(page, "<th>{}</th>", escape(name));
    }
    page.push_str("</tr>\n");
    for k in keys {
        let _ = write!(page, "<tr><th>{}</th><td>{}</td>", escape(k), builtin.get(k).map_or(String::new(), |v| escape(&cell(v))));
        for m in outside.values() {
            let _ = write!(page, "<td>{}</td>", m.get(k).map_or(String::new(), |v| escape(&cell(v))));
        }
        page.push_str("</tr>\n");
    }
    page.push_str("</table>\n");
}

/// The plots among the run's files (`report.files`), embedded.
fn plots_section(page: &mut String, out_dir: &Path, files: &[String]) -> Result<()> {
    let pngs: Vec<&String> = files.iter().filter(|f| f.ends_with(".png")).collect();
    if pngs.is_empty() {
        return Ok(());
    }
    page.push_str("<h2>Plots</h2>\n<div class=\"plots\">\n");
    for f in pngs {
        let bytes = std::fs::read(out_dir.join(f))?;
        let data = base64::engine::general_purpose::STANDARD.encode(bytes);
        let _ = writeln!(page, "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{data}\"><figcaption>{0}</figcaption></figure>", escape(f));
    }
    page.push_str("</div>\n");
    Ok(())
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em;max-width:1400px}\
table{border-collapse:collapse;margin:0.5em 0 1em}th,td{border:1px solid #ccc;padding:2px 8px;text-align:left;vertical-align:top}\
th{background:#f4f4f4;font-weight:normal;font-family:monospace}td{font-family:monospace}\
.in-sample td,.in-sample th{color:#777}.warn{color:#a40}.interrupted{background:#fdd;padding:0.5em}\
.plots{display:flex;flex-wrap:wrap;gap:1em}figure{margin:0}figure img{max-width:640px;border:1px solid #ddd}\
pre{background:#f8f8f8;padding:0.5em;overflow:auto}";

const RENDER_MARK: &str = "<script>window.addEventListener('load',function(){var i=document.images,n=0;\
for(var k=0;k<i.length;k++){if(i[k].complete&&i[k].naturalWidth>0){n++;}}\
document.body.setAttribute('data-images-loaded',String(n));document.body.setAttribute('data-images-total',String(i.length));});</script>";

/// The page of `report` (whose `files` list the run's outputs, relative to
/// `out_dir`).
pub fn render(report: &Report, out_dir: &Path) -> Result<String> {
    let v = serde_json::to_value(report)?;
    let mut page = String::new();
    let title = format!("spoutlab run: {}", report.case);
    let _ = writeln!(
        page,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>",
        escape(&title)
    );
    let _ = writeln!(page, "<h1>{}</h1>", escape(&title));
    if let Some(i) = &report.interrupted {
        let _ = writeln!(
            page,
            "<p class=\"interrupted\">Interrupted by {} at t = {} s: the truth ends there and no instrument was analysed.</p>",
            escape(&i.signal),
            i.time_s
        );
    }
    let mut run = serde_json::Map::new();
    for k in ["case", "case_file", "version", "git_commit", "started_at", "seed", "threads", "wall_time_s"] {
        if let Some(x) = v.get(k) {
            run.insert(k.into(), x.clone());
        }
    }
    run.insert("overrides".into(), Value::String(if report.overrides.is_empty() { "none".into() } else { report.overrides.join(" ") }));
    object_table(&mut page, "Run", &Value::Object(run));
    for w in &report.warnings {
        let _ = writeln!(page, "<p class=\"warn\">warning: {}</p>", escape(w));
    }
    if !report.instruments.is_empty() {
        page.push_str("<h2>Instruments</h2>\n");
        let glossary = glossary_map();
        for (name, inst) in v.get("instruments").and_then(Value::as_object).into_iter().flatten() {
            instrument_section(&mut page, name, inst, &glossary);
        }
    }
    page.push_str("<h2>Simulation</h2>\n");
    for (key, title) in [("dem", "DEM"), ("gas", "Gas"), ("analysis", "Bed analysis"), ("stages_s", "Wall time per stage, s")] {
        if let Some(x) = v.get(key) {
            object_table(&mut page, title, x);
        }
    }
    plots_section(&mut page, out_dir, &report.files)?;
    page.push_str("<h2>Files</h2>\n<ul>\n");
    for f in &report.files {
        let _ = writeln!(page, "<li>{}</li>", escape(f));
    }
    page.push_str("</ul>\n<details><summary>Resolved case</summary>\n<pre>");
    page.push_str(&escape(&serde_json::to_string_pretty(&report.resolved_case)?));
    page.push_str("</pre></details>\n");
    page.push_str(RENDER_MARK);
    page.push_str("\n</body>\n</html>\n");
    Ok(page)
}

/// Write `report.html` into `out_dir` atomically.
pub fn write(report: &Report, out_dir: &Path) -> Result<()> {
    let page = render(report, out_dir)?;
    write_atomic(&out_dir.join(PAGE), page.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_characters_are_escaped() {
        assert_eq!(escape(r#"<a href="x">'b' & c</a>"#), "&lt;a href=&quot;x&quot;&gt;&#39;b&#39; &amp; c&lt;/a&gt;");
    }

    #[test]
    fn numbers_are_shown_to_six_significant_places() {
        assert_eq!(cell(&serde_json::json!(0.123456789)), "0.123457");
        assert_eq!(cell(&serde_json::json!(2.5)), "2.5");
        assert_eq!(cell(&serde_json::json!(42)), "42");
        assert_eq!(cell(&serde_json::json!(1.5e-7)), "1.50000e-7");
    }

    #[test]
    fn per_plane_ect_keys_find_their_generic_definition() {
        let g = glossary_map();
        let generic: Vec<&String> = g.keys().filter(|k| k.starts_with("plane<k>_")).collect();
        assert!(!generic.is_empty());
        let name = generic[0].trim_start_matches("plane<k>_");
        assert!(definition(&g, &format!("plane2_{name}")).is_some());
        assert!(definition(&g, &format!("planeX_{name}")).is_none());
    }

    #[test]
    fn in_sample_metrics_are_not_among_the_scores() {
        let mut r = Report { case: "c<1>".into(), ..Default::default() };
        let mut m = crate::report::Metrics::new();
        m.insert("score_a".into(), serde_json::json!(1.25));
        m.insert("fit_b".into(), serde_json::json!(0.0));
        r.instruments
            .insert("piv".into(), crate::report::InstrumentReport { runtime_s: 1.0, metrics: m, in_sample: vec!["fit_b".into()], ..Default::default() });
        let page = render(&r, Path::new(".")).unwrap();
        assert!(page.contains("<title>spoutlab run: c&lt;1&gt;</title>"));
        let scores = page.find("Scores against the truth").unwrap();
        let fitted = page.find("In-sample").unwrap();
        let a = page.find("score_a").unwrap();
        let b = page.find("fit_b").unwrap();
        assert!(scores < a && a < fitted && fitted < b, "headline score first, in-sample one after its heading");
    }
}
