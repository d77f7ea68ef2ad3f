//! One variant as one `spoutlab run` child process, and the record of how
//! it ended (`task.json` in its run folder). Both executors go through
//! [`run_variant`], so a variant runs the same way locally and on Slurm.

use super::plan::Plan;
use crate::io::atomic::write_atomic;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// How the last attempt of a variant ended.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TaskRecord {
    pub id: String,
    /// Exit code of `spoutlab run` (-1: killed by a signal).
    pub exit_code: i32,
    /// Wall time of the attempt, s.
    pub wall_s: f64,
    /// The last lines of its standard error.
    pub stderr_tail: String,
    /// Where it ran: `local` or `slurm JOB_TASK`.
    pub executor: String,
}

/// The state of a variant in a study folder.
#[derive(Debug, Clone, PartialEq)]
pub enum State {
    /// Finished with exit 0 and a `report.json`.
    Done,
    /// Its last attempt failed with this exit code.
    Failed(i32),
    /// Not run, or interrupted before it ended.
    Pending,
}

const TAIL_LINES: usize = 12;

fn record_path(run_dir: &Path) -> PathBuf {
    run_dir.join("task.json")
}

/// The state of variant `i` (from its run folder).
pub fn state(plan: &Plan, dir: &Path, i: usize) -> State {
    let rd = plan.run_dir(dir, i);
    match read_record(&rd) {
        Some(r) if r.exit_code == 0 && rd.join("report.json").is_file() => State::Done,
        Some(r) if r.exit_code != 0 => State::Failed(r.exit_code),
        _ => State::Pending,
    }
}

/// The record of the last attempt of the variant in `run_dir`, if any.
pub fn read_record(run_dir: &Path) -> Option<TaskRecord> {
    serde_json::from_str(&std::fs::read_to_string(record_path(run_dir)).ok()?).ok()
}

/// The `spoutlab` binary the runs use: `SPOUTLAB_BIN` when set, else this one.
pub fn spoutlab_bin() -> Result<PathBuf> {
    match std::env::var_os("SPOUTLAB_BIN") {
        Some(p) => Ok(PathBuf::from(p)),
        None => std::env::current_exe().context("locating the spoutlab binary"),
    }
}

/// Run variant `i` of the study in `dir` to its end and record how it ended.
/// A variant already done is not run again. `executor` labels the record.
pub fn run_variant(plan: &Plan, dir: &Path, i: usize, executor: &str) -> Result<TaskRecord> {
    let v = &plan.variants[i];
    let rd = plan.run_dir(dir, i);
    if state(plan, dir, i) == State::Done {
        return read_record(&rd).context("reading a finished task record");
    }
    std::fs::create_dir_all(&rd).with_context(|| format!("creating {}", rd.display()))?;
    // A new attempt: the old record no longer describes the folder.
    let _ = std::fs::remove_file(record_path(&rd));
    let mut cmd = Command::new(spoutlab_bin()?);
    cmd.arg("run").arg(&plan.base).arg("--out").arg(&rd).arg("--threads").arg(plan.threads.to_string());
    if let Some(seed) = v.seed {
        cmd.arg("--seed").arg(seed.to_string());
    }
    if let Some(t) = plan.until_s {
        cmd.arg("--until").arg(format!("{t:e}"));
    }
    for o in plan.overrides(i) {
        cmd.arg("--set").arg(o);
    }
    let log = std::fs::File::create(rd.join("run.log")).with_context(|| format!("creating {}", rd.join("run.log").display()))?;
    let t0 = Instant::now();
    let out = cmd.stdout(log).stderr(Stdio::piped()).output().with_context(|| format!("starting {:?}", cmd.get_program()))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    std::fs::write(rd.join("stderr.log"), stderr.as_bytes())?;
    let lines: Vec<&str> = stderr.lines().collect();
    let tail = lines[lines.len().saturating_sub(TAIL_LINES)..].join("\n");
    let rec = TaskRecord {
        id: v.id.clone(),
        exit_code: out.status.code().unwrap_or(-1),
        wall_s: t0.elapsed().as_secs_f64(),
        stderr_tail: tail,
        executor: executor.into(),
    };
    write_atomic(&record_path(&rd), serde_json::to_string_pretty(&rec)?.as_bytes())?;
    Ok(rec)
}
