//! Particles that grow by their captured water [4.15] and the neighbour
//! list (`docs/wet.md`, Volume growth). The list's cells are at least the
//! design diameter d_0 plus the skin s wide, and its 27-cell stencil finds
//! every pair closer than one cell width c: a pair of diameters up to d is
//! listed whenever closer than d + s' when d + s' <= c. So a growing bed
//! keeps the effective skin s' = min(s, c - d_max) (rebuilds come sooner
//! as it shrinks) and stops with a diagnosis once s' would fall below
//! [`MIN_SKIN_FRACTION`] of the design skin, before any contact is missed.

use super::Wet;
use crate::dem::DemSystem;
use crate::error::NumericalError;

/// Smallest effective skin, as a fraction of the design skin, a growing
/// bed may run with (rebuilds up to 1 / this fraction times as often).
pub const MIN_SKIN_FRACTION: f64 = 0.25;

/// Largest diameter (m) the neighbour list of `dem` covers with a skin of
/// `MIN_SKIN_FRACTION` times `design_skin` (m).
pub fn largest_diameter(dem: &DemSystem, design_skin: f64) -> f64 {
    dem.nl.cell_size() - MIN_SKIN_FRACTION * design_skin
}

impl Wet {
    /// Fit the neighbour list's skin to the grown particles: s' = min(s, c -
    /// d_max); an error (exit 1) naming the largest particle when it has
    /// outgrown [`largest_diameter`].
    pub fn fit_skin(&self, dem: &mut DemSystem, time: f64) -> Result<(), NumericalError> {
        let design = self.design_skin;
        let p = &dem.p;
        let Some((i, r)) = p.radius.iter().copied().enumerate().fold(None, |b: Option<(usize, f64)>, (i, r)| match b {
            Some((_, rb)) if rb >= r => b,
            _ => Some((i, r)),
        }) else {
            return Ok(());
        };
        let (d, cell) = (2.0 * r, dem.nl.cell_size());
        let limit = largest_diameter(dem, design);
        if d > limit {
            let x = p.pos[i];
            let d0 = 2.0 * (3.0 * self.moisture.dry_volume[i] / (4.0 * std::f64::consts::PI)).cbrt();
            return Err(NumericalError::new(format!(
                "t = {time:.6e} s: particle {i} at ({:.4e}, {:.4e}, {:.4e}) m has grown by its water (X_w = {:.4}) from {:.4} mm to {:.4} mm, \
                 beyond the {:.4} mm the neighbour list covers (cells of {:.4} mm, at least the design diameter plus the skin of {:.4} mm; at least {} of the skin kept): \
                 contacts would be missed; widen the cells with a larger neighbor.skin_over_d or spray less water",
                x.x,
                x.y,
                x.z,
                self.moisture.x_w(i),
                d0 * 1e3,
                d * 1e3,
                limit * 1e3,
                cell * 1e3,
                design * 1e3,
                MIN_SKIN_FRACTION
            )));
        }
        dem.nl.skin = design.min(cell - d);
        Ok(())
    }
}
