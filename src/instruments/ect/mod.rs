//! Electrical capacitance tomography (docs/ect.md): a circular sensor of N
//! electrodes around the column, its 2D field model, the emulation of its
//! capacitances on simulation snapshots and the analysis that works on
//! capacitances from any source.
//!
//! - sensor and field model: [`sensor`] (SENSOR.toml, Maxwell-Garnett
//!   mixture), [`mesh`], [`fem`] (P1 elements for div(eps grad phi) = 0,
//!   capacitance matrix), [`pixels`] (image grid), [`sensitivity`] ([6.1]);
//! - emulation: [`emulate`] (slab fraction -> permittivity -> nonlinear
//!   solve -> capacitances + noise);
//! - analysis: [`analyse`] (normalise [6.4] -> reconstruct -> eps_p [6.3] ->
//!   residual [6.6]), [`caps`] (CAPS.csv), [`concentration`], [`recon`]
//!   (LBP, projected Landweber, Tikhonov), [`symmetry`] and [`kernel`] (the
//!   symmetry-adapted Landweber and its SIMD micro-kernel), [`series`]
//!   (IMAGE.csv, mean/RMS maps, profiles, tomograms);
//! - wet particles: [`wet`] (their permittivity, the wetting scores);
//! - scoring: [`score`]; the instrument a run drives: [`instrument`];
//! - commands: [`cli`] (parsing and dispatch), [`reconstruct`],
//!   [`phantoms`], [`compare`], [`convergence`]; the sweep and the bench are
//!   in `crate::sweep::ect` and `crate::bench::ect`.

pub mod analyse;
pub mod caps;
pub mod cli;
pub mod compare;
pub mod concentration;
pub mod convergence;
pub mod emulate;
pub mod fem;
pub mod instrument;
pub mod kernel;
pub mod mesh;
pub mod outside;
pub mod phantoms;
pub mod pixels;
pub mod recon;
pub mod reconstruct;
pub mod score;
pub mod sensitivity;
pub mod sensor;
pub mod series;
pub mod symmetry;
pub mod wet;

use super::Instrument;
use crate::config::Case;
use crate::error::InputError;
use std::path::Path;

/// Build the emulator from the case's `[instruments.ect]` table.
pub fn emulator_from_case(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<Box<dyn Instrument>, InputError> {
    instrument::EctEmulator::from_case(path, case, table, field).map(|e| Box::new(e) as Box<dyn Instrument>)
}
