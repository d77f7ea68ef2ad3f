//! The study file (TOML): a base case, the parameters to vary, the seeds,
//! how to run each variant and what to collect from its `report.json`
//! (`docs/studies.md`).

use crate::error::InputError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A study as written by a user.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// Name of the study (default: the file's stem).
    #[serde(default)]
    pub name: Option<String>,
    /// The base case file, relative to the study file.
    pub base: PathBuf,
    /// Overrides applied to every variant (`KEY=VALUE`, as `--set`).
    #[serde(default)]
    pub set: Vec<String>,
    /// Seeds: every variant runs once per seed. Empty: the case's own seed.
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// Stop every run at this simulated time (s) instead of the case's end.
    #[serde(default)]
    pub until_s: Option<f64>,
    /// Worker threads per run (results do not depend on it).
    #[serde(default = "one")]
    pub threads: usize,
    /// Start every variant from this saved particle state (`spoutlab run
    /// --from-state`: a raw `state.bin` or a `truth.h5`), relative to the
    /// study file; e.g. a settled bed made once for all variants.
    #[serde(default)]
    pub from_state: Option<PathBuf>,
    /// Dotted paths into each `report.json` to gather, e.g. `dem.bed_height_m`.
    #[serde(default)]
    pub collect: Vec<String>,
    /// Classify each finished variant's flow regime (`docs/regimes.md`)
    /// from the pressure drop of this name in its `[analysis]` (e.g.
    /// `plate_0.01`) and its averaged fields, in `study collect`.
    #[serde(default)]
    pub regime_drop: Option<String>,
    /// Axes of a grid: the variants are their Cartesian product.
    #[serde(default)]
    pub axis: Vec<Axis>,
    /// Explicit variants, run in addition to the grid.
    #[serde(default)]
    pub variant: Vec<ExplicitVariant>,
    #[serde(default)]
    pub local: LocalSettings,
    #[serde(default)]
    pub slurm: SlurmSettings,
}

fn one() -> usize {
    1
}

/// One axis of the grid: one key, or several keys set together (paired
/// values, e.g. p-p and p-w restitution).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Dotted case-file paths set by this axis.
    pub keys: Vec<String>,
    /// The points of the axis: a value per point when there is one key, an
    /// array of as many values as keys when there are several.
    pub values: Vec<toml::Value>,
}

/// A variant given by its overrides.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ExplicitVariant {
    /// Dotted path -> value.
    pub set: toml::Table,
}

/// The local executor.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LocalSettings {
    /// Runs at a time (default 1).
    #[serde(default = "one")]
    pub concurrent: usize,
}

impl Default for LocalSettings {
    fn default() -> Self {
        LocalSettings { concurrent: 1 }
    }
}

/// The Slurm executor: one job array, one task per variant.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlurmSettings {
    /// `--partition`.
    #[serde(default)]
    pub partition: Option<String>,
    /// `--time` per task (Slurm's format, e.g. "02:00:00").
    #[serde(default)]
    pub time: Option<String>,
    /// `--mem` per task (e.g. "2G").
    #[serde(default)]
    pub mem: Option<String>,
    /// `--cpus-per-task` (default: the study's `threads`).
    #[serde(default)]
    pub cpus_per_task: Option<usize>,
    /// Tasks running at once (`--array=...%N`).
    #[serde(default)]
    pub max_running: Option<usize>,
    /// Further `sbatch` options, passed as given.
    #[serde(default)]
    pub extra: Vec<String>,
}

/// Read and check a study file.
pub fn load(path: &Path) -> Result<StudyFile, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read file: {e}")))?;
    let value: toml::Table = text.parse().map_err(|e: toml::de::Error| InputError::new(path, "", format!("TOML syntax error: {}", e.message())))?;
    let study: StudyFile =
        serde_path_to_error::deserialize(toml::Value::Table(value)).map_err(|e| InputError::new(path, e.path().to_string(), e.inner().to_string()))?;
    check(path, &study)?;
    Ok(study)
}

fn check(path: &Path, s: &StudyFile) -> Result<(), InputError> {
    let bad = |field: &str, problem: String| Err(InputError::new(path, field, problem));
    if s.threads == 0 || s.threads > 4096 {
        return bad("threads", format!("{} is not a thread count in 1..=4096", s.threads));
    }
    if s.local.concurrent == 0 || s.local.concurrent > 1024 {
        return bad("local.concurrent", format!("{} is not in 1..=1024", s.local.concurrent));
    }
    if let Some(t) = s.until_s {
        if !(t.is_finite() && t > 0.0) {
            return bad("until_s", format!("{t} is not a positive time"));
        }
    }
    if s.axis.is_empty() && s.variant.is_empty() {
        return bad("axis", "the study has no [[axis]] and no [[variant]]: nothing to vary".into());
    }
    for (i, a) in s.axis.iter().enumerate() {
        let field = format!("axis[{i}]");
        if a.keys.is_empty() {
            return bad(&format!("{field}.keys"), "no key".into());
        }
        if a.values.is_empty() {
            return bad(&format!("{field}.values"), "no value".into());
        }
        if a.keys.len() > 1 {
            for (j, v) in a.values.iter().enumerate() {
                match v.as_array() {
                    Some(row) if row.len() == a.keys.len() => {}
                    _ => return bad(&format!("{field}.values[{j}]"), format!("expected an array of {} values (one per key)", a.keys.len())),
                }
            }
        }
    }
    for (i, c) in s.collect.iter().enumerate() {
        if c.is_empty() || c.split('.').any(str::is_empty) {
            return bad(&format!("collect[{i}]"), format!("`{c}` is not a dotted path"));
        }
    }
    if let Some(n) = s.slurm.max_running {
        if n == 0 {
            return bad("slurm.max_running", "0 tasks at a time".into());
        }
    }
    Ok(())
}
