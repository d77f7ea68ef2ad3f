//! The metrics glossary, `docs/metrics.md`: every key of `report.json`'s
//! `dem` section and of each instrument's `metrics`, with its JSON type,
//! unit and definition, generated from the typed metrics structs (their
//! doc comments, through `schemars`) so that it cannot drift from the code.
//! `spoutlab glossary` prints it; a test checks the file is current.

use crate::instruments::{ect, pept, piv};
use schemars::JsonSchema;
use serde_json::Value;

/// One metric: its key in the report, JSON type, unit and definition.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub key: String,
    /// `number`, `integer`, `boolean` (`?` appended when it may be absent).
    pub ty: String,
    pub unit: &'static str,
    pub definition: String,
    /// Always scored on the data its parameters were fitted to (the
    /// definition starts "In-sample"); a metric in-sample only in some runs
    /// says when in its definition.
    pub in_sample: bool,
}

/// A group of keys: where they sit in `report.json`, and what they are.
pub struct Section {
    pub title: &'static str,
    /// Where the keys are in report.json.
    pub place: &'static str,
    pub intro: &'static str,
    pub entries: Vec<Entry>,
}

/// Units by key suffix, longest first (SI unless the name says otherwise).
const UNITS: &[(&str, &str)] = &[
    ("_ms_per_frame", "ms"),
    ("_mm_s", "mm/s"),
    ("_m_s", "m/s"),
    ("_per_s", "1/s"),
    ("_percent", "%"),
    ("_over_d", "-"),
    ("_eps_p", "-"),
    ("_mm", "mm"),
    ("_px", "px"),
    ("_kg", "kg"),
    ("_j", "J"),
    ("_m", "m"),
    ("_s", "s"),
];

/// The unit of a key from its suffix; `-` (dimensionless or a count) when
/// none applies.
pub fn unit_of(key: &str, ty: &str) -> &'static str {
    if ty.starts_with("boolean") {
        return "flag";
    }
    if ty.starts_with("integer") {
        return "count";
    }
    UNITS.iter().find(|(suffix, _)| key.ends_with(suffix)).map(|(_, u)| *u).unwrap_or("-")
}

/// The JSON type of a property schema (`number`, `integer?`, ...).
fn type_of(prop: &Value, required: bool) -> String {
    let names: Vec<&str> = match prop.get("type") {
        Some(Value::String(t)) => vec![t.as_str()],
        Some(Value::Array(a)) => a.iter().filter_map(Value::as_str).collect(),
        _ => vec!["value"],
    };
    let nullable = names.contains(&"null");
    let base = names.iter().find(|t| **t != "null").copied().unwrap_or("null");
    let optional = if nullable || !required { "?" } else { "" };
    format!("{base}{optional}")
}

/// The entries of a metrics struct `T`, keys prefixed with `prefix`, in
/// alphabetical order (as the report writes them).
pub fn entries_of<T: JsonSchema>(prefix: &str) -> Vec<Entry> {
    let schema = schemars::schema_for!(T);
    let v = schema.as_value();
    let required: Vec<&str> = v.get("required").and_then(Value::as_array).map(|a| a.iter().filter_map(Value::as_str).collect()).unwrap_or_default();
    let mut out: Vec<Entry> = v
        .get("properties")
        .and_then(Value::as_object)
        .map(|props| {
            props
                .iter()
                .map(|(k, p)| {
                    let ty = type_of(p, required.contains(&k.as_str()));
                    let definition = p.get("description").and_then(Value::as_str).unwrap_or("").split_whitespace().collect::<Vec<_>>().join(" ");
                    Entry { key: format!("{prefix}{k}"), unit: unit_of(k, &ty), in_sample: definition.starts_with("In-sample"), ty, definition }
                })
                .collect()
        })
        .unwrap_or_default();
    out.sort_by(|a, b| a.key.cmp(&b.key));
    out
}

/// Every section of the glossary, in the order of the document.
pub fn sections() -> Vec<Section> {
    vec![
        Section {
            title: "DEM",
            place: "`dem`",
            intro: "The particle stage of every run.",
            entries: entries_of::<crate::report::DemReport>(""),
        },
        Section {
            title: "PIV and DIA",
            place: "`instruments.piv.metrics`",
            intro: "Displacements against the visible truth, the wall bias, the DIA volume fraction and bed mass, the solids flux (`docs/piv.md`). Only `pairs` when no pair was recorded.",
            entries: entries_of::<piv::score::PivMetrics>(""),
        },
        Section {
            title: "PEPT",
            place: "`instruments.pept.metrics`",
            intro: "Emulation, Birmingham location, track, velocities and maps against the truth (`docs/pept.md`). Only `lors` (0) when fewer than two tracer samples were recorded.",
            entries: entries_of::<pept::score::PeptMetrics>(""),
        },
        Section {
            title: "ECT, whole instrument",
            place: "`instruments.ect.metrics`",
            intro: "The field model, throughput and the scores pooled over the planes (`docs/ect.md`).",
            entries: entries_of::<ect::score::EctMetrics>(""),
        },
        Section {
            title: "ECT, per plane",
            place: "`instruments.ect.metrics`, `plane<k>_` + key",
            intro: "One set per sensor plane, k = 1, 2, ... in the order of `planes_m`; eps_p is the solids volume fraction. A score with no finite value is left out.",
            entries: entries_of::<ect::score::PlaneMetrics>("plane<k>_"),
        },
    ]
}

/// `docs/metrics.md`.
pub fn markdown() -> String {
    let mut s = String::from(
        "# Metrics\n\n\
         Every key of `report.json`'s `dem` section and of each instrument's\n\
         `metrics` (`docs/interface.md`), with its JSON type, unit and definition.\n\
         Generated from the code by `spoutlab glossary > docs/metrics.md`; a test\n\
         checks that this file is current. Type `?`: the key may be absent (or\n\
         null when not finite). Unit `-`: dimensionless. Equation numbers refer\n\
         to `docs/model.md` and the instruments' documents.\n\n\
         An **in-sample** metric is scored on the data its parameters were\n\
         fitted to, so it is zero or optimistic by construction: it is listed\n\
         in the instrument's `in_sample` array in `report.json` and never shown\n\
         as a headline score.\n",
    );
    for sec in sections() {
        s.push_str(&format!("\n## {}\n\nIn {}. {}\n\n| key | type | unit | definition |\n|---|---|---|---|\n", sec.title, sec.place, sec.intro));
        for e in &sec.entries {
            let mark = if e.in_sample { " **(in-sample)**" } else { "" };
            s.push_str(&format!("| `{}` | {} | {} | {}{} |\n", e.key, e.ty, e.unit, e.definition.replace('|', "\\|"), mark));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_follow_the_key_suffix() {
        assert_eq!(unit_of("flux_rms_m_s", "number"), "m/s");
        assert_eq!(unit_of("velocity_rms_3d_mm_s", "number"), "mm/s");
        assert_eq!(unit_of("location_rms_x_mm", "number"), "mm");
        assert_eq!(unit_of("forward_solve_ms_per_frame", "number?"), "ms");
        assert_eq!(unit_of("lor_rate_per_s", "number"), "1/s");
        assert_eq!(unit_of("locate_s", "number"), "s");
        assert_eq!(unit_of("map_xz_coverage", "number"), "-");
        assert_eq!(unit_of("lors", "integer"), "count");
        assert_eq!(unit_of("dia_self_calibrated", "boolean"), "flag");
    }

    #[test]
    fn every_reported_key_is_defined_once() {
        for sec in sections() {
            assert!(!sec.entries.is_empty(), "{}", sec.title);
            for e in &sec.entries {
                assert!(e.definition.len() > 10, "{}: `{}` has no definition", sec.title, e.key);
            }
            let mut keys: Vec<&str> = sec.entries.iter().map(|e| e.key.as_str()).collect();
            keys.dedup();
            assert_eq!(keys.len(), sec.entries.len(), "{}", sec.title);
        }
    }

    #[test]
    fn glossary_types_match_what_the_report_writes() {
        // Counts are integers and flags booleans in report.json; the scores
        // of a run without pairs are absent.
        let piv = entries_of::<piv::score::PivMetrics>("");
        let ty = |k: &str| piv.iter().find(|e| e.key == k).map(|e| e.ty.clone());
        assert_eq!(ty("pairs").as_deref(), Some("integer"));
        assert_eq!(ty("dia_self_calibrated").as_deref(), Some("boolean?"));
        assert_eq!(ty("piv_rms_px").as_deref(), Some("number?"));
        let in_sample: Vec<String> = piv.iter().filter(|e| e.in_sample).map(|e| e.key.clone()).collect();
        assert_eq!(in_sample, ["dia_b_adjusted", "dia_bed_mass_error"], "always in-sample");
        let s = piv::score::RunSamples::default();
        let full = piv::score::PivMetrics {
            pairs: 2,
            scores: Some(piv::score::PairMetrics {
                vectors: piv::score::VectorMetrics::new(&s, 1e-3, 1e4),
                wall: piv::score::WallBiasMetrics::new(&s, 1e-3, 1e4),
                dia: piv::score::DiaMetrics::new(
                    &piv::score::DiaConversion { a: 1.0, b: 1.0, self_calibrated: true, b_adjusted: 1.0 },
                    &[0.1],
                    &[0.1],
                    1.0,
                    0.0,
                    0.0,
                ),
                flux: piv::score::FluxMetrics::new(&[0.0], &[0.0]),
                wet: piv::score::WetDiaMetrics::of(&[&[0.0, 0.01, 0.02, 0.04]], &[0.3, 0.28, 0.25, 0.2], &[0.3, 0.3, 0.3, 0.3], 1.0, 2.0),
            }),
        };
        let written: Vec<String> = crate::report::metrics_of(&full).keys().cloned().collect();
        let listed: Vec<String> = piv.iter().map(|e| e.key.clone()).collect();
        assert_eq!(written, listed, "the glossary lists exactly the keys the report writes");
        let ect = entries_of::<ect::score::PlaneMetrics>("plane<k>_");
        assert!(ect.iter().any(|e| e.key == "plane<k>_frames" && e.ty == "integer?"));
    }
}
