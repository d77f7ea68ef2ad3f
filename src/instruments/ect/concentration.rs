//! From capacitances to solids fraction (docs/ect.md, "Normalisation and
//! concentration models"):
//!
//! - normalised capacitance [6.4], parallel model:
//!   lambda = (C - C_L) / (C_H - C_L), 0 for the empty and 1 for the full
//!   calibration;
//! - inverted Maxwell model [6.3]: relative concentration
//!   c = (2 K K_perm + K) / (3 K_perm + K - K K_perm), K_perm = eps_H / eps_L,
//!   of the normalised permittivity K; eps_p = alpha c (alpha: the packed
//!   fraction of the full calibration);
//! - the exact inverse of the Maxwell-Garnett mixture the emulator uses;
//! - the parallel model eps_p = alpha K.

use super::sensor::Sensor;
use serde::{Deserialize, Serialize};

/// Normalised capacitances lambda = (C - C_L)/(C_H - C_L) [6.4] (parallel).
pub fn normalise(c: &[f64], c_empty: &[f64], c_full: &[f64]) -> Vec<f64> {
    c.iter().zip(c_empty.iter().zip(c_full)).map(|(c, (l, h))| (c - l) / (h - l)).collect()
}

/// Inverted Maxwell model [6.3]: relative concentration
/// c = (2 K K_perm + K) / (3 K_perm + K - K K_perm), K_perm = eps_H / eps_L,
/// for the normalised permittivity K (clipped to [0, 1]); eps_p = alpha c.
/// Maps 0 -> 0, 1 -> alpha, monotonic increasing.
pub fn maxwell_eps_p(k: f64, k_perm: f64, alpha: f64) -> f64 {
    let k = k.clamp(0.0, 1.0);
    alpha * (2.0 * k * k_perm + k) / (3.0 * k_perm + k - k * k_perm)
}

/// Exact inverse of the Maxwell-Garnett mixture used by the emulator
/// (particles eps_s in gas eps_g): the solids fraction of a pixel whose
/// normalised permittivity is K (parallel normalisation on eps_L, eps_H).
pub fn mg_inverse_eps_p(k: f64, eps_l: f64, eps_h: f64, eps_s: f64) -> f64 {
    let k = k.clamp(0.0, 1.0);
    let em = eps_l + k * (eps_h - eps_l);
    ((em - eps_l) * (eps_s + 2.0 * eps_l) / ((em + 2.0 * eps_l) * (eps_s - eps_l))).max(0.0)
}

/// Concentration model from K to eps_p.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Concentration {
    /// The inverted Maxwell model [6.3].
    Maxwell,
    /// Exact inversion of the Maxwell-Garnett law (consistent with our emulator).
    MaxwellGarnett,
    /// eps_p = alpha K.
    Parallel,
}

impl Concentration {
    /// The model named `maxwell`, `maxwell-garnett` or `parallel`.
    pub fn parse(name: &str) -> Option<Concentration> {
        match name {
            "maxwell" => Some(Concentration::Maxwell),
            "maxwell-garnett" => Some(Concentration::MaxwellGarnett),
            "parallel" => Some(Concentration::Parallel),
            _ => None,
        }
    }

    /// Solids fraction eps_p of normalised permittivity K.
    pub fn eps_p(&self, k: f64, sensor: &Sensor) -> f64 {
        let (el, eh) = (sensor.eps_low(), sensor.eps_high());
        match self {
            Concentration::Maxwell => maxwell_eps_p(k, eh / el, sensor.packed_fraction),
            Concentration::MaxwellGarnett => mg_inverse_eps_p(k, el, eh, sensor.particle_permittivity),
            Concentration::Parallel => sensor.packed_fraction * k.clamp(0.0, 1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instruments::ect::sensor::maxwell_garnett;

    #[test]
    fn mg_inverse_undoes_the_mixture_and_normalise_spans_0_to_1() {
        let (eg, es, alpha) = (1.0, 5.0, 0.6);
        let eh = maxwell_garnett(eg, es, alpha);
        for i in 0..=20 {
            let f = alpha * i as f64 / 20.0;
            let k = (maxwell_garnett(eg, es, f) - eg) / (eh - eg);
            assert!((mg_inverse_eps_p(k, eg, eh, es) - f).abs() < 1e-12, "fraction {f}");
        }
        assert_eq!(normalise(&[1.0, 3.0, 2.0], &[1.0, 1.0, 1.0], &[2.0, 3.0, 5.0]), vec![0.0, 1.0, 0.25]);
    }
}
