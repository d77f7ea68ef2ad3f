//! The supported Rust API in one import: `use spoutlab::prelude::*;`
//! (`docs/api.md`). It covers the jobs of the command line and the Python
//! package: run a case, read its report, analyse instrument data from any
//! source, score a measurement against the simulated truth, and plug your
//! own analysis or instrument into a run. Everything else in the crate is
//! its implementation (hidden from the documentation, free to change).

// Cases and runs.
pub use crate::config::{load_case, Case};
pub use crate::error::InputError;
pub use crate::report::{AnalysisMetrics, Metrics, Report};
pub use crate::run::{run, run_with, RunOptions, RunResult};
pub use crate::V3;

// Your own analyses and instruments inside a run.
pub use crate::instruments::plugin::{Analyses, Analysis, InstrumentFactory, InstrumentKind, Named};
pub use crate::instruments::{Instrument, Observer, SampleContext, Wetness};
pub use crate::io::checkpoint::{Checkpoint, Decoder, Encoder};

// PIV: images, analysis, vectors, scores.
pub use crate::instruments::piv::analyse::analyse as piv_analyse;
pub use crate::instruments::piv::grid::Grid as PivGrid;
pub use crate::instruments::piv::image::{Img, TruthField};
pub use crate::instruments::piv::outside::{vectors_on_grid, Piv, PivPair};
pub use crate::instruments::piv::score::score_against_field as piv_score_against_field;
pub use crate::instruments::piv::settings::Settings as PivSettings;
pub use crate::instruments::piv::synth::{generate as piv_synth_pair, truth_field as piv_synth_truth, Field as PivField, SynthParams as PivSynthParams};
pub use crate::instruments::piv::vectors::VectorField;

// PEPT: lines of response, the Birmingham method, tracks, scores.
pub use crate::instruments::pept::birmingham::{locate_all as pept_locate_all, prepare as pept_lines, LocateOpts as PeptLocateOpts, Location};
pub use crate::instruments::pept::lor::{read_lors, Lor, TimeUnit};
pub use crate::instruments::pept::outside::{Pept, PeptLors};
pub use crate::instruments::pept::score::{score_locations as pept_score_locations, LocationMetrics as PeptLocationMetrics};
pub use crate::instruments::pept::track::Trajectory;

// ECT: sensor, sensitivity, reconstruction, scores.
pub use crate::instruments::ect::analyse::analyse as ect_analyse;
pub use crate::instruments::ect::outside::{Ect, EctPlane};
pub use crate::instruments::ect::recon::Recon as EctRecon;
pub use crate::instruments::ect::score::score_plane as ect_score_plane;
pub use crate::instruments::ect::sensor::Sensor as EctSensor;
