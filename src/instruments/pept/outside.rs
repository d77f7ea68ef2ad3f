//! PEPT as an [`InstrumentKind`]: outside analyses locate the tracer from
//! the run's lines of response and are scored like the built-in
//! Birmingham method ([`super::score::score_locations`]).

use super::birmingham::Location;
use super::locations::write_locations;
use super::lor::Lor;
use super::score::{score_locations, LocationMetrics};
use super::track::Trajectory;
use crate::instruments::plugin::{run_each, Analyses, AnalysisMetrics, InstrumentKind};
use crate::report::metrics_of;
use anyhow::Result;
use std::path::Path;

/// The PEPT instrument's kind.
pub struct Pept;

/// The raw data of a PEPT run.
pub struct PeptLors<'a> {
    /// Every recorded line of response in time order (t s, end points m).
    pub lors: &'a [Lor],
    /// The run's lines per location and overlap (`[instruments.pept]`), for
    /// analyses that sample as the built-in one does.
    pub sample: usize,
    pub overlap: usize,
}

impl InstrumentKind for Pept {
    const NAME: &'static str = "pept";
    type Raw<'a> = PeptLors<'a>;
    /// Tracer locations (time s, position m); those with `valid = false`
    /// are not scored.
    type Measurement = Vec<Location>;
}

/// Run every outside PEPT analysis on `raw`, write each one's locations to
/// `dir/analyses/<name>_locations.csv`, and score them against the tracer's
/// true path `truth` (the location metrics of the built-in analysis, plus
/// `locations`, the number returned).
pub fn score_outside(analyses: &mut Analyses, raw: &PeptLors<'_>, truth: &Trajectory, dir: &Path) -> Result<AnalysisMetrics> {
    let mut out = AnalysisMetrics::new();
    let names: Vec<String> = analyses.of::<Pept>().iter().map(|a| a.name().to_string()).collect();
    run_each::<Pept>(analyses.of::<Pept>(), raw, |i, locs| {
        write_locations(&dir.join("analyses").join(format!("{}_locations.csv", names[i])), &locs)?;
        let mut m = metrics_of(&LocationMetrics::from(&score_locations(&locs, truth, true)));
        m.insert("locations".into(), locs.len().into());
        out.insert(names[i].clone(), m);
        Ok(())
    })?;
    Ok(out)
}
