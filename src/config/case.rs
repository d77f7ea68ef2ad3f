//! The case file (TOML) as written by a user. Every struct rejects unknown
//! fields; values are SI units, named in the field (`_m`, `_s`, `_kg_m3`).
//! Validation of ranges and consistency lives in [`super::validate`]; the
//! physics checks (contact time against the step, grid and kernel limits)
//! live with the physics and run when a scene is built.

use serde::{Deserialize, Serialize};

/// A whole scene.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Name used for the default output directory `runs/<name>`.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Master seed; placement and instruments derive their streams from it.
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub domain: Domain,
    /// Gravitational acceleration, m/s^2.
    #[serde(default = "default_gravity")]
    pub gravity_m_s2: [f64; 3],
    pub species: Vec<Species>,
    pub contact: Contact,
    pub placement: Vec<Placement>,
    pub time: Time,
    #[serde(default)]
    pub guard: Guard,
    #[serde(default)]
    pub neighbor: Neighbor,
    #[serde(default)]
    pub output: Output,
    /// Gas phase and two-way coupling (`docs/model.md`, Gas phase, Coupling, Flow step); absent = pure DEM.
    #[serde(default)]
    pub gas: Option<super::gas::GasCase>,
    /// On-line bed analysis (`docs/scenes.md`, Analysis); absent = none.
    #[serde(default)]
    pub analysis: Option<super::analysis::AnalysisCase>,
    /// Wet particles and droplets (`docs/wet.md`); absent = dry (and left
    /// out of the resolved case, which a dry run writes as before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wet: Option<super::wet::WetCase>,
    /// Instruments to emulate, `[instruments.<name>]` tables parsed by each
    /// instrument (see `crate::instruments`).
    #[serde(default)]
    pub instruments: std::collections::BTreeMap<String, toml::Value>,
}

fn default_seed() -> u64 {
    1
}
fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// Shape of the vessel. All domains have their lower corner at the origin:
/// a box spans `[0, size_m]`, a cylinder of diameter D has its axis along z
/// at (D/2, D/2) and spans `[0, D]^2 x [0, height_m]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, tag = "shape", rename_all = "snake_case")]
pub enum Domain {
    Box {
        size_m: [f64; 3],
        /// Which box faces are solid walls: any of "x-", "x+", "y-", "y+",
        /// "z-", "z+". Default: all six.
        #[serde(default = "all_faces")]
        walls: Vec<String>,
        /// Internal axis-aligned solids (spout tube walls, baffles).
        #[serde(default)]
        solids: Vec<SolidBox>,
    },
    Cylinder {
        diameter_m: f64,
        height_m: f64,
        /// Solid bottom plate (z = 0) and lid (z = height). Default both.
        #[serde(default = "yes")]
        bottom_wall: bool,
        #[serde(default = "yes")]
        top_wall: bool,
        #[serde(default)]
        solids: Vec<SolidBox>,
    },
}

fn all_faces() -> Vec<String> {
    ["x-", "x+", "y-", "y+", "z-", "z+"].iter().map(|s| s.to_string()).collect()
}
fn yes() -> bool {
    true
}

/// An axis-aligned solid box inside the domain.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SolidBox {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

/// A particle species.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Species {
    pub name: String,
    /// Monodisperse diameter, m. Give this or `diameter_range_m`.
    pub diameter_m: Option<f64>,
    /// Uniformly distributed diameters in [min, max], m.
    pub diameter_range_m: Option<[f64; 2]>,
    pub density_kg_m3: f64,
}

/// Contact law parameters per pair type.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// Particle-particle.
    pub pp: PairLaw,
    /// Particle-wall.
    pub pw: PairLaw,
}

/// Linear spring / dash-pot / slider parameters [2.15]-[2.28].
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PairLaw {
    /// Normal restitution coefficient, [0, 1].
    pub e_n: f64,
    /// Tangential restitution coefficient, [0, 1].
    pub e_t: f64,
    /// Coulomb friction coefficient, >= 0.
    pub mu: f64,
    /// Normal spring stiffness, N/m.
    pub k_n: f64,
    /// Tangential spring stiffness, what a sticking contact then returns:
    /// - "matched" (default): the stiffness for which a sticking contact
    ///   returns e_t exactly: the tangential damped half-period equals the
    ///   compressive phase of the normal contact (the Deen et al. 2007 rule
    ///   with the friction-free tensile end of a damped contact left out;
    ///   equal to "deen" as e_n -> 1);
    /// - "deen": 2/7 k_n (pi^2 + ln^2 e_t)/(pi^2 + ln^2 e_n), which returns
    ///   e_t only when e_n is close to 1 (e.g. 0.406 for e_t = 0.33 at
    ///   e_n = 0.5, 0.335 at e_n = 0.97);
    /// - "two_sevenths": 2/7 k_n (e.g. 0.371 for e_t = 0.33 at e_n = 0.97);
    /// - a number, N/m.
    #[serde(default)]
    pub k_t: Option<TangentialStiffness>,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum TangentialStiffness {
    Value(f64),
    Named(TangentialRule),
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum TangentialRule {
    TwoSevenths,
    Matched,
    Deen,
}

/// How particles are put into the domain at t = 0.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Species name.
    pub species: String,
    pub count: usize,
    /// Region (axis-aligned box) to fill, m. Defaults to the whole domain.
    pub region_min_m: Option<[f64; 3]>,
    pub region_max_m: Option<[f64; 3]>,
    #[serde(default)]
    pub method: PlacementMethod,
    /// Lattice spacing over the largest diameter (lattice method).
    #[serde(default = "default_spacing")]
    pub spacing_over_d: f64,
    /// Jitter amplitude as a fraction of the free half-gap (lattice method).
    #[serde(default = "default_jitter")]
    pub jitter: f64,
    /// Initial velocity of every placed particle, m/s.
    #[serde(default)]
    pub velocity_m_s: [f64; 3],
    /// Placement seed; defaults to the case seed.
    pub seed: Option<u64>,
}

fn default_spacing() -> f64 {
    1.1
}
fn default_jitter() -> f64 {
    0.9
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Default)]
#[serde(rename_all = "snake_case")]
pub enum PlacementMethod {
    /// Simple-cubic lattice from the bottom of the region up, jittered.
    #[default]
    Lattice,
    /// Random sequential addition without overlap.
    Random,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Collision (particle) time step, s.
    pub dt_coll_s: f64,
    /// End of the simulation, s.
    pub end_s: f64,
    /// Time between particle snapshots in truth.h5, s (0 = only the last).
    #[serde(default)]
    pub snapshot_every_s: f64,
    #[serde(default)]
    pub integrator: Integrator,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// First-order symplectic Euler [2.35] (the seed's scheme).
    #[default]
    SymplecticEuler,
    /// Velocity Verlet (kick-drift-kick).
    VelocityVerlet,
}

/// Stability guard.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Guard {
    /// Stop when any overlap exceeds this fraction of the pair's smaller
    /// diameter.
    #[serde(default = "default_max_overlap")]
    pub max_overlap_over_d: f64,
}

impl Default for Guard {
    fn default() -> Self {
        Guard { max_overlap_over_d: default_max_overlap() }
    }
}
fn default_max_overlap() -> f64 {
    0.1
}

/// Verlet neighbour list settings.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Neighbor {
    /// Skin distance over the largest diameter.
    #[serde(default = "default_skin")]
    pub skin_over_d: f64,
}

impl Default for Neighbor {
    fn default() -> Self {
        Neighbor { skin_over_d: default_skin() }
    }
}
fn default_skin() -> f64 {
    0.1
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Write truth.h5.
    #[serde(default = "yes")]
    pub truth: bool,
    /// Write plots/*.png.
    #[serde(default = "yes")]
    pub plots: bool,
}

impl Default for Output {
    fn default() -> Self {
        Output { truth: true, plots: true }
    }
}

/// Smallest and largest diameter of a species, m.
pub fn diameter_bounds(s: &Species) -> (f64, f64) {
    match (s.diameter_m, s.diameter_range_m) {
        (Some(d), _) => (d, d),
        (None, Some([a, b])) => (a, b),
        _ => (f64::NAN, f64::NAN),
    }
}

/// Lower corner and upper corner of the domain's bounding box, m.
pub fn domain_bounds(d: &Domain) -> ([f64; 3], [f64; 3]) {
    match d {
        Domain::Box { size_m, .. } => ([0.0; 3], *size_m),
        Domain::Cylinder { diameter_m, height_m, .. } => ([0.0; 3], [*diameter_m, *diameter_m, *height_m]),
    }
}
