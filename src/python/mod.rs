//! The Python extension module `spoutlab._native` (cargo feature `python`,
//! built by maturin from `python/pyproject.toml`; docs/python.md). Thin
//! wrappers over the crate's own analyses and scores on numpy arrays: the
//! pure-Python package `spoutlab` (python/spoutlab/) gives them defaults,
//! units in docstrings and type stubs. Nothing here computes anything the
//! command line does not: each function calls the same code as its command.
//!
//! Units at this boundary: PIV in px (frames in grey levels), PEPT in ms and
//! mm (the LORS.csv and locations layouts), ECT capacitances in any
//! consistent unit (pF/m from our field model), lengths of runs in SI.
//! Structured results (scores, summaries) cross as JSON text and become
//! dicts in Python.

mod conv;
mod dia;
mod ect;
mod pept;
mod piv;
mod runs;

use pyo3::prelude::*;

/// The extension module: every function of the submodules.
#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    piv::register(m)?;
    pept::register(m)?;
    ect::register(m)?;
    dia::register(m)?;
    runs::register(m)?;
    Ok(())
}
