//! The `spoutlab` command line (`docs/interface.md`). Exit status: 0 success,
//! 2 bad input (one line on stderr: file, field, problem), 1 failure.

use crate::error::exit_code;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

mod check;
mod study;

#[derive(Parser)]
#[command(name = "spoutlab", version, about = "A virtual measurement lab for dense gas-solid flows (CFD-DEM + PIV/DIA, PEPT, ECT emulators)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Studies: a base case over a grid of overrides and seeds, run locally or on Slurm, resumable, gathered into one table.
    Study {
        #[command(subcommand)]
        cmd: study::StudyCommand,
    },
    /// Simulate a scene and run every instrument it lists.
    Run {
        /// Case file (TOML).
        case: PathBuf,
        /// Output directory (default `runs/<case name>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores); results do not depend on it.
        #[arg(long, value_parser = crate::runtime::limits::threads)]
        threads: Option<usize>,
        /// Override the case seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Stop at this simulated time (s) instead of the case's end time.
        #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        until: Option<f64>,
        /// Override one case field by dotted path, e.g. --set contact.pp.e_n=0.8
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Replace the outputs of another run in the output folder (default: refuse).
        #[arg(long)]
        force: bool,
        /// Start from a saved particle state (state.bin from --save-state, or
        /// a truth.h5: its last snapshot) instead of the case's placement.
        #[arg(long)]
        from_state: Option<PathBuf>,
        /// Save the final particle state (state.bin format), e.g. a filled and
        /// settled bed for --from-state.
        #[arg(long)]
        save_state: Option<PathBuf>,
        /// Simulated seconds between checkpoints (OUT/checkpoint.bin; default
        /// 0.5; 0: only when interrupted by SIGINT/SIGTERM).
        #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = non_negative)]
        checkpoint_every: Option<f64>,
        /// Go on from the checkpoint in the output folder (same case, --set,
        /// --seed and --until as the run that wrote it).
        #[arg(long, conflicts_with_all = ["force", "from_state"])]
        resume: bool,
    },
    /// Validate a case without running it; print derived quantities.
    Check {
        /// Case file (TOML).
        case: PathBuf,
        /// Override one case field by dotted path, as for `run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Measure DEM throughput (particle-steps per second) on a case.
    Bench {
        /// The case file whose scene is timed.
        case: PathBuf,
        /// Collision steps to time (after placement).
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Steps run before timing starts (e.g. to settle a loose lattice).
        #[arg(long, default_value_t = 0)]
        warmup: u64,
        /// Thread counts to measure, comma separated.
        #[arg(long, default_value = "1,2", value_delimiter = ',', value_parser = crate::runtime::limits::threads)]
        threads: Vec<usize>,
        /// Write the results as JSON here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Start from a state saved with --save-state (e.g. a settled bed);
        /// also for --coupled (the gas starts from its initial field over it).
        #[arg(long, conflicts_with = "gas_solvers")]
        from_state: Option<PathBuf>,
        /// Save the particle state after the warm-up steps (also --coupled).
        #[arg(long, conflicts_with = "gas_solvers")]
        save_state: Option<PathBuf>,
        /// Instead of the DEM, time the gas phase alone with each pressure
        /// solver (--steps flow steps on the case's grid).
        #[arg(long)]
        gas_solvers: bool,
        /// Instead of the DEM, time the coupled flow step (case with [gas]):
        /// --steps and --warmup count flow steps; per-stage costs.
        #[arg(long, conflicts_with = "gas_solvers")]
        coupled: bool,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// PEPT: synthetic LoRs, Birmingham-method tracking, tracks, maps, sweeps.
    Pept {
        #[command(subcommand)]
        cmd: PeptCommand,
    },
    /// ECT: sensitivity matrix, reconstruction, field-model checks.
    Ect {
        #[command(subcommand)]
        cmd: EctCommand,
    },
    /// PIV: analyse frame pairs, generate synthetic pairs, sweep window/passes.
    Piv {
        #[command(subcommand)]
        cmd: crate::instruments::piv::cli::Command,
    },
    /// DIA: calibrate the 2D-to-3D volume fraction conversion.
    Dia {
        #[command(subcommand)]
        cmd: crate::instruments::dia::cli::Command,
    },
    /// Error-versus-run-time sweeps.
    Sweep {
        #[command(subcommand)]
        what: SweepCommand,
    },
    /// Print the metrics glossary (docs/metrics.md): every report.json
    /// metric with its type, unit and definition, from the code.
    Glossary,
}

/// `spoutlab pept`: the instrument's subcommands, then its sweep and bench.
#[derive(Subcommand)]
enum PeptCommand {
    #[command(flatten)]
    Instrument(crate::instruments::pept::cli::Command),
    #[command(flatten)]
    Timing(crate::instruments::pept::cli::TimingCommand),
}

/// `spoutlab ect ...`: the instrument's own subcommands, its sweep and its bench.
#[derive(Subcommand)]
enum EctCommand {
    #[command(flatten)]
    Instrument(crate::instruments::ect::cli::Command),
    /// Error vs run time over method and iteration count on the standard
    /// phantoms (nonlinear forward model, noise 0.005): table + plot.
    Sweep(crate::instruments::ect::cli::SweepArgs),
    /// Batched reconstruction throughput (frames/s) for Landweber.
    Bench(crate::instruments::ect::cli::BenchArgs),
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Collision step (the seed's ~13 to 100 steps per contact, over 25 contact
    /// phases) and integrator: mean and largest restitution, e_t and sliding
    /// impulse errors, energy drift and the cost per particle-step.
    DemStep {
        /// Output directory for dem_step.csv and dem_step*.png.
        #[arg(long, default_value = "runs/sweep_dem_step")]
        out: PathBuf,
        /// Quick version (fewer phases and particles), for a smoke test.
        #[arg(long)]
        quick: bool,
    },
    /// Fluidization curve of a small 3 mm glass bed: pressure drop vs
    /// superficial velocity (packed and coupled), u_mf vs Wen-Yu.
    Fluidization {
        /// Output directory for fluidization.{csv,json} and fluidization_curve.png.
        #[arg(long, default_value = "runs/sweep_fluidization")]
        out: PathBuf,
        /// Fewer velocities and particles, shorter runs (smoke test).
        #[arg(long)]
        quick: bool,
    },
}

pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if e.use_stderr() => {
            eprintln!("{}", clap_error_line(&e));
            return 2;
        }
        Err(e) => {
            let _ = e.print();
            return 0;
        }
    };
    match dispatch(cli.command) {
        Ok(()) => 0,
        Err(e) => {
            let code = exit_code(&e);
            if code == 2 {
                // The input error itself is the one line.
                let msg = e.chain().find_map(|c| c.downcast_ref::<crate::error::InputError>().map(|ie| ie.to_string())).unwrap_or_else(|| e.to_string());
                eprintln!("{msg}");
            } else {
                eprintln!("error: {e:#}");
            }
            code
        }
    }
}

/// A finite number >= 0 (a flag's value).
fn non_negative(s: &str) -> Result<f64, String> {
    let v = crate::runtime::limits::finite(s)?;
    if v < 0.0 {
        return Err(format!("must be >= 0, got {v}"));
    }
    Ok(v)
}

/// A command-line parsing error as one `<command line>: FLAG: PROBLEM`
/// line: clap's message without its `error:` prefix, usage and hints
/// folded into one line, the flag it names as FIELD.
fn clap_error_line(e: &clap::Error) -> String {
    use clap::error::{ContextKind, ContextValue};
    let text = e.render().to_string();
    let body: Vec<&str> =
        text.lines().take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information")).map(str::trim).filter(|l| !l.is_empty()).collect();
    let problem = body.join(" ");
    let problem = problem.strip_prefix("error: ").unwrap_or(&problem);
    let field = match e.get(ContextKind::InvalidArg) {
        Some(ContextValue::String(s)) => s.split_whitespace().next().unwrap_or("").to_string(),
        _ => String::new(),
    };
    crate::error::InputError::arg(field, problem).to_string()
}

fn dispatch(cmd: Command) -> anyhow::Result<()> {
    match cmd {
        Command::Study { cmd } => study::run(cmd),
        Command::Run { case, out, threads, seed, until, set, force, from_state, save_state, checkpoint_every, resume } => {
            let opts = crate::run::RunOptions {
                case_path: case,
                out,
                threads,
                seed,
                until,
                overrides: set,
                force,
                from_state,
                save_state,
                checkpoint_every_s: checkpoint_every,
                resume,
                quiet: false,
            };
            crate::runtime::signals::install()?;
            let res = crate::run::run(&opts)?;
            print_run_summary(&res);
            Ok(())
        }
        Command::Check { case, set } => check::check(&case, &set),
        Command::Glossary => {
            print!("{}", crate::glossary::markdown());
            Ok(())
        }
        Command::Bench { case, steps, threads, gas_solvers: true, set, .. } => crate::bench::gas::solvers(&case, &set, steps, &threads),
        Command::Bench { case, steps, warmup, threads, out, coupled: true, from_state, save_state, set, .. } => {
            let state = crate::bench::coupled::BenchState { from: from_state.as_deref(), save: save_state.as_deref() };
            crate::bench::coupled::bench_cli(&case, &set, steps, warmup, &threads, out.as_deref(), state)
        }
        Command::Bench { case, steps, warmup, threads, out, from_state, save_state, set, .. } => {
            crate::bench::dem::bench_cli(&case, &set, steps, warmup, &threads, out.as_deref(), from_state.as_deref(), save_state.as_deref())
        }
        Command::Pept { cmd } => match cmd {
            PeptCommand::Instrument(c) => crate::instruments::pept::cli::run(c),
            PeptCommand::Timing(crate::instruments::pept::cli::TimingCommand::Sweep(a)) => crate::sweep::pept::run(&a),
            PeptCommand::Timing(crate::instruments::pept::cli::TimingCommand::Bench(a)) => crate::bench::pept::run(&a),
        },
        Command::Ect { cmd } => match cmd {
            EctCommand::Instrument(c) => crate::instruments::ect::cli::run(c),
            EctCommand::Sweep(a) => crate::sweep::ect::run(&a),
            EctCommand::Bench(a) => {
                a.check_limits()?;
                crate::bench::ect::run(&a)
            }
        },
        Command::Piv { cmd } => {
            use crate::instruments::piv::cli::{run, Action};
            match cmd.into_action()? {
                Action::Here(local) => run(local),
                Action::TimedAnalyse(job) => crate::bench::piv::timed_analyse(&job),
                Action::SynthBench(b) => crate::bench::piv::synth(&b),
                Action::Sweep { out, quick } => crate::sweep::piv::sweep(&out, quick),
            }
        }
        Command::Dia { cmd } => crate::instruments::dia::cli::run(cmd),
        Command::Sweep { what } => match what {
            SweepCommand::DemStep { out, quick } => crate::sweep::dem_step::dem_step(&out, quick),
            SweepCommand::Fluidization { out, quick } => crate::sweep::fluidization::fluidization(&out, quick),
        },
    }
}

fn print_run_summary(res: &crate::run::RunResult) {
    let r = &res.report;
    println!("case {} finished in {:.1} s on {} thread(s)", r.case, r.wall_time_s, r.threads);
    if let Some(d) = &r.dem {
        println!(
            "  dem: {} particles, {} collision steps to t = {:.4} s, {:.3e} particle-steps/s, max overlap {:.3}% of d, bed height {:.4} m",
            d.particles,
            d.collision_steps,
            d.end_time_s,
            d.particle_steps_per_s,
            100.0 * d.max_overlap_over_d,
            d.bed_height_m
        );
    }
    for (k, v) in &r.stages_s {
        println!("  stage {k}: {v:.2} s");
    }
    for (name, ir) in &r.instruments {
        let head = headline_metrics(ir);
        println!("  instrument {name}: {} metrics in report.json, e.g. {}", ir.metrics.len(), head.join(", "));
    }
    println!("wrote:");
    let mut files: Vec<PathBuf> = Vec::new();
    collect_files(&res.out_dir, &mut files);
    files.sort();
    for f in files {
        let size = std::fs::metadata(&f).map(|m| m.len()).unwrap_or(0);
        println!("  {} ({} kB)", f.display(), size.div_ceil(1024));
    }
}

/// Up to six scores of one instrument for the terminal summary: the
/// metrics whose names say they compare against the truth (rms, error,
/// correlation) and that are not in-sample, in the report's (alphabetical)
/// order.
fn headline_metrics(ir: &crate::report::InstrumentReport) -> Vec<String> {
    ir.metrics
        .iter()
        .filter(|(k, _)| !ir.in_sample.contains(k))
        .filter(|(k, _)| k.contains("rms") || k.contains("error") || k.contains("correlation"))
        .filter_map(|(k, v)| v.as_f64().map(|v| format!("{k} = {v:.4}")))
        .take(6)
        .collect()
}

fn collect_files(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                collect_files(&p, out);
            } else {
                out.push(p);
            }
        }
    }
}
