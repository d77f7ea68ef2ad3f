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

/// How the water shows in the images of one plane, on the active pixels.
/// The water's signal is the wet image minus the image the same sensor
/// (same frames, same noise) gives with every particle dry: what only an
/// emulator can separate from the reconstruction's own error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WettingScores {
    /// Pixel mean of the true time-mean water volume fraction of the slab (-).
    pub true_mean_water_fraction: f64,
    /// Pixel mean of the time-mean signal, in apparent eps_p (-).
    pub signal_mean_eps_p: f64,
    /// Correlation over the pixels of the time-mean signal map with the
    /// time-mean water map (where the water is).
    pub signal_map_correlation: f64,
    /// Correlation over the frames of the pixel-mean signal with the
    /// pixel-mean water fraction (when the water comes).
    pub signal_series_correlation: f64,
    /// Least-squares slope (through 0) of the signal on the water fraction
    /// over all pixels and frames: apparent eps_p per unit water volume
    /// fraction (the factor that converts a wet reading back to water).
    pub signal_per_water: f64,
}

/// Score the wetting of one plane: the wet and dry readings (eps_p) and the
/// true water-fraction images (one per frame, n x n), active pixels.
pub fn score_wetting(wet: &[Vec<f64>], dry: &[Vec<f64>], water: &[Vec<f64>], active: &[usize]) -> WettingScores {
    let nf = wet.len().max(1) as f64;
    let np = active.len().max(1) as f64;
    let mut signal_map = vec![0.0; active.len()];
    let mut water_map = vec![0.0; active.len()];
    let (mut signal_series, mut water_series) = (Vec::with_capacity(wet.len()), Vec::with_capacity(wet.len()));
    let (mut sw, mut ww) = (0.0, 0.0);
    for ((m, d), w) in wet.iter().zip(dry).zip(water) {
        let (mut s_sum, mut w_sum) = (0.0, 0.0);
        for (j, &p) in active.iter().enumerate() {
            let s = m[p] - d[p];
            signal_map[j] += s / nf;
            water_map[j] += w[p] / nf;
            s_sum += s;
            w_sum += w[p];
            sw += s * w[p];
            ww += w[p] * w[p];
        }
        signal_series.push(s_sum / np);
        water_series.push(w_sum / np);
    }
    WettingScores {
        true_mean_water_fraction: water_map.iter().sum::<f64>() / np,
        signal_mean_eps_p: signal_map.iter().sum::<f64>() / np,
        signal_map_correlation: correlation(&signal_map, &water_map),
        signal_series_correlation: correlation(&signal_series, &water_series),
        signal_per_water: sw / ww,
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
    fn a_signal_where_and_when_the_water_is_correlates_and_one_elsewhere_does_not() {
        // 6 pixels, 5 frames; water in pixels 0..3 rising over time.
        let active: Vec<usize> = (0..6).collect();
        let dry: Vec<Vec<f64>> = (0..5).map(|f| (0..6).map(|p| 0.4 + 0.01 * ((f * 7 + p * 3) % 5) as f64).collect()).collect();
        let water: Vec<Vec<f64>> = (0..5).map(|f| (0..6).map(|p| if p < 3 { 0.01 * (f as f64 + 1.0) } else { 0.0 }).collect()).collect();
        let follows: Vec<Vec<f64>> = dry.iter().zip(&water).map(|(t, w)| t.iter().zip(w).map(|(a, b)| a + 2.0 * b).collect()).collect();
        let s = score_wetting(&follows, &dry, &water, &active);
        assert!((s.true_mean_water_fraction - 0.015).abs() < 1e-12);
        assert!((s.signal_mean_eps_p - 0.03).abs() < 1e-12);
        assert!((s.signal_map_correlation - 1.0).abs() < 1e-9);
        assert!((s.signal_series_correlation - 1.0).abs() < 1e-9);
        assert!((s.signal_per_water - 2.0).abs() < 1e-12);
        let elsewhere: Vec<Vec<f64>> = dry.iter().zip(&water).map(|(t, w)| (0..6).map(|p| t[p] + 2.0 * w[5 - p]).collect()).collect();
        let s = score_wetting(&elsewhere, &dry, &water, &active);
        assert!((s.signal_map_correlation + 1.0).abs() < 1e-9);
        assert!(s.signal_per_water.abs() < 1e-12);
        assert_eq!(crate::instruments::ect::series::mean_rms(&water).0[0], 0.03);
    }
}
