//! PEPT instrument (instruments.md). Work in progress.

use super::Instrument;
use crate::config::Case;
use crate::error::InputError;
use std::path::Path;

/// Build the emulator from the case's `[instruments.pept]` table.
pub fn emulator_from_case(path: &Path, _case: &Case, _table: &toml::Value, field: &str) -> Result<Box<dyn Instrument>, InputError> {
    Err(InputError::new(path, field, "the pept emulator is not available in this build yet"))
}
