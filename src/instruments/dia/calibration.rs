//! DIA calibration files (`calibration/*.toml`; docs/piv.md, "DIA") and
//! `spoutlab dia calibrate`: A, B of [3.3] fitted by least squares against
//! the true depth-averaged eps_3D of the interrogation areas of simulated
//! runs (RUN_DIR/piv/ia_truth.csv, written by the PIV emulator), with the
//! provenance of the fit: the case and seed of every run (from its
//! report.json) and the command line.

use super::analyse::fit_ab;
use crate::error::InputError;
use crate::io::table::{for_each_row, Delimiter, Header, ReadSpec};
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A simulated run a calibration was fitted on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunSource {
    /// Case name (report.json `case`).
    pub case: String,
    /// Seed of the run (report.json `seed`).
    pub seed: u64,
}

/// A DIA calibration: eps_3D = a eps_2D / (b - eps_2D), capped at 0.6 [3.3].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub a: f64,
    pub b: f64,
    /// Interrogation areas fitted.
    #[serde(default)]
    pub samples: usize,
    /// RMS of eps_3D(fit) - eps_3D(true) over the samples.
    #[serde(default)]
    pub rms_residual: f64,
    /// The command line that wrote the file.
    #[serde(default)]
    pub command: String,
    #[serde(default)]
    pub note: String,
    /// The runs fitted.
    #[serde(default)]
    pub runs: Vec<RunSource>,
}

impl Calibration {
    /// Read and check a calibration file.
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read DIA calibration: {e}")))?;
        let c: Calibration = toml::from_str(&text).map_err(|e| InputError::new(path, "", e.to_string()))?;
        if !(c.a > 0.0 && c.b > 0.0 && c.a.is_finite() && c.b.is_finite()) {
            return Err(InputError::new(path, "a/b", "must be finite and > 0"));
        }
        Ok(c)
    }

    /// Write the file (atomically), with a comment naming the model.
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut t = String::from("# DIA 2D-to-3D calibration: eps_3D = a eps_2D / (b - eps_2D), capped at 0.6 [3.3]\n");
        t.push_str(&toml::to_string(self)?);
        crate::io::atomic::write_atomic(path, t.as_bytes())
    }
}

/// (eps_2D, true eps_3D) of every row of an ia_truth.csv (columns found by
/// name in its header).
pub fn read_samples(path: &Path) -> Result<(Vec<f64>, Vec<f64>), InputError> {
    let (mut e2, mut e3) = (Vec::new(), Vec::new());
    let mut cols: Option<(usize, usize)> = None;
    for_each_row(path, ReadSpec::new(Delimiter::Comma, Header::FirstField("pair")), |row| {
        let (i2, i3) = match cols {
            Some(c) => c,
            None => *cols.insert((row.column("eps2d")?, row.column("eps3d_true")?)),
        };
        e2.push(row.f64(i2)?);
        e3.push(row.f64(i3)?);
        Ok(())
    })?;
    Ok((e2, e3))
}

/// Case name and seed of a run, from RUN/report.json.
pub fn run_source(run: &Path) -> Result<RunSource, InputError> {
    let p = run.join("report.json");
    let text = std::fs::read_to_string(&p).map_err(|e| InputError::new(&p, "", format!("cannot read the run's report: {e}")))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| InputError::new(&p, "", format!("not JSON: {e}")))?;
    let case = v.get("case").and_then(|c| c.as_str()).ok_or_else(|| InputError::new(&p, "case", "missing (not a `spoutlab run` report)"))?;
    let seed = v.get("seed").and_then(|s| s.as_u64()).ok_or_else(|| InputError::new(&p, "seed", "missing (not a `spoutlab run` report)"))?;
    Ok(RunSource { case: case.to_string(), seed })
}

/// `spoutlab dia calibrate RUN_DIR... --out FILE`: fit A, B on the runs'
/// ia_truth.csv and write FILE with `command` as its provenance.
pub fn calibrate(runs: &[PathBuf], out: &Path, command: &str) -> Result<Calibration> {
    let (mut e2, mut e3) = (Vec::new(), Vec::new());
    let mut sources = Vec::with_capacity(runs.len());
    for r in runs {
        sources.push(run_source(r)?);
        let (a, b) = read_samples(&r.join("piv").join("ia_truth.csv"))?;
        e2.extend(a);
        e3.extend(b);
    }
    let (a, b, rms) = fit_ab(&e2, &e3).map_err(|m| InputError::new(&runs[0], "piv/ia_truth.csv", m.to_string()))?;
    let cal = Calibration {
        a,
        b,
        samples: e2.len(),
        rms_residual: rms,
        command: command.to_string(),
        note: "least-squares fit of [3.3] against the true depth-averaged eps_3D of simulated interrogation areas".into(),
        runs: sources,
    };
    cal.save(out)?;
    println!("A = {a:.5}, B = {b:.5} from {} samples (RMS residual {rms:.4}) -> {}", e2.len(), out.display());
    Ok(cal)
}
