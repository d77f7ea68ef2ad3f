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
    Status { dir: PathBuf },
    /// Gather the finished variants' report values into collected.csv and
    /// collected.h5, and plot them over the varied parameters.
    Collect { dir: PathBuf },
    /// Run one variant of a study folder (what each Slurm array task runs).
    Task {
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
            study::run(&RunStudy { study: &study, out: &out, executor, concurrent, rerun_failed, wait })
        }
        StudyCommand::Status { dir } => study::print_status(&dir),
        StudyCommand::Collect { dir } => study::collect_cli(&dir),
        StudyCommand::Task { dir, index } => study::run_task(&dir, index),
    }
}
