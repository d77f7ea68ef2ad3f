//! spoutlab: a virtual measurement lab for dense gas-solid flows.
//!
//! A CFD-DEM simulator of spout fluidized beds (`docs/model.md`) with
//! emulators of the instruments used on them (`docs/instruments.md`). Data
//! flows one way, each layer using only those above it in this list:
//!
//! - plumbing with no model in it: [`error`], [`runtime`], [`simd`], [`score`];
//! - the case file's schema and its own validation: [`config`];
//! - file formats (tables, arrays, the HDF5 truth, atomic writes): [`io`];
//! - the physics, each checking what it needs when the scene is built:
//!   [`dem`], [`gas`], [`coupling`], and the wet particles and droplets [`wet`];
//! - figures: [`plot`];
//! - the simulation of a scene, its time loop and its recorder: [`sim`];
//! - emulators (truth -> raw data), analyses (raw data -> measurement, also
//!   on outside files) and scores: [`instruments`];
//! - what the commands do: [`report`], [`glossary`], [`run`], [`bench`],
//!   [`sweep`], [`cli`];
//! - with the `python` feature, the Python extension module (`src/python/`,
//!   docs/python.md), over all of the above.

/// A 3-vector of f64 (positions m, velocities m/s, forces N).
pub type V3 = nalgebra::Vector3<f64>;

pub mod bench;
pub mod cli;
pub mod config;
pub mod coupling;
pub mod dem;
pub mod error;
pub mod gas;
pub mod glossary;
pub mod instruments;
pub mod io;
pub mod plot;
#[cfg(feature = "python")]
mod python;
pub mod report;
pub mod run;
pub mod runtime;
pub mod score;
pub mod sim;
pub mod simd;
pub mod study;
pub mod summary_page;
pub mod sweep;
pub mod wet;
