//! Error kinds that decide the exit status (`interface.md`): bad input -> 2,
//! numerical trouble or internal failure -> 1.

use std::fmt;
use std::path::{Path, PathBuf};

/// Bad input: an unreadable or invalid file, an unknown field, an out-of-range
/// or inconsistent value. Printed as one line `FILE: FIELD: PROBLEM`; exit 2.
#[derive(Debug, Clone)]
pub struct InputError {
    pub file: PathBuf,
    pub field: String,
    pub problem: String,
}

impl InputError {
    pub fn new(file: impl AsRef<Path>, field: impl Into<String>, problem: impl Into<String>) -> Self {
        InputError { file: file.as_ref().to_path_buf(), field: field.into(), problem: problem.into() }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Always one line: fold any newline the underlying parser produced.
        let problem = self.problem.replace('\n', " ");
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file.display(), problem)
        } else {
            write!(f, "{}: {}: {}", self.file.display(), self.field, problem)
        }
    }
}

impl std::error::Error for InputError {}

/// Numerical trouble detected during a run (overlap too deep, NaN, a particle
/// leaving the domain, ...): the run stops with this diagnosis; exit 1.
#[derive(Debug, Clone)]
pub struct NumericalError {
    pub diagnosis: String,
}

impl fmt::Display for NumericalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "numerical failure: {}", self.diagnosis)
    }
}

impl std::error::Error for NumericalError {}

/// Exit status for an error chain: 2 when any cause is an [`InputError`].
pub fn exit_code(err: &anyhow::Error) -> i32 {
    if err.chain().any(|c| c.downcast_ref::<InputError>().is_some()) {
        2
    } else {
        1
    }
}
