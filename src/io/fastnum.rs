//! A fast reader for big all-numeric tables with a fixed column count (LoR
//! files: docs/interface.md, "Bulk outputs"): one pass over the bytes, each
//! number parsed where it starts by `fast-float2` (the Eisel-Lemire
//! algorithm of the standard library's `str::parse`, on bytes and a prefix
//! at a time, so no field splitting, UTF-8 check or allocation per line),
//! blocks of lines in parallel, rows in file order.
//!
//! It is an accelerator, not a second grammar: it accepts only the plain
//! layout (an optional header line, then lines of exactly `cols` finite
//! numbers separated by commas or by blanks, blank lines allowed) and
//! returns `None` for anything else (quotes, comments after the first
//! line, a short or long row, a field that is not a finite number), so that
//! the caller reads the file with [`crate::io::table`], which accepts what
//! it accepts and reports `FILE: line N, column C: PROBLEM`.

use rayon::prelude::*;

/// Bytes per parallel block (at least; blocks end at a line end).
const BLOCK_BYTES: usize = 1 << 18;

fn is_blank(b: u8) -> bool {
    b == b' ' || b == b'\t' || b == b'\r'
}

fn skip_blanks(s: &[u8]) -> (&[u8], usize) {
    let n = s.iter().take_while(|&&b| is_blank(b)).count();
    (&s[n..], n)
}

/// Parse one line of `cols` numbers onto `out`; None when it is not one.
fn parse_line(line: &[u8], cols: usize, comma: bool, out: &mut Vec<f64>) -> Option<()> {
    let (mut s, _) = skip_blanks(line);
    for c in 0..cols {
        let (v, n) = fast_float2::parse_partial::<f64, _>(s).ok()?;
        if n == 0 || !v.is_finite() {
            return None;
        }
        out.push(v);
        let (rest, blanks) = skip_blanks(&s[n..]);
        s = rest;
        if c + 1 < cols {
            if comma {
                s = skip_blanks(s.strip_prefix(b",")?).0;
            } else if blanks == 0 {
                return None;
            }
        }
    }
    s.is_empty().then_some(())
}

/// The rows of `block` made by `row` from each line's numbers, blank lines
/// skipped.
fn parse_block<T>(block: &[u8], cols: usize, comma: bool, row: &(impl Fn(&[f64]) -> Option<T> + Sync)) -> Option<Vec<T>> {
    let mut out = Vec::with_capacity(block.iter().filter(|&&b| b == b'\n').count() + 1);
    let mut buf = Vec::with_capacity(cols);
    for line in block.split(|&b| b == b'\n') {
        if line.iter().all(|&b| is_blank(b)) {
            continue;
        }
        buf.clear();
        parse_line(line, cols, comma, &mut buf)?;
        out.push(row(&buf)?);
    }
    Some(out)
}

/// The names of a header line (trimmed, quotes removed), when it is one by
/// the rule of [`crate::io::table::Header::Detect`]: not all numbers and a
/// field that starts like a name.
fn header_names(line: &[u8], comma: bool) -> Option<Vec<String>> {
    let text = std::str::from_utf8(line).ok()?;
    let fields: Vec<&str> = if comma { text.split(',').map(str::trim).collect() } else { text.split_whitespace().collect() };
    let any_text = fields.iter().any(|s| s.parse::<f64>().is_err());
    let any_name = fields.iter().any(|s| s.trim_matches('"').chars().next().is_some_and(|c| c.is_alphabetic() || c == '_'));
    (any_text && any_name).then(|| fields.iter().map(|s| s.trim_matches('"').to_string()).collect())
}

/// Split `text` into blocks of about [`BLOCK_BYTES`] that end at line ends.
fn blocks(text: &[u8]) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut rest = text;
    while rest.len() > BLOCK_BYTES {
        match rest[BLOCK_BYTES..].iter().position(|&b| b == b'\n') {
            Some(k) => {
                let (a, b) = rest.split_at(BLOCK_BYTES + k + 1);
                out.push(a);
                rest = b;
            }
            None => break,
        }
    }
    out.push(rest);
    out
}

/// Read an all-numeric table of exactly `cols` columns, comma separated
/// when its first line holds a comma, else blank separated, with an
/// optional header line: the header's names (empty when the first line is
/// data) and `row(numbers)` of every data line in file order. None for
/// anything outside that plain layout, or when `row` returns None.
pub fn parse_rows<T: Send>(text: &[u8], cols: usize, row: impl Fn(&[f64]) -> Option<T> + Sync) -> Option<(Vec<String>, Vec<T>)> {
    if cols == 0 || text.contains(&b'"') || text.contains(&b'#') {
        return None;
    }
    let start = text.iter().position(|&b| !(is_blank(b) || b == b'\n'))?;
    let text = &text[start..];
    let first_end = text.iter().position(|&b| b == b'\n').unwrap_or(text.len());
    let first = &text[..first_end];
    let comma = first.contains(&b',');
    let mut probe = Vec::with_capacity(cols);
    let (header, body) = if parse_line(first, cols, comma, &mut probe).is_some() {
        (Vec::new(), text)
    } else {
        (header_names(first, comma)?, &text[(first_end + 1).min(text.len())..])
    };
    let parts: Vec<Option<Vec<T>>> = blocks(body).into_par_iter().map(|b| parse_block(b, cols, comma, &row)).collect();
    let mut rows = Vec::with_capacity(parts.iter().map(|p| p.as_ref().map_or(0, Vec::len)).sum());
    for p in parts {
        rows.extend(p?);
    }
    Some((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// The fast parse of one field: Some only when it takes the whole text.
    fn fast(s: &str) -> Option<f64> {
        let mut v = Vec::new();
        parse_line(s.as_bytes(), 1, true, &mut v).map(|_| v[0])
    }

    #[test]
    fn numbers_parse_to_the_same_f64_as_std() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(15);
        let mut cases: Vec<String> = [
            "0",
            "-0",
            "+1",
            "1.",
            ".5",
            "-.5",
            "1e5",
            "1E+05",
            "1e-5",
            "-2.5e-3",
            "1e308",
            "2e308",
            "1e-400",
            "4.9e-324",
            "2.2250738585072011e-308",
            "0.1",
            "3.141592653589793238462643383279",
            "123456789012345678901234567890",
            "9007199254740993",
            "1.7976931348623157e308",
            "0.000000000000000000000000000001",
            "00012.5000",
            "1_0",
            "1e",
            "e5",
            ".",
            "-",
            "+",
            "",
            "1..2",
            "1e5.5",
            "0x10",
            "inf",
            "NaN",
            "infinity",
            "1,5",
            " 7 ",
            "--1",
            "1e+",
            "1.5f",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for _ in 0..50_000 {
            let x = f64::from_bits(rng.random::<u64>());
            let digits = rng.random_range(1..25);
            cases.push(match rng.random_range(0..4) {
                0 => format!("{x:e}"),
                1 => format!("{x}"),
                2 => format!("{:.*}", digits, rng.random_range(-1e4..1e4)),
                _ => format!("{:.*e}", digits, x),
            });
        }
        for s in &cases {
            let want = s.trim().parse::<f64>().ok().filter(|v| v.is_finite());
            assert_eq!(fast(s).map(f64::to_bits), want.map(f64::to_bits), "`{s}`");
        }
    }

    /// The header and the flat values of a plain table.
    fn parse_fixed_columns(text: &[u8], cols: usize) -> Option<(Vec<String>, Vec<f64>)> {
        parse_rows(text, cols, |r| Some(r.to_vec())).map(|(h, rows)| (h, rows.concat()))
    }

    #[test]
    fn plain_tables_parse_and_others_are_left_to_the_table_reader() {
        let (header, values) = parse_fixed_columns(b"t, x,y\n0.5,1,2\n\n  1.5 , -3e2,4\r\n", 3).unwrap();
        assert_eq!(header, vec!["t", "x", "y"]);
        assert_eq!(values, vec![0.5, 1.0, 2.0, 1.5, -300.0, 4.0]);
        let (header, values) = parse_fixed_columns(b"1 2\t3\n4  5 6", 3).unwrap();
        assert!(header.is_empty());
        assert_eq!(values, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        // a row the caller refuses sends the whole file to the table reader
        assert_eq!(parse_rows(b"1,2\n3,4\n", 2, |r| (r[0] < 2.0).then_some(r[0])), None);
        for bad in
            ["1,2,3\n4,5\n", "1,2,3\n4,5,6,7\n", "1,2,3\n4,x,6\n", "1,2,3\n4,inf,6\n", "# c\n1,2,3\n", "\"a\",b,c\n1,2,3\n", "1 2 3\n4,5,6\n", "1,,2,3\n"]
        {
            assert_eq!(parse_fixed_columns(bad.as_bytes(), 3), None, "{bad:?}");
        }
        // many blocks, in order
        let text: String = (0..200_000).map(|k| format!("{k},{}.25,-{k}e-3\n", k % 7)).collect();
        let (_, values) = parse_fixed_columns(text.as_bytes(), 3).unwrap();
        assert_eq!(values.len(), 600_000);
        let milli = |k: usize| -format!("{k}e-3").parse::<f64>().unwrap();
        assert!(values.chunks(3).enumerate().all(|(k, r)| r == [k as f64, (k % 7) as f64 + 0.25, milli(k)]));
    }
}
