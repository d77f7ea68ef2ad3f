//! The optional `[gas]` section of a case file and its validation.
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

use crate::config::case::{Case, Domain};
use crate::config::validate::{diameter_bounds, domain_bounds};
use crate::error::InputError;
use serde::{Deserialize, Serialize};
use std::path::Path;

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
fn yes() -> bool {
    true
}

/// Universal gas constant, J/(mol K).
pub const R_GAS: f64 = 8.314_462_618;

/// Number of collision steps per flow step, if dt_flow is a whole multiple.
pub fn substeps(dt_flow: f64, dt_coll: f64) -> Option<u64> {
    let k = (dt_flow / dt_coll).round();
    if k >= 1.0 && (k * dt_coll - dt_flow).abs() <= 1e-9 * dt_flow {
        Some(k as u64)
    } else {
        None
    }
}

fn pos(path: &Path, field: &str, v: f64) -> Result<(), InputError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(InputError::new(path, field, format!("must be a positive finite number, got {v}")))
    }
}

/// Range and consistency checks of `[gas]` (called from `config::validate`).
pub fn validate(path: &Path, case: &Case, g: &GasCase) -> Result<(), InputError> {
    for (k, &n) in g.cells.iter().enumerate() {
        if n == 0 || n > 4096 {
            return Err(InputError::new(path, format!("gas.cells[{k}]"), format!("must lie in 1..=4096, got {n}")));
        }
    }
    pos(path, "gas.dt_flow_s", g.dt_flow_s)?;
    pos(path, "gas.outlet_pressure_pa", g.outlet_pressure_pa)?;
    pos(path, "gas.temperature_k", g.temperature_k)?;
    pos(path, "gas.molar_mass_kg_mol", g.molar_mass_kg_mol)?;
    pos(path, "gas.viscosity_pa_s", g.viscosity_pa_s)?;
    pos(path, "gas.max_cfl", g.max_cfl)?;
    pos(path, "gas.pressure_every_s", g.pressure_every_s)?;
    if !(g.kernel_radii.is_finite() && g.kernel_radii >= 1.0 && g.kernel_radii <= 20.0) {
        return Err(InputError::new(path, "gas.kernel_radii", format!("must lie in [1, 20], got {}", g.kernel_radii)));
    }
    if !(g.eps_min > 0.0 && g.eps_min < 1.0) {
        return Err(InputError::new(path, "gas.eps_min", format!("must lie in (0, 1), got {}", g.eps_min)));
    }
    if !(g.pressure_tol > 0.0 && g.pressure_tol < 1.0) {
        return Err(InputError::new(path, "gas.pressure_tol", format!("must lie in (0, 1), got {}", g.pressure_tol)));
    }
    if g.pressure_max_iter == 0 {
        return Err(InputError::new(path, "gas.pressure_max_iter", "must be at least 1"));
    }
    if !(g.background_velocity_m_s.is_finite() && g.background_velocity_m_s >= 0.0) {
        return Err(InputError::new(path, "gas.background_velocity_m_s", format!("must be >= 0, got {}", g.background_velocity_m_s)));
    }
    let dt_coll = case.time.dt_coll_s;
    if substeps(g.dt_flow_s, dt_coll).is_none() {
        return Err(InputError::new(
            path,
            "gas.dt_flow_s",
            format!(
                "{:e} s is not a whole multiple of time.dt_coll_s = {:e} s (ratio {:.6}); the particles are sub-cycled dt_flow/dt_coll times per flow step",
                g.dt_flow_s,
                dt_coll,
                g.dt_flow_s / dt_coll
            ),
        ));
    }
    let (lo, hi) = domain_bounds(&case.domain);
    let h: Vec<f64> = (0..3).map(|k| (hi[k] - lo[k]) / g.cells[k] as f64).collect();
    // The kernel's footprint per axis is bounded (see coupling::kernel).
    let d_max = case.species.iter().map(|s| diameter_bounds(s).1).fold(0.0, f64::max);
    for k in 0..3 {
        let half = g.kernel_radii * d_max / 2.0;
        if 2.0 * half / h[k] + 2.0 > crate::coupling::kernel::MAX_1D as f64 {
            return Err(InputError::new(
                path,
                format!("gas.cells[{k}]"),
                format!(
                    "cell size {:.3e} m is too small for the mapping cube of half-width {:.3e} m (kernel_radii x r_p): at most {} cells per axis; use coarser cells",
                    h[k],
                    half,
                    crate::coupling::kernel::MAX_1D - 2
                ),
            ));
        }
    }
    if let Domain::Box { walls, .. } = &case.domain {
        for (a, b) in [("x-", "x+"), ("y-", "y+")] {
            let ha = walls.iter().any(|w| w == a);
            let hb = walls.iter().any(|w| w == b);
            if ha != hb {
                return Err(InputError::new(path, "domain.walls", format!("with [gas], faces {a} and {b} must both be walls or both be open (periodic gas)")));
            }
        }
    }
    let mut u_max = g.background_velocity_m_s;
    for (i, s) in g.inlet.iter().enumerate() {
        let f = format!("gas.inlet[{i}]");
        for k in 0..2 {
            if !(s.min_m[k].is_finite() && s.max_m[k].is_finite() && s.min_m[k] < s.max_m[k]) {
                return Err(InputError::new(path, format!("{f}.min_m"), format!("component {k} must be finite and below max_m's")));
            }
            if s.max_m[k] <= lo[k] || s.min_m[k] >= hi[k] {
                return Err(InputError::new(path, &f, format!("lies outside the bottom plate along axis {k}")));
            }
        }
        if !(s.velocity_m_s.is_finite() && s.velocity_m_s >= 0.0) {
            return Err(InputError::new(path, format!("{f}.velocity_m_s"), format!("must be >= 0, got {}", s.velocity_m_s)));
        }
        // Must cover at least one bottom face centre.
        let covers = (0..g.cells[0]).any(|i| {
            let x = lo[0] + (i as f64 + 0.5) * h[0];
            x >= s.min_m[0] && x < s.max_m[0]
        }) && (0..g.cells[1]).any(|j| {
            let y = lo[1] + (j as f64 + 0.5) * h[1];
            y >= s.min_m[1] && y < s.max_m[1]
        });
        if !covers {
            return Err(InputError::new(
                path,
                &f,
                format!(
                    "covers no bottom cell centre of the {}x{} grid (cell size {:.3e} x {:.3e} m); widen it or refine gas.cells",
                    g.cells[0], g.cells[1], h[0], h[1]
                ),
            ));
        }
        u_max = u_max.max(s.velocity_m_s);
    }
    let cfl = u_max * g.dt_flow_s / h[2];
    if cfl > g.max_cfl {
        return Err(InputError::new(
            path,
            "gas.dt_flow_s",
            format!(
                "inflow of {u_max} m/s gives a Courant number {cfl:.3} on the {:.3e} m cells above the plate, above gas.max_cfl = {}; use dt_flow_s <= {:.3e} s",
                h[2],
                g.max_cfl,
                g.max_cfl * h[2] / u_max
            ),
        ));
    }
    if let Some([a, b]) = g.pressure_drop_heights_m {
        if !(a.is_finite() && b.is_finite() && a < b && a >= lo[2] && b <= hi[2]) {
            return Err(InputError::new(path, "gas.pressure_drop_heights_m", format!("must be two increasing heights inside [0, {}] m", hi[2])));
        }
    }
    Ok(())
}
