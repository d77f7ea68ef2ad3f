//! `spoutlab run`: assemble the stages a scene needs, advance them to the end
//! time, record the ground truth and write the report.

use crate::config::validate::{contact_times, domain_bounds, warnings};
use crate::config::{load_case, Case};
use crate::dem::{self, DemSystem};
use crate::instruments::{Instrument, SampleContext};
use crate::io::report::{DemReport, Report};
use crate::io::truth::TruthWriter;
use crate::plot::{self, Series};
use anyhow::{Context, Result};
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
    /// Suppress progress output (tests).
    pub quiet: bool,
}

/// Outcome of a run, for callers that continue with it (tests, sweeps).
pub struct RunResult {
    pub report: Report,
    pub out_dir: PathBuf,
    pub dem: DemSystem,
}

/// Load the case with the CLI overrides applied.
pub fn resolve_case(opts: &RunOptions) -> Result<Case> {
    let mut overrides = opts.overrides.clone();
    if let Some(s) = opts.seed {
        overrides.push(format!("seed={s}"));
    }
    if let Some(t) = opts.until {
        overrides.push(format!("time.end_s={t:e}"));
    }
    Ok(load_case(&opts.case_path, &overrides)?)
}

/// Number of threads to use: the flag, else RAYON_NUM_THREADS, else all cores.
pub fn thread_count(requested: Option<usize>) -> usize {
    requested
        .or_else(|| std::env::var("RAYON_NUM_THREADS").ok().and_then(|s| s.parse().ok()))
        .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
        .max(1)
}

pub fn run(opts: &RunOptions) -> Result<RunResult> {
    let case = resolve_case(opts)?;
    let threads = thread_count(opts.threads);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    pool.install(|| run_case(opts, &case, threads))
}

struct Progress {
    bar: Option<indicatif::ProgressBar>,
    next_line: f64,
    quiet: bool,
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
        let _ = end;
        Progress { bar, next_line: 0.1, quiet }
    }

    fn update(&mut self, t: f64, end: f64) {
        let frac = (t / end).clamp(0.0, 1.0);
        if let Some(b) = &self.bar {
            b.set_position((frac * 1000.0) as u64);
            b.set_message(format!("t = {t:.4} / {end} s"));
        } else if !self.quiet && frac + 1e-12 >= self.next_line {
            eprintln!("progress: t = {t:.4} s of {end} s ({:.0}%)", 100.0 * frac);
            self.next_line += 0.1;
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Mean particle height [4.19], m.
pub fn bed_height(d: &DemSystem) -> f64 {
    if d.p.is_empty() {
        return 0.0;
    }
    d.p.pos.iter().map(|x| x.z).sum::<f64>() / d.p.len() as f64
}

fn run_case(opts: &RunOptions, case: &Case, threads: usize) -> Result<RunResult> {
    let t_wall = Instant::now();
    let path = &opts.case_path;
    let out_dir = opts.out.clone().unwrap_or_else(|| Path::new("runs").join(&case.name));
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut report = Report { case: case.name.clone(), version: env!("CARGO_PKG_VERSION").to_string(), threads, seed: case.seed, ..Default::default() };
    for w in warnings(case) {
        if !opts.quiet {
            eprintln!("warning: {}: {w}", path.display());
        }
        report.warnings.push(w);
    }

    let t0 = Instant::now();
    let mut sim = dem::build(path, case)?;
    let mut cfd = match &case.gas {
        Some(g) => Some(crate::coupling::CfdDem::build(path, case, g, &sim)?),
        None => None,
    };
    let mut insts = crate::instruments::build_all(path, case)?;
    report.add_stage("setup", t0.elapsed().as_secs_f64());

    let mut truth = if case.output.truth { Some(TruthWriter::create(&out_dir.join("truth.h5"), &case.name, case.seed)?) } else { None };
    let result = advance(opts, case, &mut sim, cfd.as_mut(), truth.as_mut(), &mut insts, &mut report);
    if let Err(e) = result {
        if let Some(t) = truth {
            t.abandon();
        }
        return Err(e);
    }
    let series = result?;

    let t_io = Instant::now();
    if let Some(mut t) = truth {
        t.write_particles(sim.time, &sim.p)?;
        t.write_series("time_s", &series.t, "s")?;
        t.write_series("kinetic_energy", &series.ke, "J")?;
        t.write_series("bed_height", &series.h, "m")?;
        if let Some(c) = cfd.as_mut() {
            crate::coupling::output::write_truth(c, &mut t, sim.time, case)?;
        }
        t.finish()?;
    }
    let (lo, hi) = domain_bounds(&case.domain);
    if case.output.plots {
        let plots = out_dir.join("plots");
        let z_top = sim.p.pos.iter().zip(&sim.p.radius).map(|(x, r)| x.z + r).fold(0.0, f64::max);
        let z_top = (z_top * 1.15).min(hi[2]).max(hi[2].min(0.05));
        plot::bed::bed_snapshot(&plots.join("bed.png"), &sim.p, lo, hi, z_top, &format!("{} at t = {:.3} s", case.name, sim.time))?;
        plot::chart(
            &plots.join("kinetic_energy.png"),
            "Kinetic energy",
            "t [s]",
            "E_kin [J]",
            &[Series::line("translational + rotational", series.t.iter().cloned().zip(series.ke.iter().cloned()).collect())],
            plot::Axes { log_y: true, ..Default::default() },
        )?;
        plot::chart(
            &plots.join("bed_height.png"),
            "Mean particle height [4.19]",
            "t [s]",
            "<z> [m]",
            &[Series::line("bed height", series.t.iter().cloned().zip(series.h.iter().cloned()).collect())],
            plot::Axes::default(),
        )?;
        if let Some(c) = cfd.as_mut() {
            crate::coupling::output::plots(c, &plots, case)?;
        }
    }
    if let Some(c) = cfd.as_mut() {
        report.gas = Some(serde_json::to_value(c.finish_report())?);
    }
    report.add_stage("io", t_io.elapsed().as_secs_f64());

    for inst in insts.iter_mut() {
        let t_i = Instant::now();
        let name = inst.name().to_string();
        let mut entry = report.instruments.remove(&name).unwrap_or_default();
        inst.finish(&out_dir.join(&name), &out_dir.join("plots"), &mut entry)?;
        let dt_i = t_i.elapsed().as_secs_f64();
        entry.runtime_s += dt_i;
        report.add_stage(&name, dt_i);
        report.instruments.insert(name, entry);
    }

    let ct = contact_times(case);
    let dem_s = report.stages_s.get("dem").cloned().unwrap_or(0.0);
    report.dem = Some(DemReport {
        particles: sim.p.len(),
        collision_steps: sim.stats.steps,
        particle_steps_per_s: if dem_s > 0.0 { sim.p.len() as f64 * sim.stats.steps as f64 / dem_s } else { 0.0 },
        max_overlap_over_d: sim.stats.max_overlap_over_d,
        dt_coll_s: sim.dt,
        steps_per_contact: ct.pp.min(ct.pw) / sim.dt,
        neighbor_builds: sim.nl.builds,
        end_time_s: sim.time,
        kinetic_energy_j: sim.p.kinetic_energy(),
        bed_height_m: bed_height(&sim),
        pair_contacts: sim.pair_contacts(),
        wall_contacts: sim.stats.wall_contacts,
    });
    report.wall_time_s = t_wall.elapsed().as_secs_f64();
    report.write(&out_dir.join("report.json"))?;
    Ok(RunResult { report, out_dir, dem: sim })
}

struct TimeSeries {
    t: Vec<f64>,
    ke: Vec<f64>,
    h: Vec<f64>,
}

/// Step the scene to its end time, writing snapshots on the way.
fn advance(
    opts: &RunOptions,
    case: &Case,
    sim: &mut DemSystem,
    mut cfd: Option<&mut crate::coupling::CfdDem>,
    mut truth: Option<&mut TruthWriter>,
    insts: &mut [Box<dyn Instrument>],
    report: &mut Report,
) -> Result<TimeSeries> {
    let dt = case.time.dt_coll_s;
    // With gas every interval is a whole number of flow steps of k collision steps.
    let k = cfd.as_ref().map(|c| c.substeps).unwrap_or(1);
    let up = |e: u64| if e == 0 { 0 } else { e.div_ceil(k) * k };
    let total = up((case.time.end_s / dt).round() as u64);
    let snap_every = up(if case.time.snapshot_every_s > 0.0 { ((case.time.snapshot_every_s / dt).round() as u64).max(1) } else { 0 });
    let series_every = up((total / 500).max(1));
    let mut series = TimeSeries { t: vec![0.0], ke: vec![sim.p.kinetic_energy()], h: vec![bed_height(sim)] };
    let mut progress = Progress::new(case.time.end_s, opts.quiet);
    let mut dem_s = 0.0;
    let mut io_s = 0.0;
    if snap_every > 0 {
        if let Some(t) = truth.as_deref_mut() {
            let t_io = Instant::now();
            t.write_particles(sim.time, &sim.p)?;
            if let Some(c) = cfd.as_deref_mut() {
                crate::coupling::output::write_snapshot(c, t, sim.time)?;
            }
            io_s += t_io.elapsed().as_secs_f64();
        }
    }
    let next_multiple = |s: u64, every: u64| if every == 0 { u64::MAX } else { (s / every + 1) * every };
    let inst_every: Vec<u64> = insts.iter().map(|i| up(((i.sample_interval_s() / dt).round() as u64).max(1))).collect();
    let mut inst_s = vec![0.0; insts.len()];
    let sample_insts = |insts: &mut [Box<dyn Instrument>], inst_s: &mut [f64], s: u64, sim: &DemSystem| -> Result<()> {
        for (k, inst) in insts.iter_mut().enumerate() {
            if s % inst_every[k] == 0 {
                let t_i = Instant::now();
                inst.sample(&SampleContext { time_s: sim.time, particles: &sim.p })?;
                inst_s[k] += t_i.elapsed().as_secs_f64();
            }
        }
        Ok(())
    };
    sample_insts(insts, &mut inst_s, 0, sim)?;
    let mut s = 0u64;
    while s < total {
        let mut next = total.min(s + up(200)).min(next_multiple(s, series_every)).min(next_multiple(s, snap_every));
        for &e in &inst_every {
            next = next.min(next_multiple(s, e));
        }
        let t_dem = Instant::now();
        if let Some(c) = cfd.as_deref_mut() {
            let mut q = s;
            while q < next {
                c.flow_step(sim)?;
                q += k;
            }
        } else {
            for _ in s..next {
                sim.step()?;
            }
        }
        dem_s += t_dem.elapsed().as_secs_f64();
        s = next;
        if s % series_every == 0 {
            series.t.push(sim.time);
            series.ke.push(sim.p.kinetic_energy());
            series.h.push(bed_height(sim));
        }
        if snap_every > 0 && s % snap_every == 0 && s < total {
            if let Some(t) = truth.as_deref_mut() {
                let t_io = Instant::now();
                t.write_particles(sim.time, &sim.p)?;
                if let Some(c) = cfd.as_deref_mut() {
                    crate::coupling::output::write_snapshot(c, t, sim.time)?;
                }
                io_s += t_io.elapsed().as_secs_f64();
            }
        }
        sample_insts(insts, &mut inst_s, s, sim)?;
        progress.update(sim.time, case.time.end_s);
    }
    for (k, inst) in insts.iter().enumerate() {
        let e = report.instruments.entry(inst.name().to_string()).or_default();
        e.runtime_s += inst_s[k];
        report.add_stage(inst.name(), inst_s[k]);
    }
    progress.finish();
    if let Some(c) = cfd.as_deref() {
        // The flow steps time their own stages.
        report.add_stage("gas", c.times.gas);
        report.add_stage("coupling", c.times.coupling);
        dem_s = c.times.dem;
    }
    report.add_stage("dem", dem_s);
    report.add_stage("io", io_s);
    Ok(series)
}
