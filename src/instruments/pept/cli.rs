//! `spoutlab pept ...`: the subcommands' arguments, their checks, and the
//! dispatch to the modules that do the work ([`super::synth`],
//! [`super::analyse`], [`super::score`]; `sweep` and `bench` to
//! `crate::sweep::pept` and `crate::bench::pept`, dispatched by `crate::cli`).

use super::analyse::{locate_file, track_file, LocateJob, TimedFile, TrackJob};
use super::birmingham::{Fopt, LocateOpts};
use super::emulate::EmuParams;
use super::lor::TimeUnit;
use super::post::TrackOpts;
use super::score::{score_file, ScoreJob};
use super::synth::{synth, SynthJob};
use super::track::AnalyticPath;
use crate::error::InputError;
use anyhow::Result;
use clap::{Args, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum PathKind {
    Circle,
    Line,
    Helix,
    Static,
}

/// The analysis and emulation subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Birmingham-method tracking of a LoR file (t,x1,y1,z1,x2,y2,z2;
    /// positions in mm, t in ms or s: from a t_ms / t_s header, else told
    /// apart by the line rate, see --time-unit). Writes
    /// t_ms,x_mm,y_mm,z_mm,error_mm then the extra columns
    /// n_used,t_first_ms,t_last_ms,valid.
    Locate(LocateArgs),
    /// Synthetic LoRs from an analytic tracer path (camera frame: origin at the
    /// centre of the field of view, y between the heads). Writes
    /// PREFIX_lors.csv, PREFIX_truth.csv, PREFIX_kind.csv, PREFIX_meta.json.
    Synth(SynthArgs),
    /// Score locations against a true trajectory: bias and RMS per axis, 3D RMS.
    Score(ScoreArgs),
    /// Post-process locations: drop readings at field-of-view exits/returns,
    /// smoothing spline, 6-point regression velocity [5.1], Eulerian velocity
    /// map, axisymmetric (r, z) map, occupancy [6.7], plots.
    Track(TrackArgs),
}

/// The timing subcommands (run by `crate::sweep::pept` and `crate::bench::pept`).
#[derive(Subcommand)]
pub enum TimingCommand {
    /// Error against run time: locate one LoR file over a grid of sample
    /// sizes and f_opt values; writes pept_sweep.csv/json and plots.
    Sweep(SweepArgs),
    /// Time the locator (excluding file I/O) per thread count: locations per
    /// second and per CPU-second (median of --repeat runs after a warm-up).
    Bench(BenchArgs),
}

#[derive(Args)]
pub struct LocateArgs {
    pub lors: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// LoRs per sample.
    #[arg(long, default_value_t = 200)]
    pub sample: usize,
    /// LoRs shared by consecutive samples.
    #[arg(long, default_value_t = 0)]
    pub overlap: usize,
    /// Fraction of lines kept, or `auto` (estimated from the data's fraction of good lines).
    #[arg(long, default_value = "0.5")]
    pub fopt: Fopt,
    /// Worker threads (default: all cores); results do not depend on it.
    #[arg(long, value_parser = crate::runtime::limits::threads)]
    pub threads: Option<usize>,
    /// Time unit of the file when its header does not say (t_ms / t_s); the `pept` library uses s.
    /// `auto`: from the line rate, refused when both are plausible.
    #[arg(long, value_enum, default_value = "auto")]
    pub time_unit: TimeUnit,
    /// Reject (valid = 0) locations with a larger error estimate, mm (default: 5 x the median).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub max_error_mm: Option<f64>,
    /// Also score against this true trajectory (t,x,y,z).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Time unit of the truth file when its header does not say.
    #[arg(long, value_enum, default_value = "ms")]
    pub truth_time_unit: TimeUnit,
}

#[derive(Args)]
pub struct SynthArgs {
    #[arg(long, value_enum, default_value = "circle")]
    pub path: PathKind,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub duration_s: f64,
    /// Circle / helix radius, mm.
    #[arg(long, default_value_t = 50.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub radius_mm: f64,
    /// Revolutions per second (circle, helix).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub freq: f64,
    /// Rise per revolution (helix), mm.
    #[arg(long, default_value_t = 50.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub pitch_mm: f64,
    /// Centre of the circle / helix start, or the static point, mm.
    #[arg(long, num_args = 3, default_values_t = [0.0, 0.0, 0.0], allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub centre_mm: Vec<f64>,
    /// Line start and end, mm.
    #[arg(long, num_args = 3, default_values_t = [-50.0, 0.0, -100.0], allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub from_mm: Vec<f64>,
    #[arg(long, num_args = 3, default_values_t = [50.0, 50.0, 100.0], allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub to_mm: Vec<f64>,
    /// Detected LoRs per second at the path's start (sets the activity); overrides --activity-mbq.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub rate: Option<f64>,
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub activity_mbq: f64,
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub random_fraction: f64,
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub scatter_fraction: f64,
    #[arg(long, default_value_t = 0.2, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub positron_range_mm: f64,
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub acollinearity_deg: f64,
    /// Camera definition (`instruments/<name>.toml`).
    #[arg(long, default_value = "pept_forte")]
    pub camera: String,
    /// Override the camera's hit blur FWHM, mm.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub fwhm_mm: Option<f64>,
    /// Time stamps in the LoR file: ms (interface) or s (pept library).
    #[arg(long, value_enum, default_value = "ms")]
    pub time_unit: TimeUnit,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[derive(Args)]
pub struct ScoreArgs {
    pub locations: PathBuf,
    #[arg(long)]
    pub truth: PathBuf,
    #[arg(long, value_enum, default_value = "ms")]
    pub time_unit: TimeUnit,
    #[arg(long, value_enum, default_value = "ms")]
    pub truth_time_unit: TimeUnit,
    /// Only the locations flagged valid.
    #[arg(long)]
    pub valid_only: bool,
    /// Write the score as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Args)]
pub struct TrackArgs {
    pub locations: PathBuf,
    /// Output directory (track.csv, velocities.csv, map_*.csv, *.png).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value = "ms")]
    pub time_unit: TimeUnit,
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub gap_factor: f64,
    #[arg(long, default_value_t = 2)]
    pub drop: usize,
    #[arg(long)]
    pub no_spline: bool,
    /// Map cell size, mm.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub cell_mm: f64,
    /// Column axis (x, y) for the (r, z) map, mm; default the mean tracer position.
    #[arg(long, num_args = 2, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
    pub axis_mm: Option<Vec<f64>>,
    /// True trajectory to score velocities against.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "ms")]
    pub truth_time_unit: TimeUnit,
}

#[derive(Args)]
pub struct SweepArgs {
    pub lors: PathBuf,
    #[arg(long)]
    pub truth: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_delimiter = ',', default_value = "50,100,200,400,800")]
    pub samples: Vec<usize>,
    #[arg(long, value_delimiter = ',', default_value = "0.3,0.5,0.7,0.9,auto")]
    pub fopts: Vec<Fopt>,
    #[arg(long, default_value_t = 0)]
    pub overlap: usize,
    #[arg(long, default_value_t = 1, value_parser = crate::runtime::limits::threads)]
    pub threads: usize,
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    #[arg(long, value_enum, default_value = "ms")]
    pub time_unit: TimeUnit,
    #[arg(long, value_enum, default_value = "ms")]
    pub truth_time_unit: TimeUnit,
}

#[derive(Args)]
pub struct BenchArgs {
    pub lors: PathBuf,
    #[arg(long, default_value_t = 200)]
    pub sample: usize,
    #[arg(long, default_value_t = 0)]
    pub overlap: usize,
    #[arg(long, default_value = "0.5")]
    pub fopt: Fopt,
    #[arg(long, value_delimiter = ',', default_value = "1,2", value_parser = crate::runtime::limits::threads)]
    pub threads: Vec<usize>,
    #[arg(long, default_value_t = 7)]
    pub repeat: usize,
    #[arg(long, value_enum, default_value = "ms")]
    pub time_unit: TimeUnit,
    #[arg(long)]
    pub truth: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "ms")]
    pub truth_time_unit: TimeUnit,
    /// Append the results as JSON lines here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

fn check_fraction(flag: &str, v: f64) -> Result<(), InputError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(InputError::arg(flag, format!("must lie in [0, 1], got {v}")))
    }
}

fn positive(flag: &str, v: f64) -> Result<(), InputError> {
    if v > 0.0 {
        Ok(())
    } else {
        Err(InputError::arg(flag, format!("must be > 0, got {v}")))
    }
}

fn non_negative(flag: &str, v: f64) -> Result<(), InputError> {
    if v >= 0.0 {
        Ok(())
    } else {
        Err(InputError::arg(flag, format!("must be >= 0, got {v}")))
    }
}

/// Bytes held per recorded LoR (the line, its kind, its time and the
/// written row in flight), for the memory estimate of `pept synth`.
const BYTES_PER_LOR: f64 = 96.0;
/// Bytes per sample of the tracer path (sampled every 0.1 ms).
const BYTES_PER_PATH_SAMPLE: f64 = 32.0;

impl SynthArgs {
    /// Ranges of the physical flags, and the memory estimate of the job:
    /// the path sampled every 0.1 ms plus every recorded LoR (at most one
    /// per decay, A t decays for activity A over duration t, or
    /// `rate` x t when the rate is given).
    fn check_limits(&self) -> Result<(), InputError> {
        positive("--duration-s", self.duration_s)?;
        positive("--activity-mbq", self.activity_mbq)?;
        if let Some(r) = self.rate {
            positive("--rate", r)?;
        }
        non_negative("--radius-mm", self.radius_mm)?;
        non_negative("--positron-range-mm", self.positron_range_mm)?;
        non_negative("--acollinearity-deg", self.acollinearity_deg)?;
        if let Some(f) = self.fwhm_mm {
            non_negative("--fwhm-mm", f)?;
        }
        let lors = match self.rate {
            Some(r) => r * self.duration_s,
            None => self.activity_mbq * 1e6 * self.duration_s,
        };
        let bytes = self.duration_s / 1e-4 * BYTES_PER_PATH_SAMPLE + lors * BYTES_PER_LOR;
        let field = if self.rate.is_some() { "--rate/--duration-s" } else { "--activity-mbq/--duration-s" };
        crate::runtime::limits::check_memory(crate::error::COMMAND_LINE, field, &format!("{lors:.3e} LoRs over {} s", self.duration_s), bytes)
    }
}

/// Three values given in mm, in m.
fn metres(v: &[f64]) -> [f64; 3] {
    [v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3]
}

fn timed(path: Option<PathBuf>, time_unit: TimeUnit) -> Option<TimedFile> {
    path.map(|path| TimedFile { path, time_unit })
}

impl LocateArgs {
    fn job(self) -> Result<LocateJob, InputError> {
        if let Some(e) = self.max_error_mm {
            positive("--max-error-mm", e)?;
        }
        let (sample, overlap) = (self.sample, self.overlap);
        if overlap >= sample || sample < 3 {
            return Err(InputError::arg("--overlap", format!("need 3 <= sample and overlap < sample (sample {sample}, overlap {overlap})")));
        }
        Ok(LocateJob {
            lors: TimedFile { path: self.lors, time_unit: self.time_unit },
            out: self.out,
            opts: LocateOpts { sample, overlap, fopt: self.fopt, max_error: self.max_error_mm.map(|e| e * 1e-3) },
            threads: crate::runtime::threads::thread_count(self.threads),
            truth: timed(self.truth, self.truth_time_unit),
        })
    }
}

impl SynthArgs {
    fn job(self) -> Result<SynthJob, InputError> {
        self.check_limits()?;
        check_fraction("--random-fraction", self.random_fraction)?;
        check_fraction("--scatter-fraction", self.scatter_fraction)?;
        if self.random_fraction + self.scatter_fraction > 1.0 {
            return Err(InputError::arg("--scatter-fraction", "random + scatter fraction must not exceed 1"));
        }
        let c = metres(&self.centre_mm);
        let (radius, freq) = (self.radius_mm * 1e-3, self.freq);
        let path = match self.path {
            PathKind::Circle => AnalyticPath::Circle { centre: c, radius, freq },
            PathKind::Helix => AnalyticPath::Helix { centre: c, radius, freq, pitch: self.pitch_mm * 1e-3 },
            PathKind::Line => AnalyticPath::Line { from: metres(&self.from_mm), to: metres(&self.to_mm), duration: self.duration_s },
            PathKind::Static => AnalyticPath::Static { at: c },
        };
        Ok(SynthJob {
            path,
            path_name: format!("{:?}", self.path),
            duration_s: self.duration_s,
            out: self.out,
            rate: self.rate,
            params: EmuParams {
                activity_mbq: self.activity_mbq,
                positron_range_rms_mm: self.positron_range_mm,
                acollinearity_fwhm_deg: self.acollinearity_deg,
                random_fraction: self.random_fraction,
                scatter_fraction: self.scatter_fraction,
                seed: self.seed,
                ..Default::default()
            },
            camera: self.camera,
            fwhm_mm: self.fwhm_mm,
            time_unit: self.time_unit,
        })
    }
}

impl TrackArgs {
    fn job(self) -> Result<TrackJob, InputError> {
        positive("--gap-factor", self.gap_factor)?;
        positive("--cell-mm", self.cell_mm)?;
        Ok(TrackJob {
            locations: TimedFile { path: self.locations, time_unit: self.time_unit },
            out: self.out,
            opts: TrackOpts { gap_factor: self.gap_factor, drop: self.drop, spline: !self.no_spline, ..Default::default() },
            cell: self.cell_mm * 1e-3,
            axis: self.axis_mm.map(|a| [a[0] * 1e-3, a[1] * 1e-3]),
            truth: timed(self.truth, self.truth_time_unit),
        })
    }
}

pub fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Locate(a) => println!("{}", locate_file(&a.job()?)?),
        Command::Synth(a) => println!("{}", synth(&a.job()?)?),
        Command::Score(a) => {
            let what = if a.valid_only { "valid" } else { "all" };
            let job = ScoreJob {
                locations: a.locations,
                time_unit: a.time_unit,
                truth: a.truth,
                truth_time_unit: a.truth_time_unit,
                valid_only: a.valid_only,
                json: a.json,
            };
            println!("{}", score_file(&job)?.summary(what));
        }
        Command::Track(a) => println!("{}", track_file(&a.job()?)?),
    }
    Ok(())
}
