//! Two-way gas-particle coupling (`docs/model.md`, sections Coupling and
//! Flow step): map particles to the grid (porosity and the drag sink [2.4]),
//! solve the gas for dt_flow, interpolate u_f and grad p back to the
//! particles and sub-cycle the DEM dt_flow/dt_coll collision steps.
//!
//! Per flow step:
//! 1. eps_f(cell) = 1 - (1/V_cell) sum_i V_i W_i(cell) [2.32]-[2.34].
//! 2. At each particle (same kernel): eps_f, u_f of the current gas field;
//!    beta/(1-eps_f) from the drag closure with the particle's velocity now;
//!    drag_coef_i = V_i beta/(1-eps_f) (kg/s). The sink per cell is
//!    B = sum_i drag_coef_i W / V_cell and B v_s = sum_i drag_coef_i v_i W / V_cell
//!    (particle velocities of this flow step), averaged to the faces.
//! 3. Gas step ([`crate::gas::solver`]), driven by [`crate::sim::Flow`].
//! 4. u_f and grad p of the new gas field at each particle: the DEM sees
//!    F = drag_coef (u_f - v) with its current v in every sub-step, plus
//!    -V_p grad p (ext_force) [2.9].

pub mod drag;
pub mod exchange;
pub mod hook;
pub mod kernel;
pub mod scatter;

pub use exchange::Coupling;
pub use hook::FlowHook;
