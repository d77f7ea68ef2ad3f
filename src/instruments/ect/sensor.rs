//! ECT sensor definition (docs/ect.md, "Sensor and field model";
//! SENSOR.toml): a circular column with N electrodes on a ring, a
//! dielectric wall and an earthed screen, plus the materials that fix the
//! empty/full calibration (the full permittivity eps_H by the
//! Maxwell-Garnett mixture of particles in gas at the packed fraction) and
//! the mesh knobs. All lengths in m, angles in degrees at the file boundary.

use crate::error::InputError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Changes whenever the field model changes, so cached S files are not reused.
pub const SOLVER_VERSION: &str = "spoutlab-ect-fem-p1-v1";

/// Gap treatment between electrodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Gaps {
    /// No conductor in the gaps (field passes into wall and outer air).
    Open,
    /// Earthed strips fill the gaps (0 V).
    Grounded,
}

fn default_gaps() -> Gaps {
    Gaps::Open
}
fn default_length() -> f64 {
    0.05
}
fn default_gas() -> f64 {
    1.0
}
fn default_particle() -> f64 {
    5.0
}
fn default_packed() -> f64 {
    0.6
}
fn default_cells() -> f64 {
    60.0
}
fn default_edge_refine() -> f64 {
    32.0
}
fn default_grade() -> f64 {
    0.25
}

/// SENSOR.toml (the standard fields first, then spoutlab's optional extras).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// Number of measurement electrodes in the plane (>= 3).
    pub electrodes: usize,
    /// Inner radius of the column, m (imaging region r < R).
    pub inner_radius_m: f64,
    /// Outer radius of the wall, m (electrodes sit here by default).
    pub wall_outer_radius_m: f64,
    /// Relative permittivity of the wall.
    pub wall_permittivity: f64,
    /// Radius of the earthed screen, m.
    pub screen_radius_m: f64,
    /// Angular span of one electrode, degrees (< 360 / electrodes).
    pub electrode_arc_deg: f64,
    /// Image pixels per side (32 -> 32 x 32).
    pub pixels: usize,
    /// Guard electrodes above and below (informational: the 2D model has no
    /// end effects, guards are what makes that a fair model).
    #[serde(default)]
    pub guards: Option<bool>,
    /// Electrode length along the axis, m: the slab the sensor averages
    /// over and the factor from F/m (2D) to F. Default 0.05.
    #[serde(default = "default_length")]
    pub length_m: f64,
    #[serde(default = "default_gaps")]
    pub gaps: Gaps,
    /// Extra: radius of the electrode ring, m (default wall_outer_radius_m,
    /// electrodes on the outside of the wall; inner_radius_m puts them inside).
    #[serde(default)]
    pub electrode_radius_m: Option<f64>,
    /// Extra: relative permittivity of the gas (empty calibration). Default 1.
    #[serde(default = "default_gas")]
    pub gas_permittivity: f64,
    /// Extra: relative permittivity of the particle material (glass). Default 5.
    #[serde(default = "default_particle")]
    pub particle_permittivity: f64,
    /// Extra: solids fraction of the packed bed used for the full
    /// calibration (alpha in [6.3]). Default 0.6.
    #[serde(default = "default_packed")]
    pub packed_fraction: f64,
    /// Extra: explicit full-calibration permittivity (default: Maxwell-Garnett
    /// of particle_permittivity in gas at packed_fraction).
    #[serde(default)]
    pub full_permittivity: Option<f64>,
    /// Extra: mesh size h = inner_radius_m / mesh_cells_per_radius. Default 60.
    #[serde(default = "default_cells")]
    pub mesh_cells_per_radius: f64,
    /// Extra: element size at the electrode edges is h / mesh_edge_refine. Default 32.
    #[serde(default = "default_edge_refine")]
    pub mesh_edge_refine: f64,
    /// Extra: growth of the element size with distance from an electrode edge
    /// (size = h_edge + grade * distance, capped at h). Default 0.25.
    #[serde(default = "default_grade")]
    pub mesh_grade: f64,
}

/// Maxwell-Garnett permittivity of spheres (eps_i) at volume fraction f in a
/// host (eps_h): eps = eps_h [(eps_i + 2 eps_h) + 2 f (eps_i - eps_h)] /
/// [(eps_i + 2 eps_h) - f (eps_i - eps_h)].
pub fn maxwell_garnett(eps_h: f64, eps_i: f64, f: f64) -> f64 {
    let a = eps_i + 2.0 * eps_h;
    let d = eps_i - eps_h;
    eps_h * (a + 2.0 * f * d) / (a - f * d)
}

impl Sensor {
    /// The default sensor (instruments/ect_seed.toml).
    pub fn seed_default() -> Sensor {
        Sensor {
            electrodes: 12,
            inner_radius_m: 0.07,
            wall_outer_radius_m: 0.075,
            wall_permittivity: 3.0,
            screen_radius_m: 0.09,
            electrode_arc_deg: 26.0,
            pixels: 32,
            guards: Some(true),
            length_m: 0.05,
            gaps: Gaps::Open,
            electrode_radius_m: None,
            gas_permittivity: 1.0,
            particle_permittivity: 5.0,
            packed_fraction: 0.6,
            full_permittivity: None,
            mesh_cells_per_radius: 60.0,
            mesh_edge_refine: 32.0,
            mesh_grade: 0.25,
        }
    }

    pub fn load(path: &Path) -> Result<Sensor, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
        let de = toml::Deserializer::parse(&text).map_err(|e| InputError::new(path, "", e.to_string()))?;
        let s: Sensor = serde_path_to_error::deserialize(de).map_err(|e| {
            let f = e.path().to_string();
            InputError::new(path, if f == "." { String::new() } else { f }, e.inner().to_string())
        })?;
        s.validate(path)?;
        Ok(s)
    }

    pub fn electrode_radius(&self) -> f64 {
        self.electrode_radius_m.unwrap_or(self.wall_outer_radius_m)
    }
    pub fn eps_low(&self) -> f64 {
        self.gas_permittivity
    }
    /// Full-calibration permittivity eps_H (packed bed).
    pub fn eps_high(&self) -> f64 {
        self.full_permittivity.unwrap_or_else(|| maxwell_garnett(self.gas_permittivity, self.particle_permittivity, self.packed_fraction))
    }
    pub fn n_pairs(&self) -> usize {
        self.electrodes * (self.electrodes - 1) / 2
    }
    /// Pairs (i, j), 0-based, i < j, in the file order 1-2, 1-3, ..., 11-12.
    pub fn pairs(&self) -> Vec<(usize, usize)> {
        let n = self.electrodes;
        let mut v = Vec::with_capacity(self.n_pairs());
        for i in 0..n {
            for j in i + 1..n {
                v.push((i, j));
            }
        }
        v
    }
    /// Mesh size in the imaging region, m.
    pub fn mesh_h(&self) -> f64 {
        self.inner_radius_m / self.mesh_cells_per_radius
    }

    pub fn validate(&self, path: &Path) -> Result<(), InputError> {
        let err = |f: &str, p: String| Err(InputError::new(path, f, p));
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if self.electrodes < 3 || self.electrodes > 64 {
            return err("electrodes", format!("{} is outside 3..=64", self.electrodes));
        }
        if !pos(self.inner_radius_m) {
            return err("inner_radius_m", format!("must be > 0, got {}", self.inner_radius_m));
        }
        if !(self.wall_outer_radius_m.is_finite() && self.wall_outer_radius_m > self.inner_radius_m) {
            return err("wall_outer_radius_m", format!("must exceed inner_radius_m ({}), got {}", self.inner_radius_m, self.wall_outer_radius_m));
        }
        if !(self.screen_radius_m.is_finite() && self.screen_radius_m > self.wall_outer_radius_m) {
            return err("screen_radius_m", format!("must exceed wall_outer_radius_m ({}), got {}", self.wall_outer_radius_m, self.screen_radius_m));
        }
        if !(self.wall_permittivity.is_finite() && self.wall_permittivity >= 1.0) {
            return err("wall_permittivity", format!("must be >= 1, got {}", self.wall_permittivity));
        }
        let pitch = 360.0 / self.electrodes as f64;
        if !(self.electrode_arc_deg.is_finite() && self.electrode_arc_deg > 0.0 && self.electrode_arc_deg < pitch) {
            return err("electrode_arc_deg", format!("must be in (0, {pitch}) for {} electrodes, got {}", self.electrodes, self.electrode_arc_deg));
        }
        if self.pixels < 4 || self.pixels > 256 {
            return err("pixels", format!("{} is outside 4..=256", self.pixels));
        }
        if !pos(self.length_m) {
            return err("length_m", format!("must be > 0, got {}", self.length_m));
        }
        if let Some(re) = self.electrode_radius_m {
            if !(re.is_finite() && re >= self.inner_radius_m && re < self.screen_radius_m) {
                return err("electrode_radius_m", format!("must be in [inner_radius_m, screen_radius_m), got {re}"));
            }
        }
        if !(self.gas_permittivity.is_finite() && self.gas_permittivity >= 1.0) {
            return err("gas_permittivity", format!("must be >= 1, got {}", self.gas_permittivity));
        }
        if !(self.particle_permittivity.is_finite() && self.particle_permittivity > self.gas_permittivity) {
            return err("particle_permittivity", format!("must exceed gas_permittivity, got {}", self.particle_permittivity));
        }
        if !(self.packed_fraction > 0.0 && self.packed_fraction < 0.75) {
            return err("packed_fraction", format!("must be in (0, 0.75), got {}", self.packed_fraction));
        }
        if let Some(f) = self.full_permittivity {
            if !(f.is_finite() && f > self.gas_permittivity) {
                return err("full_permittivity", format!("must exceed gas_permittivity, got {f}"));
            }
        }
        if !(self.mesh_cells_per_radius >= 8.0 && self.mesh_cells_per_radius <= 1000.0) {
            return err("mesh_cells_per_radius", format!("must be in [8, 1000], got {}", self.mesh_cells_per_radius));
        }
        if !(self.mesh_edge_refine >= 1.0 && self.mesh_edge_refine <= 256.0) {
            return err("mesh_edge_refine", format!("must be in [1, 256], got {}", self.mesh_edge_refine));
        }
        if !(self.mesh_grade > 0.01 && self.mesh_grade <= 2.0) {
            return err("mesh_grade", format!("must be in (0.01, 2], got {}", self.mesh_grade));
        }
        Ok(())
    }

    /// Content hash of everything that determines S (FNV-1a 64 over the
    /// canonical TOML of the sensor plus the solver version tag).
    pub fn content_hash(&self) -> String {
        let text = toml::to_string(self).unwrap_or_default();
        let mut h: u64 = 0xcbf29ce484222325;
        for b in text.bytes().chain(SOLVER_VERSION.bytes()) {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
        format!("{h:016x}")
    }
}
