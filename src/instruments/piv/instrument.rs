//! The PIV/DIA camera as an instrument of a run (docs/piv.md): records
//! particle snapshots in frame pairs dt = 1 / frame rate apart, then
//! renders and exposes the frames (`emulate`), analyses them (PIV
//! [3.1], DIA [3.2]-[3.5], flux [3.6]) exactly as real frames would be
//! (`analyse`, `dia`), and scores them against the truth per
//! interrogation area (`truth`, `score`): the "visible" displacement
//! (pixel-weighted over the visible beads), the "bulk" displacement (all
//! beads of the IA's column) and the true depth-averaged eps_3D.
//!
//! Writes, under the instrument's folder: frames/ (16-bit TIFF), vectors/
//! (one table per pair in px, with `exchange`'s m/s, OpenPIV and JSON
//! companions), ia_truth.csv, flux.csv; plots under the run's plots folder.

use super::analyse::{analyse, VectorField};
use super::camera::CameraDef;
use super::emulate::{calibration_frames, pair_seeds, record_pair, Bead, Optics, RenderMode, Snapshot};
use super::image::{write_u16, Img};
use super::interp::Interp;
use super::outside::{OutsideSamples, PivPair};
use super::plots::{emulator_plots, RunFigures};
use super::score::{DiaConversion, DiaMetrics, FluxMetrics, PairMetrics, PivMetrics, RunSamples, VectorMetrics, WallBiasMetrics, WetDiaMetrics};
use super::settings::Settings;
use super::truth::{covered_bed, ia_mean, ia_truth, Frame, IaTruth};
use crate::config::case::Domain;
use crate::config::Case;
use crate::error::InputError;
use crate::instruments::dia::analyse::{bed_mass_error, eps3d, fit_ab, flux, normalised, search_b};
use crate::instruments::dia::calibration::Calibration;
use crate::instruments::plugin::{Analyses, AnalysisMetrics};
use crate::instruments::{Instrument, Observer, SampleContext};
use crate::io::lookup;
use crate::io::table::fmt::{Fixed, Sci};
use crate::io::table::TableWriter;
use crate::report::Metrics;
use crate::runtime::clock::Stopwatch;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod checkpoint;

/// The case's `[instruments.piv]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PivTable {
    /// Camera definition: a name under instruments/ (e.g. "camera_608x1280")
    /// or a path to a TOML file (relative to the case file).
    pub camera: String,
    /// Simulated time of the first frame A, s.
    #[serde(default)]
    pub start_s: f64,
    /// Number of frame pairs.
    #[serde(default = "d_pairs")]
    pub pairs: usize,
    /// Time between the starts of consecutive pairs, s.
    #[serde(default = "d_every")]
    pub pair_every_s: f64,
    /// Final interrogation window, px.
    #[serde(default = "d_window")]
    pub window: usize,
    /// Window overlap fraction.
    #[serde(default = "d_overlap")]
    pub overlap: f64,
    #[serde(default = "d_passes")]
    pub passes: usize,
    /// "occlusion" (nearest bead wins) or "max" (brightest wins).
    #[serde(default = "d_mode")]
    pub mode: String,
    /// Positions averaged over the exposure (1 = no motion blur).
    #[serde(default = "d_blur")]
    pub blur_samples: usize,
    /// Normalised median test threshold (Westerweel & Scarano 2005).
    #[serde(default = "d_median")]
    pub median_threshold: f64,
    /// Low-signal window test (`signal.rs`): windows whose grey-level std
    /// in either frame is below this many grey levels are flagged; default
    /// 5 x the camera's noise std at the background level
    /// (`CameraDef::background_noise_dn`); 0 = off.
    #[serde(default)]
    pub min_window_std: Option<f64>,
    /// DIA calibration file (A, B); without it A, B are fitted on this run.
    #[serde(default)]
    pub dia_calibration: Option<String>,
    /// Write the frames as 16-bit TIFF (12-bit data).
    #[serde(default = "d_true")]
    pub write_frames: bool,
    /// Wet beads look darker (docs/piv.md, "Wet beads"): a bead of moisture
    /// content X_w (kg/kg) has exp(-wet_darkening X_w) of a dry bead's
    /// brightness. 0 (default): the camera ignores moisture.
    #[serde(default)]
    pub wet_darkening: f64,
}
fn d_pairs() -> usize {
    4
}
fn d_every() -> f64 {
    0.05
}
fn d_window() -> usize {
    32
}
fn d_overlap() -> f64 {
    0.5
}
fn d_passes() -> usize {
    3
}
fn d_median() -> f64 {
    2.0
}
fn d_mode() -> String {
    "occlusion".into()
}
fn d_blur() -> usize {
    1
}
fn d_true() -> bool {
    true
}

/// The instrument of a run.
pub struct PivEmulator {
    cfg: PivTable,
    cam: CameraDef,
    optics: Optics,
    /// Bead density, kg/m^3 (the DIA bed mass).
    rho_p: f64,
    seed: u64,
    cal: Option<Calibration>,
    next_a: f64,
    pending: Option<Snapshot>,
    pairs: Vec<(Snapshot, Snapshot)>,
}

/// Build the instrument from a case's `[instruments.piv]` table.
pub fn from_case(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<Box<dyn Instrument>, InputError> {
    Ok(Box::new(build(path, case, table, field)?))
}

/// The instrument of a case's `[instruments.piv]` table (also used by the
/// phantom command, which feeds it frame pairs directly).
pub(super) fn build(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<PivEmulator, InputError> {
    let cfg: PivTable = crate::instruments::parse_table(path, table, field)?;
    let cam_field = format!("{field}.camera");
    let cam_path = lookup::require(&cfg.camera, Some(path), path, &cam_field, "camera")?;
    let cam = CameraDef::load(&cam_path).map_err(|e| InputError::new(path, &cam_field, e.to_string()))?;
    let depth_m = match &case.domain {
        Domain::Box { size_m, .. } => size_m[1],
        _ => return Err(InputError::new(path, "domain", "the PIV camera needs a pseudo-2D box (depth along y)")),
    };
    let mode = match cfg.mode.as_str() {
        "occlusion" => RenderMode::Occlusion,
        "max" => RenderMode::Max,
        o => return Err(InputError::new(path, format!("{field}.mode"), format!("`{o}`: expected occlusion or max"))),
    };
    if cfg.pairs == 0 || cfg.pairs > 1000 {
        return Err(InputError::new(path, format!("{field}.pairs"), "must be 1..1000"));
    }
    if !(cfg.start_s >= 0.0 && cfg.pair_every_s > 2.0 * cam.dt()) {
        return Err(InputError::new(path, format!("{field}.pair_every_s"), format!("must exceed two frame separations ({} s)", 2.0 * cam.dt())));
    }
    if cfg.blur_samples == 0 || cfg.blur_samples > 64 {
        return Err(InputError::new(path, format!("{field}.blur_samples"), "must be 1..64"));
    }
    if cfg.median_threshold.is_nan() || cfg.median_threshold <= 0.0 {
        return Err(InputError::new(path, format!("{field}.median_threshold"), "must be > 0"));
    }
    if !(cfg.wet_darkening.is_finite() && cfg.wet_darkening >= 0.0) {
        return Err(InputError::new(path, format!("{field}.wet_darkening"), "must be >= 0 (per unit X_w)"));
    }
    if cfg.min_window_std.is_some_and(|m| m.is_nan() || m < 0.0) {
        return Err(InputError::new(path, format!("{field}.min_window_std"), "must be >= 0 (grey levels)"));
    }
    let set = Settings { window: cfg.window, overlap: cfg.overlap, passes: cfg.passes, ..Settings::default() };
    set.check(cam.width_px, cam.height_px).map_err(|e| InputError::new(path, format!("{field}.window"), e.to_string()))?;
    let cal = match &cfg.dia_calibration {
        Some(c) => {
            // a path as given, else beside the case file
            let p = if lookup::is_path(c) { lookup::find(c, Some(path)).unwrap_or_else(|| PathBuf::from(c)) } else { PathBuf::from(c) };
            Some(Calibration::load(&p).map_err(|e| InputError::new(path, format!("{field}.dia_calibration"), e.to_string()))?)
        }
        None => None,
    };
    let rho_p = case.species.first().map(|s| s.density_kg_m3).unwrap_or(2500.0);
    let optics = Optics { depth_m, mode, blur_samples: cfg.blur_samples };
    Ok(PivEmulator { next_a: cfg.start_s, cfg, cam, optics, rho_p, seed: case.seed, cal, pending: None, pairs: Vec::new() })
}

/// A bead of a phantom frame: position (m), radius (m), mass (kg), id.
pub(super) struct PhantomBead {
    pub pos: [f64; 3],
    pub r: f64,
    pub mass: f64,
    pub id: u32,
}

impl PivEmulator {
    pub(super) fn camera(&self) -> &CameraDef {
        &self.cam
    }

    pub(super) fn optics(&self) -> Optics {
        self.optics
    }

    /// The analysis settings of the case.
    pub(super) fn settings(&self) -> Settings {
        Settings {
            window: self.cfg.window,
            overlap: self.cfg.overlap,
            passes: self.cfg.passes,
            interp: Interp::Quintic,
            median_threshold: self.cfg.median_threshold,
            min_window_std: self.cfg.min_window_std.unwrap_or(5.0 * self.cam.background_noise_dn()),
            ..Settings::default()
        }
    }

    /// Add a frame pair given directly (phantoms), frames at t_a and t_b.
    pub(super) fn push_pair(&mut self, t_a: f64, a: &[PhantomBead], t_b: f64, b: &[PhantomBead]) {
        let snap = |t: f64, v: &[PhantomBead]| Snapshot {
            t,
            beads: v
                .iter()
                .enumerate()
                .map(|(k, p)| Bead { x: p.pos[0], y: p.pos[1], z: p.pos[2], r: p.r, vel: [0.0; 3], index: k as u32, shade: 1.0 })
                .collect(),
            ids: v.iter().map(|p| p.id).collect(),
            mass: v.iter().map(|p| p.mass).collect(),
            x_w: Vec::new(),
        };
        self.pairs.push((snap(t_a, a), snap(t_b, b)));
    }

    /// Analyse and score the recorded pairs; write the folder `dir` and the plots.
    pub(super) fn finish_pairs(&mut self, dir: &Path, plots: &Path, analyses: &mut Analyses) -> Result<(PivMetrics, AnalysisMetrics)> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let n = self.pairs.len();
        if n == 0 {
            eprintln!("warning: piv: no frame pair was recorded (start_s {} beyond the run's end?)", self.cfg.start_s);
            return Ok((PivMetrics { pairs: 0, scores: None }, AnalysisMetrics::new()));
        }
        let (flat, dark) = calibration_frames(&self.cam, 16, self.seed ^ 0xF1A7);
        if self.cfg.write_frames {
            write_u16(&dir.join("frames").join("flat.tif"), &flat)?;
            write_u16(&dir.join("frames").join("dark.tif"), &dark)?;
        }
        let pairs = std::mem::take(&mut self.pairs);
        let mut res = Vec::with_capacity(n);
        let mut outside = OutsideSamples::new(analyses);
        for (k, (a, b)) in pairs.iter().enumerate() {
            res.push(self.process_pair(k, (a, b), (&flat, &dark), dir, (analyses, &mut outside))?);
        }
        let mut samples = RunSamples::default();
        for r in &res {
            samples.add_pair(&r.vf, &r.truth, r.analysis_s);
        }
        let dt = res.iter().map(|r| r.dt).sum::<f64>() / res.len() as f64;
        let m = self.cam.magnification_px_per_m;
        let dia = self.dia(&res);
        let (flux_meas, flux_true) = self.flux(&res, &dia.conversion);
        write_ia_truth(&dir.join("ia_truth.csv"), &pairs, &res, &dia.conversion)?;
        write_flux(&dir.join("flux.csv"), &res[0].vf, &flux_meas, &flux_true)?;
        let times: Vec<f64> = pairs.iter().map(|(a, _)| a.t).collect();
        super::vectors::write_stack_h5(&dir.join("vectors.h5"), &res.iter().map(|r| &r.vf).collect::<Vec<_>>(), Some(&times))?;
        if res.iter().all(|r| !r.x_w_visible.is_empty()) {
            write_ia_moisture(&dir.join("ia_moisture.csv"), &pairs, &res, &dia.conversion)?;
        }
        let c = &dia.conversion;
        let mass_error = |b: f64| bed_mass_error(&dia.eps2d, c.a, b, self.rho_p, dia.v_cov, dia.m_real);
        emulator_plots(
            plots,
            &RunFigures {
                vf: &res[0].vf,
                vis: &res[0].truth.vis,
                cam: &self.cam,
                eps2d: &dia.eps2d,
                eps3d_true: &dia.eps3d_true,
                a: c.a,
                b: c.b,
                b_adjusted: c.b_adjusted,
                mass_error: &mass_error,
                b_lo: dia.b_lo,
                flux_meas: &flux_meas,
                flux_true: &flux_true,
                locking: &samples.locking,
            },
        )?;
        let outside = outside.metrics(dt, m);
        let piv = PivMetrics {
            pairs: n,
            scores: Some(PairMetrics {
                vectors: VectorMetrics::new(&samples, dt, m),
                wall: WallBiasMetrics::new(&samples, dt, m),
                dia: dia.metrics,
                flux: FluxMetrics::new(&flux_meas, &flux_true),
                wet: WetDiaMetrics::of(&res.iter().map(|r| r.x_w_visible.as_slice()).collect::<Vec<_>>(), &dia.eps2d, &dia.eps3d_true, c.a, c.b),
            }),
        };
        Ok((piv, outside))
    }

    /// Record, analyse and compare one pair (also by the outside analyses);
    /// writes its frames and vectors.
    fn process_pair(
        &self,
        k: usize,
        (a, b): (&Snapshot, &Snapshot),
        (flat, dark): (&Img, &Img),
        dir: &Path,
        (analyses, outside): (&mut Analyses, &mut OutsideSamples),
    ) -> Result<PairResult> {
        let cam = &self.cam;
        let fp = record_pair(cam, self.optics, a, b, pair_seeds(self.seed, k));
        if self.cfg.write_frames {
            write_u16(&dir.join("frames").join(format!("pair_{k:03}_a.tif")), &fp.a)?;
            write_u16(&dir.join("frames").join(format!("pair_{k:03}_b.tif")), &fp.b)?;
        }
        let sw = Stopwatch::start();
        let vf = analyse(&fp.a, &fp.b, &self.settings()).map_err(|e| anyhow::anyhow!("PIV analysis of pair {k}: {e}"))?;
        let analysis_s = sw.elapsed().wall_s;
        vf.write_csv(&dir.join("vectors").join(format!("pair_{k:03}.csv")))?;
        let scale = super::exchange::PhysicalScale::of_camera(cam, b.t - a.t);
        super::exchange::write_pair(&dir.join("vectors"), &format!("pair_{k:03}"), super::exchange::PixelVectors::of(&vf), &scale, Some(a.t))?;
        let g = &vf.grid;
        let (frame_a, frame_b) =
            (Frame { beads: &a.beads, ids: &a.ids, rendered: &fp.rendered_a }, Frame { beads: &b.beads, ids: &b.ids, rendered: &fp.rendered_b });
        let truth = ia_truth(cam, g, &frame_a, &frame_b, self.optics.depth_m);
        let raw = PivPair { index: k, a: &fp.a, b: &fp.b, dt_s: b.t - a.t, px_per_m: cam.magnification_px_per_m };
        outside.add_pair(analyses, &raw, dir, |grid| ia_truth(cam, grid, &frame_a, &frame_b, self.optics.depth_m))?;
        // DIA's eps_2D per IA: normalised frames [3.2], IA means of A and B
        let (na, nb) = (normalised(&fp.a.data, &flat.data, &dark.data), normalised(&fp.b.data, &flat.data, &dark.data));
        let eps2d = (0..g.len())
            .map(|q| {
                let (x0, y0) = g.origin(q);
                0.5 * (ia_mean(&na, cam.width_px, x0, y0, g.win) + ia_mean(&nb, cam.width_px, x0, y0, g.win))
            })
            .collect();
        let (m_real, v_cov) = covered_bed(cam, g, &a.beads, &a.mass, self.optics.depth_m);
        let x_w_visible = if a.x_w.is_empty() { Vec::new() } else { visible_moisture(&fp.rendered_a.visible, &a.x_w, cam.width_px, g) };
        Ok(PairResult { vf, truth, eps2d, dt: b.t - a.t, m_real, v_cov, analysis_s, x_w_visible })
    }

    /// The DIA conversion of the run: A, B from the calibration file or
    /// fitted on the run, B adjusted to the bed mass, and its metrics.
    fn dia(&self, res: &[PairResult]) -> DiaRun {
        let eps2d: Vec<f64> = res.iter().flat_map(|r| r.eps2d.iter().copied()).collect();
        let eps3d_true: Vec<f64> = res.iter().flat_map(|r| r.truth.eps_true.iter().copied()).collect();
        let (a, b, self_calibrated) = match &self.cal {
            Some(c) => (c.a, c.b, false),
            None => match fit_ab(&eps2d, &eps3d_true) {
                Ok((a, b, _)) => (a, b, true),
                Err(e) => {
                    eprintln!("warning: piv: DIA fit impossible on this run ({e}); using A = 1, B = 1");
                    (1.0, 1.0, true)
                }
            },
        };
        let m_real = res.iter().map(|r| r.m_real).sum::<f64>() / res.len() as f64;
        let v_cov = res[0].v_cov;
        let rho = self.rho_p;
        let e_cal = bed_mass_error(&eps2d, a, b, rho, v_cov, m_real);
        let emax = eps2d.iter().cloned().fold(0.0, f64::max);
        let b_lo = (emax * 1.0001).max(1e-6);
        let b_adjusted = search_b(&eps2d, a, rho, v_cov, m_real, b_lo, 20.0 * b.max(1.0));
        let e_adj = bed_mass_error(&eps2d, a, b_adjusted, rho, v_cov, m_real);
        let conversion = DiaConversion { a, b, self_calibrated, b_adjusted };
        let metrics = DiaMetrics::new(&conversion, &eps2d, &eps3d_true, m_real, e_cal, e_adj);
        DiaRun { conversion, metrics, eps2d, eps3d_true, m_real, v_cov, b_lo }
    }

    /// Time-averaged vertical solids flux [3.6] per IA, m/s: PIV + DIA
    /// (eps_3D with the adjusted B) and the truth (bulk velocity, true eps_3D).
    fn flux(&self, res: &[PairResult], c: &DiaConversion) -> (Vec<f64>, Vec<f64>) {
        let m = self.cam.magnification_px_per_m;
        let vz_meas: Vec<Vec<f64>> = res.iter().map(|r| r.vf.v.iter().map(|v| -v / (m * r.dt)).collect()).collect();
        let eps_meas: Vec<Vec<f64>> = res.iter().map(|r| r.eps2d.iter().map(|x| eps3d(*x, c.a, c.b_adjusted)).collect()).collect();
        let vz_true: Vec<Vec<f64>> =
            res.iter().map(|r| r.truth.bulk.iter().map(|b| if b[1].is_finite() { -b[1] / (m * r.dt) } else { 0.0 }).collect()).collect();
        let eps_true: Vec<Vec<f64>> = res.iter().map(|r| r.truth.eps_true.clone()).collect();
        (flux(&vz_meas, &eps_meas), flux(&vz_true, &eps_true))
    }
}

/// Per-IA truth and measurement of one pair.
struct PairResult {
    vf: VectorField,
    truth: IaTruth,
    /// DIA eps_2D per IA.
    eps2d: Vec<f64>,
    /// Frame separation, s.
    dt: f64,
    /// Bed mass (kg) and volume (m^3) the IAs cover.
    m_real: f64,
    v_cov: f64,
    /// Analysis wall time, s.
    analysis_s: f64,
    /// Wet beads: mean X_w (kg/kg) of the visible beads per IA (pixel
    /// weighted, NaN where none is visible); empty when dry.
    x_w_visible: Vec<f64>,
}

/// Mean moisture content of the beads visible in each IA of grid `g`,
/// weighted by their visible pixels (NaN in an IA without a visible bead).
fn visible_moisture(visible: &[u32], x_w: &[f64], width: usize, g: &super::grid::Grid) -> Vec<f64> {
    (0..g.len())
        .map(|q| {
            let (x0, y0) = g.origin(q);
            let (mut s, mut n) = (0.0, 0usize);
            for r in y0..y0 + g.win {
                for &v in &visible[r * width + x0..r * width + x0 + g.win] {
                    if v != u32::MAX {
                        s += x_w[v as usize];
                        n += 1;
                    }
                }
            }
            if n > 0 {
                s / n as f64
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// The DIA results of a run.
struct DiaRun {
    conversion: DiaConversion,
    metrics: DiaMetrics,
    eps2d: Vec<f64>,
    eps3d_true: Vec<f64>,
    m_real: f64,
    v_cov: f64,
    /// Lower end of the B search (just above the largest eps_2D).
    b_lo: f64,
}

impl Observer for PivEmulator {
    fn name(&self) -> &str {
        "piv"
    }
    fn sample_interval_s(&self) -> f64 {
        self.cam.dt()
    }
    fn sample(&mut self, ctx: &SampleContext) -> Result<()> {
        if self.pairs.len() >= self.cfg.pairs {
            return Ok(());
        }
        let eps = 0.25 * self.cam.dt();
        let k = self.cfg.wet_darkening;
        let wet = ctx.wetness.filter(|_| k > 0.0).map(|w| (k, w.x_w.as_slice()));
        if let Some(a) = self.pending.take() {
            let b = Snapshot::of_particles(ctx.time_s, ctx.particles, wet);
            self.pairs.push((a, b));
            while self.next_a <= ctx.time_s + eps {
                self.next_a += self.cfg.pair_every_s;
            }
        } else if ctx.time_s + eps >= self.next_a {
            self.pending = Some(Snapshot::of_particles(ctx.time_s, ctx.particles, wet));
        }
        Ok(())
    }
}

impl Instrument for PivEmulator {
    fn finish(&mut self, dir: &Path, plots: &Path) -> Result<Metrics> {
        Ok(self.finish_with(dir, plots, &mut Analyses::default())?.0)
    }

    fn finish_with(&mut self, dir: &Path, plots: &Path, analyses: &mut Analyses) -> Result<(Metrics, AnalysisMetrics)> {
        let (piv, outside) = self.finish_pairs(dir, plots, analyses)?;
        Ok((crate::report::metrics_of(&piv), outside))
    }

    fn in_sample(&self, metrics: &Metrics) -> Vec<String> {
        super::score::in_sample_keys(metrics)
    }
}

/// One row of ia_truth.csv (docs/piv.md, "Files"); empty fields where an
/// IA has no visible bead.
#[derive(Serialize)]
struct IaTruthRow {
    pair: usize,
    t_s: Fixed<6>,
    x_px: Fixed<2>,
    y_px: Fixed<2>,
    dx_px: Fixed<5>,
    dy_px: Fixed<5>,
    valid: u8,
    vis_dx_px: Option<Fixed<5>>,
    vis_dy_px: Option<Fixed<5>>,
    bulk_dx_px: Option<Fixed<5>>,
    bulk_dy_px: Option<Fixed<5>>,
    eps2d: Fixed<6>,
    eps3d_true: Fixed<6>,
    eps3d_dia: Fixed<6>,
    vis_spread_px: Option<Fixed<5>>,
    vis_coverage: Fixed<4>,
    vis_iw_dx_px: Option<Fixed<5>>,
    vis_iw_dy_px: Option<Fixed<5>>,
    vis_gw_dx_px: Option<Fixed<5>>,
    vis_gw_dy_px: Option<Fixed<5>>,
}

/// One row of ia_moisture.csv (wet beads only): the visible beads' mean
/// X_w per IA beside the DIA and true eps_3D.
#[derive(Serialize)]
struct IaMoistureRow {
    pair: usize,
    t_s: Fixed<6>,
    x_px: Fixed<2>,
    y_px: Fixed<2>,
    x_w_visible: Option<Fixed<6>>,
    eps3d_true: Fixed<6>,
    eps3d_dia: Fixed<6>,
}

fn write_ia_moisture(path: &Path, pairs: &[(Snapshot, Snapshot)], res: &[PairResult], c: &DiaConversion) -> Result<()> {
    let mut t = TableWriter::create(path)?;
    for (k, r) in res.iter().enumerate() {
        for i in 0..r.vf.x.len() {
            let x = r.x_w_visible[i];
            t.row(&IaMoistureRow {
                pair: k,
                t_s: Fixed(pairs[k].0.t),
                x_px: Fixed(r.vf.x[i]),
                y_px: Fixed(r.vf.y[i]),
                x_w_visible: x.is_finite().then_some(Fixed(x)),
                eps3d_true: Fixed(r.truth.eps_true[i]),
                eps3d_dia: Fixed(eps3d(r.eps2d[i], c.a, c.b)),
            })?;
        }
    }
    t.finish()
}

/// A finite value with 5 decimals, or an empty field.
fn opt5(x: f64) -> Option<Fixed<5>> {
    x.is_finite().then_some(Fixed(x))
}

fn write_ia_truth(path: &Path, pairs: &[(Snapshot, Snapshot)], res: &[PairResult], c: &DiaConversion) -> Result<()> {
    let mut t = TableWriter::create(path)?;
    for (k, r) in res.iter().enumerate() {
        let (vf, tr) = (&r.vf, &r.truth);
        for i in 0..vf.x.len() {
            t.row(&IaTruthRow {
                pair: k,
                t_s: Fixed(pairs[k].0.t),
                x_px: Fixed(vf.x[i]),
                y_px: Fixed(vf.y[i]),
                dx_px: Fixed(vf.u[i]),
                dy_px: Fixed(vf.v[i]),
                valid: vf.valid[i] as u8,
                vis_dx_px: opt5(tr.vis[i][0]),
                vis_dy_px: opt5(tr.vis[i][1]),
                bulk_dx_px: opt5(tr.bulk[i][0]),
                bulk_dy_px: opt5(tr.bulk[i][1]),
                eps2d: Fixed(r.eps2d[i]),
                eps3d_true: Fixed(tr.eps_true[i]),
                eps3d_dia: Fixed(eps3d(r.eps2d[i], c.a, c.b_adjusted)),
                vis_spread_px: opt5(tr.vis_spread[i]),
                vis_coverage: Fixed(tr.coverage[i]),
                vis_iw_dx_px: opt5(tr.vis_iw[i][0]),
                vis_iw_dy_px: opt5(tr.vis_iw[i][1]),
                vis_gw_dx_px: opt5(tr.vis_gw[i][0]),
                vis_gw_dy_px: opt5(tr.vis_gw[i][1]),
            })?;
        }
    }
    t.finish()
}

/// One row of flux.csv: IA centre (px), measured and true flux [3.6] (m/s).
#[derive(Serialize)]
struct FluxRow {
    x_px: Fixed<2>,
    y_px: Fixed<2>,
    flux_meas_m_s: Sci<6>,
    flux_true_m_s: Sci<6>,
}

fn write_flux(path: &Path, vf: &VectorField, meas: &[f64], truth: &[f64]) -> Result<()> {
    let mut t = TableWriter::create(path)?;
    for i in 0..meas.len() {
        t.row(&FluxRow { x_px: Fixed(vf.x[i]), y_px: Fixed(vf.y[i]), flux_meas_m_s: Sci(meas[i]), flux_true_m_s: Sci(truth[i]) })?;
    }
    t.finish()
}
