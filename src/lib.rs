//! spoutlab: a virtual measurement lab for dense gas-solid flows.
//!
//! A CFD-DEM simulator of spout fluidized beds (`docs/model.md`) with
//! emulators of the instruments used on them (`docs/instruments.md`). Data
//! flows one way, each layer using only those above it in this list:
//!
//! - plumbing with no model in it: [`error`], `runtime`, `simd`, `score`;
//! - the case file's schema and its own validation: [`config`];
//! - file formats (tables, arrays, the HDF5 truth, atomic writes): [`io`];
//! - the physics, each checking what it needs when the scene is built:
//!   `dem`, `gas`, `coupling`, and the wet particles and droplets `wet`;
//! - figures: `plot`;
//! - the simulation of a scene, its time loop and its recorder: `sim`;
//! - emulators (truth -> raw data), analyses (raw data -> measurement, also
//!   on outside files) and scores: [`instruments`];
//! - what the commands do: [`report`], `glossary`, [`run`], `bench`,
//!   `sweep`, `cli`;
//! - with the `python` feature, the Python extension module (`src/python/`,
//!   docs/python.md), over all of the above.
//!
//! A program using the crate needs only [`prelude`] (`docs/api.md`): run a
//! case ([`run::run`]), plug its own analyses or instruments into the run
//! ([`instruments::plugin`]), analyse and score instrument data. The other
//! modules are the implementation; they are public for the binary and the
//! tests, hidden from the documentation and not part of the API.

/// A 3-vector of f64 (positions m, velocities m/s, forces N).
pub type V3 = nalgebra::Vector3<f64>;

// The supported API: the prelude and the modules it draws from.
pub mod config;
pub mod error;
pub mod instruments;
pub mod io;
pub mod prelude;
pub mod report;
pub mod run;

// The implementation: public to the binary, the benchmarks and the
// integration tests, left out of the documentation and free to change.
#[doc(hidden)]
pub mod bench;
#[doc(hidden)]
pub mod cli;
#[doc(hidden)]
pub mod coupling;
#[doc(hidden)]
pub mod dem;
#[doc(hidden)]
pub mod gas;
#[doc(hidden)]
pub mod glossary;
#[doc(hidden)]
pub mod plot;
#[cfg(feature = "python")]
mod python;
#[doc(hidden)]
pub mod runtime;
#[doc(hidden)]
pub mod score;
#[doc(hidden)]
pub mod sim;
#[doc(hidden)]
pub mod simd;
#[doc(hidden)]
pub mod study;
#[doc(hidden)]
pub mod summary_page;
#[doc(hidden)]
pub mod sweep;
#[doc(hidden)]
pub mod wet;
