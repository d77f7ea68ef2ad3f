//! The `[wet]` table of a case: moisture-dependent restitution, sprayed
//! droplets, evaporation and heat (`docs/wet.md`). Absent = a dry scene
//! that carries none of this state.

use serde::{Deserialize, Serialize};

/// How contacts take their normal restitution.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum RestitutionModel {
    /// Per particle from its moisture [4.17], harmonic mean per pair [4.18].
    #[default]
    Variable,
    /// The contact laws' e_n whatever the moisture (moisture still tracked).
    Constant,
}

/// Wet particles and droplets.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WetCase {
    #[serde(default)]
    pub restitution: RestitutionModel,
    /// e_n of a dry particle, e_n,0 of [4.17]; default `contact.pp.e_n`.
    #[serde(default)]
    pub e_n_dry: Option<f64>,
    /// e_n of a saturated particle, e_n,sat of [4.17].
    #[serde(default = "e_sat")]
    pub e_n_sat: f64,
    /// Captured droplets add their mass and momentum to the particle
    /// [4.12]-[4.15]; false: the particle's mass and velocity stay, only its
    /// moisture grows ("variable e_n, mass fixed").
    #[serde(default = "yes")]
    pub mass_change: bool,
    /// The particle's volume grows by the captured water's, V_p' = V_p + V_d [4.15].
    #[serde(default)]
    pub volume_growth: bool,
    /// Moisture evaporates into the (dry) gas [4.4]-[4.8].
    #[serde(default)]
    pub evaporation: bool,
    /// Moisture content X_w [4.16] of every particle at the start, kg/kg.
    #[serde(default)]
    pub initial_moisture: f64,
    /// Particle temperature at the start, K (the gas's is `gas.temperature_k`).
    #[serde(default = "t25")]
    pub particle_temperature_k: f64,
    /// Specific heat of the dry particle material, J/(kg K) (glass).
    #[serde(default = "cp_glass")]
    pub particle_heat_capacity_j_kg_k: f64,
    /// Interval of the wet time series (mean e_n, moisture), s.
    #[serde(default = "every")]
    pub every_s: f64,
    /// Stages of wetting the report splits the analysis window
    /// [analysis.start_s, time.end_s] into: equal time windows
    /// (`docs/wet.md`, Stages of wetting).
    #[serde(default = "three")]
    pub stages: usize,
    /// Droplets sprayed with the gas of one inlet; absent = none.
    #[serde(default)]
    pub droplets: Option<DropletCase>,
}

/// Droplets injected with the gas of an inlet section.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DropletCase {
    /// Name of the `[[gas.inlet]]` they enter with.
    pub inlet: String,
    /// Droplets per second.
    pub rate_per_s: f64,
    #[serde(default = "d_drop")]
    pub diameter_m: f64,
    #[serde(default = "rho_w")]
    pub density_kg_m3: f64,
    #[serde(default = "t25")]
    pub temperature_k: f64,
    /// Spraying starts and ends at these times, s (no end: to the run's end).
    #[serde(default)]
    pub start_s: f64,
    #[serde(default)]
    pub end_s: Option<f64>,
    /// Velocity the droplets enter the bed with (`docs/wet.md`, Droplets).
    #[serde(default)]
    pub injection: Injection,
}

/// The droplets' velocity at injection, along +z.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Injection {
    /// The inlet's superficial velocity: the gas speed in the nozzle the
    /// droplets leave.
    #[default]
    Superficial,
    /// The gas's interstitial velocity in the inlet cell, u_sup / eps_f.
    Interstitial,
}

fn yes() -> bool {
    true
}
fn e_sat() -> f64 {
    0.10
}
fn t25() -> f64 {
    298.15
}
fn cp_glass() -> f64 {
    840.0
}
fn three() -> usize {
    3
}

fn every() -> f64 {
    0.01
}
fn d_drop() -> f64 {
    4.0e-4
}
fn rho_w() -> f64 {
    998.0
}
