//! `spoutlab dia calibrate RUN_DIR... --out calibration/NAME.toml`: fit A, B
//! of [3.3] against the true eps_3D of the interrogation areas of
//! simulated runs (RUN_DIR/piv/ia_truth.csv, written by the PIV emulator).

use super::{fit_ab, Calibration};
use crate::error::InputError;
use anyhow::Result;
use clap::Subcommand;
use std::path::{Path, PathBuf};

#[derive(Subcommand)]
pub enum Command {
    /// Least-squares A, B from runs with the PIV/DIA emulator.
    Calibrate {
        /// Run directories (each with piv/ia_truth.csv).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
}

/// Read (eps_2D, eps_3D true) from an ia_truth.csv.
pub fn read_samples(path: &Path) -> Result<(Vec<f64>, Vec<f64>), InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
    let mut lines = text.lines();
    let header = lines.next().ok_or_else(|| InputError::new(path, "line 1", "empty file"))?;
    let cols: Vec<&str> = header.split(',').map(|s| s.trim()).collect();
    let find = |n: &str| cols.iter().position(|c| *c == n).ok_or_else(|| InputError::new(path, "line 1", format!("no column `{n}`")));
    let (i2, i3) = (find("eps2d")?, find("eps3d_true")?);
    let (mut e2, mut e3) = (Vec::new(), Vec::new());
    for (ln, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let get = |i: usize| -> Result<f64, InputError> {
            let s = f.get(i).ok_or_else(|| InputError::new(path, format!("line {}", ln + 2), "too few columns"))?;
            let v: f64 = s.trim().parse().map_err(|_| InputError::new(path, format!("line {}, column {}", ln + 2, i + 1), format!("`{s}` is not a number")))?;
            if !v.is_finite() {
                return Err(InputError::new(path, format!("line {}, column {}", ln + 2, i + 1), "not finite"));
            }
            Ok(v)
        };
        e2.push(get(i2)?);
        e3.push(get(i3)?);
    }
    Ok((e2, e3))
}

pub fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Calibrate { runs, out } => {
            let (mut e2, mut e3) = (Vec::new(), Vec::new());
            for r in &runs {
                let p = r.join("piv").join("ia_truth.csv");
                let (a, b) = read_samples(&p)?;
                e2.extend(a);
                e3.extend(b);
            }
            let (a, b, rms) = fit_ab(&e2, &e3).map_err(|m| InputError::new(&runs[0], "piv/ia_truth.csv", m))?;
            let cal = Calibration {
                a,
                b,
                samples: e2.len(),
                rms_residual: rms,
                source: runs.iter().map(|r| r.display().to_string()).collect(),
                note: "least-squares fit of [3.3] against the true depth-averaged eps_3D of simulated interrogation areas".into(),
            };
            cal.save(&out)?;
            println!("A = {a:.5}, B = {b:.5} from {} samples (RMS residual {rms:.4}) -> {}", e2.len(), out.display());
            Ok(())
        }
    }
}
