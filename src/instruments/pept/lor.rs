//! Lines of response (LoRs): the raw data of a PEPT camera, and their CSV
//! form (`interface.md`): `t,x1,y1,z1,x2,y2,z2` per line, t in ms and
//! positions in mm, comma or white-space separated, optional header line.
//! This is the layout the public `pept` Python library reads
//! (`pept.LineData(np.loadtxt(..., delimiter=",", skiprows=1))`).
//!
//! Inside the crate a LoR is SI (s, m); conversion happens only here.

use crate::error::InputError;
use crate::io::atomic::write_atomic;
use anyhow::Result;
use std::fmt::Write as _;
use std::path::Path;

/// One line of response: time stamp (s) and the two detector hits (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lor {
    pub t: f64,
    pub p1: [f64; 3],
    pub p2: [f64; 3],
}

/// Unit of a time column in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum TimeUnit {
    /// milliseconds (the interface default)
    #[default]
    Ms,
    /// seconds (the `pept` library's and the peer generator's convention)
    S,
}

impl TimeUnit {
    /// Seconds per file unit.
    pub fn to_s(self) -> f64 {
        match self {
            TimeUnit::Ms => 1e-3,
            TimeUnit::S => 1.0,
        }
    }
}

/// Split a data line on commas (when it has any) or white space.
pub fn split_fields(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(|s| s.trim()).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// A numeric table read from a CSV / white-space file: rows of finite
/// numbers, with the header's names (empty when there was none) and the
/// 1-based file line of each row.
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub lines: Vec<usize>,
}

/// Read a numeric table with at least `min_cols` columns (exactly
/// `exact_cols` when given). A first non-empty line that does not parse as
/// numbers is the header; `#` lines and blank lines are skipped. Any short
/// row, text in a number or non-finite value is an [`InputError`] naming the
/// line and column.
pub fn read_table(path: &Path, min_cols: usize, exact_cols: Option<usize>) -> Result<Table, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
    parse_table_text(path, &text, min_cols, exact_cols)
}

pub fn parse_table_text(path: &Path, text: &str, min_cols: usize, exact_cols: Option<usize>) -> Result<Table, InputError> {
    let mut header = Vec::new();
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    let mut first = true;
    for (k, raw) in text.lines().enumerate() {
        let lineno = k + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let f = split_fields(line);
        if first {
            first = false;
            if f.iter().any(|s| s.parse::<f64>().is_err()) && f.iter().any(|s| s.chars().next().is_some_and(|c| c.is_alphabetic() || c == '_')) {
                header = f.iter().map(|s| s.trim_matches('"').to_string()).collect();
                continue;
            }
        }
        if f.len() < min_cols {
            return Err(InputError::new(path, format!("line {lineno}"), format!("expected {min_cols} columns, found {}", f.len())));
        }
        if let Some(n) = exact_cols {
            if f.len() != n {
                return Err(InputError::new(path, format!("line {lineno}"), format!("expected {n} columns, found {}", f.len())));
            }
        }
        let mut row = Vec::with_capacity(f.len());
        for (c, s) in f.iter().enumerate() {
            let v: f64 = s.parse().map_err(|_| InputError::new(path, format!("line {lineno}, column {}", c + 1), format!("`{s}` is not a number")))?;
            if !v.is_finite() {
                return Err(InputError::new(path, format!("line {lineno}, column {}", c + 1), format!("`{s}` is not a finite number")));
            }
            row.push(v);
        }
        rows.push(row);
        lines.push(lineno);
    }
    Ok(Table { header, rows, lines })
}

/// Time unit named by a header's first column (`t_ms`, `t_s`), else `default`.
pub fn header_time_unit(header: &[String], default: TimeUnit) -> TimeUnit {
    match header.first().map(|s| s.to_ascii_lowercase()) {
        Some(h) if h == "t_ms" || h == "time_ms" => TimeUnit::Ms,
        Some(h) if h == "t_s" || h == "time_s" => TimeUnit::S,
        _ => default,
    }
}

/// Read a LoR file. The time unit comes from the header (`t_ms` / `t_s`)
/// when it names one, else `unit`. Times must not decrease.
pub fn read_lors(path: &Path, unit: TimeUnit) -> Result<Vec<Lor>, InputError> {
    let tab = read_table(path, 7, Some(7))?;
    let unit = header_time_unit(&tab.header, unit);
    let ts = unit.to_s();
    let mut out = Vec::with_capacity(tab.rows.len());
    let mut last = f64::NEG_INFINITY;
    for (r, &ln) in tab.rows.iter().zip(&tab.lines) {
        let t = r[0] * ts;
        if t < last {
            return Err(InputError::new(path, format!("line {ln}, column 1"), format!("time {} goes backwards (previous {})", r[0], last / ts)));
        }
        last = t;
        let p1 = [r[1] * 1e-3, r[2] * 1e-3, r[3] * 1e-3];
        let p2 = [r[4] * 1e-3, r[5] * 1e-3, r[6] * 1e-3];
        if p1 == p2 {
            return Err(InputError::new(path, format!("line {ln}"), "both end points are the same: not a line"));
        }
        out.push(Lor { t, p1, p2 });
    }
    if out.is_empty() {
        return Err(InputError::new(path, "", "no lines of response in the file"));
    }
    Ok(out)
}

/// Write LoRs in the interface layout (t in ms, positions in mm).
pub fn write_lors(path: &Path, lors: &[Lor]) -> Result<()> {
    let mut s = String::with_capacity(lors.len() * 64 + 64);
    s.push_str("t_ms,x1_mm,y1_mm,z1_mm,x2_mm,y2_mm,z2_mm\n");
    for l in lors {
        let _ = writeln!(
            s,
            "{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
            l.t * 1e3,
            l.p1[0] * 1e3,
            l.p1[1] * 1e3,
            l.p1[2] * 1e3,
            l.p2[0] * 1e3,
            l.p2[1] * 1e3,
            l.p2[2] * 1e3
        );
    }
    write_atomic(path, s.as_bytes())
}
