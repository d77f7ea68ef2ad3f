//! Running a case from Python (`spoutlab run`): the same run, folder and
//! report; reading the folder is done in Python (`spoutlab.Run`).

use super::conv::{arg_err, py_err};
use crate::run::{run, RunOptions};
use pyo3::prelude::*;
use std::path::PathBuf;

/// Run a case file; returns the run folder. `overrides` are `--set`
/// values (`KEY=VALUE`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (case, out=None, seed=None, until=None, overrides=Vec::new(), threads=None, force=false, quiet=true))]
fn run_case(
    py: Python<'_>,
    case: &str,
    out: Option<&str>,
    seed: Option<u64>,
    until: Option<f64>,
    overrides: Vec<String>,
    threads: Option<usize>,
    force: bool,
    quiet: bool,
) -> PyResult<String> {
    if threads == Some(0) {
        return Err(arg_err("threads", "must be >= 1"));
    }
    let opts =
        RunOptions { case_path: PathBuf::from(case), out: out.map(PathBuf::from), threads, seed, until, overrides, force, quiet, ..RunOptions::default() };
    let res = py.detach(|| run(&opts)).map_err(py_err)?;
    Ok(res.out_dir.display().to_string())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_case, m)?)
}
