//! Flow-regime classifier of a multiple-spout bed (`docs/regimes.md`): the
//! regimes A-F of the seed's triple-spout map told apart from the spectrum
//! of the pressure drop just above the plate and the time-averaged particle
//! velocity field of the bed analysis.
//!
//! The seed names the regimes and says they were classified from the FFT of
//! the pressure-drop fluctuations; its numerical criteria are not part of
//! this project's reference, so the criteria here are operational ones,
//! stated in `docs/regimes.md` with every threshold a field of
//! [`Thresholds`]:
//!
//! | regime | name | criterion |
//! |---|---|---|
//! | A | multiple internal spouts | no spout channel reaches `surface` of the bed height, background at rest |
//! | B | multiple spouts | every spout reaches the surface as its own channel, steady, background at rest, no dominant peak |
//! | C | multiple interacting spouts | as B, with a dominant peak (the spouts exchange gas through the windbox) |
//! | D | multiple jets in a fluidized bed | background fluidized and not every jet reaching the surface as a channel |
//! | E | alternating two-spout contraction | fewer channels near the surface than spouts, two or more spouts intermittent |
//! | F | contracted spouts, periodic channel blocking | fewer channels near the surface than spouts, spouts steady, a dominant peak |
//!
//! Features: the dominant frequency f_d of the one-sided periodogram and
//! the fraction of the fluctuation power within `peak_band` f_d of it; per
//! spout the channel's penetration (first height above the plate where the
//! y-averaged mean v_z on the spout axis falls below `channel` of its
//! maximum) over the bed surface height (top of the highest cell row whose
//! mean solids fraction is at least half the densest row's), and its
//! intermittency (RMS over mean of v_z along the lower half of the
//! channel); the channels counted across the bed at `contraction_height`
//! of the surface (runs of columns with v_z above `channel` of that row's
//! maximum); the background activity (median RMS v_z of the columns
//! farther than a quarter spacing from every spout, in the lower half of
//! the bed, over the largest axis velocity).

use crate::error::InputError;
use crate::sim::spectrum::power_spectrum;
use serde::Serialize;
use std::path::Path;

/// A regime of the map (letters as in the seed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Regime {
    A,
    B,
    C,
    D,
    E,
    F,
}

impl Regime {
    /// The seed's name of the regime.
    pub fn name(self) -> &'static str {
        match self {
            Regime::A => "multiple internal spouts",
            Regime::B => "multiple spouts",
            Regime::C => "multiple interacting spouts",
            Regime::D => "multiple jets in a fluidized bed",
            Regime::E => "alternating two-spout contraction",
            Regime::F => "contracted spouts with periodic channel blocking",
        }
    }

    pub fn letter(self) -> char {
        match self {
            Regime::A => 'A',
            Regime::B => 'B',
            Regime::C => 'C',
            Regime::D => 'D',
            Regime::E => 'E',
            Regime::F => 'F',
        }
    }
}

/// Thresholds of the criteria (dimensionless; defaults in `docs/regimes.md`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Thresholds {
    /// A channel holds v_z above this fraction of its maximum.
    pub channel: f64,
    /// A channel reaching this fraction of the surface height reaches the surface.
    pub surface: f64,
    /// Height, as a fraction of the surface height, where channels are counted.
    pub contraction_height: f64,
    /// A spout whose RMS v_z over mean v_z exceeds this is intermittent.
    pub intermittency: f64,
    /// A background whose RMS v_z exceeds this fraction of the axis velocity is fluidized.
    pub background: f64,
    /// Half-width of the peak band, as a fraction of f_d (at least one bin).
    pub peak_band: f64,
    /// A peak holding more than this fraction of the power is dominant.
    pub peak_power: f64,
    /// The dominant peak is searched up to this frequency, Hz (spouting and
    /// bubbling lie at a few Hz; bins above hold solver and sampling noise,
    /// still counted in the total power).
    pub max_frequency_hz: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            channel: 0.2,
            surface: 0.85,
            contraction_height: 0.75,
            intermittency: 0.8,
            background: 0.08,
            peak_band: 0.15,
            peak_power: 0.3,
            max_frequency_hz: 30.0,
        }
    }
}

/// Time-averaged particle fields on the analysis grid, index (k ny + j) nx + i.
pub struct AveragedField<'a> {
    /// Cells (nx, ny, nz).
    pub n: [usize; 3],
    /// Lower corner, m, and cell size, m.
    pub lo: [f64; 3],
    pub h: [f64; 3],
    /// Mean vertical particle velocity, m/s (NaN where no particle came).
    pub mean_vz: &'a [f64],
    /// RMS of the vertical particle velocity, m/s.
    pub rms_vz: &'a [f64],
    pub solids_fraction: &'a [f64],
}

/// What the classifier measured (reported with the regime).
#[derive(Debug, Clone, Serialize)]
pub struct Features {
    pub dominant_frequency_hz: f64,
    /// Fraction of the fluctuation power in the band around f_d.
    pub peak_power_fraction: f64,
    /// Bed surface height above the plate, m.
    pub surface_m: f64,
    /// Per spout: channel penetration over the surface height.
    pub penetration: Vec<f64>,
    /// Per spout: RMS over mean v_z in the lower half of its channel.
    pub intermittency: Vec<f64>,
    /// Channels across the bed at the contraction height.
    pub channels_near_surface: usize,
    /// Background RMS v_z over the largest axis velocity.
    pub background_activity: f64,
}

/// The regime and the features it was decided on.
#[derive(Debug, Clone, Serialize)]
pub struct Classification {
    pub regime: Regime,
    pub name: &'static str,
    pub features: Features,
}

/// The dominant frequency of `x` sampled at `rate_hz` (largest bin in
/// (0, `max_hz`]) and the fraction of the fluctuation power within `band`
/// f_d of it (at least one bin each side) over all bins above 0 Hz; (0, 0)
/// for a constant or too short signal.
pub fn spectral_peak(x: &[f64], rate_hz: f64, band: f64, max_hz: f64) -> (f64, f64) {
    let s = power_spectrum(x, rate_hz);
    let total: f64 = s.psd.iter().skip(1).sum();
    if s.psd.len() < 3 || !(total > 0.0) {
        return (0.0, 0.0);
    }
    let last = s.frequency_hz.iter().rposition(|&f| f <= max_hz).unwrap_or(1).max(1);
    let (k, _) = s.psd.iter().enumerate().take(last + 1).skip(1).fold((1, f64::MIN), |b, (k, &p)| if p > b.1 { (k, p) } else { b });
    let df = s.frequency_hz[1];
    let half = ((band * s.frequency_hz[k] / df).round() as usize).max(1);
    let lo = k.saturating_sub(half).max(1);
    let hi = (k + half).min(s.psd.len() - 1);
    (s.frequency_hz[k], s.psd[lo..=hi].iter().sum::<f64>() / total)
}

impl AveragedField<'_> {
    fn at(&self, v: &[f64], i: usize, k: usize) -> f64 {
        let [nx, ny, _] = self.n;
        let (mut s, mut c) = (0.0, 0);
        for j in 0..ny {
            let x = v[(k * ny + j) * nx + i];
            if x.is_finite() {
                s += x;
                c += 1;
            }
        }
        if c > 0 {
            s / c as f64
        } else {
            f64::NAN
        }
    }

    fn column_of(&self, x: f64) -> usize {
        (((x - self.lo[0]) / self.h[0]).floor().max(0.0) as usize).min(self.n[0] - 1)
    }

    /// Rows 0..k_top of the bed: the surface is the top of the highest row
    /// whose mean solids fraction is at least half the densest row's.
    fn surface_rows(&self) -> usize {
        let [nx, _, nz] = self.n;
        let rows: Vec<f64> = (0..nz).map(|k| (0..nx).map(|i| self.at(self.solids_fraction, i, k)).filter(|v| v.is_finite()).sum::<f64>() / nx as f64).collect();
        let dense = rows.iter().cloned().fold(0.0, f64::max);
        rows.iter().rposition(|&r| r >= 0.5 * dense && dense > 0.0).map_or(0, |k| k + 1)
    }
}

/// Classify a run: `drop_pa` the pressure drop above the plate sampled at
/// `rate_hz`, `field` the averaged fields, `spouts_x_m` the spout axes.
pub fn classify(drop_pa: &[f64], rate_hz: f64, field: &AveragedField, spouts_x_m: &[f64], th: &Thresholds) -> Classification {
    let (f_d, peak) = spectral_peak(drop_pa, rate_hz, th.peak_band, th.max_frequency_hz);
    let rows = field.surface_rows();
    let surface_m = rows as f64 * field.h[2];
    let mut penetration = Vec::new();
    let mut intermittency = Vec::new();
    let mut axis_max: f64 = 0.0;
    for &x in spouts_x_m {
        let i = field.column_of(x);
        let vz: Vec<f64> = (0..rows).map(|k| field.at(field.mean_vz, i, k)).collect();
        let top = vz.iter().cloned().filter(|v| v.is_finite()).fold(0.0, f64::max);
        axis_max = axis_max.max(top);
        let reach = if top > 0.0 { vz.iter().position(|&v| !(v >= th.channel * top)).unwrap_or(rows) } else { 0 };
        penetration.push(if rows > 0 { reach as f64 / rows as f64 } else { 0.0 });
        let lower = (reach / 2).max(1);
        let (mut r, mut m) = (0.0, 0.0);
        for k in 0..lower.min(rows) {
            let (a, b) = (field.at(field.rms_vz, i, k), field.at(field.mean_vz, i, k));
            if a.is_finite() && b.is_finite() {
                r += a;
                m += b;
            }
        }
        intermittency.push(if m > 0.0 { r / m } else { f64::INFINITY });
    }
    let k_c = ((th.contraction_height * rows as f64) as usize).min(rows.saturating_sub(1));
    let lateral: Vec<f64> = (0..field.n[0]).map(|i| field.at(field.mean_vz, i, k_c)).collect();
    let row_max = lateral.iter().cloned().filter(|v| v.is_finite()).fold(0.0, f64::max);
    let mut channels = 0;
    let mut inside = false;
    for &v in &lateral {
        let up = row_max > 0.0 && v > th.channel * row_max;
        if up && !inside {
            channels += 1;
        }
        inside = up;
    }
    let spacing =
        if spouts_x_m.len() > 1 { (spouts_x_m[spouts_x_m.len() - 1] - spouts_x_m[0]) / (spouts_x_m.len() - 1) as f64 } else { field.n[0] as f64 * field.h[0] };
    let mut bg: Vec<f64> = Vec::new();
    for i in 0..field.n[0] {
        let xc = field.lo[0] + (i as f64 + 0.5) * field.h[0];
        if spouts_x_m.iter().all(|&s| (xc - s).abs() > 0.25 * spacing) {
            for k in 0..(rows / 2).max(1) {
                let r = field.at(field.rms_vz, i, k);
                if r.is_finite() {
                    bg.push(r);
                }
            }
        }
    }
    bg.sort_by(f64::total_cmp);
    let background_activity = if bg.is_empty() || axis_max <= 0.0 { 0.0 } else { bg[bg.len() / 2] / axis_max };
    let features = Features {
        dominant_frequency_hz: f_d,
        peak_power_fraction: peak,
        surface_m,
        penetration,
        intermittency,
        channels_near_surface: channels,
        background_activity,
    };
    let regime = decide(&features, spouts_x_m.len(), th);
    Classification { regime, name: regime.name(), features }
}

/// The decision table of the module documentation.
fn decide(f: &Features, spouts: usize, th: &Thresholds) -> Regime {
    let fluidized = f.background_activity > th.background;
    let all_reach = f.penetration.iter().all(|&p| p >= th.surface);
    let any_reach = f.penetration.iter().any(|&p| p >= th.surface);
    let dominant = f.peak_power_fraction > th.peak_power;
    let intermittent = f.intermittency.iter().filter(|&&x| x > th.intermittency).count();
    if fluidized && !(all_reach && f.channels_near_surface >= spouts) {
        return Regime::D;
    }
    if !any_reach {
        return Regime::A;
    }
    if f.channels_near_surface < spouts {
        return if intermittent >= 2 { Regime::E } else { Regime::F };
    }
    if dominant {
        Regime::C
    } else {
        Regime::B
    }
}

/// Classify a finished run in `run_dir` from its `truth.h5` (`/analysis`:
/// the series `drop_<drop>` and its sample rate, the averaged fields) and
/// the spout axes of its resolved case (the centres of `gas.inlet`).
pub fn classify_run(run_dir: &Path, drop: &str, th: &Thresholds) -> Result<Classification, InputError> {
    let truth = run_dir.join("truth.h5");
    let bad = |field: &str, m: String| InputError::new(&truth, field, m);
    let file = hdf5::File::open(&truth).map_err(|e| bad("file", format!("cannot open: {e}")))?;
    let a = file.group("analysis").map_err(|_| bad("/analysis", "missing: the case needs an [analysis] with fields and the pressure drop".into()))?;
    let rate: f64 = a.attr("sample_rate_hz").and_then(|x| x.read_scalar()).map_err(|e| bad("/analysis.sample_rate_hz", e.to_string()))?;
    let name = format!("series/drop_{drop}");
    let series: Vec<f64> = a
        .dataset(&name)
        .and_then(|d| d.read_raw())
        .map_err(|_| bad(&format!("/analysis/{name}"), format!("missing: no pressure drop named `{drop}` in the analysis")))?;
    let g = a.group("fields").map_err(|_| bad("/analysis/fields", "missing: the analysis has no averaged fields".into()))?;
    let read =
        |n: &str| -> Result<Vec<f64>, InputError> { g.dataset(n).and_then(|d| d.read_raw()).map_err(|e| bad(&format!("/analysis/fields/{n}"), e.to_string())) };
    let cells: Vec<u64> = g.attr("cells").and_then(|x| x.read_raw()).map_err(|e| bad("/analysis/fields.cells", e.to_string()))?;
    let lo: Vec<f64> = g.attr("origin_m").and_then(|x| x.read_raw()).map_err(|e| bad("/analysis/fields.origin_m", e.to_string()))?;
    let h: Vec<f64> = g.attr("cell_size_m").and_then(|x| x.read_raw()).map_err(|e| bad("/analysis/fields.cell_size_m", e.to_string()))?;
    if cells.len() != 3 || lo.len() != 3 || h.len() != 3 {
        return Err(bad("/analysis/fields", "cells, origin_m and cell_size_m must have 3 values".into()));
    }
    let z = |v: Vec<f64>| -> Vec<f64> { v.chunks_exact(3).map(|c| c[2]).collect() };
    let (mean_vz, rms_vz, eps) = (z(read("mean_velocity")?), z(read("rms_velocity")?), read("solids_fraction")?);
    let n = [cells[0] as usize, cells[1] as usize, cells[2] as usize];
    if eps.len() != n[0] * n[1] * n[2] || mean_vz.len() != eps.len() || rms_vz.len() != eps.len() {
        return Err(bad("/analysis/fields", format!("field sizes do not match the {n:?} cells")));
    }
    let spouts = spout_axes(run_dir)?;
    let field = AveragedField { n, lo: [lo[0], lo[1], lo[2]], h: [h[0], h[1], h[2]], mean_vz: &mean_vz, rms_vz: &rms_vz, solids_fraction: &eps };
    Ok(classify(&series, rate, &field, &spouts, th))
}

/// x of each spout axis, m: the centres of the resolved case's `gas.inlet`
/// (from the run's `report.json`).
fn spout_axes(run_dir: &Path) -> Result<Vec<f64>, InputError> {
    let file = run_dir.join("report.json");
    let bad = |m: String| InputError::new(&file, "resolved_case.gas.inlet", m);
    let text = std::fs::read_to_string(&file).map_err(|e| bad(format!("cannot read: {e}")))?;
    let doc: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let inlets = doc.pointer("/resolved_case/gas/inlet").and_then(|v| v.as_array()).ok_or_else(|| bad("missing: the run has no gas inlets".into()))?;
    let x: Option<Vec<f64>> = inlets.iter().map(|i| Some(0.5 * (i.pointer("/min_m/0")?.as_f64()? + i.pointer("/max_m/0")?.as_f64()?))).collect();
    match x {
        Some(x) if !x.is_empty() => Ok(x),
        _ => Err(bad("every inlet needs min_m and max_m".into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sine_in_noise_has_its_frequency_and_most_of_the_power() {
        let rate = 250.0;
        let x: Vec<f64> = (0..2500)
            .map(|n| 3.0 * (2.0 * std::f64::consts::PI * 3.7 * n as f64 / rate).sin() + 0.3 * ((n * 7919 % 104_729) as f64 / 104_729.0 - 0.5))
            .collect();
        let (f, p) = spectral_peak(&x, rate, 0.15, 30.0);
        assert!((f - 3.7).abs() <= rate / 2500.0, "f_d {f}");
        assert!(p > 0.9, "power fraction {p}");
    }
}
