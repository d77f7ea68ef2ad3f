//! Fast text for big tables (docs/interface.md, "Bulk outputs"): numbers
//! appended to byte buffers, with the same bytes as the standard formatting
//! they replace, and a streaming writer that formats blocks of lines in
//! parallel and writes them in order (same bytes for any thread count).
//!
//! - [`push_fixed`]: `format!("{:.P$}", x)`, byte for byte. Exact: the
//!   scaled value `|x| 10^P` is rounded directly when it lies below 2^40 and
//!   its fraction is more than 1e-3 away from one half (the product's
//!   rounding error, at most 2^-13 there, cannot move it across a half);
//!   every other value (ties and near-ties, large or non-finite values) goes
//!   through `std::fmt`, so the output never differs from it.
//! - [`push_shortest`]: the shortest text that reads back to the same f64
//!   (`ryu`), for lossless columns.
//! - [`push_uint`]: integers (`itoa`).
//! - [`csv_field`]: a field quoted exactly as the `csv` crate's writer
//!   quotes it inside a record, so fast rows match rows it writes.

use crate::io::atomic::AtomicFile;
use anyhow::{Context, Result};
use rayon::prelude::*;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// 10^k for k = 0..=9 (the decimals [`push_fixed`] handles itself).
const POW10: [u64; 10] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000, 1_000_000_000];
/// Scaled values below this are rounded directly (their ulp is <= 2^-13).
const FAST_LIMIT: f64 = (1u64 << 40) as f64;
/// Half-way margin of the direct rounding (>> 2^-13).
const TIE_MARGIN: f64 = 1e-3;

/// Append `x` with `decimals` digits after the point, exactly as
/// `format!("{:.decimals$}", x)` writes it.
pub fn push_fixed(out: &mut Vec<u8>, x: f64, decimals: usize) {
    if let Some(&p) = POW10.get(decimals) {
        let y = x.abs() * p as f64;
        if y < FAST_LIMIT {
            // y >= 0 here: truncation is the floor, exact below 2^40.
            let floor = y as u64;
            let frac = y - floor as f64;
            if (frac - 0.5).abs() > TIE_MARGIN {
                let m = floor + u64::from(frac > 0.5);
                if x.is_sign_negative() {
                    out.push(b'-');
                }
                push_uint(out, m / p);
                if decimals > 0 {
                    let mut buf = itoa::Buffer::new();
                    let digits = buf.format(m % p).as_bytes();
                    out.push(b'.');
                    out.extend_from_slice(&b"000000000"[..decimals - digits.len()]);
                    out.extend_from_slice(digits);
                }
                return;
            }
        }
    }
    let _ = write!(out, "{x:.decimals$}");
}

/// Append the shortest decimal text that parses back to exactly `x`
/// (`ryu`; `NaN`, `inf`, `-inf` for non-finite values).
pub fn push_shortest(out: &mut Vec<u8>, x: f64) {
    if x.is_finite() {
        let mut buf = ryu::Buffer::new();
        out.extend_from_slice(buf.format_finite(x).as_bytes());
    } else {
        let _ = write!(out, "{x}");
    }
}

/// Append an unsigned integer.
pub fn push_uint(out: &mut Vec<u8>, v: u64) {
    let mut buf = itoa::Buffer::new();
    out.extend_from_slice(buf.format(v).as_bytes());
}

/// The bytes of `s` as one field of a CSV record of several fields, quoted
/// when the `csv` crate's writer would quote it.
pub fn csv_field(s: &str) -> Vec<u8> {
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    // A second field keeps the quoting of a lone empty field out of it.
    let _ = w.write_record([s, ""]);
    let mut v = w.into_inner().unwrap_or_default();
    v.truncate(v.len().saturating_sub(2));
    v
}

/// A text file written in blocks: `block(k, buf)` appends the bytes of
/// block `k`; blocks are formatted in parallel, a few per thread at a time,
/// and written in order to a temporary file renamed over `path` at the end.
pub fn write_blocks(path: &Path, head: &[u8], blocks: usize, block: impl Fn(usize, &mut Vec<u8>) + Sync) -> Result<()> {
    let mut w = BlockWriter::create(path)?;
    w.write(head)?;
    let batch = 2 * rayon::current_num_threads().max(1);
    let mut k0 = 0;
    while k0 < blocks {
        let k1 = (k0 + batch).min(blocks);
        let bufs: Vec<Vec<u8>> = (k0..k1)
            .into_par_iter()
            .map(|k| {
                let mut b = Vec::new();
                block(k, &mut b);
                b
            })
            .collect();
        for b in &bufs {
            w.write(b)?;
        }
        k0 = k1;
    }
    w.finish()
}

/// Buffered bytes to a temporary file (blocks larger than the buffer go
/// straight to the file), renamed over the target by
/// [`BlockWriter::finish`].
struct BlockWriter {
    out: BufWriter<AtomicFile>,
    path: PathBuf,
}

impl BlockWriter {
    fn create(path: &Path) -> Result<Self> {
        Ok(BlockWriter { out: BufWriter::with_capacity(1 << 16, AtomicFile::create(path)?), path: path.to_path_buf() })
    }

    fn write(&mut self, bytes: &[u8]) -> Result<()> {
        self.out.write_all(bytes).with_context(|| format!("writing {}", self.path.display()))
    }

    fn finish(self) -> Result<()> {
        let path = self.path;
        self.out.into_inner().map_err(|e| anyhow::anyhow!("writing {}: {}", path.display(), e.error()))?.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn fixed(x: f64, d: usize) -> String {
        let mut v = Vec::new();
        push_fixed(&mut v, x, d);
        String::from_utf8(v).unwrap()
    }

    #[test]
    fn fixed_matches_std_on_random_and_edge_values() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(15);
        let mut xs: Vec<f64> =
            vec![0.0, -0.0, 0.5, -0.5, 1.5, 2.5, 0.25, 0.125, 1.005, 2.675, 1e-7, -1e-7, 5e-7, -5e-7, 4.9999995e-7, 0.9999995, 999999.9999995];
        xs.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, f64::MIN_POSITIVE, 1e300, -3e15, 2.0f64.powi(40), 1099511.6277755]);
        for _ in 0..20_000 {
            let mag = 10f64.powf(rng.random_range(-9.0..13.0));
            xs.push(if rng.random_bool(0.5) { -mag } else { mag } * rng.random_range(0.0..1.0));
            // exact and near ties of every decimal count
            let d = rng.random_range(0..10);
            let k = rng.random_range(0..2_000_000i64) as f64;
            xs.push((k + 0.5) / 10f64.powi(d));
            xs.push((k + 0.5 + 1e-4 * rng.random_range(-1.0..1.0)) / 10f64.powi(d));
        }
        for &x in &xs {
            for d in 0..12 {
                assert_eq!(fixed(x, d), format!("{x:.d$}"), "x = {x:e}, {d} decimals");
            }
        }
    }

    #[test]
    fn shortest_reads_back_exactly() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(16);
        for _ in 0..20_000 {
            let x = f64::from_bits(rng.random::<u64>());
            if !x.is_finite() {
                continue;
            }
            let mut v = Vec::new();
            push_shortest(&mut v, x);
            let s = std::str::from_utf8(&v).unwrap();
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
    }

    #[test]
    fn fields_are_quoted_like_the_csv_writer() {
        for s in ["plain", "a,b", "say \"hi\"", "", " x ", "line\nbreak"] {
            let mut w = csv::Writer::from_writer(Vec::new());
            w.write_record([s, "1"]).unwrap();
            let want = String::from_utf8(w.into_inner().unwrap()).unwrap();
            let mut got = csv_field(s);
            got.extend_from_slice(b",1\n");
            assert_eq!(String::from_utf8(got).unwrap(), want);
        }
    }

    #[test]
    fn blocks_are_written_in_order_for_any_thread_count() {
        let d = tempfile::tempdir().unwrap();
        let mut files = Vec::new();
        for threads in [1, 3] {
            let p = d.path().join(format!("b{threads}.txt"));
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| write_blocks(&p, b"k\n", 37, |k, b| (0..k).for_each(|j| push_uint(b, (k * 100 + j) as u64)))).unwrap();
            files.push(std::fs::read(&p).unwrap());
        }
        let want: Vec<u8> = b"k\n".iter().copied().chain((0..37).flat_map(|k| (0..k).flat_map(move |j| (k * 100 + j).to_string().into_bytes()))).collect();
        assert_eq!(files[0], want);
        assert_eq!(files[1], want);
    }
}
