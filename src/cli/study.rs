//! `spoutlab study ...`: parse and dispatch to [`crate::study`].

use crate::study::{self, Executor, RunStudy};
use clap::Subcommand;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Subcommand)]
pub enum StudyCommand {
    /// Run the unfinished variants of a study (a finished one is never run
    /// again): locally, or as one Slurm job array.
    Run {
        /// Study file (TOML).
        study: PathBuf,
        /// Study folder (plan, one run folder per variant, collected table).
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_enum, default_value = "local")]
        executor: Executor,
        /// Local runs at a time (default: the study file's local.concurrent).
        #[arg(long)]
        concurrent: Option<usize>,
        /// Also run the variants whose last attempt failed.
        #[arg(long)]
        rerun_failed: bool,
        /// Slurm: wait until the array has left the queue, at most this many seconds.
        #[arg(long, value_name = "SECONDS")]
        wait: Option<f64>,
    },
    /// One line per variant: done, failed (exit code, last stderr line) or pending.
    Status {
        /// The study's output folder (`study run --out`).
        dir: PathBuf,
    },
    /// Gather the finished variants' report values into collected.csv and
    /// collected.h5, and plot them over the varied parameters.
    Collect {
        /// The study's output folder (`study run --out`).
        dir: PathBuf,
    },
    /// Classify the flow regime of finished runs (docs/regimes.md) from
    /// their truth.h5 analysis: one JSON line per run folder.
    Regime {
        /// Run folders (each with truth.h5 holding /analysis and report.json).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Pressure drop of the case's [analysis] to read (0.01 m above the plate in scene C).
        #[arg(long, default_value = "plate_0.01")]
        drop: String,
    },
    /// Run one variant of a study folder (what each Slurm array task runs).
    Task {
        /// The study's output folder (`study run --out`).
        dir: PathBuf,
        #[arg(long)]
        index: usize,
    },
}

pub fn run(cmd: StudyCommand) -> anyhow::Result<()> {
    match cmd {
        StudyCommand::Run { study, out, executor, concurrent, rerun_failed, wait } => {
            if concurrent == Some(0) {
                return Err(crate::error::InputError::arg("--concurrent", "0 runs at a time").into());
            }
            let wait = match wait {
                Some(s) if s.is_finite() && s > 0.0 && s < 1e9 => Some(Duration::from_secs_f64(s)),
                Some(s) => return Err(crate::error::InputError::arg("--wait", format!("{s} is not a positive number of seconds")).into()),
                None => None,
            };
            crate::runtime::signals::install()?;
            study::run(&RunStudy { study: &study, out: &out, executor, concurrent, rerun_failed, wait })
        }
        StudyCommand::Status { dir } => study::print_status(&dir),
        StudyCommand::Collect { dir } => study::collect_cli(&dir),
        StudyCommand::Task { dir, index } => {
            crate::runtime::signals::install()?;
            study::run_task(&dir, index)
        }
        StudyCommand::Regime { runs, drop } => {
            for r in runs {
                let c = study::regime::classify_run(&r, &drop, &study::regime::Thresholds::default())?;
                let mut v = serde_json::to_value(&c)?;
                v["run"] = serde_json::Value::String(r.display().to_string());
                println!("{v}");
            }
            Ok(())
        }
    }
}
