//! Sensitivity matrix [6.1] (docs/ect.md, "Sensitivity"):
//! S_raw[m, p] = -eps0 * integral over pixel p of grad phi_i . grad phi_j dA
//! (empty-sensor fields, 1 V excitation), which is dC_ij / d eps_r(pixel)
//! in F/m. Normalised for the normalised-capacitance convention [6.4]
//! lambda = (C - C_L)/(C_H - C_L), g = (eps - eps_L)/(eps_H - eps_L):
//! S[m, p] = S_raw[m, p] (eps_H - eps_L) / (C_H - C_L)_m, so lambda ~ S g
//! (dimensionless; a uniform full image gives lambda close to 1 per pair).
//! Pixels outside the circle are zero. S.csv holds n_pairs rows of
//! pixels^2 values; a sensor's S is cached as
//! `calibration/ect_S_<content hash>.csv` in the same format.

use super::fem::{pair_vector, Fem, EPS0};
use super::pixels::{element_pixel_weights, PixelGrid};
use super::recon::Recon;
use super::sensor::Sensor;
use crate::error::InputError;
use crate::io::table::{for_each_row, Delimiter, Header, ReadSpec, TableWriter};
use anyhow::{anyhow, Result};
use std::path::{Path, PathBuf};

/// Everything the analysis needs about a sensor's linear model.
#[derive(Debug, Clone)]
pub struct SensorModel {
    pub grid: PixelGrid,
    /// Normalised S, row-major n_pairs x n_pix (n_pix = pixels^2).
    pub s: Vec<f64>,
    pub n_pairs: usize,
    /// Empty and full calibration capacitances from our field model, F/m
    /// (informational: reconstructions use the CAPS.csv rows).
    pub c_empty: Vec<f64>,
    pub c_full: Vec<f64>,
}

impl SensorModel {
    pub fn n_pix(&self) -> usize {
        self.grid.n * self.grid.n
    }
}

/// Compute S (normalised) with the sensor's mesh.
pub fn compute(sensor: &Sensor) -> Result<SensorModel> {
    let fem = Fem::new(sensor, sensor.mesh_h())?;
    compute_with(sensor, &fem)
}

pub fn compute_with(sensor: &Sensor, fem: &Fem) -> Result<SensorModel> {
    let grid = PixelGrid::new(sensor.pixels, sensor.inner_radius_m);
    let (el, eh) = (sensor.eps_low(), sensor.eps_high());
    let empty = fem.solve(&fem.element_eps(&vec![el; fem.interior.len()]))?;
    let full = fem.solve(&fem.element_eps(&vec![eh; fem.interior.len()]))?;
    let (cl, ch) = (pair_vector(&empty.c), pair_vector(&full.c));
    let w = element_pixel_weights(fem, &grid);
    let pairs = sensor.pairs();
    let npix = grid.n * grid.n;
    let mut s = vec![0.0; pairs.len() * npix];
    // Element gradients of the empty fields.
    let grads: Vec<Vec<[f64; 2]>> = empty.phi.iter().map(|ph| fem.interior.iter().map(|&e| fem.grad(e, ph)).collect()).collect();
    for (m, &(i, j)) in pairs.iter().enumerate() {
        let range = ch[m] - cl[m];
        if range == 0.0 || range.is_nan() {
            return Err(anyhow!("pair {}-{}: full and empty capacitances are equal in the field model", i + 1, j + 1));
        }
        let scale = -EPS0 * (eh - el) / range;
        let row = &mut s[m * npix..(m + 1) * npix];
        for (k, &e) in fem.interior.iter().enumerate() {
            let (gi, gj) = (grads[i][k], grads[j][k]);
            let dot = (gi[0] * gj[0] + gi[1] * gj[1]) * fem.area[e];
            for &(p, share) in &w[k] {
                row[p] += scale * dot * share;
            }
        }
    }
    Ok(SensorModel { grid, s, n_pairs: pairs.len(), c_empty: cl, c_full: ch })
}

/// Write S as S.csv: n_pairs rows of pixels^2 values, no header, in the
/// shortest scientific form that reads back exactly.
pub fn write_csv(path: &Path, model: &SensorModel) -> Result<()> {
    let npix = model.n_pix();
    let mut w = TableWriter::create(path)?;
    let mut fields: Vec<String> = Vec::with_capacity(npix);
    for row in model.s.chunks_exact(npix) {
        fields.clear();
        fields.extend(row.iter().map(|v| format!("{v:e}")));
        w.fields(&fields)?;
    }
    w.finish()
}

/// Read an S.csv written by [`write_csv`] for this sensor.
pub fn read_csv(path: &Path, sensor: &Sensor) -> Result<Vec<f64>, InputError> {
    let npix = sensor.pixels * sensor.pixels;
    let mut s = Vec::with_capacity(sensor.n_pairs() * npix);
    let mut rows = 0;
    for_each_row(path, ReadSpec::new(Delimiter::Comma, Header::Absent), |row| {
        rows += 1;
        if row.len() != npix {
            return Err(row.error(format!("expected {npix} values, found {}", row.len())));
        }
        for c in 0..npix {
            let v = row.str(c);
            let x: f64 = v.parse().map_err(|_| row.field_error(c, format!("not a number: `{v}`")))?;
            if !x.is_finite() {
                return Err(row.field_error(c, format!("not a finite number: `{v}`")));
            }
            s.push(x);
        }
        Ok(())
    })?;
    if rows != sensor.n_pairs() {
        return Err(InputError::new(path, "", format!("expected {} rows, found {rows}", sensor.n_pairs())));
    }
    Ok(s)
}

/// Cache file of a sensor's S: `DIR/ect_S_<content hash>.csv`.
pub fn cache_path(dir: &Path, sensor: &Sensor) -> PathBuf {
    dir.join(format!("ect_S_{}.csv", sensor.content_hash()))
}

/// S from the cache in `dir` if present, else computed and cached.
/// Returns the model and whether it came from the cache.
pub fn load_or_compute(dir: &Path, sensor: &Sensor) -> Result<(SensorModel, bool)> {
    let path = cache_path(dir, sensor);
    if path.exists() {
        if let Ok(s) = read_csv(&path, sensor) {
            let grid = PixelGrid::new(sensor.pixels, sensor.inner_radius_m);
            return Ok((SensorModel { grid, s, n_pairs: sensor.n_pairs(), c_empty: vec![], c_full: vec![] }, true));
        }
    }
    let model = compute(sensor)?;
    // A failure to cache is not fatal (read-only checkout).
    if let Err(e) = write_csv(&path, &model) {
        eprintln!("warning: could not cache S at {}: {e:#}", path.display());
    }
    Ok((model, false))
}

/// `spoutlab ect sensitivity`: S of the sensor file (from the cache in
/// `cache_dir` or computed) written to `out`, with a summary line.
pub fn sensitivity_command(sensor: &Path, out: &Path, cache_dir: &Path) -> Result<()> {
    let s = Sensor::load(sensor)?;
    let (model, cached) = load_or_compute(cache_dir, &s)?;
    write_csv(out, &model)?;
    let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
    println!(
        "S: {} pairs x {} pixels ({} active), sigma_max = {:.4} (2/sigma^2 = {:.3}){}; wrote {}",
        model.n_pairs,
        model.n_pix(),
        model.grid.active_idx.len(),
        recon.sigma2.sqrt(),
        2.0 / recon.sigma2,
        if cached { ", from cache" } else { "" },
        out.display()
    );
    Ok(())
}
