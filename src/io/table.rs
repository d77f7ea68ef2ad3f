//! Tables in delimited text files (CSV, or white-space separated columns),
//! read and written through the `csv` crate: quoting, header checks,
//! streaming, and errors that name the file, the line and the column
//! (`FILE: line L, column C (NAME): PROBLEM`, exit 2).
//!
//! Reading: [`for_each_row`] streams the rows of a file to a closure as
//! [`Row`]s with typed accessors; [`read_numeric`] collects an all-numeric
//! table. White-space separated files (the layout of many instrument
//! exports) are split on runs of blanks, which the `csv` crate does not do.
//!
//! Writing: [`TableWriter`] writes serde records (structs give the header
//! from their field names; tuples take it from [`TableWriter::header`]) to
//! a temporary file that replaces the target on [`TableWriter::finish`].
//! Floating-point fields keep a fixed format through the wrappers in
//! [`fmt`] (`Fixed::<2>(x)` writes `{:.2}`), so a file's bytes do not depend
//! on serde's float formatting.

use crate::error::InputError;
use crate::io::atomic::AtomicFile;
use anyhow::{Context, Result};
use serde::Serialize;
use std::io::Read;
use std::path::{Path, PathBuf};

/// How fields are separated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Delimiter {
    /// Commas (quotes respected).
    #[default]
    Comma,
    /// Commas if the first data line has one, else runs of white space.
    Auto,
}

/// Which line, if any, is the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Header {
    /// The first line is a header when it is not all numbers and one of its
    /// fields starts like a name (a letter or `_`).
    #[default]
    Detect,
    /// The first line is a header when its first field equals this name
    /// (case-insensitive).
    FirstField(&'static str),
    /// No header: every line is data.
    Absent,
}

/// How to read a file.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReadSpec {
    pub delimiter: Delimiter,
    pub header: Header,
}

impl ReadSpec {
    pub const fn new(delimiter: Delimiter, header: Header) -> Self {
        ReadSpec { delimiter, header }
    }
}

/// One data row, with accessors that report bad fields as [`InputError`]s
/// naming the line and the column.
pub struct Row<'a> {
    path: &'a Path,
    header: &'a [String],
    line: u64,
    fields: &'a csv::StringRecord,
}

impl<'a> Row<'a> {
    /// 1-based line number in the file.
    pub fn line(&self) -> u64 {
        self.line
    }

    pub fn len(&self) -> usize {
        self.fields.len()
    }

    pub fn is_empty(&self) -> bool {
        self.fields.is_empty()
    }

    /// The field `c` (0-based), trimmed; empty when the row is shorter.
    pub fn str(&self, c: usize) -> &'a str {
        self.fields.get(c).map(str::trim).unwrap_or("")
    }

    /// `line L, column C` (with the header's name of the column when known).
    pub fn place(&self, c: usize) -> String {
        match self.header.get(c) {
            Some(name) if !name.is_empty() => format!("line {}, column {} ({name})", self.line, c + 1),
            _ => format!("line {}, column {}", self.line, c + 1),
        }
    }

    /// An error about this row as a whole.
    pub fn error(&self, problem: impl Into<String>) -> InputError {
        InputError::new(self.path, format!("line {}", self.line), problem)
    }

    /// An error about field `c`.
    pub fn field_error(&self, c: usize, problem: impl Into<String>) -> InputError {
        InputError::new(self.path, self.place(c), problem)
    }

    /// Field `c` as a finite number.
    pub fn f64(&self, c: usize) -> Result<f64, InputError> {
        let s = self.str(c);
        let v: f64 = s.parse().map_err(|_| self.field_error(c, format!("`{s}` is not a number")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.field_error(c, format!("`{s}` is not a finite number")))
        }
    }

    /// Fields `from..` as finite numbers.
    pub fn f64s_from(&self, from: usize) -> Result<Vec<f64>, InputError> {
        (from..self.len()).map(|c| self.f64(c)).collect()
    }

    /// Require exactly `n` fields.
    pub fn expect_len(&self, n: usize) -> Result<(), InputError> {
        if self.len() == n {
            Ok(())
        } else {
            Err(self.error(format!("expected {n} columns, found {}", self.len())))
        }
    }

    /// Require at least `n` fields.
    pub fn expect_at_least(&self, n: usize) -> Result<(), InputError> {
        if self.len() >= n {
            Ok(())
        } else {
            Err(self.error(format!("expected {n} columns, found {}", self.len())))
        }
    }
}

fn read_text(path: &Path) -> Result<String, InputError> {
    let mut s = String::new();
    std::fs::File::open(path).and_then(|mut f| f.read_to_string(&mut s)).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
    Ok(s)
}

fn looks_like_header(fields: &csv::StringRecord, rule: Header) -> bool {
    match rule {
        Header::Absent => false,
        Header::FirstField(name) => fields.get(0).is_some_and(|f| f.trim().eq_ignore_ascii_case(name)),
        Header::Detect => {
            let any_text = fields.iter().any(|s| s.trim().parse::<f64>().is_err());
            let any_name = fields.iter().any(|s| s.trim().trim_matches('"').chars().next().is_some_and(|c| c.is_alphabetic() || c == '_'));
            any_text && any_name
        }
    }
}

/// Stream the data rows of a table file to `f`, in file order. Blank lines
/// and lines starting with `#` are skipped. Returns the header's names
/// (empty when there was none).
pub fn for_each_row(path: &Path, spec: ReadSpec, f: impl FnMut(&Row) -> Result<(), InputError>) -> Result<Vec<String>, InputError> {
    let text = read_text(path)?;
    for_each_row_in(path, &text, spec, f)
}

/// As [`for_each_row`] on text already in memory (`path` names it in errors).
pub fn for_each_row_in(path: &Path, text: &str, spec: ReadSpec, mut f: impl FnMut(&Row) -> Result<(), InputError>) -> Result<Vec<String>, InputError> {
    let first_data = text.lines().map(str::trim).find(|l| !l.is_empty() && !l.starts_with('#'));
    let whitespace = spec.delimiter == Delimiter::Auto && first_data.is_some_and(|l| !l.contains(','));
    let mut header: Vec<String> = Vec::new();
    let mut first = true;
    let mut handle = |line: u64, fields: &csv::StringRecord, header: &mut Vec<String>| -> Result<(), InputError> {
        if std::mem::take(&mut first) && looks_like_header(fields, spec.header) {
            *header = fields.iter().map(|s| s.trim().trim_matches('"').to_string()).collect();
            return Ok(());
        }
        f(&Row { path, header, line, fields })
    };
    if whitespace {
        let mut rec = csv::StringRecord::new();
        for (k, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            rec.clear();
            for field in line.split_whitespace() {
                rec.push_field(field);
            }
            handle(k as u64 + 1, &rec, &mut header)?;
        }
        return Ok(header);
    }
    let mut rdr = csv::ReaderBuilder::new().has_headers(false).flexible(true).comment(Some(b'#')).trim(csv::Trim::All).from_reader(text.as_bytes());
    // Line numbers from byte offsets: a record's position is where the reader
    // started looking for it, before any blank or comment lines it skipped.
    let lines: Vec<&str> = text.split('\n').collect();
    let line_starts: Vec<usize> = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
    let line_of = |byte: u64| {
        let mut k = line_starts.partition_point(|&s| s as u64 <= byte).max(1) - 1;
        while k + 1 < lines.len() && (lines[k].trim().is_empty() || lines[k].trim_start().starts_with('#')) {
            k += 1;
        }
        k as u64 + 1
    };
    let mut rec = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut rec) {
            Ok(false) => break,
            Ok(true) => {
                if rec.len() == 1 && rec.get(0).is_some_and(str::is_empty) {
                    continue;
                }
                let line = rec.position().map(|p| line_of(p.byte())).unwrap_or(0);
                handle(line, &rec, &mut header)?;
            }
            Err(e) => {
                let line = e.position().map(|p| format!("line {}", line_of(p.byte()))).unwrap_or_default();
                return Err(InputError::new(path, line, format!("not a valid CSV line: {e}")));
            }
        }
    }
    Ok(header)
}

/// An all-numeric table: its header's names (empty when there was none) and
/// its rows with the file line of each.
#[derive(Debug, Clone, Default)]
pub struct NumericTable {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub lines: Vec<u64>,
}

/// Read a table of finite numbers with at least `min_cols` columns (exactly
/// `exact_cols` when given), comma or white-space separated, header detected.
pub fn read_numeric(path: &Path, min_cols: usize, exact_cols: Option<usize>) -> Result<NumericTable, InputError> {
    let text = read_text(path)?;
    read_numeric_in(path, &text, min_cols, exact_cols)
}

/// As [`read_numeric`] on text already in memory.
pub fn read_numeric_in(path: &Path, text: &str, min_cols: usize, exact_cols: Option<usize>) -> Result<NumericTable, InputError> {
    let mut t = NumericTable::default();
    t.header = for_each_row_in(path, text, ReadSpec::new(Delimiter::Auto, Header::Detect), |row| {
        row.expect_at_least(min_cols)?;
        if let Some(n) = exact_cols {
            row.expect_len(n)?;
        }
        t.rows.push(row.f64s_from(0)?);
        t.lines.push(row.line());
        Ok(())
    })?;
    Ok(t)
}

/// Check that a header holds the `expected` names (in order, from column 0).
pub fn check_header(path: &Path, header: &[String], expected: &[&str]) -> Result<(), InputError> {
    for (c, want) in expected.iter().enumerate() {
        match header.get(c) {
            Some(h) if h.eq_ignore_ascii_case(want) => {}
            Some(h) => return Err(InputError::new(path, format!("header, column {}", c + 1), format!("expected `{want}`, found `{h}`"))),
            None => return Err(InputError::new(path, "header", format!("missing column {} `{want}`", c + 1))),
        }
    }
    Ok(())
}

/// A CSV file being written; it replaces its target on [`Self::finish`].
pub struct TableWriter {
    csv: csv::Writer<AtomicFile>,
    path: PathBuf,
}

impl TableWriter {
    /// Start writing `path` (the header comes from the first struct record,
    /// or from [`Self::header`]).
    pub fn create(path: &Path) -> Result<Self> {
        let file = AtomicFile::create(path)?;
        let csv = csv::WriterBuilder::new().has_headers(true).from_writer(file);
        Ok(TableWriter { csv, path: path.to_path_buf() })
    }

    /// Write the header line (for tuple records, or before any record).
    pub fn header<I, T>(&mut self, names: I) -> Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.csv.write_record(names).with_context(|| format!("writing {}", self.path.display()))
    }

    /// Write one serde record (a struct, a tuple or a sequence of fields).
    pub fn row<T: Serialize>(&mut self, record: &T) -> Result<()> {
        self.csv.serialize(record).with_context(|| format!("writing {}", self.path.display()))
    }

    /// Write one record of already formatted fields.
    pub fn fields<I, T>(&mut self, fields: I) -> Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.csv.write_record(fields).with_context(|| format!("writing {}", self.path.display()))
    }

    /// Flush and move the file to its target name.
    pub fn finish(self) -> Result<()> {
        let TableWriter { csv, path } = self;
        let file = csv.into_inner().map_err(|e| anyhow::anyhow!("writing {}: {}", path.display(), e.error()))?;
        file.commit()
    }
}

/// Fixed formats for floating-point fields (Display and Serialize agree).
pub mod fmt {
    use serde::{Serialize, Serializer};
    use std::fmt;

    /// `{:.P}`: P decimals.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Fixed<const P: usize>(pub f64);
    /// `{:.Pe}`: scientific with P decimals.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Sci<const P: usize>(pub f64);
    /// `{:e}`: the shortest scientific form that reads back exactly.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct SciShort(pub f64);
    /// `{}`: the shortest plain form that reads back exactly.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Plain(pub f64);

    impl<const P: usize> fmt::Display for Fixed<P> {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{:.*}", P, self.0)
        }
    }
    impl<const P: usize> fmt::Display for Sci<P> {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{:.*e}", P, self.0)
        }
    }
    impl fmt::Display for SciShort {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{:e}", self.0)
        }
    }
    impl fmt::Display for Plain {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{}", self.0)
        }
    }

    macro_rules! serialize_as_text {
        ($($t:ty),*) => {$(
            impl Serialize for $t {
                fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                    s.collect_str(self)
                }
            }
        )*};
    }
    serialize_as_text!(SciShort, Plain);
    impl<const P: usize> Serialize for Fixed<P> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.collect_str(self)
        }
    }
    impl<const P: usize> Serialize for Sci<P> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.collect_str(self)
        }
    }
}

impl<'a> Row<'a> {
    /// The header's names (empty when the table has none).
    pub fn header(&self) -> &'a [String] {
        self.header
    }

    /// Index of the header column `name` (case-insensitive), or an error
    /// naming the header line.
    pub fn column(&self, name: &str) -> Result<usize, InputError> {
        self.header.iter().position(|h| h.eq_ignore_ascii_case(name)).ok_or_else(|| InputError::new(self.path, "header", format!("no column `{name}`")))
    }
}

#[cfg(test)]
mod tests {
    use super::fmt::{Fixed, Sci, SciShort};
    use super::*;

    fn tmp(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        (d, p)
    }

    #[test]
    fn numeric_table_detects_header_and_whitespace() {
        let (_d, p) = tmp("a.csv", "# comment\nt_ms,x\n1,2.5\n\n3, 4\n");
        let t = read_numeric(&p, 2, Some(2)).unwrap();
        assert_eq!(t.header, vec!["t_ms", "x"]);
        assert_eq!(t.rows, vec![vec![1.0, 2.5], vec![3.0, 4.0]]);
        assert_eq!(t.lines, vec![3, 5]);
        let (_d, p) = tmp("b.txt", "1  2\t3\n4 5 6\n");
        let t = read_numeric(&p, 3, None).unwrap();
        assert!(t.header.is_empty());
        assert_eq!(t.rows[1], vec![4.0, 5.0, 6.0]);
    }

    #[test]
    fn errors_name_line_and_column() {
        let (_d, p) = tmp("c.csv", "a,b\n1,2\n3,x\n");
        let e = read_numeric(&p, 2, None).unwrap_err().to_string();
        assert!(e.ends_with("c.csv: line 3, column 2 (b): `x` is not a number"), "{e}");
        let (_d, p) = tmp("d.csv", "1,2\n3\n");
        let e = read_numeric(&p, 2, None).unwrap_err().to_string();
        assert!(e.ends_with("d.csv: line 2: expected 2 columns, found 1"), "{e}");
        let (_d, p) = tmp("e.csv", "1,inf\n");
        assert!(read_numeric(&p, 2, None).unwrap_err().to_string().contains("not a finite number"));
    }

    #[test]
    fn quoted_fields_and_round_trip() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("w.csv");
        let mut w = TableWriter::create(&p).unwrap();
        w.header(["label", "x", "y", "z"]).unwrap();
        w.row(&("rod, off centre", Fixed::<2>(1.005), Sci::<3>(12345.678), SciShort(0.25))).unwrap();
        w.finish().unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text, "label,x,y,z\n\"rod, off centre\",1.00,1.235e4,2.5e-1\n");
        let mut labels = Vec::new();
        let header = for_each_row(&p, ReadSpec::new(Delimiter::Comma, Header::FirstField("label")), |r| {
            labels.push(r.str(0).to_string());
            assert_eq!(r.f64(3)?, 0.25);
            Ok(())
        })
        .unwrap();
        assert_eq!(header, vec!["label", "x", "y", "z"]);
        assert_eq!(labels, vec!["rod, off centre"]);
    }

    #[test]
    fn struct_records_write_their_header() {
        #[derive(Serialize)]
        struct Rec {
            t_ms: Fixed<1>,
            n: u32,
        }
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("s.csv");
        let mut w = TableWriter::create(&p).unwrap();
        w.row(&Rec { t_ms: Fixed(0.25), n: 3 }).unwrap();
        w.finish().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "t_ms,n\n0.2,3\n");
    }
}
