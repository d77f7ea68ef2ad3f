//! Instrument emulators and their analyses (`docs/instruments.md`). Each
//! instrument has two halves kept apart: the emulator turns simulated truth
//! into raw data, the analysis turns raw data (ours or a real instrument's)
//! into measurements; scoring is where both meet.
//!
//! A case lists instruments as TOML tables under `[instruments.<name>]`;
//! each instrument parses its own table (unknown fields rejected) and is
//! driven by the run loop through [`Instrument`].

pub mod dia;
pub mod ect;
pub mod pept;
pub mod piv;
pub mod plugin;

use crate::config::Case;
use crate::error::InputError;
use crate::report::Metrics;
use anyhow::Result;
use plugin::{Analyses, AnalysisMetrics};
use std::path::Path;

pub use crate::sim::{Observer, SampleContext, Wetness};

/// An emulator attached to a run: sampled during the run (its
/// [`Observer`] half), then finished.
pub trait Instrument: Observer {
    /// Write raw data and analysis results under `dir` (= `run dir/<name>`),
    /// plots under `plots`, and return the metrics for the report.
    fn finish(&mut self, dir: &Path, plots: &Path) -> Result<Metrics>;

    /// The keys of `metrics` (as `finish` returned them) scored on the data
    /// their parameters were fitted to: labelled in the report, never
    /// headlines.
    fn in_sample(&self, _metrics: &Metrics) -> Vec<String> {
        Vec::new()
    }

    /// As [`Instrument::finish`], also running the user's `analyses` of this
    /// instrument's kind on the same raw data and scoring each against the
    /// truth ([`plugin`]). Instruments without outside analyses keep this
    /// default.
    fn finish_with(&mut self, dir: &Path, plots: &Path, _analyses: &mut Analyses) -> Result<(Metrics, AnalysisMetrics)> {
        Ok((self.finish(dir, plots)?, AnalysisMetrics::new()))
    }
}

/// The instruments spoutlab emulates itself.
pub const BUILT_IN: [&str; 3] = ["ect", "pept", "piv"];

/// Build every instrument the case lists, in name order.
pub fn build_all(path: &Path, case: &Case) -> Result<Vec<Box<dyn Instrument>>, InputError> {
    build_all_with(path, case, &Analyses::default())
}

/// As [`build_all`], with the instruments of new kinds registered in `extra`.
pub fn build_all_with(path: &Path, case: &Case, extra: &Analyses) -> Result<Vec<Box<dyn Instrument>>, InputError> {
    let mut out: Vec<Box<dyn Instrument>> = Vec::new();
    for (name, table) in &case.instruments {
        let field = format!("instruments.{name}");
        let inst: Box<dyn Instrument> = match (name.as_str(), extra.factory(name)) {
            ("pept", _) => pept::emulator_from_case(path, case, table, &field)?,
            ("ect", _) => ect::emulator_from_case(path, case, table, &field)?,
            ("piv", _) => piv::emulator_from_case(path, case, table, &field)?,
            (_, Some(make)) => make(path, case, table, &field)?,
            (other, None) => {
                let known: Vec<&str> = BUILT_IN.iter().copied().chain(extra.instrument_names()).collect();
                return Err(InputError::new(path, field, format!("unknown instrument `{other}`, expected one of {}", known.join(", "))));
            }
        };
        out.push(inst);
    }
    Ok(out)
}

/// Parse an instrument's table into its config type, naming the field on error.
pub fn parse_table<T: serde::de::DeserializeOwned>(path: &Path, table: &toml::Value, field: &str) -> Result<T, InputError> {
    serde_path_to_error::deserialize(table.clone()).map_err(|e| {
        let sub = e.path().to_string();
        let f = if sub == "." { field.to_string() } else { format!("{field}.{sub}") };
        InputError::new(path, f, e.inner().to_string())
    })
}
