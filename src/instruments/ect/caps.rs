//! CAPS.csv (docs/ect.md, "Files"): one frame per line,
//! `label,c_1_2,...,c_11_12`, raw capacitances in any consistent unit; rows
//! labelled `empty` and `full` are the calibration frames; an optional
//! header line starts with `label`. Labels that hold a comma are quoted (CSV
//! quoting). `empty` and `full` may be repeated (repeated calibration
//! frames): the calibration is their mean and their spread estimates the
//! measurement noise ([`Caps::noise_lambda`]). Errors name the line, the
//! column and the pair (exit 2).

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
    for_each_row_in(path, text, ReadSpec::new(Delimiter::Comma, Header::Absent), |row| {
        let ln = row.line();
        let cols = row.len();
        if std::mem::take(&mut first) && row.str(0).eq_ignore_ascii_case("label") {
            if cols != np + 1 {
                return Err(InputError::new(
                    path,
                    format!("line {ln} (header), column {}", cols.min(np + 1) + 1),
                    format!("header has {cols} columns, expected {} (label + {np} pairs c_1_2..c_{}_{})", np + 1, electrodes - 1, electrodes),
                ));
            }
            return Ok(());
        }
        if cols != np + 1 {
            let (col, what) = if cols < np + 1 {
                (cols + 1, format!("row has {cols} columns, expected {} (label + {np} pairs): missing {} onwards", np + 1, names[cols - 1]))
            } else {
                (np + 2, format!("row has {cols} columns, expected {} (label + {np} pairs): unexpected extra value", np + 1))
            };
            return Err(InputError::new(path, format!("line {ln}, column {col}"), what));
        }
        let label = row.str(0).to_string();
        if label.is_empty() {
            return Err(InputError::new(path, format!("line {ln}, column 1"), "empty label"));
        }
        let mut v = Vec::with_capacity(np);
        for (k, name) in names.iter().enumerate() {
            let s = row.str(k + 1);
            let place = || format!("line {ln}, column {} ({name})", k + 2);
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
    Ok(Caps { labels, frames, empty: e, full: f, n_empty: er.len(), n_full: fr.len(), calib_var })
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
