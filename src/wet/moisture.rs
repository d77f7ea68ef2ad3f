//! Wet state of the particles: dry mass and volume, water held, uniform
//! temperature (`docs/wet.md`, Particle state). Structure of arrays in
//! the DEM's particle order.

/// Per-particle wet state.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Moisture {
    /// Mass of the dry particle m_p,0, kg.
    pub dry_mass: Vec<f64>,
    /// Volume of the dry particle, m^3.
    pub dry_volume: Vec<f64>,
    /// Water held m_moist, kg (never negative).
    pub water: Vec<f64>,
    /// Particle temperature (uniform in the particle), K.
    pub temperature: Vec<f64>,
}

impl Moisture {
    /// Moisture content X_w = m_moist / (m_p,0 + m_moist) [4.16], kg/kg.
    #[inline]
    pub fn x_w(&self, i: usize) -> f64 {
        let w = self.water[i];
        if w > 0.0 {
            w / (self.dry_mass[i] + w)
        } else {
            0.0
        }
    }

    /// Heat capacity of particle i with its water, J/K.
    #[inline]
    pub fn heat_capacity(&self, i: usize, cp_dry: f64) -> f64 {
        self.dry_mass[i] * cp_dry + self.water[i] * super::properties::CP_WATER
    }

    /// Water mass that gives moisture content `x_w` to a dry mass `m0` (kg): m0 X / (1 - X).
    pub fn water_for(m0: f64, x_w: f64) -> f64 {
        m0 * x_w / (1.0 - x_w)
    }

    pub fn len(&self) -> usize {
        self.water.len()
    }

    pub fn is_empty(&self) -> bool {
        self.water.is_empty()
    }
}
