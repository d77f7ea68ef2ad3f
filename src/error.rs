//! Error kinds that decide the exit status: bad input -> 2, numerical
//! trouble or internal failure -> 1 (`docs/interface.md`).

use std::path::{Path, PathBuf};
use thiserror::Error;

/// Bad input: an unreadable or invalid file, an unknown field, an out-of-range
/// or inconsistent value. Printed as one line `FILE: FIELD: PROBLEM` (the
/// FIELD part left out when empty); exit 2.
#[derive(Debug, Clone, Error)]
#[error("{}", self.line())]
pub struct InputError {
    pub file: PathBuf,
    pub field: String,
    pub problem: String,
}

/// The FILE part of an error about a command-line argument.
pub const COMMAND_LINE: &str = "<command line>";

/// The FILE part of an error about a file given as the empty string.
pub const EMPTY_PATH: &str = "<empty path>";

impl InputError {
    pub fn new(file: impl AsRef<Path>, field: impl Into<String>, problem: impl Into<String>) -> Self {
        InputError { file: file.as_ref().to_path_buf(), field: field.into(), problem: problem.into() }
    }

    /// An error about a command-line argument (`--flag`).
    pub fn arg(flag: impl Into<String>, problem: impl Into<String>) -> Self {
        Self::new(COMMAND_LINE, flag, problem)
    }

    /// The one-line form; any line break an underlying parser produced is
    /// folded, and an empty file name is shown as `<empty path>`.
    fn line(&self) -> String {
        let fold = |s: &str| s.split(['\n', '\r']).map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ");
        let file = self.file.display().to_string();
        let file = if file.is_empty() { EMPTY_PATH.to_string() } else { fold(&file) };
        let problem = fold(&self.problem);
        if self.field.is_empty() {
            format!("{file}: {problem}")
        } else {
            format!("{file}: {}: {problem}", fold(&self.field))
        }
    }
}

/// Numerical trouble detected during a run (overlap too deep, NaN, a particle
/// leaving the domain, a solver that does not converge): the run stops with
/// this diagnosis; exit 1.
#[derive(Debug, Clone, Error)]
#[error("numerical failure: {diagnosis}")]
pub struct NumericalError {
    pub diagnosis: String,
}

impl NumericalError {
    pub fn new(diagnosis: impl Into<String>) -> Self {
        NumericalError { diagnosis: diagnosis.into() }
    }
}

/// A run stopped by a signal (SIGINT, SIGTERM) after writing its outputs
/// marked interrupted; exit 128 + the signal (130, 143).
#[derive(Debug, Clone, Error)]
#[error("interrupted by {name} at t = {time_s} s; truth.h5 and report.json (marked interrupted) written")]
pub struct Interrupted {
    pub signal: i32,
    pub name: &'static str,
    /// Simulated time reached, s.
    pub time_s: f64,
}

/// A command other than a run stopped by a signal (a study: its running
/// variants were stopped and stay pending); exit 128 + the signal.
#[derive(Debug, Clone, Error)]
#[error("stopped by {name}; the unfinished variants stay pending (run the study again to continue)")]
pub struct Stopped {
    pub signal: i32,
    pub name: &'static str,
}

/// Exit status for an error chain: 2 when any cause is an [`InputError`],
/// 128 + the signal for an [`Interrupted`] run or a [`Stopped`] command,
/// else 1.
pub fn exit_code(err: &anyhow::Error) -> i32 {
    if err.chain().any(|c| c.downcast_ref::<InputError>().is_some()) {
        2
    } else if let Some(i) = err.chain().find_map(|c| c.downcast_ref::<Interrupted>()) {
        128 + i.signal
    } else if let Some(s) = err.chain().find_map(|c| c.downcast_ref::<Stopped>()) {
        128 + s.signal
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_error_is_one_line_and_maps_to_exit_2() {
        let e = InputError::new("a.toml", "time.dt_coll_s", "must be\npositive");
        assert_eq!(e.to_string(), "a.toml: time.dt_coll_s: must be positive");
        assert_eq!(InputError::new("a.csv", "", "empty").to_string(), "a.csv: empty");
        assert_eq!(InputError::new("", "x", "bad\r\n\n  value").to_string(), "<empty path>: x: bad value");
        let chained = anyhow::Error::new(e).context("loading the case");
        assert_eq!(exit_code(&chained), 2);
        assert_eq!(exit_code(&anyhow::Error::new(NumericalError::new("NaN"))), 1);
    }
}
