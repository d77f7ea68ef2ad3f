//! spoutlab: a virtual measurement lab for dense gas-solid flows.
//!
//! A CFD-DEM simulator of spout fluidized beds (`physics.md`) with emulators
//! of the instruments used on them (`instruments.md`). Data flows one way:
//! case file -> [`config`] -> stages ([`dem`], ...) -> ground truth
//! ([`io::truth`]) -> instruments -> [`score`] -> [`io::report`] and plots.

pub mod bench;
pub mod cli;
pub mod config;
pub mod coupling;
pub mod dem;
pub mod error;
pub mod gas;
pub mod instruments;
pub mod io;
pub mod plot;
pub mod run;
pub mod score;
pub mod sweep;
