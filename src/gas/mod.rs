//! The gas phase (`docs/model.md`, section Gas phase): volume-averaged
//! Navier-Stokes [2.1]-[2.3] on a staggered grid with ideal-gas density and
//! an implicit pressure correction. [`grid`] is the MAC grid with its
//! boundary sections and blocked cells, [`solver`] one flow step,
//! [`stencil`] the pressure matrix, [`pressure`] its solvers,
//! [`multigrid`] the multigrid preconditioner and [`build`] the gas stage of
//! a case with the checks that need the grid; [`windbox`] the plenum below
//! the plate that feeds its openings.

pub mod build;
pub mod grid;
pub mod multigrid;
pub mod par;
pub mod pressure;
pub mod solver;
pub mod stencil;
pub mod windbox;

pub use solver::GasSystem;

/// Universal gas constant, J/(mol K).
pub const R_GAS: f64 = 8.314_462_618;
