//! What the ECT sensor sees of wet particles (docs/ect.md, "Wet
//! particles"): the permittivity of a particle holding water, and the
//! scores that say how well the sensor follows the wetting.
//!
//! A wet particle is solid (the sensor's particle permittivity eps_s) with
//! a volume fraction phi_w of water (eps_w, 80 at 20 C by default). Its
//! permittivity is
//! - `maxwell-garnett`: water as inclusions in the solid,
//!   eps = eps_s (eps_w + 2 eps_s + 2 phi_w (eps_w - eps_s)) /
//!   (eps_w + 2 eps_s - phi_w (eps_w - eps_s));
//! - `parallel`: the volume-weighted mean (1 - phi_w) eps_s + phi_w eps_w,
//!   the upper (Wiener) bound;
//! - `ignore` (default): eps_s whatever the water, so a wet scene's ECT
//!   output is that of the dry instrument.
//!
//! The analysis keeps its dry calibration (empty column, packed dry bed),
//! as a lab's would: water therefore shows as an apparent excess of solids
//! fraction, and the scores compare that excess with the true water
//! fraction of the slab.

use super::sensor::maxwell_garnett;
use crate::score::correlation;
use serde::{Deserialize, Serialize};

/// How water in the particles changes their permittivity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MoistureModel {
    #[default]
    Ignore,
    MaxwellGarnett,
    Parallel,
}

impl MoistureModel {
    /// Relative permittivity of a particle of solid `eps_s` holding the
    /// volume fraction `phi_w` (0..1) of water of permittivity `eps_w`.
    pub fn particle_permittivity(self, eps_s: f64, eps_w: f64, phi_w: f64) -> f64 {
        let phi = phi_w.clamp(0.0, 1.0);
        match self {
            MoistureModel::Ignore => eps_s,
            MoistureModel::MaxwellGarnett => maxwell_garnett(eps_s, eps_w, phi),
            MoistureModel::Parallel => (1.0 - phi) * eps_s + phi * eps_w,
        }
    }
}

/// How the measured images follow the water of one plane, on the active
/// pixels: the apparent excess is measured minus true eps_p.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WettingScores {
    /// Pixel mean of the true time-mean water volume fraction of the slab (-).
    pub true_mean_water_fraction: f64,
    /// Pixel mean of the time-mean apparent excess of eps_p (-).
    pub mean_excess_eps_p: f64,
    /// Correlation over the pixels of the time-mean excess map with the
    /// time-mean water map (low where the reconstruction's own error
    /// pattern is larger than the water's signal).
    pub excess_water_map_correlation: f64,
    /// Time-mean excess in the wetter half of the pixels (by the true
    /// time-mean water) minus that in the drier half (-): positive when the
    /// images show the water where it is.
    pub excess_contrast_eps_p: f64,
    /// Correlation over the frames of the pixel-mean excess with the
    /// pixel-mean water fraction (when the water comes).
    pub excess_water_series_correlation: f64,
}

/// Score the wetting of one plane: measured and true eps_p images and the
/// true water-fraction images (one per frame, n x n), active pixels.
pub fn score_wetting(measured: &[Vec<f64>], truth: &[Vec<f64>], water: &[Vec<f64>], active: &[usize]) -> WettingScores {
    let nf = measured.len().max(1) as f64;
    let np = active.len().max(1) as f64;
    let mut excess_map = vec![0.0; active.len()];
    let mut water_map = vec![0.0; active.len()];
    let mut excess_series = Vec::with_capacity(measured.len());
    let mut water_series = Vec::with_capacity(measured.len());
    for ((m, t), w) in measured.iter().zip(truth).zip(water) {
        let (mut e_sum, mut w_sum) = (0.0, 0.0);
        for (j, &p) in active.iter().enumerate() {
            let e = m[p] - t[p];
            excess_map[j] += e / nf;
            water_map[j] += w[p] / nf;
            e_sum += e;
            w_sum += w[p];
        }
        excess_series.push(e_sum / np);
        water_series.push(w_sum / np);
    }
    let mut order: Vec<usize> = (0..active.len()).collect();
    order.sort_by(|&i, &j| water_map[i].total_cmp(&water_map[j]));
    let half = active.len() / 2;
    let mean_of = |idx: &[usize]| idx.iter().map(|&i| excess_map[i]).sum::<f64>() / idx.len().max(1) as f64;
    WettingScores {
        excess_contrast_eps_p: mean_of(&order[active.len() - half..]) - mean_of(&order[..half]),
        true_mean_water_fraction: water_map.iter().sum::<f64>() / np,
        mean_excess_eps_p: excess_map.iter().sum::<f64>() / np,
        excess_water_map_correlation: correlation(&excess_map, &water_map),
        excess_water_series_correlation: correlation(&excess_series, &water_series),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wet_permittivity_spans_solid_to_water_and_mg_stays_below_the_parallel_bound() {
        let (es, ew) = (4.3, 78.5);
        for m in [MoistureModel::MaxwellGarnett, MoistureModel::Parallel] {
            assert!((m.particle_permittivity(es, ew, 0.0) - es).abs() < 1e-12);
            assert!((m.particle_permittivity(es, ew, 1.0) - ew).abs() < 1e-9);
        }
        for phi in [0.013, 0.21, 0.47, 0.83] {
            let mg = MoistureModel::MaxwellGarnett.particle_permittivity(es, ew, phi);
            let par = MoistureModel::Parallel.particle_permittivity(es, ew, phi);
            // Hashin-Shtrikman lower bound (MG with the lower-eps host) <= Wiener upper bound
            assert!(mg > es && mg < par, "phi {phi}: {mg} vs {par}");
        }
        assert_eq!(MoistureModel::Ignore.particle_permittivity(es, ew, 0.5), es);
    }

    #[test]
    fn an_excess_where_the_water_is_correlates_and_one_elsewhere_does_not() {
        // 6 pixels, 5 frames; water in pixels 0..3 rising over time.
        let active: Vec<usize> = (0..6).collect();
        let truth: Vec<Vec<f64>> = (0..5).map(|_| vec![0.4; 6]).collect();
        let water: Vec<Vec<f64>> = (0..5).map(|f| (0..6).map(|p| if p < 3 { 0.01 * (f as f64 + 1.0) } else { 0.0 }).collect()).collect();
        let follows: Vec<Vec<f64>> = truth.iter().zip(&water).map(|(t, w)| t.iter().zip(w).map(|(a, b)| a + 2.0 * b).collect()).collect();
        let s = score_wetting(&follows, &truth, &water, &active);
        assert!((s.true_mean_water_fraction - 0.015).abs() < 1e-12);
        assert!((s.mean_excess_eps_p - 0.03).abs() < 1e-12);
        assert!((s.excess_water_map_correlation - 1.0).abs() < 1e-9);
        // wetter half: pixels 0..3 at a mean water 0.03 -> excess 0.06
        assert!((s.excess_contrast_eps_p - 0.06).abs() < 1e-12);
        assert!((s.excess_water_series_correlation - 1.0).abs() < 1e-9);
        let elsewhere: Vec<Vec<f64>> = truth.iter().zip(&water).map(|(t, w)| (0..6).map(|p| t[p] + 2.0 * w[5 - p]).collect()).collect();
        let s = score_wetting(&elsewhere, &truth, &water, &active);
        assert!((s.excess_water_map_correlation + 1.0).abs() < 1e-9);
        assert!((s.excess_contrast_eps_p + 0.06).abs() < 1e-12);
    }
}
