//! PIV instrument (instruments.md, PIV): camera emulator on simulation
//! snapshots, analytic tracer-image generator, and a stand-alone
//! multi-pass cross-correlation analysis for any grey image pair.

pub mod analyze;
pub mod camera;
pub mod cli;
pub mod correlate;
pub mod deform;
pub mod emulator;
pub mod image;
pub mod interp;
pub mod metrics;
pub mod phantom;
pub mod plots;
pub mod signal;
pub mod sweep;
pub mod synth;
pub mod truth;
pub mod validate;

use super::Instrument;
use crate::config::Case;
use crate::error::InputError;
use std::path::Path;

/// Build the emulator from the case's `[instruments.piv]` table.
pub fn emulator_from_case(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<Box<dyn Instrument>, InputError> {
    emulator::from_case(path, case, table, field)
}
