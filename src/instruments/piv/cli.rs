//! `spoutlab piv ...` commands: parsing (flags -> jobs) and dispatch. The
//! timed variants (`analyze --repeat`, `synth --bench`) and the sweep run
//! in `crate::bench::piv` and `crate::sweep::piv`, dispatched by
//! `crate::cli`.

use super::analyse::{analyse_files, FilesJob};
use super::interp::Interp;
use super::phantom::{print_summary, run_phantom, Motion};
use super::settings::Settings;
use super::synth::{write_pair, Field, SynthBench, SynthParams};
use crate::error::InputError;
use anyhow::Result;
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum Command {
    /// Cross-correlation PIV on a pair of 8/16-bit grey TIFF/PNG frames.
    /// Writes VECTORS.csv: x_px,y_px,dx_px,dy_px,valid (pixel-centre
    /// origin, x right, y down; valid 0 = replaced after the median test or
    /// an empty window); `--out VECTORS.h5` writes the HDF5 vector stack.
    Analyze {
        /// First exposure (8/16-bit grey TIFF or PNG).
        frame_a: PathBuf,
        /// Second exposure, same size.
        frame_b: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Final interrogation window, px.
        #[arg(long, default_value_t = 32)]
        window: usize,
        /// Window overlap fraction.
        #[arg(long, default_value_t = 0.5, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        overlap: f64,
        /// Passes: the first at 2 x window (see --first-window), the rest at window.
        #[arg(long, default_value_t = 3)]
        passes: usize,
        /// First-pass window, px (default 2 x window).
        #[arg(long)]
        first_window: Option<usize>,
        /// Image interpolation for window deformation: quintic, cubic or linear.
        #[arg(long, default_value = "quintic")]
        interp: Interp,
        /// Intermediate passes (all but the last): deformation with cubic,
        /// quintic or linear interpolation, or `offset` (integer window
        /// offset, no deformation). The last pass uses --interp.
        #[arg(long, default_value = "cubic")]
        interp_intermediate: String,
        /// Integer window offset only (no image deformation).
        #[arg(long)]
        no_deform: bool,
        /// FFT correlation in every deformed / offset pass (default: they
        /// use the direct correlation around the predictor, FFT as
        /// fallback; the refinement of the binned first pass is direct
        /// either way).
        #[arg(long)]
        fft_only: bool,
        /// First pass on frames binned N x N (window and step / N), then
        /// refined at full resolution around the binned peak (see
        /// --no-first-refine); 1 = the first pass's FFT at full resolution.
        #[arg(long, default_value_t = 2)]
        first_bin: usize,
        /// With --first-bin > 1: keep the binned estimate as the first pass
        /// (no full-resolution refinement; faster, ~0.001 px more error at
        /// integer shifts).
        #[arg(long)]
        no_first_refine: bool,
        /// Overlap-corrected three-point Gaussian fit (each correlation
        /// value divided by the overlap fraction of its lag; the plain fit
        /// is biased ~8% toward zero at 32 px).
        #[arg(long)]
        unbias: bool,
        /// With the refined binned first pass: bin-locate every Nth window
        /// in x and y (1 = every window).
        #[arg(long, default_value_t = 2)]
        first_locate_stride: usize,
        /// Deformed passes: climb over the 3 x 3 lag neighbourhood (default:
        /// the four edge neighbours).
        #[arg(long)]
        direct_3x3: bool,
        /// Normalised median test threshold (Westerweel & Scarano 2005).
        #[arg(long, default_value_t = 2.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        median_threshold: f64,
        /// Flag windows whose grey-level standard deviation in either frame
        /// is below this (grey levels: ~5 x the camera noise; 0 = off):
        /// particle-free windows (signal.rs).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        min_std: f64,
        /// Ground truth (.npy, float (H, W, 2), px at pixel centres): print bias and RMS.
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Border excluded from scoring, px (default: the final window).
        #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        border: Option<f64>,
        /// Time the analysis: 1 warm-up and this many timed runs.
        #[arg(long, default_value_t = 0)]
        repeat: usize,
        /// Worker threads (default all cores); the vectors do not depend on it.
        #[arg(long, value_parser = crate::runtime::limits::threads)]
        threads: Option<usize>,
        /// Append a JSON line with timings (and scores) to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Magnification of the frames, px/m: with --dt-s, also write the
        /// vectors in m/s (`STEM_m_s.csv`), in OpenPIV's text layout
        /// (`STEM.openpiv.txt`) and a JSON sidecar (`STEM.json`) beside --out.
        #[arg(long, requires = "dt_s", allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        px_per_m: Option<f64>,
        /// Time between frame A and frame B, s (with --px-per-m).
        #[arg(long, requires = "px_per_m", allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        dt_s: Option<f64>,
        /// Position of the image's lower-left corner, m, as X,Z (with --px-per-m).
        #[arg(long, requires = "px_per_m", value_delimiter = ',', value_name = "X,Z", allow_negative_numbers = true)]
        origin_m: Option<Vec<f64>>,
    },
    /// Generate synthetic tracer-image pairs with exact truth: PREFIX_a.tif,
    /// PREFIX_b.tif (16-bit), PREFIX_truth.npy (float64 (H, W, 2), px at
    /// pixel centres) and PREFIX_meta.json.
    Synth {
        #[arg(long, default_value = "runs/piv_synth")]
        out_dir: PathBuf,
        #[arg(long, default_value = "pair")]
        prefix: String,
        #[arg(long, default_value_t = 1280)]
        width: usize,
        #[arg(long, default_value_t = 608)]
        height: usize,
        /// Particles per pixel.
        #[arg(long, default_value_t = 0.02, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        ppp: f64,
        /// Particle image e^-2 diameter, px.
        #[arg(long, default_value_t = 3.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        diameter: f64,
        /// uniform | lamb | shear
        #[arg(long, default_value = "uniform")]
        field: String,
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = crate::runtime::limits::finite)]
        dx: f64,
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = crate::runtime::limits::finite)]
        dy: f64,
        /// Lamb-Oseen core radius, px.
        #[arg(long, default_value_t = 120.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        rc: f64,
        /// Lamb-Oseen peak tangential displacement, px.
        #[arg(long, default_value_t = 6.0, allow_hyphen_values = true, value_parser = crate::runtime::limits::finite)]
        vmax: f64,
        /// Shear amplitude, px.
        #[arg(long, default_value_t = 4.0, allow_hyphen_values = true, value_parser = crate::runtime::limits::finite)]
        amp: f64,
        /// Shear wavelength, px.
        #[arg(long, default_value_t = 256.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        wavelength: f64,
        /// Bit depth of the data (8, 12 or 16); written as 16-bit TIFF (or PNG with --format png).
        #[arg(long, default_value_t = 16)]
        bits: u32,
        /// Peak intensity, fraction of full scale.
        #[arg(long, default_value_t = 0.7, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        imax: f64,
        /// Read-noise std, fraction of full scale.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        noise: f64,
        /// Background, fraction of full scale.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        background: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// tif or png
        #[arg(long, default_value = "tif")]
        format: String,
        /// Throughput benchmark: generate this many pairs in memory (seeds
        /// seed, seed+1, ...), in parallel, print pairs/s; writes nothing.
        #[arg(long)]
        bench: Option<usize>,
        /// With --bench: also write each pair as 16-bit TIFFs into this
        /// directory (e.g. a tmpfs) and report that rate too.
        #[arg(long)]
        bench_write: Option<PathBuf>,
    },
    /// Known-motion phantom of a real bed: frame A = the snapshot of a
    /// finished run's truth.h5 nearest --time, frame B = the same beads
    /// moved by --motion (shift, rotate, jet, ballistic); both go through
    /// the case's [instruments.piv] emulator. Writes OUT/piv (frames,
    /// ia_truth.csv, phantom_truth.csv with the exact truth), OUT/plots,
    /// OUT/report.json.
    Phantom {
        /// The case whose [instruments.piv] table (camera, window, ...) is used.
        #[arg(long)]
        case: PathBuf,
        /// truth.h5 of a finished run of that case.
        #[arg(long)]
        truth: PathBuf,
        /// Snapshot time, s (the nearest stored snapshot is used).
        #[arg(long, default_value_t = 0.3, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        time: f64,
        /// shift | rotate | jet | ballistic.
        #[arg(long, default_value = "shift")]
        motion: String,
        /// shift: horizontal displacement, px per pair (image x, right).
        #[arg(long, default_value_t = 2.3, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        dx: f64,
        /// shift: vertical displacement, px per pair (image y, down).
        #[arg(long, default_value_t = -1.6, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        dy: f64,
        /// rotate: angle per pair, degrees, about (cx, cy).
        #[arg(long, default_value_t = 0.5, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        angle_deg: f64,
        /// rotate: centre x, px (default: the image centre).
        #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        cx: Option<f64>,
        /// rotate: centre y, px (default: the image centre).
        #[arg(long, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        cy: Option<f64>,
        /// jet: peak upward displacement, px per pair.
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        amp: f64,
        /// jet: centre column of the jet, px.
        #[arg(long, default_value_t = 262.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        xc: f64,
        /// jet: e-fold half-width, px.
        #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = crate::runtime::limits::finite)]
        width: f64,
        /// Case overrides, as for `spoutlab run` (e.g. 'instruments.piv.window=64').
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output folder (piv/, plots/, report.json).
        #[arg(long)]
        out: PathBuf,
    },
    /// Error-versus-run-time sweep over final window and passes on synthetic pairs.
    Sweep {
        /// Output folder (piv_sweep.csv, piv_sweep.png).
        #[arg(long, default_value = "runs/piv_sweep")]
        out: PathBuf,
        /// Fewer cases (smoke test).
        #[arg(long)]
        quick: bool,
    },
}

/// A `piv synth` that writes one pair.
pub struct SynthJob {
    pub params: SynthParams,
    pub out_dir: PathBuf,
    pub prefix: String,
    /// File extension of the frames: tif or png.
    pub ext: &'static str,
}

/// A `piv phantom` run.
pub struct PhantomJob {
    pub case: PathBuf,
    pub truth: PathBuf,
    pub time: f64,
    pub motion: Motion,
    pub set: Vec<String>,
    pub out: PathBuf,
}

/// The commands this module runs ([`run`]).
pub enum Local {
    Analyse(FilesJob),
    Synth(SynthJob),
    Phantom(PhantomJob),
}

/// What a parsed `piv` command does.
pub enum Action {
    Here(Local),
    /// `piv analyze --repeat N` (`crate::bench::piv`).
    TimedAnalyse(FilesJob),
    /// `piv synth --bench N` (`crate::bench::piv`).
    SynthBench(SynthBench),
    /// `piv sweep` (`crate::sweep::piv`).
    Sweep {
        out: PathBuf,
        quick: bool,
    },
}

impl Command {
    /// Check the flags and turn them into a job.
    pub fn into_action(self) -> Result<Action, InputError> {
        Ok(match self {
            Command::Analyze {
                frame_a,
                frame_b,
                out,
                window,
                overlap,
                passes,
                first_window,
                interp,
                interp_intermediate,
                no_deform,
                fft_only,
                first_bin,
                no_first_refine,
                unbias,
                first_locate_stride,
                direct_3x3,
                median_threshold,
                min_std,
                truth,
                border,
                repeat,
                threads,
                json,
                px_per_m,
                dt_s,
                origin_m,
            } => {
                check_analyse_flags(median_threshold, min_std, border)?;
                let exchange = exchange_scale(px_per_m, dt_s, origin_m)?;
                let offset = interp_intermediate == "offset";
                let intermediate = if offset {
                    Interp::Cubic
                } else {
                    interp_intermediate.parse().map_err(|e: super::interp::UnknownInterp| InputError::arg("--interp-intermediate", e.to_string()))?
                };
                let settings = Settings {
                    window,
                    overlap,
                    passes,
                    first_window,
                    deform: !no_deform,
                    interp,
                    interp_intermediate: Some(intermediate),
                    offset_intermediate: offset,
                    direct: !fft_only,
                    first_bin,
                    first_refine: !no_first_refine,
                    unbias,
                    first_locate_stride,
                    direct_plus: !direct_3x3,
                    median_threshold,
                    min_window_std: min_std,
                    ..Settings::default()
                };
                let job = FilesJob { frame_a, frame_b, out, settings, interp_intermediate, truth, border, threads, json, repeat, exchange };
                if repeat > 0 {
                    Action::TimedAnalyse(job)
                } else {
                    Action::Here(Local::Analyse(job))
                }
            }
            Command::Synth {
                out_dir,
                prefix,
                width,
                height,
                ppp,
                diameter,
                field,
                dx,
                dy,
                rc,
                vmax,
                amp,
                wavelength,
                bits,
                imax,
                noise,
                background,
                seed,
                format,
                bench,
                bench_write,
            } => {
                let field = match field.as_str() {
                    "uniform" => Field::Uniform { dx, dy },
                    "lamb" => Field::Lamb { rc, vmax, dx, dy },
                    "shear" => Field::Shear { amp, wavelength, dx, dy },
                    o => return Err(InputError::arg("--field", format!("unknown field `{o}`, expected uniform, lamb or shear"))),
                };
                let ext = match format.as_str() {
                    "tif" | "tiff" => "tif",
                    "png" => "png",
                    o => return Err(InputError::arg("--format", format!("`{o}`: expected tif or png"))),
                };
                let params = SynthParams { width, height, ppp, diameter, field, bits, imax, noise, background, sheet: true, seed };
                params.check()?;
                check_synth_resources(width, height, bench, bench_write.is_some())?;
                match bench {
                    Some(n) => Action::SynthBench(SynthBench { params, pairs: n.max(1), write_dir: bench_write, prefix }),
                    None => Action::Here(Local::Synth(SynthJob { params, out_dir, prefix, ext })),
                }
            }
            Command::Phantom { case, truth, time, motion, dx, dy, angle_deg, cx, cy, amp, xc, width, set, out } => {
                at_least("--time", time, 0.0)?;
                above("--width", width, 0.0)?;
                let motion = match motion.as_str() {
                    "shift" => Motion::Shift { dx, dy },
                    // default centre: the centre of a 608 x 1280 px frame
                    "rotate" => Motion::Rotate { angle_deg, cx: cx.unwrap_or(303.5), cy: cy.unwrap_or(639.5) },
                    "jet" => Motion::Jet { amp, xc, width },
                    "ballistic" => Motion::Ballistic,
                    o => return Err(InputError::arg("--motion", format!("`{o}`: expected shift, rotate, jet or ballistic"))),
                };
                Action::Here(Local::Phantom(PhantomJob { case, truth, time, motion, set, out }))
            }
            Command::Sweep { out, quick } => Action::Sweep { out, quick },
        })
    }
}

/// `v > lo`, else an error naming `flag`.
fn above(flag: &str, v: f64, lo: f64) -> Result<(), InputError> {
    if v > lo {
        Ok(())
    } else {
        Err(InputError::arg(flag, format!("must be > {lo}, got {v}")))
    }
}

/// `v >= lo`, else an error naming `flag`.
fn at_least(flag: &str, v: f64, lo: f64) -> Result<(), InputError> {
    if v >= lo {
        Ok(())
    } else {
        Err(InputError::arg(flag, format!("must be >= {lo}, got {v}")))
    }
}

/// The analysis flags a range would silently spoil: a median threshold at
/// or below zero replaces every vector, a negative standard deviation or
/// border means nothing.
fn check_analyse_flags(median_threshold: f64, min_std: f64, border: Option<f64>) -> Result<(), InputError> {
    above("--median-threshold", median_threshold, 0.0)?;
    at_least("--min-std", min_std, 0.0)?;
    if let Some(b) = border {
        at_least("--border", b, 0.0)?;
    }
    Ok(())
}

/// Bytes per pixel of one synthetic pair in memory: two f32 frames, the
/// f64 (dx, dy) truth, two 16-bit encoded frames and scratch.
const BYTES_PER_SYNTH_PIXEL: f64 = 48.0;

/// Memory of the frames (one pair per worker thread with `--bench`) and
/// the number of files `--bench-write` would write.
fn check_synth_resources(width: usize, height: usize, bench: Option<usize>, writes: bool) -> Result<(), InputError> {
    use crate::runtime::limits::{check_file_count, check_memory};
    let workers = if bench.is_some() { rayon::current_num_threads() as f64 + 1.0 } else { 1.0 };
    let bytes = width as f64 * height as f64 * BYTES_PER_SYNTH_PIXEL * workers;
    check_memory(crate::error::COMMAND_LINE, "--width/--height", &format!("{workers} pair(s) of {width} x {height} px"), bytes)?;
    if let (Some(n), true) = (bench, writes) {
        check_file_count(crate::error::COMMAND_LINE, "--bench", 2.0 * n as f64)?;
    }
    Ok(())
}

/// Run a command of this module.
pub fn run(cmd: Local) -> Result<()> {
    match cmd {
        Local::Analyse(job) => analyse_files(&job),
        Local::Synth(j) => write_pair(&j.params, &j.out_dir, &j.prefix, j.ext),
        Local::Phantom(p) => {
            let rep = run_phantom(&p.case, &p.set, &p.truth, p.time, p.motion, &p.out)?;
            print_summary(&rep, &p.out);
            Ok(())
        }
    }
}

/// The physical scale of `piv analyze`'s exchange files: both of
/// --px-per-m and --dt-s positive (the image height is taken from the
/// frames when they are read).
fn exchange_scale(px_per_m: Option<f64>, dt_s: Option<f64>, origin_m: Option<Vec<f64>>) -> Result<Option<super::exchange::PhysicalScale>, InputError> {
    let (Some(m), Some(dt)) = (px_per_m, dt_s) else { return Ok(None) };
    if m <= 0.0 {
        return Err(InputError::arg("--px-per-m", format!("must be > 0, got {m}")));
    }
    if dt <= 0.0 {
        return Err(InputError::arg("--dt-s", format!("must be > 0, got {dt}")));
    }
    let o = origin_m.unwrap_or_else(|| vec![0.0, 0.0]);
    if o.len() != 2 || o.iter().any(|v| !v.is_finite()) {
        return Err(InputError::arg("--origin-m", "must be two finite numbers X,Z"));
    }
    Ok(Some(super::exchange::PhysicalScale { px_per_m: m, frame_interval_s: dt, fov_origin_m: [o[0], o[1]], height_px: 0 }))
}
