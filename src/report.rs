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

/// The metrics of several analyses of one instrument, by analysis name.
pub type AnalysisMetrics = std::collections::BTreeMap<String, Metrics>;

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
    /// Crate version of the binary that wrote the report.
    pub version: String,
    /// Git commit the binary was built from, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub git_commit: Option<String>,
    /// Start of the run, UTC, RFC 3339 to the second.
    pub started_at: String,
    /// The case file as given on the command line.
    pub case_file: String,
    /// `--set KEY=VALUE` overrides in the order applied (`--seed` and
    /// `--until` as `seed=S` and `time.end_s=T`).
    pub overrides: Vec<String>,
    /// The case the run used: the file after the overrides, every default
    /// filled in.
    pub resolved_case: serde_json::Value,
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
    /// Wet particles and droplets (`[wet]`, `docs/wet.md`); absent for a dry scene.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wet: Option<crate::wet::WetReport>,
    /// Warnings the run printed (too few steps per contact, ...).
    pub warnings: Vec<String>,
    /// Files the run wrote into its folder (relative, sorted; the report
    /// itself, written last as the completion mark, left out).
    pub files: Vec<String>,
    /// Present when a stop signal ended the run early.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<Interruption>,
    /// Simulated time of the checkpoint this run went on from, s
    /// (`spoutlab run --resume`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resumed_from_s: Option<f64>,
}

/// How a run was cut short: its truth ends at `time_s`, the instruments'
/// analyses were not run.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Interruption {
    /// `SIGINT` or `SIGTERM`.
    pub signal: String,
    /// Simulated time reached, s.
    pub time_s: f64,
}

/// The DEM stage of a run (`report.json`, `dem`).
#[derive(Debug, Clone, Serialize, Default, schemars::JsonSchema)]
pub struct DemReport {
    /// Particles in the scene.
    pub particles: usize,
    /// Collision (DEM) time steps taken.
    pub collision_steps: u64,
    /// Particles x collision steps / wall time of the DEM stage, 1/s.
    pub particle_steps_per_s: f64,
    /// Largest contact overlap over the smaller diameter during the run (-).
    pub max_overlap_over_d: f64,
    /// Collision time step, s.
    pub dt_coll_s: f64,
    /// Shortest contact time over the collision step (-).
    pub steps_per_contact: f64,
    /// Neighbour-list rebuilds.
    pub neighbor_builds: u64,
    /// Simulated time at the end, s.
    pub end_time_s: f64,
    /// Translational + rotational kinetic energy at the end, J.
    pub kinetic_energy_j: f64,
    /// Mean particle z [4.19] at the end, m.
    pub bed_height_m: f64,
    /// Particle-particle contacts at the end.
    pub pair_contacts: usize,
    /// Particle-wall contacts at the end.
    pub wall_contacts: usize,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct InstrumentReport {
    pub runtime_s: f64,
    pub metrics: Metrics,
    /// Metrics scored on the data their parameters were fitted to (zero or
    /// optimistic by construction): reported, never shown as headlines.
    pub in_sample: Vec<String>,
    /// The metrics of each outside analysis run on this instrument's raw
    /// data (`crate::instruments::plugin`), by its name.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub analyses: AnalysisMetrics,
}

/// Git commit the binary was built from (`build.rs`), when known.
pub fn git_commit() -> Option<String> {
    option_env!("SPOUTLAB_GIT_COMMIT").map(str::to_string)
}

/// `t` as an RFC 3339 UTC time to the second (`2026-12-18T00:06:20Z`).
pub fn rfc3339_utc(t: std::time::SystemTime) -> String {
    let secs = t.duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// Proleptic Gregorian (year, month, day) of `z` days after 1970-01-01
/// (H. Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, UNIX_EPOCH};

    #[test]
    fn utc_times_match_known_dates() {
        assert_eq!(rfc3339_utc(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        // 2000-02-29 12:34:56 UTC (a leap day of a century leap year).
        assert_eq!(rfc3339_utc(UNIX_EPOCH + Duration::from_secs(951_827_696)), "2000-02-29T12:34:56Z");
        // 2100-03-01 (2100 is not a leap year): 4,107,542,400 s.
        assert_eq!(rfc3339_utc(UNIX_EPOCH + Duration::from_secs(4_107_542_400)), "2100-03-01T00:00:00Z");
    }
}
