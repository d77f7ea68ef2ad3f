//! CAPS.csv (interface.md): one frame per line, `label,c_1_2,...,c_11_12`,
//! raw capacitances in any consistent unit; rows labelled `empty` and `full`
//! are the calibration frames; an optional header line starts with `label`.
//! `empty` and `full` may be repeated (repeated calibration frames): the
//! calibration is their mean and their spread estimates the measurement
//! noise ([`Caps::noise_lambda`]).
//! Errors name the line and column (exit 2).

use crate::error::InputError;
use crate::io::atomic::write_atomic;
use anyhow::Result;
use std::path::Path;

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

pub fn parse(path: &Path, text: &str, electrodes: usize) -> Result<Caps, InputError> {
    let names = pair_names(electrodes);
    let np = names.len();
    let mut labels = Vec::new();
    let mut frames = Vec::new();
    let mut empty: Option<(usize, Vec<Vec<f64>>)> = None;
    let mut full: Option<(usize, Vec<Vec<f64>>)> = None;
    let mut first = true;
    for (ln0, raw) in text.lines().enumerate() {
        let ln = ln0 + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
        if first && cols[0].eq_ignore_ascii_case("label") {
            first = false;
            if cols.len() != np + 1 {
                return Err(InputError::new(
                    path,
                    format!("line {ln} (header), column {}", cols.len().min(np + 1) + 1),
                    format!("header has {} columns, expected {} (label + {np} pairs c_1_2..c_{}_{})", cols.len(), np + 1, electrodes - 1, electrodes),
                ));
            }
            continue;
        }
        first = false;
        if cols.len() != np + 1 {
            let (col, what) = if cols.len() < np + 1 {
                (cols.len() + 1, format!("row has {} columns, expected {} (label + {np} pairs): missing {} onwards", cols.len(), np + 1, names[cols.len() - 1]))
            } else {
                (np + 2, format!("row has {} columns, expected {} (label + {np} pairs): unexpected extra value", cols.len(), np + 1))
            };
            return Err(InputError::new(path, format!("line {ln}, column {col}"), what));
        }
        let label = cols[0].to_string();
        if label.is_empty() {
            return Err(InputError::new(path, format!("line {ln}, column 1"), "empty label"));
        }
        let mut v = Vec::with_capacity(np);
        for (k, s) in cols[1..].iter().enumerate() {
            let x: f64 = s.parse().map_err(|_| InputError::new(path, format!("line {ln}, column {} ({})", k + 2, names[k]), format!("not a number: `{s}`")))?;
            if !x.is_finite() {
                return Err(InputError::new(path, format!("line {ln}, column {} ({})", k + 2, names[k]), format!("not finite: `{s}`")));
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
    }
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

pub fn read(path: &Path, electrodes: usize) -> Result<Caps, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
    parse(path, &text, electrodes)
}

/// Write CAPS.csv with a header, the calibration rows first.
pub fn write(path: &Path, electrodes: usize, empty: &[f64], full: &[f64], labels: &[String], frames: &[Vec<f64>]) -> Result<()> {
    let mut s = String::from("label");
    for n in pair_names(electrodes) {
        s.push(',');
        s.push_str(&n);
    }
    s.push('\n');
    let mut row = |label: &str, v: &[f64]| {
        // Labels must not contain the separator.
        s.push_str(&label.replace(',', ";"));
        for x in v {
            s.push_str(&format!(",{x:e}"));
        }
        s.push('\n');
    };
    row("empty", empty);
    row("full", full);
    for (l, v) in labels.iter().zip(frames) {
        row(l, v);
    }
    write_atomic(path, s.as_bytes())
}
