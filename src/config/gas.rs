//! The optional `[gas]` section of a case file (checked by
//! `config::validate`; what needs the grid or the mapping kernel, such as
//! inlet coverage, the Courant number and the kernel footprint, is checked
//! where those are built: `gas::build`, `coupling::kernel`).
//!
//! ```toml
//! [gas]
//! cells = [29, 2, 250]          # grid over the domain's bounding box
//! dt_flow_s = 1.0e-4            # whole multiple of time.dt_coll_s
//! background_velocity_m_s = 2.4 # superficial velocity through the plate
//! drag = "koch_hill"            # or "ergun_wen_yu", "beetstra"
//! [[gas.inlet]]                 # sections of the bottom plate
//! name = "spout"
//! min_m = [0.070, 0.0]          # (x, y) rectangle on the plate, m
//! max_m = [0.075, 0.020]
//! velocity_m_s = 43.5           # superficial velocity, m/s
//! ```
//!
//! A bottom face whose centre lies in an inlet section gets that section's
//! superficial velocity (first match); every other open bottom face gets
//! `background_velocity_m_s` (0 = a closed plate). The top of the domain is a
//! pressure outlet. Box faces not listed in `domain.walls` (x or y only, in
//! pairs) are periodic for the gas and the mapping.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GasCase {
    /// Number of cells along x, y, z over the domain's bounding box.
    pub cells: [usize; 3],
    /// Flow time step, s; a whole multiple of `time.dt_coll_s`.
    pub dt_flow_s: f64,
    /// Superficial velocity through open bottom faces outside every inlet, m/s.
    #[serde(default)]
    pub background_velocity_m_s: f64,
    #[serde(default)]
    pub inlet: Vec<Inlet>,
    /// Absolute pressure at the outlet (top), Pa.
    #[serde(default = "default_p_out")]
    pub outlet_pressure_pa: f64,
    /// Gas temperature, K (ideal gas law rho = p M / (R T)).
    #[serde(default = "default_temperature")]
    pub temperature_k: f64,
    /// Molar mass, kg/mol (air 0.02896).
    #[serde(default = "default_molar_mass")]
    pub molar_mass_kg_mol: f64,
    /// Dynamic viscosity, Pa s.
    #[serde(default = "default_mu")]
    pub viscosity_pa_s: f64,
    /// Side walls for the gas: "no_slip" (default) or "free_slip".
    #[serde(default)]
    pub wall: WallSlip,
    /// Drag closure.
    #[serde(default)]
    pub drag: DragChoice,
    /// Half-width of the mapping cube over the particle radius (n = 5 r_p [2.32]).
    #[serde(default = "default_kernel")]
    pub kernel_radii: f64,
    /// Lower bound on the gas volume fraction the gas sees (a cell at maximum
    /// packing or beyond, e.g. by folding at a corner).
    #[serde(default = "default_eps_min")]
    pub eps_min: f64,
    /// Largest Courant number |u| dt / h on any face; a flow step above it
    /// stops the run (convection is implicit upwind, stable beyond 1, so this
    /// is an accuracy guard).
    #[serde(default = "default_max_cfl")]
    pub max_cfl: f64,
    /// Relative tolerance of the pressure solve (2-norm of the mass residual
    /// over that of the right-hand side).
    #[serde(default = "default_tol")]
    pub pressure_tol: f64,
    /// Iteration limit of the pressure solve; reaching it stops the run.
    #[serde(default = "default_max_iter")]
    pub pressure_max_iter: usize,
    /// Pressure solver: "mgpcg" (default; CG with an aggregation-multigrid
    /// V-cycle preconditioner; lexicographic Gauss-Seidel smoother),
    /// "mgpcg_rb" (the same with a parallel red-black smoother), "pcg"
    /// (matrix-free, Jacobi preconditioned) or
    /// "cholesky" (faer sparse Cholesky, symbolic analysis once, numeric
    /// factorisation every step).
    #[serde(default)]
    pub pressure_solver: PressureSolverChoice,
    /// Heights (m) between which the pressure drop series is measured
    /// (layer-averaged pressure in the cells containing them; 0 = at the
    /// plate, the momentum-consistent extrapolation of
    /// `GasSystem::plate_pressure`); default from the plate to the outlet.
    pub pressure_drop_heights_m: Option<[f64; 2]>,
    /// Sampling interval of the pressure-drop series, s (250 Hz default).
    #[serde(default = "default_probe")]
    pub pressure_every_s: f64,
    /// Write eps_f, u_f, p fields into truth.h5 at each particle snapshot.
    #[serde(default = "yes")]
    pub write_fields: bool,
    /// A windbox below the plate feeding every opening (`docs/scenes.md`,
    /// Windbox); absent = the plate velocities are prescribed.
    pub windbox: Option<Windbox>,
}

/// `[gas.windbox]`: a plenum of uniform pressure below the plate, fed with a
/// constant mass flow; each plate face passes the orifice flow of its
/// opening, m = phi C_d A sqrt(2 rho |p_wb - p_cell|) (upstream density, sign
/// of the difference), so the openings share the feed through the windbox
/// pressure, solved implicitly with the bed every flow step.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Windbox {
    /// Depth of the plenum below the plate, m (volume = open bottom area x depth).
    pub height_m: f64,
    /// Volume flow fed into the windbox at the outlet density, m^3/s; default
    /// the flow the plate's velocities give (sum of u A over inlets and background).
    pub feed_m3_s: Option<f64>,
    /// Discharge coefficient C_d of every opening.
    #[serde(default = "default_cd")]
    pub discharge_coefficient: f64,
    /// Open area fraction phi of the perforated plate outside every inlet
    /// (0 = a closed plate: only the inlets are fed), or `"design"`: phi =
    /// phi_k u_bg / u_k, which makes the orifice pressure drops of the
    /// background and every inlet k equal at their design velocities (the
    /// inlets must then share one u_k / phi_k), so a study over u_bg and
    /// u_sp keeps the windbox matched at every point.
    #[serde(default)]
    pub background_open_fraction: OpenFraction,
    /// Closed sections of the plate (e.g. a blocked spout).
    #[serde(default)]
    pub blocked: Vec<PlateSection>,
    /// Response time tau of the opening flows, s (the gas inertia in the
    /// holes; 0 = instantaneous, which oscillates against the bed above).
    #[serde(default = "default_response")]
    pub response_time_s: f64,
}

/// The background open fraction of the plate: a value, or the rule
/// `"design"` ([`Windbox::background_open_fraction`]).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum OpenFraction {
    Value(f64),
    Rule(OpenFractionRule),
}

impl Default for OpenFraction {
    fn default() -> Self {
        OpenFraction::Value(0.0)
    }
}

/// Rules that derive the background open fraction from the velocities.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum OpenFractionRule {
    Design,
}

/// An (x, y) rectangle on the plate, m.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlateSection {
    pub min_m: [f64; 2],
    pub max_m: [f64; 2],
}

/// One section of the bottom plate with its own inflow.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Inlet {
    #[serde(default)]
    pub name: String,
    /// Lower (x, y) corner on the plate, m.
    pub min_m: [f64; 2],
    /// Upper (x, y) corner, m.
    pub max_m: [f64; 2],
    /// Superficial velocity, m/s (upwards).
    pub velocity_m_s: f64,
    /// Open area fraction of this section of the plate (with a windbox).
    #[serde(default = "one")]
    pub open_fraction: f64,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum WallSlip {
    #[default]
    NoSlip,
    FreeSlip,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum DragChoice {
    /// Koch & Hill (2001) [2.5]-[2.8].
    #[default]
    KochHill,
    /// Ergun (eps_f < 0.8) / Wen & Yu (eps_f >= 0.8), Gidaspow's combination.
    ErgunWenYu,
    /// Beetstra, van der Hoef & Kuipers (2007).
    Beetstra,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum PressureSolverChoice {
    /// Jacobi-preconditioned CG.
    Pcg,
    /// faer sparse Cholesky (symbolic analysis once, numeric every step).
    Cholesky,
    /// CG preconditioned by an aggregation-multigrid V-cycle (default).
    #[default]
    Mgpcg,
    /// The same with a red-black (multicolour) Gauss-Seidel smoother whose
    /// colour sweeps run in parallel: the same answer to the solve
    /// tolerance, not bit-identical to "mgpcg" (different smoother), but
    /// identical for any thread count.
    MgpcgRb,
}

fn default_p_out() -> f64 {
    101_325.0
}
fn default_temperature() -> f64 {
    293.15
}
fn default_molar_mass() -> f64 {
    0.02896
}
fn default_mu() -> f64 {
    1.8e-5
}
fn default_kernel() -> f64 {
    5.0
}
fn default_eps_min() -> f64 {
    0.3
}
fn default_max_cfl() -> f64 {
    2.0
}
fn default_tol() -> f64 {
    1e-6
}
fn default_max_iter() -> usize {
    1000
}
fn default_probe() -> f64 {
    0.004
}
fn default_response() -> f64 {
    2.0e-3
}
fn default_cd() -> f64 {
    0.6
}
fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}

/// Number of collision steps per flow step, if dt_flow is a whole multiple.
pub fn substeps(dt_flow: f64, dt_coll: f64) -> Option<u64> {
    let k = (dt_flow / dt_coll).round();
    if k >= 1.0 && (k * dt_coll - dt_flow).abs() <= 1e-9 * dt_flow {
        Some(k as u64)
    } else {
        None
    }
}
