//! `spoutlab ect compare` (docs/ect.md, "Validation"): our forward
//! capacitances against a reference table of another field solver for the
//! same sensor and the standard phantoms. The table has the header
//! `i,j,empty,full,<phantom>...` and one row per electrode pair (i < j,
//! 1-based) in pF/m; its value columns are, in order, empty, full and the
//! five standard phantoms of [`super::phantoms::standard_phantoms`] (their
//! names are not parsed). Per column and pair: the relative difference
//! (ours - reference) / reference and the difference of the normalised
//! capacitances [6.4].

use super::fem::Fem;
use super::phantoms::{phantom_caps, standard_phantoms};
use super::sensor::Sensor;
use crate::error::InputError;
use crate::io::table::{check_header, fmt::Fixed, fmt::Sci, for_each_row, Delimiter, Header, ReadSpec, TableWriter};
use anyhow::Result;
use std::path::Path;

/// The reference table: per value column (empty, full, phantoms) the
/// capacitance of each of our pairs (NaN where the table has no row).
fn read_reference(path: &Path, pairs: &[(usize, usize)], n_columns: usize) -> Result<Vec<Vec<f64>>, InputError> {
    let mut refv = vec![vec![f64::NAN; pairs.len()]; n_columns];
    let header = for_each_row(path, ReadSpec::new(Delimiter::Comma, Header::Detect), |row| {
        row.expect_len(2 + n_columns)?;
        let electrode = |c: usize| row.str(c).parse::<usize>().map_err(|_| row.field_error(c, "not an electrode number"));
        let (i, j) = (electrode(0)?, electrode(1)?);
        let Some(m) = pairs.iter().position(|&(a, b)| a + 1 == i && b + 1 == j) else { return Ok(()) };
        for (k, column) in refv.iter_mut().enumerate() {
            column[m] = row.f64(2 + k)?;
        }
        Ok(())
    })?;
    if header.is_empty() {
        return Err(InputError::new(path, "header", "missing: the first line must start with i,j,empty,full"));
    }
    check_header(path, &header, &["i", "j", "empty", "full"])?;
    Ok(refv)
}

/// Compare the forward model of the sensor file `sensor` (phantoms and full
/// calibration at `eps_high`, default the sensor's) with the table
/// `reference`; print a summary per column and write the per-pair table to
/// `out` when given.
pub fn compare_command(sensor: &Path, reference: &Path, eps_high: Option<f64>, out: Option<&Path>) -> Result<()> {
    let s = Sensor::load(sensor)?;
    let pairs = s.pairs();
    let names: Vec<String> = ["empty".to_string(), "full".to_string()].into_iter().chain(standard_phantoms(1.0).into_iter().map(|p| p.name)).collect();
    let refv = read_reference(reference, &pairs, names.len())?;
    let fem = Fem::new(&s, s.mesh_h())?;
    let (empty, full, ph) = phantom_caps(&s, &fem, eps_high.unwrap_or(s.eps_high()))?;
    let ours: Vec<&[f64]> = [empty.as_slice(), full.as_slice()].into_iter().chain(ph.iter().map(|p| p.caps.as_slice())).collect();
    let (ie, ifu) = (0, 1);
    let mut table = match out {
        Some(o) => {
            let mut w = TableWriter::create(o)?;
            w.header(["column", "i", "j", "ours_pF_m", "reference_pF_m", "rel_diff", "lambda_ours", "lambda_reference", "lambda_diff"])?;
            Some(w)
        }
        None => None,
    };
    println!("{:<34} {:>12} {:>12} {:>12} {:>14}", "column", "max |rel|", "median |rel|", "max |dlam|", "adjacent rel");
    for (k, (name, ours)) in names.iter().zip(&ours).enumerate() {
        let mut rel = Vec::new();
        let mut dl = Vec::new();
        for m in 0..pairs.len() {
            let (o, r) = (ours[m] * 1e12, refv[k][m]);
            let lo = (ours[m] - empty[m]) / (full[m] - empty[m]);
            let lr = (r - refv[ie][m]) / (refv[ifu][m] - refv[ie][m]);
            rel.push((o - r) / r);
            dl.push(lo - lr);
            if let Some(w) = table.as_mut() {
                w.row(&(
                    name,
                    pairs[m].0 + 1,
                    pairs[m].1 + 1,
                    Fixed::<6>(o),
                    Fixed::<6>(r),
                    Sci::<3>((o - r) / r),
                    Fixed::<6>(lo),
                    Fixed::<6>(lr),
                    Sci::<3>(lo - lr),
                ))?;
            }
        }
        let mut a: Vec<f64> = rel.iter().map(|x| x.abs()).collect();
        a.sort_by(|x, y| x.total_cmp(y));
        let maxl = dl.iter().map(|x| x.abs()).fold(0.0, f64::max);
        println!("{:<34} {:>12.3e} {:>12.3e} {:>12.3e} {:>14.3e}", name, a[a.len() - 1], a[a.len() / 2], maxl, rel[0]);
    }
    if let Some(w) = table {
        w.finish()?;
    }
    Ok(())
}
