//! PEPT instrument (docs/pept.md): positron emission particle tracking with
//! a parallel-screens camera.
//!
//! Emulator: [`camera`] (two planar heads), [`track`] (true trajectories,
//! chained particles, analytic paths), [`emulate`] (18F decays, positron
//! range, acollinearity, acceptance, blur, scatter, randoms, time stamps),
//! [`lor`] (LoR files in the `pept` library's layout), [`synth`] (files from
//! an analytic path).
//! Analysis (works on any LoR file): [`analyse`] (the entry), with
//! [`birmingham`] (Birmingham method, automatic f_opt), [`post`]
//! (field-of-view exits, [`spline`] smoothing, 6-point regression velocity
//! [5.1]), [`maps`] (Eulerian, (r, z), occupancy [6.7]), [`locations`] (its
//! files) and [`plots`].
//! [`score`] compares with the truth and holds the run's typed metrics;
//! [`instrument`] drives it all inside `spoutlab run`; [`cli`] parses
//! `spoutlab pept ...` (its sweep and bench are in `crate::sweep::pept` and
//! `crate::bench::pept`).

pub mod analyse;
pub mod birmingham;
pub mod camera;
pub mod cli;
pub mod emulate;
pub mod instrument;
pub mod locations;
pub mod lor;
pub mod maps;
pub mod outside;
pub mod plots;
pub mod post;
pub mod score;
pub mod spline;
pub mod synth;
pub mod track;

use super::Instrument;
use crate::config::Case;
use crate::error::InputError;
use std::path::Path;

/// Build the emulator from the case's `[instruments.pept]` table.
pub fn emulator_from_case(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<Box<dyn Instrument>, InputError> {
    Ok(Box::new(instrument::build(path, case, table, field)?))
}
