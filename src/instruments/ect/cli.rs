//! `spoutlab ect ...` (docs/ect.md, "Commands"): the instrument's
//! subcommands, parsed here and dispatched to the modules that do the work:
//! sensitivity ([`super::sensitivity`]), reconstruct
//! ([`super::reconstruct`]), convergence ([`super::convergence`]), phantoms
//! ([`super::phantoms`]), compare ([`super::compare`]). The arguments of
//! `ect sweep` and `ect bench` are parsed here too; the top-level command
//! line dispatches them to `crate::sweep::ect` and `crate::bench::ect`.

use super::analyse::MethodSpec;
use super::concentration::Concentration;
use super::recon::{DEFAULT_TAU, DEFAULT_TIKHONOV_REL};
use super::reconstruct::{reconstruct_command, ReconstructOptions, Stopping};
use super::symmetry::DEFAULT_SUB_BLOCK;
use crate::error::InputError;
use anyhow::Result;
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum Command {
    /// Sensitivity matrix S (normalised, lambda ~ S g) -> S.csv (66 x 1024).
    Sensitivity {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Cache folder for S (content-addressed `ect_S_<hash>.csv`).
        #[arg(long, default_value = "calibration")]
        cache_dir: PathBuf,
    },
    /// Reconstruct images from CAPS.csv (rows `empty`, `full`, then frames).
    ///
    /// Relaxation: absolute, in the scaling of our normalised S (lambda ~ S g);
    /// the default is 1.8 / sigma_max(S)^2 (Landweber converges below
    /// 2 / sigma_max^2; steps at or above it are refused with exit 2). A
    /// value of 0.01, common in other scalings of S, is about
    /// 0.002 / sigma_max^2 in ours and barely moves the image in 110 iterations.
    Reconstruct(ReconstructArgs),
    /// Grid-convergence report of the field model (capacitances per mesh level).
    Convergence {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Mesh levels as cells per radius.
        #[arg(long, default_value = "20,40,80,160", value_delimiter = ',', allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        levels: Vec<f64>,
    },
    /// Forward capacitances (F/m x 1e12 = pF/m, 2D) of empty, full and the
    /// standard phantoms -> CAPS.csv; true images -> OUT.truth.csv.
    Phantoms {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Permittivity inside the phantoms and of the full frame (default: the sensor's full permittivity).
        #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        eps_high: Option<f64>,
        /// Noise std on lambda (fraction of each pair's full - empty range).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        noise: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Compare our forward capacitances with a reference table
    /// (`i,j,empty,full,<phantom>...` in pF/m, the standard phantoms of
    /// `ect phantoms` at --eps-high): relative difference per pair and the
    /// difference of the normalised capacitances.
    Compare {
        #[arg(long)]
        sensor: PathBuf,
        #[arg(long)]
        reference: PathBuf,
        #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        eps_high: Option<f64>,
        /// Write the per-pair table here (CSV).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// The arguments of `ect reconstruct`.
#[derive(Args)]
pub struct ReconstructArgs {
    pub caps: PathBuf,
    #[arg(long)]
    pub sensor: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// landweber | lbp | tikhonov
    #[arg(long, default_value = "landweber")]
    pub method: String,
    #[arg(long, default_value_t = 110)]
    pub iterations: usize,
    /// Landweber step (absolute; default 1.8 / sigma_max^2).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub relaxation: Option<f64>,
    /// Tikhonov mu in units of sigma_max^2.
    #[arg(long, default_value_t = DEFAULT_TIKHONOV_REL, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub mu_rel: f64,
    /// maxwell ([6.3]) | maxwell-garnett | parallel
    #[arg(long, default_value = "maxwell")]
    pub concentration: String,
    /// Choose method, iterations and relaxation by the smallest residual
    /// [6.6] among images with 0 <= eps_p <= alpha (overrides --method).
    #[arg(long)]
    pub select: bool,
    /// Stop Landweber per frame by the discrepancy principle: at the first
    /// iteration (at most --iterations) whose residual |lambda - S K|
    /// reaches tau x the noise norm delta = sqrt(sum_m sigma_m^2).
    #[arg(long)]
    pub discrepancy: bool,
    /// Noise std of the normalised capacitance, per pair (fraction of
    /// full - empty), for --discrepancy; default: estimated from repeated
    /// `empty`/`full` rows in CAPS.csv.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub noise: Option<f64>,
    /// Discrepancy factor tau (> 1 allows for the error of the linear model).
    #[arg(long, default_value_t = DEFAULT_TAU, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub tau: f64,
    /// Also write mean/RMS maps, the central-row profile and plots here.
    #[arg(long)]
    pub maps: Option<PathBuf>,
    #[arg(long, default_value = "calibration")]
    pub cache_dir: PathBuf,
}

/// `spoutlab ect sweep`: error vs run time over method and iteration count
/// on the standard phantoms (nonlinear forward model, noise 0.005): table +
/// plot.
#[derive(Args)]
pub struct SweepArgs {
    #[arg(long)]
    pub sensor: PathBuf,
    #[arg(long, default_value = "runs/ect_sweep")]
    pub out: PathBuf,
    #[arg(long, default_value = "calibration")]
    pub cache_dir: PathBuf,
}

/// `spoutlab ect bench`: batched reconstruction throughput (frames/s) for
/// Landweber. SIMD is switched off for the whole process by
/// `SPOUTLAB_NO_SIMD=1`.
#[derive(Args)]
pub struct BenchArgs {
    #[arg(long)]
    pub sensor: PathBuf,
    #[arg(long, default_value_t = 4096)]
    pub frames: usize,
    #[arg(long, default_value_t = 110)]
    pub iterations: usize,
    #[arg(long, default_value = "calibration")]
    pub cache_dir: PathBuf,
    /// Use the plain S path (no symmetry-adapted blocks).
    #[arg(long)]
    pub no_symmetry: bool,
    /// Keep the (+,+) and (-,-) blocks whole (no diagonal-mirror split).
    #[arg(long)]
    pub no_d4: bool,
    /// Frames per sub-block of the tiled iteration (rounded up to a multiple of 16).
    #[arg(long, default_value_t = DEFAULT_SUB_BLOCK)]
    pub sub_block: usize,
}

/// Bytes per frame of `ect bench`: the normalised capacitances (66 f64),
/// the image and the Landweber work vectors (3 x 1024 f64 at most).
const BYTES_PER_BENCH_FRAME: f64 = (66 + 3 * 1024) as f64 * 8.0;

impl BenchArgs {
    /// The frames held in memory at once, against the memory budget.
    pub fn check_limits(&self) -> Result<(), InputError> {
        if self.frames == 0 || self.iterations == 0 {
            return Err(InputError::arg("--frames", "frames and iterations must be at least 1"));
        }
        crate::runtime::limits::check_memory(
            crate::error::COMMAND_LINE,
            "--frames",
            &format!("{} frames", self.frames),
            self.frames as f64 * BYTES_PER_BENCH_FRAME,
        )
    }
}

impl ReconstructArgs {
    /// The request, with the arguments that need no model checked.
    pub fn options(self) -> Result<ReconstructOptions, InputError> {
        let ReconstructArgs { caps, sensor, out, method, iterations, relaxation, mu_rel, concentration, select, discrepancy, noise, tau, maps, cache_dir } =
            self;
        let concentration = Concentration::parse(&concentration)
            .ok_or_else(|| InputError::arg("--concentration", format!("`{concentration}`: expected maxwell, maxwell-garnett or parallel")))?;
        let method = MethodSpec::parse(&method, iterations, relaxation, Some(mu_rel))
            .ok_or_else(|| InputError::arg("--method", format!("`{method}`: expected landweber, lbp or tikhonov")))?;
        if matches!(method, MethodSpec::Tikhonov { .. }) && !(mu_rel.is_finite() && mu_rel > 0.0) {
            return Err(InputError::arg("--mu-rel", "must be > 0"));
        }
        let stopping = match (select, discrepancy) {
            (true, true) => return Err(InputError::arg("--discrepancy", "use either --select or --discrepancy")),
            (true, false) => Stopping::Select,
            (false, false) => Stopping::Fixed,
            (false, true) => {
                if !matches!(method, MethodSpec::Landweber { .. }) {
                    return Err(InputError::arg("--discrepancy", "applies to --method landweber only"));
                }
                if !(tau.is_finite() && tau > 0.0) {
                    return Err(InputError::arg("--tau", "must be > 0"));
                }
                if noise.is_some_and(|n| !(n.is_finite() && n > 0.0)) {
                    return Err(InputError::arg("--noise", "must be > 0"));
                }
                Stopping::Discrepancy { noise, tau }
            }
        };
        Ok(ReconstructOptions { caps, sensor, out, method, concentration, stopping, maps, cache_dir })
    }
}

/// A permittivity given on the command line must be positive.
fn check_eps_high(eps_high: Option<f64>) -> Result<(), InputError> {
    match eps_high {
        Some(e) if !(e > 0.0) => Err(InputError::arg("--eps-high", format!("must be > 0, got {e}"))),
        _ => Ok(()),
    }
}

/// Run one of the instrument's subcommands.
pub fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Sensitivity { sensor, out, cache_dir } => super::sensitivity::sensitivity_command(&sensor, &out, &cache_dir),
        Command::Reconstruct(args) => reconstruct_command(&args.options()?),
        Command::Convergence { sensor, out, levels } => {
            if let Some(l) = levels.iter().find(|l| !(**l >= 1.0)) {
                return Err(InputError::arg("--levels", format!("cells per radius must be >= 1, got {l}")).into());
            }
            super::convergence::convergence_command(&sensor, &out, &levels)
        }
        Command::Phantoms { sensor, out, eps_high, noise, seed } => {
            check_eps_high(eps_high)?;
            if !(noise >= 0.0) {
                return Err(InputError::arg("--noise", format!("must be >= 0, got {noise}")).into());
            }
            super::phantoms::phantoms_command(&sensor, &out, eps_high, noise, seed)
        }
        Command::Compare { sensor, reference, eps_high, out } => {
            check_eps_high(eps_high)?;
            super::compare::compare_command(&sensor, &reference, eps_high, out.as_deref())
        }
    }
}
