//! Wet particles and sprayed droplets (`docs/wet.md`; chapter 4 of the
//! seed thesis): droplets carried by the spout gas [4.1]-[4.3], captured
//! by the particles [4.12]-[4.15], moisture [4.16] that lowers the
//! restitution [4.17]-[4.18], evaporation and heat [4.4]-[4.11].
//!
//! A scene with `[wet]` carries one [`Wet`] stage (`sim::Simulation::wet`);
//! a dry scene has none of its state. The stage exchanges with the gas
//! inside each flow step through [`crate::coupling::FlowHook`] and hands
//! the contacts their per-particle e_n through
//! [`crate::dem::damping::PerParticleRestitution`].

pub mod build;
pub mod capture;
pub mod checkpoint;
pub mod droplets;
pub mod evaporation;
pub mod gas;
pub mod growth;
pub mod moisture;
pub mod plots;
pub mod properties;
pub mod report;
pub mod restitution;
pub mod stages;
pub mod step;
pub mod transfer;
pub mod truth;

use crate::config::gas::DragChoice;
use crate::config::wet::RestitutionModel;
use crate::coupling::kernel::ParticleKernel;
pub use droplets::Droplets;
pub use moisture::Moisture;
pub use report::{WetReport, WetSeries, WetStats};
use restitution::MoistureRestitution;

/// Where and how fast droplets are sprayed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spray {
    /// (x, y) rectangle of the inlet on the plate, m.
    pub min: [f64; 2],
    pub max: [f64; 2],
    /// Superficial gas velocity of the inlet, m/s.
    pub u_sup: f64,
    /// Droplets per second, between `start_s` and `end_s`.
    pub rate_per_s: f64,
    /// Their velocity at injection.
    pub injection: crate::config::wet::Injection,
    pub start_s: f64,
    pub end_s: f64,
}

/// Bins of the time-averaged e_n map over (x, z), averaged over y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapBins {
    pub n: [usize; 2],
    pub lo: [f64; 2],
    pub h: [f64; 2],
}

impl MapBins {
    /// Bin of a position (clamped to the map), row-major with z the row.
    #[inline]
    pub fn bin(&self, x: f64, z: f64) -> usize {
        let b = |v: f64, k: usize| (((v - self.lo[k]) / self.h[k]).floor().max(0.0) as usize).min(self.n[k] - 1);
        b(z, 1) * self.n[0] + b(x, 0)
    }
}

/// Settings of the wet stage (from `[wet]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WetParams {
    pub model: RestitutionModel,
    pub law: MoistureRestitution,
    pub mass_change: bool,
    pub volume_growth: bool,
    pub evaporation: bool,
    /// Gas temperature (K) and the dry particles' specific heat (J/(kg K)).
    pub t_gas: f64,
    pub cp_dry: f64,
    /// Interval of the time series, s.
    pub every_s: f64,
    /// Time averages (report, e_n map) take the samples from this time on, s.
    pub average_from_s: f64,
    /// End of the run (s) and the number of equal stages of wetting
    /// between `average_from_s` and it.
    pub end_s: f64,
    pub stages: usize,
    /// The e_n map's bins: count along x and z, lower corner and bin size (m).
    pub map: MapBins,
    pub spray: Option<Spray>,
    /// Master seed of the droplet positions (one stream per flow step).
    pub seed: u64,
    /// Drag closure, gas viscosity (Pa s) and flow step (s) of the run.
    pub drag: DragChoice,
    pub mu: f64,
    pub dt_flow: f64,
}

/// The wet stage of a run.
#[derive(Clone)]
pub struct Wet {
    pub par: WetParams,
    pub moisture: Moisture,
    pub drops: Droplets,
    pub stats: WetStats,
    pub series: WetSeries,
    /// Flow steps taken (the index of the next step's droplet stream).
    pub steps: u64,
    /// Fraction of a droplet owed to the next step.
    pub carry: f64,
    /// Simulated time of the next series sample, s.
    pub next_sample_s: f64,
    /// Water the particles held at the start, kg.
    pub initial_water_kg: f64,
    /// Sum of the particles' e_n and the number of particle samples per
    /// map bin, over the samples after `average_from_s`.
    pub map_sum: Vec<f64>,
    pub map_count: Vec<f64>,
    /// The neighbour list's skin as the case designed it, m (volume growth
    /// narrows the list's skin from it, [`growth`]).
    pub design_skin: f64,
    kern: Vec<ParticleKernel>,
    cell_b: Vec<f64>,
    cell_bv: [Vec<f64>; 3],
    near: Vec<u32>,
}

impl Wet {
    /// A stage for `n` particles of dry masses `dry_mass` (kg) and volumes
    /// `dry_volume` (m^3), all holding `water` kg at temperature `t0` K.
    pub fn new(par: WetParams, dry_mass: Vec<f64>, dry_volume: Vec<f64>, water: f64, t0: f64, drops: Droplets) -> Self {
        let n = dry_mass.len();
        Wet {
            par,
            moisture: Moisture { water: dry_mass.iter().map(|_| water).collect(), temperature: vec![t0; n], dry_mass, dry_volume },
            drops,
            stats: WetStats::default(),
            series: WetSeries::default(),
            steps: 0,
            carry: 0.0,
            next_sample_s: 0.0,
            initial_water_kg: water * n as f64,
            map_sum: vec![0.0; par.map.n[0] * par.map.n[1]],
            map_count: vec![0.0; par.map.n[0] * par.map.n[1]],
            design_skin: 0.0,
            kern: Vec::new(),
            cell_b: Vec::new(),
            cell_bv: [Vec::new(), Vec::new(), Vec::new()],
            near: Vec::new(),
        }
    }

    /// e_n of particle i from its moisture [4.17] (the dry law's e_n,0 at
    /// X_w = 0).
    pub fn e_n(&self, i: usize) -> f64 {
        self.par.law.e_n(self.moisture.x_w(i))
    }
}
