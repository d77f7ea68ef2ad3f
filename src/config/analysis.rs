//! The optional `[analysis]` section of a case file: what the run averages
//! and samples on line for the bed analysis (`docs/scenes.md`, Analysis).
//! Checks that need the domain or the grid run where the analysis is built
//! (`sim::analysis::Analysis::build`).
//!
//! ```toml
//! [analysis]
//! start_s = 2.0                 # start-up excluded from every average
//! every_s = 0.004               # sampling interval (250 Hz)
//! [[analysis.probe]]            # gauge pressure at a point
//! name = "plate"
//! position_m = [0.07, 0.01, 0.01]
//! [[analysis.pressure_drop]]    # p(z_a) - p(z_b), layer averages
//! name = "bed"
//! heights_m = [0.0, 0.5]
//! [[analysis.profile]]          # averaged fields along a line
//! name = "z_0.1"
//! from_m = [0.0, 0.01, 0.1]
//! to_m = [0.145, 0.01, 0.1]
//! points = 29
//! ```

use serde::{Deserialize, Serialize};

/// On-line analysis settings.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisCase {
    /// Samples before this simulated time (s) are not used.
    #[serde(default = "default_start")]
    pub start_s: f64,
    /// Sampling interval, s (rounded up to whole flow or collision steps).
    #[serde(default = "default_every")]
    pub every_s: f64,
    /// Averaging cells (nx, ny, nz) over the domain's bounding box for the
    /// per-cell fields; default the `[gas]` grid (required without `[gas]`).
    pub cells: Option<[usize; 3]>,
    /// Accumulate the per-cell fields (velocity, RMS, solids fraction, flux).
    #[serde(default = "yes")]
    pub fields: bool,
    #[serde(default)]
    pub probe: Vec<Probe>,
    #[serde(default)]
    pub pressure_drop: Vec<PressureDrop>,
    #[serde(default)]
    pub profile: Vec<Profile>,
}

/// Gauge pressure in the gas cell containing a point (needs `[gas]`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Probe {
    pub name: String,
    /// m
    pub position_m: [f64; 3],
}

/// Pressure drop between two heights (needs `[gas]`): layer-averaged
/// pressures; 0 means the plate, the domain top the outlet.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PressureDrop {
    pub name: String,
    /// (z_a, z_b) with z_a < z_b, m.
    pub heights_m: [f64; 2],
}

/// A straight line along which the averaged fields are reported.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    pub name: String,
    pub from_m: [f64; 3],
    pub to_m: [f64; 3],
    /// Evenly spaced points including both ends, >= 2.
    pub points: usize,
}

fn default_start() -> f64 {
    2.0
}
fn default_every() -> f64 {
    0.004
}
fn yes() -> bool {
    true
}
