//! Normal restitution of a wet particle [4.17] and of a pair [4.18]
//! (`docs/wet.md`, Restitution).

pub use crate::dem::damping::harmonic_mean;

/// e_n,0 and e_n,sat of [4.17].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoistureRestitution {
    /// Restitution of a dry particle.
    pub e_dry: f64,
    /// Restitution approached as the moisture grows.
    pub e_sat: f64,
}

impl MoistureRestitution {
    /// e_n = (e_n,0 - e_n,sat) 10^(-5 X_w) + e_n,sat [4.17], X_w in kg/kg.
    #[inline]
    pub fn e_n(&self, x_w: f64) -> f64 {
        (self.e_dry - self.e_sat) * 10f64.powf(-5.0 * x_w) + self.e_sat
    }
}
