//! The Slurm executor: one job array through `sbatch`, one array task per
//! unfinished variant (the task index is the variant's index in the plan),
//! each task running `spoutlab study task DIR --index I`.

use super::plan::Plan;
use super::spec::SlurmSettings;
use super::task::spoutlab_bin;
use crate::io::atomic::write_atomic;
use anyhow::{bail, Context, Result};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// The batch script of the study in `dir` (absolute paths).
fn job_script(plan: &Plan, dir: &Path, bin: &Path) -> String {
    format!(
        "#!/bin/sh\n# spoutlab study {name}: one array task per variant (written by `spoutlab study run --executor slurm`)\nexec '{bin}' study task '{dir}' --index \"$SLURM_ARRAY_TASK_ID\"\n",
        name = plan.name,
        bin = bin.display(),
        dir = dir.display()
    )
}

/// `sbatch` arguments for the array of `todo`.
fn sbatch_args(plan: &Plan, dir: &Path, todo: &[usize], s: &SlurmSettings) -> Vec<String> {
    let list: Vec<String> = todo.iter().map(|i| i.to_string()).collect();
    let mut array = list.join(",");
    if let Some(n) = s.max_running {
        array.push_str(&format!("%{n}"));
    }
    let logs = dir.join("slurm");
    let mut a = vec![
        "--parsable".to_string(),
        format!("--job-name=spoutlab-{}", plan.name),
        format!("--array={array}"),
        format!("--cpus-per-task={}", s.cpus_per_task.unwrap_or(plan.threads)),
        format!("--output={}/%A_%a.out", logs.display()),
        format!("--chdir={}", dir.display()),
    ];
    if let Some(p) = &s.partition {
        a.push(format!("--partition={p}"));
    }
    if let Some(t) = &s.time {
        a.push(format!("--time={t}"));
    }
    if let Some(m) = &s.mem {
        a.push(format!("--mem={m}"));
    }
    a.extend(s.extra.iter().cloned());
    a
}

/// Submit the variants `todo`; returns the array's job id.
pub fn submit(plan: &Plan, dir: &Path, todo: &[usize], s: &SlurmSettings) -> Result<String> {
    let logs = dir.join("slurm");
    std::fs::create_dir_all(&logs)?;
    let bin = spoutlab_bin()?.canonicalize().context("locating the spoutlab binary")?;
    let script = logs.join("job.sh");
    write_atomic(&script, job_script(plan, dir, &bin).as_bytes())?;
    let out = Command::new("sbatch").args(sbatch_args(plan, dir, todo, s)).arg(&script).output().context("running sbatch (is Slurm installed and on PATH?)")?;
    if !out.status.success() {
        bail!("sbatch failed ({}): {}", out.status, String::from_utf8_lossy(&out.stderr).trim());
    }
    let id = String::from_utf8_lossy(&out.stdout).trim().split(';').next().unwrap_or_default().to_string();
    if id.is_empty() {
        bail!("sbatch printed no job id");
    }
    let mut jobs = std::fs::read_to_string(logs.join("jobs.txt")).unwrap_or_default();
    jobs.push_str(&format!("{id} {}\n", todo.iter().map(|i| plan.variants[*i].id.as_str()).collect::<Vec<_>>().join(",")));
    write_atomic(&logs.join("jobs.txt"), jobs.as_bytes())?;
    Ok(id)
}

/// Wait until job `id` has left the queue (polling `squeue`), at most `limit`.
pub fn wait(id: &str, limit: Duration) -> Result<()> {
    let t0 = Instant::now();
    loop {
        let out = Command::new("squeue").args(["-h", "-j", id, "-o", "%i"]).output().context("running squeue")?;
        // A job that has left squeue's memory is an error for squeue: done.
        if !out.status.success() || String::from_utf8_lossy(&out.stdout).trim().is_empty() {
            return Ok(());
        }
        if t0.elapsed() > limit {
            bail!("job {id} still queued or running after {:.0} s", limit.as_secs_f64());
        }
        if let Some(sig) = crate::runtime::signals::requested() {
            // Only the waiting stops: the array stays queued (scancel stops it).
            eprintln!("study: stopped waiting; job array {id} stays in the queue (`scancel {id}` stops it)");
            return Err(crate::error::Stopped { signal: sig, name: crate::runtime::signals::name(sig) }.into());
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}
