//! PIV and DIA camera instrument (docs/piv.md): a camera emulator on the
//! simulated bed, an analytic tracer-image generator with exact truth, and
//! a stand-alone multi-pass cross-correlation analysis [3.1] for any grey
//! frame pair; DIA [3.2]-[3.5] and the solids flux [3.6] are in
//! `instruments::dia`.
//!
//! - `emulate` (with `camera`): truth snapshots -> frames;
//! - `analyse` (with `settings`, `grid`, `pass`, `window`, `correlate`,
//!   `deform`, `interp`, `signal`, `validate`): frames -> `vectors`;
//! - `truth`: per-IA ground truth of emulated frames; `score`: vectors,
//!   DIA and flux against it, the typed metrics;
//! - `instrument`: the instrument a run drives; `phantom`: known-motion
//!   phantoms of a run's snapshot; `synth`: synthetic pairs; `image`: frame
//!   and truth files; `exchange`: the vectors in m/s, OpenPIV's layout and
//!   a JSON sidecar; `plots`: figures;
//! - `cli`: the `piv` subcommands.
//!
//! Sweeps are in `crate::sweep::piv`, benchmarks in `crate::bench::piv`.

pub mod analyse;
pub mod camera;
pub mod cli;
pub mod correlate;
pub mod deform;
pub mod emulate;
pub mod exchange;
pub mod grid;
pub mod image;
pub mod instrument;
pub mod interp;
pub mod outside;
pub mod pass;
pub mod phantom;
pub mod plots;
pub mod score;
pub mod settings;
pub mod signal;
pub mod synth;
pub mod truth;
pub mod validate;
pub mod vectors;
pub mod window;

use super::Instrument;
use crate::config::Case;
use crate::error::InputError;
use std::path::Path;

/// Build the instrument from the case's `[instruments.piv]` table.
pub fn emulator_from_case(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<Box<dyn Instrument>, InputError> {
    instrument::from_case(path, case, table, field)
}
