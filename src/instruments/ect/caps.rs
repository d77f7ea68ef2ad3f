//! CAPS.csv (docs/ect.md, "Files"): one frame per line,
//! `label,c_1_2,...,c_11_12`, raw capacitances in any consistent unit; rows
//! labelled `empty` and `full` are the calibration frames; an optional
//! header line starts with `label`. Labels that hold a comma are quoted (CSV
//! quoting). `empty` and `full` may be repeated (repeated calibration
//! frames): the calibration is their mean and their spread estimates the
//! measurement noise ([`Caps::noise_lambda`]). Errors name the line, the
//! column and the pair (exit 2).
//!
//! The timed layout ([`write_timed`], `ect/caps_plane<k>_timed.csv` of a
//! run) carries the units in its header and the time as a column:
//! `label,t_s,c_1_2_pF,...`, the calibration rows with an empty `t_s`. The
//! reader takes both: a header whose second column is `t_s` selects the
//! timed layout, and a pair column may carry a unit suffix (`c_1_2_pF`),
//! the same on every pair.

use crate::error::InputError;
use crate::io::table::{for_each_row_in, Delimiter, Header, ReadSpec, TableWriter};
use anyhow::Result;
use std::path::Path;

/// The frames and calibration of a CAPS.csv.
#[derive(Debug, Clone)]
pub struct Caps {
    pub labels: Vec<String>,
    pub frames: Vec<Vec<f64>>,
    /// Calibration frames: the mean of the `empty` (`full`) rows.
    pub empty: Vec<f64>,
    pub full: Vec<f64>,
    /// Number of `empty` and `full` rows.
    pub n_empty: usize,
    pub n_full: usize,
    /// Pooled per-pair sample variance of the repeated calibration rows
    /// (raw units^2); None with a single row of each.
    pub calib_var: Option<Vec<f64>>,
    /// Time of each frame, s (timed layout only; None otherwise).
    pub times: Option<Vec<f64>>,
    /// Unit of the capacitances named by the header (`pF` of `c_1_2_pF`), if any.
    pub unit: Option<String>,
}

impl Caps {
    /// Noise per pair in normalised capacitance, sigma_m / (C_H - C_L)_m,
    /// from the spread of repeated calibration rows (None without repeats).
    pub fn noise_lambda(&self) -> Option<Vec<f64>> {
        self.calib_var.as_ref().map(|v| v.iter().zip(self.empty.iter().zip(&self.full)).map(|(v, (l, h))| v.sqrt() / (h - l).abs()).collect())
    }
}

/// Column name of pair m (0-based) for `n` electrodes: c_i_j.
pub fn pair_names(n: usize) -> Vec<String> {
    let mut v = Vec::new();
    for i in 1..=n {
        for j in i + 1..=n {
            v.push(format!("c_{i}_{j}"));
        }
    }
    v
}

/// Calibration rows of one kind: the line of the first and the values of all.
type CalibrationRows = Option<(u64, Vec<Vec<f64>>)>;

/// Parse CAPS.csv text (`path` names it in errors) for `electrodes` electrodes.
pub fn parse(path: &Path, text: &str, electrodes: usize) -> Result<Caps, InputError> {
    let names = pair_names(electrodes);
    let np = names.len();
    let mut labels = Vec::new();
    let mut frames = Vec::new();
    let mut empty: CalibrationRows = None;
    let mut full: CalibrationRows = None;
    let mut first = true;
    // Columns before the pairs: the label, and `t_s` in the timed layout.
    let mut lead = 1;
    let mut unit: Option<String> = None;
    let mut times: Vec<f64> = Vec::new();
    for_each_row_in(path, text, ReadSpec::new(Delimiter::Comma, Header::Absent), |row| {
        let ln = row.line();
        let cols = row.len();
        if std::mem::take(&mut first) && row.str(0).eq_ignore_ascii_case("label") {
            let fields: Vec<&str> = (0..cols).map(|k| row.str(k)).collect();
            (lead, unit) = header_layout(path, ln, &fields, &names)?;
            return Ok(());
        }
        let width = lead + np;
        if cols != width {
            let what = if lead == 2 { "label, t_s" } else { "label" };
            let (col, what) = if cols < width {
                let missing = if cols < lead { "t_s".to_string() } else { names[cols - lead].clone() };
                (cols + 1, format!("row has {cols} columns, expected {width} ({what} + {np} pairs): missing {missing} onwards"))
            } else {
                (width + 1, format!("row has {cols} columns, expected {width} ({what} + {np} pairs): unexpected extra value"))
            };
            return Err(InputError::new(path, format!("line {ln}, column {col}"), what));
        }
        let label = row.str(0).to_string();
        if label.is_empty() {
            return Err(InputError::new(path, format!("line {ln}, column 1"), "empty label"));
        }
        let calibration = label == "empty" || label == "full";
        if lead == 2 && !calibration {
            let s = row.str(1);
            let t: f64 = s.parse().map_err(|_| InputError::new(path, format!("line {ln}, column 2 (t_s)"), format!("not a number: `{s}`")))?;
            if !t.is_finite() {
                return Err(InputError::new(path, format!("line {ln}, column 2 (t_s)"), format!("not finite: `{s}`")));
            }
            times.push(t);
        }
        let mut v = Vec::with_capacity(np);
        for (k, name) in names.iter().enumerate() {
            let s = row.str(k + lead);
            let place = || format!("line {ln}, column {} ({name})", k + lead + 1);
            let x: f64 = s.parse().map_err(|_| InputError::new(path, place(), format!("not a number: `{s}`")))?;
            if !x.is_finite() {
                return Err(InputError::new(path, place(), format!("not finite: `{s}`")));
            }
            v.push(x);
        }
        match label.as_str() {
            "empty" | "full" => {
                let slot = if label == "empty" { &mut empty } else { &mut full };
                match slot {
                    Some((_, rows)) => rows.push(v),
                    None => *slot = Some((ln, vec![v])),
                }
            }
            _ => {
                labels.push(label);
                frames.push(v);
            }
        }
        Ok(())
    })?;
    let (el, er) = empty.ok_or_else(|| InputError::new(path, "row `empty`", "missing: no row labelled `empty` (the empty-sensor calibration frame)"))?;
    let (fl, fr) = full.ok_or_else(|| InputError::new(path, "row `full`", "missing: no row labelled `full` (the full-sensor calibration frame)"))?;
    let mean = |rows: &[Vec<f64>]| (0..np).map(|k| rows.iter().map(|r| r[k]).sum::<f64>() / rows.len() as f64).collect::<Vec<f64>>();
    let (e, f) = (mean(&er), mean(&fr));
    let dof = er.len() + fr.len() - 2;
    let calib_var = if dof > 0 {
        Some(
            (0..np)
                .map(|k| (er.iter().map(|r| (r[k] - e[k]).powi(2)).sum::<f64>() + fr.iter().map(|r| (r[k] - f[k]).powi(2)).sum::<f64>()) / dof as f64)
                .collect(),
        )
    } else {
        None
    };
    for k in 0..np {
        if f[k] == e[k] {
            return Err(InputError::new(
                path,
                format!("line {fl} (full), column {} ({})", k + 2, names[k]),
                format!("full equals empty (line {el}) on this pair: {} (cannot normalise)", f[k]),
            ));
        }
    }
    if frames.is_empty() {
        return Err(InputError::new(path, "", "no frames to reconstruct (only calibration rows)"));
    }
    let times = (lead == 2).then_some(times);
    Ok(Caps { labels, frames, empty: e, full: f, n_empty: er.len(), n_full: fr.len(), calib_var, times, unit })
}

/// The layout a header line names: the number of columns before the pairs
/// (1: `label`; 2: `label,t_s`) and the unit suffix of the pair columns.
fn header_layout(path: &Path, ln: u64, fields: &[&str], names: &[String]) -> Result<(usize, Option<String>), InputError> {
    let np = names.len();
    let lead = if fields.get(1).is_some_and(|f| f.eq_ignore_ascii_case("t_s")) { 2 } else { 1 };
    let expected = if lead == 2 { "label, t_s" } else { "label" };
    if fields.len() != lead + np {
        return Err(InputError::new(
            path,
            format!("line {ln} (header), column {}", fields.len().min(lead + np) + 1),
            format!("header has {} columns, expected {} ({expected} + {np} pairs c_1_2..{})", fields.len(), lead + np, names[np - 1]),
        ));
    }
    let mut unit: Option<String> = None;
    for (k, name) in names.iter().enumerate() {
        let f = fields[k + lead];
        let suffix = match f.strip_prefix(name.as_str()) {
            Some("") => None,
            Some(rest) if rest.starts_with('_') && rest.len() > 1 => Some(rest[1..].to_string()),
            _ => return Err(InputError::new(path, format!("line {ln} (header), column {}", k + lead + 1), format!("`{f}` should be {name} (or {name}_UNIT)"))),
        };
        if k == 0 {
            unit = suffix;
        } else if suffix != unit {
            return Err(InputError::new(
                path,
                format!("line {ln} (header), column {}", k + lead + 1),
                format!("`{f}`: unit differs from the first pair's ({unit:?})"),
            ));
        }
    }
    Ok((lead, unit))
}

/// Write the timed layout: `label,t_s,c_1_2_UNIT,...`, the calibration rows
/// first (empty `t_s`), then one row per frame with its time (s); values as
/// in [`write()`].
#[allow(clippy::too_many_arguments)]
pub fn write_timed(
    path: &Path,
    electrodes: usize,
    unit: &str,
    empty: &[f64],
    full: &[f64],
    labels: &[String],
    times: &[f64],
    frames: &[Vec<f64>],
) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    w.header(["label".to_string(), "t_s".to_string()].into_iter().chain(pair_names(electrodes).into_iter().map(|n| format!("{n}_{unit}"))))?;
    let calib = [("empty", None, empty), ("full", None, full)];
    let rows = calib.into_iter().chain(labels.iter().zip(times).zip(frames).map(|((l, t), f)| (l.as_str(), Some(*t), f.as_slice())));
    let mut fields: Vec<String> = Vec::new();
    for (label, t, values) in rows {
        fields.clear();
        fields.push(label.to_string());
        fields.push(t.map(|t| format!("{t}")).unwrap_or_default());
        fields.extend(values.iter().map(|x| format!("{x:e}")));
        w.fields(&fields)?;
    }
    w.finish()
}

/// Read a CAPS.csv for `electrodes` electrodes.
pub fn read(path: &Path, electrodes: usize) -> Result<Caps, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
    parse(path, &text, electrodes)
}

/// Write CAPS.csv with a header, the calibration rows first; values in the
/// shortest scientific form that reads back exactly.
pub fn write(path: &Path, electrodes: usize, empty: &[f64], full: &[f64], labels: &[String], frames: &[Vec<f64>]) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    w.header(std::iter::once("label".to_string()).chain(pair_names(electrodes)))?;
    let rows = [("empty", empty), ("full", full)].into_iter().chain(labels.iter().map(String::as_str).zip(frames.iter().map(Vec::as_slice)));
    let mut fields: Vec<String> = Vec::new();
    for (label, values) in rows {
        fields.clear();
        fields.push(label.to_string());
        fields.extend(values.iter().map(|x| format!("{x:e}")));
        w.fields(&fields)?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timed_layout_carries_units_and_times_and_reads_back() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("caps_timed.csv");
        let row = |v: f64| vec![v; 3];
        let labels = ["f00000_t0.0125".to_string(), "f00001_t0.0250".to_string()];
        write_timed(&p, 3, "pF", &row(1.0), &row(2.0), &labels, &[0.0125, 0.025], &[row(1.25), row(1.75)]).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(
            text,
            "label,t_s,c_1_2_pF,c_1_3_pF,c_2_3_pF\nempty,,1e0,1e0,1e0\nfull,,2e0,2e0,2e0\nf00000_t0.0125,0.0125,1.25e0,1.25e0,1.25e0\nf00001_t0.0250,0.025,1.75e0,1.75e0,1.75e0\n"
        );
        let c = read(&p, 3).unwrap();
        assert_eq!(c.times, Some(vec![0.0125, 0.025]));
        assert_eq!(c.unit.as_deref(), Some("pF"));
        assert_eq!((c.labels, c.frames), (labels.to_vec(), vec![row(1.25), row(1.75)]));
        assert_eq!((c.empty, c.full), (row(1.0), row(2.0)));
    }

    #[test]
    fn timed_layout_errors_name_the_column() {
        let p = Path::new("c.csv");
        let head = "label,t_s,c_1_2_pF,c_1_3_pF,c_2_3_pF\nempty,,1,1,1\nfull,,2,2,2\n";
        let e = parse(p, &format!("{head}f0,x,1.5,1.5,1.5\n"), 3).unwrap_err();
        assert_eq!(e.to_string(), "c.csv: line 4, column 2 (t_s): not a number: `x`");
        let e = parse(p, "label,t_s,c_1_2_pF,c_1_3_fF,c_2_3_pF\n", 3).unwrap_err();
        assert!(e.to_string().starts_with("c.csv: line 1 (header), column 4: `c_1_3_fF`: unit differs"), "{e}");
        let e = parse(p, "label,t_s,c_1_2,c_2_3,c_1_3\n", 3).unwrap_err();
        assert!(e.field.ends_with("column 4"), "{e}");
        let e = parse(p, &format!("{head}f0,0.1,1.5,1.5\n"), 3).unwrap_err();
        assert!(e.to_string().contains("missing c_2_3 onwards"), "{e}");
        // the plain layout still reads, without times
        let c = parse(p, "label,c_1_2,c_1_3,c_2_3\nempty,1,1,1\nfull,2,2,2\nf0,1.5,1.5,1.5\n", 3).unwrap();
        assert_eq!((c.times, c.unit), (None, None));
    }

    #[test]
    fn labels_with_commas_round_trip_quoted() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("caps.csv");
        let row = |v: f64| vec![v; 3];
        write(&p, 3, &row(1.0), &row(2.0), &["disc at (0.5R,0)".to_string()], &[row(1.5)]).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text, "label,c_1_2,c_1_3,c_2_3\nempty,1e0,1e0,1e0\nfull,2e0,2e0,2e0\n\"disc at (0.5R,0)\",1.5e0,1.5e0,1.5e0\n");
        let c = read(&p, 3).unwrap();
        assert_eq!(c.labels, vec!["disc at (0.5R,0)"]);
        assert_eq!(c.frames, vec![row(1.5)]);
        assert!(c.calib_var.is_none());
    }
}
