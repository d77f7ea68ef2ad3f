//! The expanded study: every variant with its overrides and seed, a stable
//! id, and the folder layout of a study directory:
//!
//! ```text
//! DIR/plan.json            the expanded plan (what every variant is)
//! DIR/runs/vNNNN/          one variant's run folder (`spoutlab run --out`)
//! DIR/tasks/vNNNN.json     how its last attempt ended (exit code, time, stderr tail)
//! DIR/tasks/vNNNN.out, .err  that attempt's standard output and error
//! DIR/collected.csv, .h5   the gathered table (`study collect`)
//! DIR/plots/               collected metrics over the varied parameters
//! DIR/slurm/               job script and task logs of the Slurm executor
//! ```

use super::spec::StudyFile;
use crate::error::InputError;
use crate::io::atomic::write_atomic;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One run of the study.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Variant {
    /// `vNNNN`, its index in the plan.
    pub id: String,
    /// The varied parameters (dotted path, value as TOML text), in axis order.
    pub params: Vec<(String, String)>,
    /// `--seed` for the run (None: the case's own seed).
    pub seed: Option<u64>,
}

/// The expanded study, stored as `plan.json` in the study folder.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Plan {
    pub name: String,
    /// Absolute path of the base case.
    pub base: PathBuf,
    /// Overrides common to every variant.
    pub set: Vec<String>,
    pub until_s: Option<f64>,
    pub threads: usize,
    /// Absolute path of the saved state every variant starts from.
    #[serde(default)]
    pub from_state: Option<PathBuf>,
    pub collect: Vec<String>,
    /// Pressure drop the regime classifier reads ([`super::spec::StudyFile::regime_drop`]).
    #[serde(default)]
    pub regime_drop: Option<String>,
    /// Names of the varied parameters (first key of each axis, then the
    /// keys of explicit variants), for tables and plots.
    pub param_names: Vec<String>,
    /// Number of grid axes (the plots use the first one or two).
    pub axes: usize,
    pub variants: Vec<Variant>,
}

impl Plan {
    /// Expand a study file read from `path`.
    pub fn expand(path: &Path, s: &StudyFile) -> Result<Plan, InputError> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let base = dir.join(&s.base);
        let base = base.canonicalize().map_err(|e| InputError::new(path, "base", format!("{}: {e}", base.display())))?;
        // Its existence is checked when the study runs (`super::prepare`),
        // so a study file naming a state not yet made still expands.
        let from_state = match &s.from_state {
            Some(f) => Some(std::path::absolute(dir.join(f)).map_err(|e| InputError::new(path, "from_state", e.to_string()))?),
            None => None,
        };
        let mut points: Vec<Vec<(String, String)>> = vec![vec![]];
        for a in &s.axis {
            let mut next = Vec::with_capacity(points.len() * a.values.len());
            for p in &points {
                for v in &a.values {
                    let vals: Vec<&toml::Value> = if a.keys.len() == 1 { vec![v] } else { v.as_array().map(|r| r.iter().collect()).unwrap_or_default() };
                    let mut q = p.clone();
                    q.extend(a.keys.iter().zip(vals).map(|(k, v)| (k.clone(), v.to_string())));
                    next.push(q);
                }
            }
            points = next;
        }
        if s.axis.is_empty() {
            points.clear();
        }
        for v in &s.variant {
            points.push(v.set.iter().map(|(k, v)| (k.clone(), v.to_string())).collect());
        }
        let seeds: Vec<Option<u64>> = if s.seeds.is_empty() { vec![None] } else { s.seeds.iter().map(|&x| Some(x)).collect() };
        let mut variants = Vec::new();
        for p in &points {
            for &seed in &seeds {
                variants.push(Variant { id: format!("v{:04}", variants.len()), params: p.clone(), seed });
            }
        }
        let mut param_names: Vec<String> = s.axis.iter().map(|a| a.keys[0].clone()).collect();
        for v in &s.variant {
            for k in v.set.keys() {
                if !param_names.contains(k) {
                    param_names.push(k.clone());
                }
            }
        }
        let name = s.name.clone().unwrap_or_else(|| path.file_stem().map(|x| x.to_string_lossy().into_owned()).unwrap_or_else(|| "study".into()));
        Ok(Plan {
            name,
            base,
            set: s.set.clone(),
            until_s: s.until_s,
            threads: s.threads,
            from_state,
            collect: s.collect.clone(),
            regime_drop: s.regime_drop.clone(),
            param_names,
            axes: s.axis.len(),
            variants,
        })
    }

    /// Every override of variant `i`: the common ones, then its own.
    pub fn overrides(&self, i: usize) -> Vec<String> {
        let mut all = self.set.clone();
        all.extend(self.variants[i].params.iter().map(|(k, v)| format!("{k}={v}")));
        all
    }

    /// The run folder of variant `i` in the study folder `dir`.
    pub fn run_dir(&self, dir: &Path, i: usize) -> PathBuf {
        dir.join("runs").join(&self.variants[i].id)
    }

    /// The value of parameter `name` in variant `i` (TOML text), if it sets it.
    pub fn param(&self, i: usize, name: &str) -> Option<&str> {
        self.variants[i].params.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }

    /// Write the plan into a new study folder, or check that the folder's
    /// plan is this one (a study folder holds one study).
    pub fn store_or_check(&self, dir: &Path, study_path: &Path) -> Result<()> {
        let file = dir.join("plan.json");
        if file.exists() {
            let old: Plan = serde_json::from_str(&std::fs::read_to_string(&file)?).with_context(|| format!("reading {}", file.display()))?;
            if &old != self {
                return Err(InputError::new(
                    study_path,
                    "",
                    format!("{} holds another study (its plan.json differs from this study file); use a new --out", dir.display()),
                )
                .into());
            }
            return Ok(());
        }
        std::fs::create_dir_all(dir.join("runs")).with_context(|| format!("creating {}", dir.display()))?;
        write_atomic(&file, serde_json::to_string_pretty(self)?.as_bytes())
    }

    /// The plan stored in a study folder.
    pub fn read(dir: &Path) -> Result<Plan> {
        let file = dir.join("plan.json");
        let text = std::fs::read_to_string(&file).map_err(|e| InputError::new(&file, "", format!("not a study folder ({e})")))?;
        Ok(serde_json::from_str(&text).map_err(|e| InputError::new(&file, "", format!("damaged plan: {e}")))?)
    }
}
