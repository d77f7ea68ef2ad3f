//! `spoutlab run`: load the case, build its simulation and instruments, step
//! it to the end time with the recorder and the instruments attached, then
//! let each instrument finish and write the report. The work itself lives
//! in [`crate::sim`] and [`crate::instruments`].

use crate::config::{load_case, Case};
use crate::dem::timestep::{contact_times, warnings};
use crate::dem::DemSystem;
use crate::error::InputError;
use crate::error::Interrupted;
use crate::instruments::plugin::Analyses;
use crate::instruments::Instrument;
use crate::io::checkpoint::Sections;
use crate::report::{DemReport, Interruption, Report};
use crate::runtime::signals;
use crate::runtime::threads::{thread_count, with_pool};
use crate::sim::driver::{Checkpoints, RunKey};
use crate::sim::run_dir::{self, RunDir};
use crate::sim::state::{load_state, save_state};
use crate::sim::{self, driver, Observer, Recorder, Simulation};
use anyhow::Result;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of one run (the CLI flags).
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub case_path: PathBuf,
    pub out: Option<PathBuf>,
    pub threads: Option<usize>,
    pub seed: Option<u64>,
    pub until: Option<f64>,
    pub overrides: Vec<String>,
    /// Replace another run's outputs in the folder instead of refusing.
    pub force: bool,
    /// Start from this saved particle state (`state.bin` or a `truth.h5`)
    /// instead of the case's placement.
    pub from_state: Option<PathBuf>,
    /// Save the final particle state here (`state.bin` format).
    pub save_state: Option<PathBuf>,
    /// Simulated seconds between checkpoints (`None`: the default
    /// [`DEFAULT_CHECKPOINT_EVERY_S`]; 0: only when a stop signal arrives).
    pub checkpoint_every_s: Option<f64>,
    /// Go on from the checkpoint in the output folder.
    pub resume: bool,
    /// Suppress progress output (tests).
    pub quiet: bool,
}

/// Simulated seconds between checkpoints by default: a few wall minutes to
/// an hour of work for the seed's scenes (`docs/notes/issue-16.md`), at a
/// cost of a few per mille of the run time at most.
pub const DEFAULT_CHECKPOINT_EVERY_S: f64 = 0.5;

/// Outcome of a run, for callers that continue with it (tests, sweeps).
pub struct RunResult {
    pub report: Report,
    pub out_dir: PathBuf,
    pub dem: DemSystem,
}

/// The overrides a run applies, in order: `--set` as given, then `--seed`
/// as `seed=S` and `--until` as `time.end_s=T`.
pub fn overrides_of(opts: &RunOptions) -> Vec<String> {
    let mut overrides = opts.overrides.clone();
    if let Some(s) = opts.seed {
        overrides.push(format!("seed={s}"));
    }
    if let Some(t) = opts.until {
        overrides.push(format!("time.end_s={t:e}"));
    }
    overrides
}

/// Load the case with the CLI overrides applied.
pub fn resolve_case(opts: &RunOptions) -> Result<Case> {
    Ok(load_case(&opts.case_path, &overrides_of(opts))?)
}

/// Run a case: the `spoutlab run` command.
pub fn run(opts: &RunOptions) -> Result<RunResult> {
    run_with(opts, &mut Analyses::default())
}

/// As [`run`], with the user's analyses run and scored beside the built-in
/// ones (`report.json`: `instruments.<instrument>.analyses.<name>`) and the
/// user's instruments built from their case tables
/// ([`crate::instruments::plugin`]).
pub fn run_with(opts: &RunOptions, analyses: &mut Analyses) -> Result<RunResult> {
    let started = std::time::SystemTime::now();
    let case = resolve_case(opts)?;
    for (&kind, &n) in analyses.counts() {
        if !case.instruments.contains_key(kind) {
            return Err(
                InputError::new(&opts.case_path, "instruments", format!("{n} {kind} analyses are given but the case lists no [instruments.{kind}]")).into()
            );
        }
    }
    let threads = thread_count(opts.threads);
    with_pool(threads, || run_case(opts, &case, threads, started, analyses))?
}

/// The report's header: what produced the run (`docs/interface.md`).
fn new_report(opts: &RunOptions, case: &Case, threads: usize, started: std::time::SystemTime) -> Result<Report> {
    Ok(Report {
        case: case.name.clone(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        git_commit: crate::report::git_commit(),
        started_at: crate::report::rfc3339_utc(started),
        case_file: opts.case_path.display().to_string(),
        overrides: overrides_of(opts),
        resolved_case: serde_json::to_value(case)?,
        threads,
        seed: case.seed,
        ..Default::default()
    })
}

/// Progress on stderr: a bar on a terminal, otherwise (a log, a batch
/// system) a line every 10% with the elapsed wall time and the ETA.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    next_line: f64,
    quiet: bool,
    end: f64,
    started: Instant,
}

/// One non-terminal progress line at simulated time `t` of `end` (s) after
/// `elapsed_s` of wall time; the ETA assumes the rate so far.
fn progress_line(t: f64, end: f64, elapsed_s: f64) -> String {
    let frac = (t / end).clamp(0.0, 1.0);
    let eta = if frac > 0.0 { format!("{:.0} s", elapsed_s * (1.0 - frac) / frac) } else { "unknown".to_string() };
    format!("progress: t = {t:.4} s of {end} s ({:.0}%), elapsed {elapsed_s:.0} s, eta {eta}", 100.0 * frac)
}

impl Progress {
    fn new(end: f64, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {msg} (eta {eta})")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        Progress { bar, next_line: 0.1, quiet, end, started: Instant::now() }
    }

    fn update(&mut self, t: f64) {
        let end = self.end;
        let frac = (t / end).clamp(0.0, 1.0);
        if let Some(b) = &self.bar {
            b.set_position((frac * 1000.0) as u64);
            b.set_message(format!("t = {t:.4} / {end} s"));
        } else if !self.quiet && frac + 1e-12 >= self.next_line {
            eprintln!("{}", progress_line(t, end, self.started.elapsed().as_secs_f64()));
            self.next_line += 0.1;
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

fn run_case(opts: &RunOptions, case: &Case, threads: usize, started: std::time::SystemTime, analyses: &mut Analyses) -> Result<RunResult> {
    let t_wall = Instant::now();
    let path = &opts.case_path;
    let t0 = Instant::now();
    let mut sim = build_simulation(path, case, if opts.resume { None } else { opts.from_state.as_deref() })?;
    let mut insts = crate::instruments::build_all_with(path, case, analyses)?;
    let setup_s = t0.elapsed().as_secs_f64();
    let out_dir = opts.out.clone().unwrap_or_else(|| Path::new("runs").join(&case.name));
    let names: Vec<&str> = insts.iter().map(|i| i.name()).collect();
    let mut report = new_report(opts, case, threads, started)?;
    let resolved = serde_json::to_string_pretty(&report.resolved_case)?;
    let mut plan = Checkpoints {
        path: out_dir.join(run_dir::CHECKPOINT),
        every_s: opts.checkpoint_every_s.unwrap_or(DEFAULT_CHECKPOINT_EVERY_S),
        key: RunKey::of(&resolved, case.seed),
        resume_at: None,
    };
    // A checkpoint to resume from is checked before the folder is touched.
    let saved = if opts.resume {
        let sections = Sections::read(&plan.path)?;
        let step = driver::resume_step(&sections, &plan.path, plan.key)?;
        Some((sections, step))
    } else {
        None
    };
    let run_dir = if opts.resume { RunDir::prepare_resume(&out_dir, &names)? } else { RunDir::prepare(&out_dir, &names, opts.force)? };
    for w in warnings(case) {
        if !opts.quiet {
            eprintln!("warning: {}: {w}", path.display());
        }
        report.warnings.push(w);
    }
    report.add_stage("setup", setup_s);

    let truth_path = out_dir.join("truth.h5");
    let mut recorder = Recorder::create(case.output.truth.then_some(truth_path.as_path()), &case.name, case.seed, &resolved, opts.resume)?;
    let mut progress = Progress::new(case.time.end_s, opts.quiet);
    let looped = {
        let mut observers: Vec<&mut dyn Observer> = insts.iter_mut().map(|i| i.as_mut() as &mut dyn Observer).collect();
        if let Some((sections, step)) = &saved {
            let t_r = Instant::now();
            restore(sections, &plan.path, &mut sim, &mut recorder, &mut observers)?;
            plan.resume_at = Some(*step);
            report.resumed_from_s = Some(sim.time());
            report.add_stage("checkpoint", t_r.elapsed().as_secs_f64());
        }
        driver::run(&mut sim, case.time.end_s, case.time.snapshot_every_s, &mut recorder, &mut observers, Some(&plan), &mut |t| progress.update(t))
    };
    progress.finish();
    let times = match looped {
        Ok(t) => t,
        Err(e) => {
            recorder.abandon();
            let _ = std::fs::remove_file(&plan.path);
            return Err(e);
        }
    };
    record_loop_stages(&mut report, &sim, &insts, &times, recorder.io_s);
    if let Some(sig) = times.interrupted {
        return finish_interrupted(sig, &mut sim, &mut recorder, report, &run_dir, t_wall);
    }

    let t_io = Instant::now();
    recorder.finish(&mut sim)?;
    if case.output.plots {
        let truth = out_dir.join("truth.h5");
        let truth = (case.output.truth && truth.is_file()).then_some(truth.as_path());
        sim::plots::run_plots(&out_dir.join("plots"), case, &mut sim, &recorder.series, truth)?;
    }
    if let Some(f) = sim.flow.as_mut() {
        report.gas = Some(f.finish_report());
    }
    report.analysis = sim.analysis.as_ref().map(|a| a.report());
    report.wet = sim.wet.as_ref().map(|w| w.report(&sim.dem, sim.flow.as_ref().map(|f| (&f.dp_t[..], &f.dp[..]))));
    report.add_stage("io", t_io.elapsed().as_secs_f64());

    finish_instruments(&mut insts, &out_dir, &mut report, analyses)?;
    report.dem = Some(dem_report(case, &sim.dem, report.stages_s.get("dem").copied().unwrap_or(0.0)));
    if let Some(p) = &opts.save_state {
        save_state(p, &sim.dem)?;
    }
    // Complete: the checkpoint and the spool are no longer needed.
    for f in [run_dir::CHECKPOINT, sim::recorder::SPOOL] {
        remove_if_present(&out_dir.join(f))?;
    }
    report.wall_time_s = t_wall.elapsed().as_secs_f64();
    write_report(&mut report, &run_dir)?;
    Ok(RunResult { report, out_dir, dem: sim.dem })
}

/// Hand every stage, the recorder and every observer its section of the
/// checkpoint `file`; a section that does not fit the scene is bad input.
fn restore(sections: &Sections, file: &Path, sim: &mut Simulation, recorder: &mut Recorder, observers: &mut [&mut dyn Observer]) -> Result<()> {
    let mut stages = sim.stages_mut();
    stages.push(recorder);
    for o in observers.iter_mut() {
        let c: &mut dyn crate::io::checkpoint::Checkpoint = &mut **o;
        stages.push(c);
    }
    sections.restore(file, &mut stages)?;
    Ok(())
}

/// Remove a file; one that is not there is fine.
fn remove_if_present(p: &Path) -> Result<()> {
    match std::fs::remove_file(p) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(anyhow::anyhow!("removing {}: {e}", p.display())),
        _ => Ok(()),
    }
}

/// A run a stop signal ended: the truth up to the time reached (its last
/// snapshot and series end there), a report marked interrupted without
/// the instruments' analyses, then the [`Interrupted`] error (exit 128 +
/// the signal).
fn finish_interrupted(sig: i32, sim: &mut Simulation, recorder: &mut Recorder, mut report: Report, run_dir: &RunDir, t_wall: Instant) -> Result<RunResult> {
    recorder.finish(sim)?;
    let name = signals::name(sig);
    let time_s = sim.time();
    report.interrupted = Some(Interruption { signal: name.to_string(), time_s });
    report.wall_time_s = t_wall.elapsed().as_secs_f64();
    write_report(&mut report, run_dir)?;
    Err(Interrupted { signal: sig, name, time_s }.into())
}

/// List the run's files in `report`, write the summary page, then
/// `report.json` last (the run's completion mark).
fn write_report(report: &mut Report, run_dir: &RunDir) -> Result<()> {
    report.files = run_dir.written();
    report.files.push(crate::summary_page::PAGE.to_string());
    report.files.sort();
    report.files.dedup();
    crate::summary_page::write(report, &run_dir.path)?;
    report.write(&run_dir.path.join(run_dir::REPORT))
}

/// The scene's stages, its particles taken from a saved state when given
/// (the gas stage is then built around the loaded bed).
fn build_simulation(path: &Path, case: &Case, from_state: Option<&Path>) -> Result<Simulation> {
    let mut sim = Simulation::build(path, case)?;
    if let Some(state) = from_state {
        load_state(state, &mut sim.dem)?;
        if let (Some(g), Some(flow)) = (&case.gas, sim.flow.as_mut()) {
            *flow = sim::Flow::build(path, case, g, &sim.dem)?;
        }
    }
    Ok(sim)
}

/// Stage timings of the time loop: each instrument's sampling, gas and
/// coupling (timed by the flow steps), the DEM, the truth snapshots.
fn record_loop_stages(report: &mut Report, sim: &Simulation, insts: &[Box<dyn Instrument>], times: &driver::LoopTimes, io_s: f64) {
    for (inst, &spent) in insts.iter().zip(&times.observers_s) {
        report.instruments.entry(inst.name().to_string()).or_default().runtime_s += spent;
        report.add_stage(inst.name(), spent);
    }
    let dem_s = match &sim.flow {
        Some(f) => {
            report.add_stage("gas", f.times.gas);
            report.add_stage("coupling", f.times.coupling);
            f.times.dem
        }
        None => times.advance_s,
    };
    report.add_stage("dem", dem_s);
    report.add_stage("io", io_s);
    report.add_stage("checkpoint", times.checkpoint_s);
}

/// Let every instrument write its data and analysis, and take its metrics.
fn finish_instruments(insts: &mut [Box<dyn Instrument>], out_dir: &Path, report: &mut Report, analyses: &mut Analyses) -> Result<()> {
    for inst in insts.iter_mut() {
        let t_i = Instant::now();
        let name = inst.name().to_string();
        let (metrics, outside) = inst.finish_with(&out_dir.join(&name), &out_dir.join("plots"), analyses)?;
        let dt_i = t_i.elapsed().as_secs_f64();
        let entry = report.instruments.entry(name.clone()).or_default();
        entry.in_sample = inst.in_sample(&metrics);
        entry.metrics = metrics;
        entry.analyses = outside;
        entry.runtime_s += dt_i;
        report.add_stage(&name, dt_i);
    }
    Ok(())
}

fn dem_report(case: &Case, dem: &DemSystem, dem_s: f64) -> DemReport {
    DemReport {
        particles: dem.p.len(),
        collision_steps: dem.stats.steps,
        particle_steps_per_s: if dem_s > 0.0 { dem.p.len() as f64 * dem.stats.steps as f64 / dem_s } else { 0.0 },
        max_overlap_over_d: dem.stats.max_overlap_over_d,
        dt_coll_s: dem.dt,
        steps_per_contact: contact_times(case).min() / dem.dt,
        neighbor_builds: dem.nl.builds,
        end_time_s: dem.time,
        kinetic_energy_j: dem.p.kinetic_energy(),
        bed_height_m: sim::bed_height(dem),
        pair_contacts: dem.pair_contacts(),
        wall_contacts: dem.stats.wall_contacts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_lines_carry_elapsed_time_and_eta() {
        // A quarter done after 30 s: 90 s to go at the same rate.
        assert_eq!(progress_line(0.125, 0.5, 30.0), "progress: t = 0.1250 s of 0.5 s (25%), elapsed 30 s, eta 90 s");
        assert!(progress_line(0.0, 0.5, 1.0).ends_with("eta unknown"));
    }
}
