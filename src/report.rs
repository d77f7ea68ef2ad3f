//! `report.json` (schema in `docs/interface.md`): metrics and stage timings
//! of a run. Keys may be added, never renamed; a stage a scene does not need
//! is absent, not zero.

use crate::io::atomic::write_atomic;
use crate::sim::GasReport;
use anyhow::Result;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// An instrument's metrics, serialised from its typed metrics struct (keys
/// in alphabetical order).
pub type Metrics = serde_json::Map<String, serde_json::Value>;

/// The report form of typed metrics (a struct whose fields are the metric
/// names, or a map of them).
pub fn metrics_of<T: Serialize>(m: &T) -> Metrics {
    match serde_json::to_value(m) {
        Ok(serde_json::Value::Object(map)) => map,
        _ => Metrics::new(),
    }
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct Report {
    pub case: String,
    pub version: String,
    pub threads: usize,
    pub seed: u64,
    pub wall_time_s: f64,
    /// Wall time per stage, s.
    pub stages_s: BTreeMap<String, f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dem: Option<DemReport>,
    pub instruments: BTreeMap<String, InstrumentReport>,
    /// Gas stage statistics (grid, pressure solver, mass balance); absent
    /// for a pure-DEM scene.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gas: Option<GasReport>,
    /// The on-line bed analysis (`[analysis]`); absent when the case has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub analysis: Option<crate::sim::analysis::AnalysisReport>,
    /// Warnings the run printed (too few steps per contact, ...).
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct DemReport {
    pub particles: usize,
    pub collision_steps: u64,
    /// Particles x collision steps / wall time of the DEM stage.
    pub particle_steps_per_s: f64,
    /// Largest overlap over the smaller diameter during the run.
    pub max_overlap_over_d: f64,
    pub dt_coll_s: f64,
    /// Shortest contact time over the collision step.
    pub steps_per_contact: f64,
    pub neighbor_builds: u64,
    pub end_time_s: f64,
    pub kinetic_energy_j: f64,
    /// Mean particle z [4.19] at the end, m.
    pub bed_height_m: f64,
    pub pair_contacts: usize,
    pub wall_contacts: usize,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct InstrumentReport {
    pub runtime_s: f64,
    pub metrics: Metrics,
}

impl Report {
    pub fn add_stage(&mut self, name: &str, seconds: f64) {
        *self.stages_s.entry(name.to_string()).or_insert(0.0) += seconds;
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        let mut text = serde_json::to_string_pretty(self)?;
        text.push('\n');
        write_atomic(path, text.as_bytes())
    }
}
