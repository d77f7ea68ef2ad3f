//! Lines of response (LoRs): the raw data of a PEPT camera, and their file
//! form (docs/pept.md, Files): `t,x1,y1,z1,x2,y2,z2` per line, t in ms (or
//! s, named by a `t_s` header or chosen with `--time-unit s`) and positions
//! in mm, comma or white-space separated, optional header line. This is the
//! layout the `pept` Python library reads
//! (`pept.LineData(np.loadtxt(..., delimiter=",", skiprows=1))`).
//!
//! Inside the crate a LoR is SI (s, m); conversion happens only here.

use crate::error::InputError;
use crate::io::fastnum;
use crate::io::table::{self, fmt::Fixed, Delimiter, Header, ReadSpec, TableWriter};
use anyhow::Result;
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
    /// seconds (the `pept` library's convention)
    S,
    /// LoR files: from the line rate ([`detect_lor_time_unit`]), refused
    /// when ms and s are both plausible; other files: ms
    Auto,
}

impl TimeUnit {
    /// Seconds per file unit (`Auto` unresolved counts as ms).
    pub fn to_s(self) -> f64 {
        match self {
            TimeUnit::Ms | TimeUnit::Auto => 1e-3,
            TimeUnit::S => 1.0,
        }
    }

    /// Name of the time column of a LoR file in this unit.
    pub fn column(self) -> &'static str {
        match self {
            TimeUnit::Ms | TimeUnit::Auto => "t_ms",
            TimeUnit::S => "t_s",
        }
    }
}

/// Line rates a PEPT camera records, lines/s: from a weak source on an old
/// camera to a modular camera's highest.
pub const PLAUSIBLE_LOR_RATE_PER_S: [f64; 2] = [200.0, 2.0e6];

/// The time unit of headerless LoR times `t` (file units, not decreasing)
/// from the line rate each unit implies: the one unit whose rate is in
/// [`PLAUSIBLE_LOR_RATE_PER_S`], else `None` (both or neither: ambiguous).
/// The two rates differ by 1000, so rates of 2e5-2e6 lines/s in ms (or
/// 200-2000 lines/s in s) are ambiguous.
pub fn detect_lor_time_unit(t: &[f64]) -> Option<TimeUnit> {
    let span = t.last()? - t.first()?;
    if !(span > 0.0) || t.len() < 2 {
        return None;
    }
    let plausible = |rate: f64| (PLAUSIBLE_LOR_RATE_PER_S[0]..=PLAUSIBLE_LOR_RATE_PER_S[1]).contains(&rate);
    let per_unit = (t.len() - 1) as f64 / span;
    match (plausible(per_unit * 1e3), plausible(per_unit)) {
        (true, false) => Some(TimeUnit::Ms),
        (false, true) => Some(TimeUnit::S),
        _ => None,
    }
}

/// The unit of a LoR file's times: the header's, else the one asked for,
/// else (`Auto`) detected from the rate, or an error saying how to choose.
fn lor_time_unit(path: &Path, header: &[String], unit: TimeUnit, times: &[f64]) -> Result<TimeUnit, InputError> {
    let named = header_time_unit(header, TimeUnit::Auto);
    if named != TimeUnit::Auto {
        return Ok(named);
    }
    if unit != TimeUnit::Auto {
        return Ok(unit);
    }
    detect_lor_time_unit(times).ok_or_else(|| {
        let per_unit = (times.len().max(2) - 1) as f64 / (times.last().unwrap_or(&0.0) - times.first().unwrap_or(&0.0));
        InputError::new(
            path,
            "time unit",
            format!("cannot tell ms from s: {:.3e} lines/s if ms, {:.3e} if s; give --time-unit ms|s or a t_ms / t_s header", per_unit * 1e3, per_unit),
        )
    })
}

/// How every PEPT table is read: comma or white-space separated, header
/// detected (a first line that is not all numbers).
pub const READ_SPEC: ReadSpec = ReadSpec::new(Delimiter::Auto, Header::Detect);

/// Time unit named by a header's first column (`t_ms`, `t_s`), else
/// `default` (which may be `Auto`).
pub fn header_time_unit(header: &[String], default: TimeUnit) -> TimeUnit {
    match header.first().map(|s| s.to_ascii_lowercase()) {
        Some(h) if h == "t_ms" || h == "time_ms" => TimeUnit::Ms,
        Some(h) if h == "t_s" || h == "time_s" => TimeUnit::S,
        _ => default,
    }
}

/// Read a LoR file. The time unit comes from the header (`t_ms` / `t_s`)
/// when it names one, else `unit`, detected from the line rate when that
/// is `Auto` (an error when ambiguous). Every row has exactly 7 finite numbers;
/// times must not decrease; the two hits of a line must differ. Errors name
/// the line and column. A plain file (no quotes or comments) is read by the
/// parallel byte parser of [`fastnum`]; any other, or one that fails a
/// check, row by row by [`table`], which names the problem.
pub fn read_lors(path: &Path, unit: TimeUnit) -> Result<Vec<Lor>, InputError> {
    let bytes = std::fs::read(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
    let (header, mut out) = match plain_lors(&bytes) {
        Some(fast) => fast,
        None => read_lors_checked(path)?,
    };
    if out.is_empty() {
        return Err(InputError::new(path, "", "no lines of response in the file"));
    }
    let times: Vec<f64> = out.iter().map(|l| l.t).collect();
    let ts = lor_time_unit(path, &header, unit, &times)?.to_s();
    for l in out.iter_mut() {
        l.t *= ts;
    }
    Ok(out)
}

/// The lines of a plain LoR table ([`fastnum`]), times in file units,
/// when they pass the checks of [`read_lors_checked`] (else None: that
/// reader then names the line at fault).
fn plain_lors(bytes: &[u8]) -> Option<(Vec<String>, Vec<Lor>)> {
    let (header, lors) = fastnum::parse_rows(bytes, 7, |r| {
        let (p1, p2) = ([r[1] * 1e-3, r[2] * 1e-3, r[3] * 1e-3], [r[4] * 1e-3, r[5] * 1e-3, r[6] * 1e-3]);
        (p1 != p2).then_some(Lor { t: r[0], p1, p2 })
    })?;
    lors.windows(2).all(|w| w[0].t <= w[1].t).then_some((header, lors))
}

/// Read a LoR file row by row through [`table::for_each_row`], times in
/// file units, with every check naming the line and column.
fn read_lors_checked(path: &Path) -> Result<(Vec<String>, Vec<Lor>), InputError> {
    let mut out: Vec<Lor> = Vec::new();
    let mut last = f64::NEG_INFINITY;
    let header = table::for_each_row(path, READ_SPEC, |row| {
        row.expect_at_least(7)?;
        row.expect_len(7)?;
        let t = row.f64(0)?;
        let mut v = [0.0; 6];
        for (c, x) in v.iter_mut().enumerate() {
            *x = row.f64(c + 1)?;
        }
        if t < last {
            return Err(row.field_error(0, format!("time {t} goes backwards (previous {last})")));
        }
        last = t;
        let p1 = [v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3];
        let p2 = [v[3] * 1e-3, v[4] * 1e-3, v[5] * 1e-3];
        if p1 == p2 {
            return Err(row.error("both end points are the same: not a line"));
        }
        out.push(Lor { t, p1, p2 });
        Ok(())
    })?;
    Ok((header, out))
}

/// Write LoRs in the interface layout: t in ms (4 decimals), positions in mm
/// (3 decimals).
pub fn write_lors(path: &Path, lors: &[Lor]) -> Result<()> {
    write_lors_headed(path, lors, TimeUnit::Ms.column())
}

/// As [`write_lors`] with another name for the time column. The column
/// holds `t x 1e3` with 4 decimals: callers writing another unit pass the
/// lines with their times scaled to it (see [`super::synth`]).
pub fn write_lors_headed(path: &Path, lors: &[Lor], time_column: &str) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    w.header([time_column, "x1_mm", "y1_mm", "z1_mm", "x2_mm", "y2_mm", "z2_mm"])?;
    let mm = |v: f64| Fixed::<3>(v * 1e3);
    for l in lors {
        w.row(&(Fixed::<4>(l.t * 1e3), mm(l.p1[0]), mm(l.p1[1]), mm(l.p1[2]), mm(l.p2[0]), mm(l.p2[1]), mm(l.p2[2])))?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headerless_time_units_follow_the_line_rate_or_are_refused() {
        // 10,000 lines/s: 0.1 ms apart in ms (1e7/s if read as s), 1e-4 s
        // apart in s (10/s if read as ms).
        let ms: Vec<f64> = (0..50).map(|k| 0.1 * k as f64 + 3.7).collect();
        let s: Vec<f64> = ms.iter().map(|t| t * 1e-3).collect();
        assert_eq!(detect_lor_time_unit(&ms), Some(TimeUnit::Ms));
        assert_eq!(detect_lor_time_unit(&s), Some(TimeUnit::S));
        // 1,000 lines/s in s is also 1e6 lines/s in ms: ambiguous.
        let slow: Vec<f64> = (0..50).map(|k| 1e-3 * k as f64).collect();
        assert_eq!(detect_lor_time_unit(&slow), None);
        assert_eq!(detect_lor_time_unit(&[1.0, 1.0]), None);
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("l.csv");
        let text: String = s.iter().map(|t| format!("{t:.7},1,-300,2,3,300,4\n")).collect();
        std::fs::write(&p, &text).unwrap();
        let l = read_lors(&p, TimeUnit::Auto).unwrap();
        assert!((l[49].t - s[49]).abs() < 1e-12, "seconds detected: {}", l[49].t);
        assert!((read_lors(&p, TimeUnit::Ms).unwrap()[49].t - s[49] * 1e-3).abs() < 1e-15, "an explicit unit wins");
        let text: String = slow.iter().map(|t| format!("{t:.4},1,-300,2,3,300,4\n")).collect();
        std::fs::write(&p, &text).unwrap();
        let e = read_lors(&p, TimeUnit::Auto).unwrap_err().to_string();
        assert!(e.contains(": time unit: cannot tell ms from s"), "{e}");
    }

    #[test]
    fn header_names_the_unit_and_errors_name_line_and_column() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("l.csv");
        std::fs::write(&p, "t_s,x1,y1,z1,x2,y2,z2\n0.5,1,-300,2,3,300,4\n0.75,1,-300,2,3,300,5\n").unwrap();
        let l = read_lors(&p, TimeUnit::Ms).unwrap();
        assert_eq!(l.len(), 2);
        assert_eq!(l[1].t, 0.75);
        assert_eq!(l[0].p2, [3.0 * 1e-3, 300.0 * 1e-3, 4.0 * 1e-3]);
        std::fs::write(&p, "1 1 -300 2 3 300 4\n0.5 1 -300 2 3 300 4\n").unwrap();
        let e = read_lors(&p, TimeUnit::Ms).unwrap_err().to_string();
        assert!(e.ends_with("line 2, column 1: time 0.5 goes backwards (previous 1)"), "{e}");
        std::fs::write(&p, "t_ms,x1,y1,z1,x2,y2,z2\n1,1,2,3,1,2,3\n").unwrap();
        let e = read_lors(&p, TimeUnit::Ms).unwrap_err().to_string();
        assert!(e.ends_with("line 2: both end points are the same: not a line"), "{e}");
    }

    #[test]
    fn written_files_read_back() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("w.csv");
        let lors = [Lor { t: 0.0012345, p1: [0.001, -0.3, 0.002], p2: [0.0035, 0.3, -0.004] }];
        write_lors(&p, &lors).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text, "t_ms,x1_mm,y1_mm,z1_mm,x2_mm,y2_mm,z2_mm\n1.2345,1.000,-300.000,2.000,3.500,300.000,-4.000\n");
        let back = read_lors(&p, TimeUnit::S).unwrap();
        assert!((back[0].t - 0.0012345).abs() < 1e-15);
        for (a, b) in back[0].p2.iter().zip([0.0035, 0.3, -0.004]) {
            assert!((a - b).abs() < 1e-15);
        }
    }
}
