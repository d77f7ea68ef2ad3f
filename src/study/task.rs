//! One variant as one `spoutlab run` child process, and the record of how
//! it ended (`tasks/vNNNN.json` in the study folder, beside the run's
//! standard output and error, `tasks/vNNNN.out` and `.err`). Both executors go through
//! [`run_variant`], so a variant runs the same way locally and on Slurm.

use super::plan::Plan;
use crate::io::atomic::write_atomic;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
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
    /// Not run, or interrupted before it ended (killed, cancelled,
    /// preempted: SIGINT 130, SIGTERM 143, or a signal).
    Pending,
}

/// Exit codes of an interrupted run: it runs again, it did not fail.
const INTERRUPTED: [i32; 3] = [130, 143, -1];

const TAIL_LINES: usize = 12;

/// The task files of variant `id` in the study folder `dir`, without extension.
pub fn task_stem(dir: &Path, id: &str) -> PathBuf {
    dir.join("tasks").join(id)
}

/// The state of variant `i` (from its task record and run folder).
pub fn state(plan: &Plan, dir: &Path, i: usize) -> State {
    match read_record(dir, &plan.variants[i].id) {
        Some(r) if r.exit_code == 0 && plan.run_dir(dir, i).join("report.json").is_file() => State::Done,
        Some(r) if r.exit_code != 0 && !INTERRUPTED.contains(&r.exit_code) => State::Failed(r.exit_code),
        _ => State::Pending,
    }
}

/// The record of the last attempt of variant `id`, if any.
pub fn read_record(dir: &Path, id: &str) -> Option<TaskRecord> {
    serde_json::from_str(&std::fs::read_to_string(task_stem(dir, id).with_extension("json")).ok()?).ok()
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
    let before = state(plan, dir, i);
    if before == State::Done {
        return read_record(dir, &v.id).context("reading a finished task record");
    }
    let stem = task_stem(dir, &v.id);
    std::fs::create_dir_all(dir.join("tasks")).with_context(|| format!("creating {}", dir.join("tasks").display()))?;
    // An interrupted attempt that left a checkpoint continues from it; any
    // other earlier attempt's folder is replaced.
    let resume = before == State::Pending && rd.join(crate::sim::run_dir::CHECKPOINT).is_file();
    // A new attempt: the old record no longer describes the run folder.
    let _ = std::fs::remove_file(stem.with_extension("json"));
    let again = rd.exists();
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
    if resume {
        cmd.arg("--resume");
    } else {
        if let Some(f) = &plan.from_state {
            cmd.arg("--from-state").arg(f);
        }
        if again {
            cmd.arg("--force");
        }
    }
    let (out_path, err_path) = (stem.with_extension("out"), stem.with_extension("err"));
    let log = std::fs::File::create(&out_path).with_context(|| format!("creating {}", out_path.display()))?;
    let err_log = std::fs::File::create(&err_path).with_context(|| format!("creating {}", err_path.display()))?;
    let t0 = Instant::now();
    let child = cmd.stdout(log).stderr(err_log).spawn().with_context(|| format!("starting {:?}", cmd.get_program()))?;
    let status = wait_forwarding_signals(child)?;
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    let lines: Vec<&str> = stderr.lines().collect();
    let tail = lines[lines.len().saturating_sub(TAIL_LINES)..].join("\n");
    let rec = TaskRecord {
        id: v.id.clone(),
        exit_code: status.code().unwrap_or(-1),
        wall_s: t0.elapsed().as_secs_f64(),
        stderr_tail: tail,
        executor: executor.into(),
    };
    write_atomic(&stem.with_extension("json"), serde_json::to_string_pretty(&rec)?.as_bytes())?;
    Ok(rec)
}

/// How often a waiting study looks at its child and at the stop flag.
const POLL: std::time::Duration = std::time::Duration::from_millis(50);

/// Wait for `child` to end; a SIGINT or SIGTERM the study receives
/// ([`crate::runtime::signals`]) is passed on to it once, so the run stops
/// as a stopped run does (its outputs marked interrupted, exit 130 or 143)
/// instead of running on without the study.
fn wait_forwarding_signals(mut child: Child) -> Result<ExitStatus> {
    let mut forwarded = false;
    loop {
        if let Some(status) = child.try_wait().context("waiting for the run")? {
            return Ok(status);
        }
        if let (Some(sig), false) = (crate::runtime::signals::requested(), forwarded) {
            let pid = libc::pid_t::try_from(child.id()).context("child process id")?;
            // SAFETY: kill(2) with the id of our own child, which has not
            // been waited for yet (try_wait returned None), so the id is
            // still that child's.
            unsafe { libc::kill(pid, sig) };
            forwarded = true;
        }
        std::thread::sleep(POLL);
    }
}
