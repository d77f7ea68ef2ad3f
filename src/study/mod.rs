//! Studies: many runs of one base case over a grid or list of overrides and
//! seeds, run locally or as a Slurm job array, resumable (a finished variant
//! is never run again), with their reports gathered into one table
//! (`docs/studies.md`).

pub mod collect;
pub mod local;
pub mod plan;
pub mod regime;
pub mod slurm;
pub mod spec;
pub mod task;

use crate::error::InputError;
use anyhow::Result;
use plan::Plan;
use std::path::Path;
use std::time::Duration;
use task::State;

/// Where the runs of `study run` go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Executor {
    Local,
    Slurm,
}

/// Options of `study run`.
pub struct RunStudy<'a> {
    pub study: &'a Path,
    pub out: &'a Path,
    pub executor: Executor,
    /// Local runs at a time (overrides the study file).
    pub concurrent: Option<usize>,
    /// Run variants whose last attempt failed again.
    pub rerun_failed: bool,
    /// Slurm: wait for the array to leave the queue, at most this long.
    pub wait: Option<Duration>,
}

/// Expand the study, store or check its plan in `out`, check every
/// variant's case (bad input stops before anything runs) and return the
/// plan with the indices still to run.
pub fn prepare(study: &Path, out: &Path, rerun_failed: bool) -> Result<(Plan, Vec<usize>)> {
    let spec = spec::load(study)?;
    let plan = Plan::expand(study, &spec)?;
    for i in 0..plan.variants.len() {
        crate::config::load::load_case(&plan.base, &plan.overrides(i))
            .map_err(|e| InputError::new(study, format!("variant {}", plan.variants[i].id), e.to_string()))?;
    }
    if let Some(f) = plan.from_state.as_ref().filter(|f| !f.is_file()) {
        return Err(InputError::new(study, "from_state", format!("{}: no such file (make the state first, docs/scenes.md)", f.display())).into());
    }
    if out.is_file() {
        return Err(InputError::arg("--out", format!("{} is a file, not a folder", out.display())).into());
    }
    plan.store_or_check(out, study)?;
    let todo = (0..plan.variants.len())
        .filter(|&i| match task::state(&plan, out, i) {
            State::Done => false,
            State::Failed(_) => rerun_failed,
            State::Pending => true,
        })
        .collect();
    Ok((plan, todo))
}

/// `spoutlab study run`.
pub fn run(o: &RunStudy) -> Result<()> {
    let (plan, todo) = prepare(o.study, o.out, o.rerun_failed)?;
    let spec = spec::load(o.study)?;
    eprintln!("study {}: {} variants, {} to run", plan.name, plan.variants.len(), todo.len());
    if todo.is_empty() {
        return print_status(o.out);
    }
    // (A failed variant left out of `todo` still counts below.)
    match o.executor {
        Executor::Local => {
            local::run(&plan, o.out, &todo, o.concurrent.unwrap_or(spec.local.concurrent).max(1))?;
            if let Some(sig) = crate::runtime::signals::requested() {
                print_status(o.out)?;
                return Err(crate::error::Stopped { signal: sig, name: crate::runtime::signals::name(sig) }.into());
            }
        }
        Executor::Slurm => {
            let id = slurm::submit(&plan, o.out, &todo, &spec.slurm)?;
            println!("submitted job array {id} ({} tasks)", todo.len());
            match o.wait {
                Some(limit) => slurm::wait(&id, limit)?,
                None => return Ok(()),
            }
        }
    }
    print_status(o.out)?;
    let failed = (0..plan.variants.len()).filter(|&i| matches!(task::state(&plan, o.out, i), State::Failed(_))).count();
    if failed > 0 {
        anyhow::bail!("{failed} of {} variants failed (`spoutlab study status {}`)", plan.variants.len(), o.out.display());
    }
    Ok(())
}

/// `spoutlab study task DIR --index I` (what a Slurm array task runs).
pub fn run_task(dir: &Path, index: usize) -> Result<()> {
    let plan = Plan::read(dir)?;
    if index >= plan.variants.len() {
        return Err(InputError::arg("--index", format!("{index} is past the study's {} variants", plan.variants.len())).into());
    }
    let label = match (std::env::var("SLURM_ARRAY_JOB_ID"), std::env::var("SLURM_ARRAY_TASK_ID")) {
        (Ok(j), Ok(t)) => format!("slurm {j}_{t}"),
        _ => "task".to_string(),
    };
    let rec = task::run_variant(&plan, dir, index, &label)?;
    if let Some(sig) = crate::runtime::signals::requested() {
        return Err(crate::error::Stopped { signal: sig, name: crate::runtime::signals::name(sig) }.into());
    }
    if rec.exit_code != 0 {
        anyhow::bail!("variant {} failed with exit code {}:\n{}", rec.id, rec.exit_code, rec.stderr_tail);
    }
    Ok(())
}

/// `spoutlab study status DIR`: one line per variant, then the counts.
pub fn print_status(dir: &Path) -> Result<()> {
    let plan = Plan::read(dir)?;
    let (mut done, mut failed, mut pending) = (0, 0, 0);
    for (i, v) in plan.variants.iter().enumerate() {
        let params: Vec<String> = v.params.iter().map(|(k, x)| format!("{k}={x}")).collect();
        let seed = v.seed.map(|s| format!(" seed={s}")).unwrap_or_default();
        let st = task::state(&plan, dir, i);
        let what = match &st {
            State::Done => {
                done += 1;
                "done".to_string()
            }
            State::Failed(code) => {
                failed += 1;
                let tail = task::read_record(dir, &v.id).map(|r| r.stderr_tail.lines().last().unwrap_or("").to_string()).unwrap_or_default();
                format!("failed (exit {code}): {tail}")
            }
            State::Pending => {
                pending += 1;
                "pending".to_string()
            }
        };
        println!("{} {}{}: {what}", v.id, params.join(" "), seed);
    }
    println!("study {}: {done} done, {failed} failed, {pending} pending", plan.name);
    Ok(())
}

/// `spoutlab study collect DIR`.
pub fn collect_cli(dir: &Path) -> Result<()> {
    let plan = Plan::read(dir)?;
    let c = collect::gather(&plan, dir)?;
    collect::write_tables(&c, dir)?;
    let plots = collect::plot(&plan, &c, dir)?;
    println!("collected {} of {} variants into {}/collected.csv and collected.h5", c.ids.len(), plan.variants.len(), dir.display());
    for (id, st) in &c.missing {
        println!("  {id}: {st:?}, not in the table");
    }
    for p in plots {
        println!("  plot {p}");
    }
    Ok(())
}
