//! The ECT instrument of a run (docs/ect.md, "Forward emulation" and
//! "Ground truth and metrics"): `[instruments.ect]` of a case, sampling of
//! the slab solids fraction at every frame (1 / frame_rate_hz of simulated
//! time) and plane, then per plane emulate ([`super::emulate`]) -> analyse
//! ([`super::analyse`], exactly as on a real sensor's CAPS.csv) -> score
//! ([`super::score`]), writing `ect/caps_plane<k>.csv` (and its timed layout
//! `caps_plane<k>_timed.csv`, pF and s), `image_plane<k>.csv`,
//! `truth_plane<k>.csv`, the maps and profiles, and the plots.

use super::analyse::{analyse, Analysis, MethodSpec};
use super::concentration::Concentration;
use super::emulate::{emulate_plane, truth_image, FineGrid, Forward, Noise, PlaneCaps, PlaneFrame};
use super::outside::{score_outside, EctPlane};
use super::recon::Recon;
use super::score::{score_plane, EctMetrics, PlaneMetrics, Totals};
use super::sensitivity::load_or_compute;
use super::sensor::Sensor;
use super::series::{mean_rms, plot_map, write_image_csv, write_pixel_table, write_series, ImageGeometry};
use super::wet::{score_wetting, MoistureModel};
use super::{caps, pixels::PixelGrid};
use crate::config::case::Domain;
use crate::config::Case;
use crate::error::InputError;
use crate::instruments::plugin::{Analyses, AnalysisMetrics};
use crate::instruments::{parse_table, Instrument, Observer, SampleContext};
use crate::io::lookup;
use crate::report::{metrics_of, Metrics};
use crate::runtime::clock::Stopwatch;
use anyhow::Result;
use serde::Deserialize;
use std::path::Path;

mod checkpoint;

fn default_sensor() -> String {
    "ect_seed".into()
}
fn default_planes() -> Vec<f64> {
    vec![0.05, 0.15]
}
fn default_rate() -> f64 {
    100.0
}
fn default_noise() -> f64 {
    0.005
}
fn default_cal() -> usize {
    100
}
fn default_gpp() -> usize {
    4
}
fn default_method() -> String {
    "landweber".into()
}
fn default_iterations() -> usize {
    110
}
fn default_tomo() -> usize {
    4
}
fn default_conc() -> Concentration {
    Concentration::Maxwell
}
fn default_cal_dir() -> String {
    "calibration".into()
}

/// `[instruments.ect]` of a case.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EctConfig {
    /// Sensor: a name (`ect_seed` -> instruments/ect_seed.toml, looked up
    /// by [`crate::io::lookup`]) or a path.
    #[serde(default = "default_sensor")]
    pub sensor: String,
    /// Heights of the sensor planes above the bottom (distributor), m.
    #[serde(default = "default_planes")]
    pub planes_m: Vec<f64>,
    /// Frames per second of simulated time, 1/s.
    #[serde(default = "default_rate")]
    pub frame_rate_hz: f64,
    /// No frames before this simulated time, s.
    #[serde(default)]
    pub start_s: f64,
    /// Std of the additive capacitance noise as a fraction of each pair's
    /// full - empty range (= std on the normalised capacitance).
    #[serde(default = "default_noise")]
    pub noise: f64,
    /// Calibration frames averaged for empty and full (noise / sqrt(n)).
    #[serde(default = "default_cal")]
    pub calibration_frames: usize,
    /// Fine grid cells per image pixel side for the volume fraction.
    #[serde(default = "default_gpp")]
    pub grid_per_pixel: usize,
    /// Overrides of the sensor's particle (glass) and gas permittivities.
    pub particle_permittivity: Option<f64>,
    pub gas_permittivity: Option<f64>,
    /// Override of the sensor's mesh density (speed vs accuracy).
    pub mesh_cells_per_radius: Option<f64>,
    /// lbp | landweber | tikhonov
    #[serde(default = "default_method")]
    pub method: String,
    #[serde(default = "default_iterations")]
    pub iterations: usize,
    /// Landweber relaxation (absolute, our S scaling); default 1.8/sigma_max^2.
    pub relaxation: Option<f64>,
    /// Tikhonov mu in units of sigma_max^2 (default 1e-3).
    pub tikhonov_mu_rel: Option<f64>,
    /// maxwell ([6.3], default) | maxwell-garnett | parallel
    #[serde(default = "default_conc")]
    pub concentration_model: Concentration,
    /// Tomogram PNGs of the first N frames per plane.
    #[serde(default = "default_tomo")]
    pub tomograms: usize,
    /// Where S is cached.
    #[serde(default = "default_cal_dir")]
    pub calibration_dir: String,
    /// What the sensor sees of wet particles (docs/ect.md, "Wet
    /// particles"): ignore (default) | maxwell-garnett | parallel.
    #[serde(default)]
    pub moisture: MoistureModel,
    /// Relative permittivity of the particles' water (-).
    #[serde(default = "default_water_permittivity")]
    pub water_permittivity: f64,
}

fn default_water_permittivity() -> f64 {
    80.0
}

/// The ECT emulator attached to a run.
pub struct EctEmulator {
    cfg: EctConfig,
    sensor: Sensor,
    method: MethodSpec,
    grid: FineGrid,
    /// Samples per plane.
    frames: Vec<Vec<PlaneFrame>>,
    seed: u64,
}

/// What the analysis of every plane shares.
struct Setup {
    forward: Forward,
    grid: PixelGrid,
    recon: Recon,
    s_from_cache: bool,
}

impl EctEmulator {
    /// Parse and check `[instruments.ect]` (`field` names it in errors).
    pub fn from_case(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<EctEmulator, InputError> {
        let cfg: EctConfig = parse_table(path, table, field)?;
        let f = |k: &str| format!("{field}.{k}");
        let spath = lookup::require(&cfg.sensor, Some(path), path, &f("sensor"), "ECT sensor")?;
        let mut sensor = Sensor::load(&spath)?;
        if let Some(v) = cfg.particle_permittivity {
            sensor.particle_permittivity = v;
        }
        if let Some(v) = cfg.gas_permittivity {
            sensor.gas_permittivity = v;
        }
        if let Some(v) = cfg.mesh_cells_per_radius {
            sensor.mesh_cells_per_radius = v;
        }
        sensor.validate(path).map_err(|e| InputError::new(path, format!("{field}.{}", e.field), e.problem))?;
        if !(cfg.frame_rate_hz.is_finite() && cfg.frame_rate_hz > 0.0) {
            return Err(InputError::new(path, f("frame_rate_hz"), "must be > 0"));
        }
        if !(cfg.noise.is_finite() && cfg.noise >= 0.0 && cfg.noise < 1.0) {
            return Err(InputError::new(path, f("noise"), "must be in [0, 1)"));
        }
        if !(cfg.water_permittivity.is_finite() && cfg.water_permittivity >= 1.0) {
            return Err(InputError::new(path, f("water_permittivity"), "must be a relative permittivity >= 1"));
        }
        if cfg.calibration_frames == 0 {
            return Err(InputError::new(path, f("calibration_frames"), "must be >= 1"));
        }
        if !(1..=16).contains(&cfg.grid_per_pixel) {
            return Err(InputError::new(path, f("grid_per_pixel"), "must be in 1..=16"));
        }
        if cfg.planes_m.is_empty() || cfg.planes_m.iter().any(|z| !z.is_finite()) {
            return Err(InputError::new(path, f("planes_m"), "give at least one finite plane height"));
        }
        let method = MethodSpec::parse(&cfg.method, cfg.iterations, cfg.relaxation, cfg.tikhonov_mu_rel)
            .ok_or_else(|| InputError::new(path, f("method"), format!("`{}`: expected lbp, landweber or tikhonov", cfg.method)))?;
        if let Some(a) = cfg.relaxation {
            if !(a.is_finite() && a > 0.0) {
                return Err(InputError::new(path, f("relaxation"), "must be > 0"));
            }
        }
        let (axis, height, inner) = match &case.domain {
            Domain::Cylinder { diameter_m, height_m, .. } => ((diameter_m / 2.0, diameter_m / 2.0), *height_m, diameter_m / 2.0),
            Domain::Box { size_m, .. } => ((size_m[0] / 2.0, size_m[1] / 2.0), size_m[2], size_m[0].min(size_m[1]) / 2.0),
        };
        if (inner - sensor.inner_radius_m).abs() > 0.02 * sensor.inner_radius_m {
            return Err(InputError::new(
                path,
                f("sensor"),
                format!("sensor inner radius {} m does not match the column (radius {} m)", sensor.inner_radius_m, inner),
            ));
        }
        for (k, z) in cfg.planes_m.iter().enumerate() {
            if *z < 0.0 || *z > height {
                return Err(InputError::new(path, format!("{field}.planes_m[{k}]"), format!("{z} m is outside the column height 0..{height} m")));
            }
        }
        let grid = FineGrid { ng: sensor.pixels * cfg.grid_per_pixel, r: sensor.inner_radius_m, axis };
        let nplanes = cfg.planes_m.len();
        Ok(EctEmulator { cfg, sensor, method, grid, frames: (0..nplanes).map(|_| Vec::new()).collect(), seed: case.seed })
    }

    /// The field model, the linear model (S from the cache or computed) and
    /// the noise-free calibration.
    fn setup(&self) -> Result<Setup> {
        let forward = Forward::new(&self.sensor, &self.grid)?;
        let (model, s_from_cache) = load_or_compute(Path::new(&self.cfg.calibration_dir), &self.sensor)?;
        let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
        Ok(Setup { forward, grid: model.grid, recon, s_from_cache })
    }

    /// Emulate, analyse, write and score plane number `k` (0-based).
    #[allow(clippy::too_many_arguments)]
    fn finish_plane(
        &self,
        k: usize,
        frames: &[PlaneFrame],
        setup: &Setup,
        dir: &Path,
        plots: &Path,
        totals: &mut Totals,
        analyses: (&mut Analyses, &mut AnalysisMetrics),
    ) -> Result<PlaneMetrics> {
        let tag = format!("plane{}", k + 1);
        let noise = Noise { level: self.cfg.noise, calibration_frames: self.cfg.calibration_frames };
        let raw = emulate_plane(&setup.forward, frames, noise, self.seed, k)?;
        caps::write(&dir.join(format!("caps_{tag}.csv")), self.sensor.electrodes, &raw.empty, &raw.full, &raw.labels, &raw.frames)?;
        let times: Vec<f64> = frames.iter().map(|f| f.time_s).collect();
        caps::write_timed(&dir.join(format!("caps_{tag}_timed.csv")), self.sensor.electrodes, "pF", &raw.empty, &raw.full, &raw.labels, &times, &raw.frames)?;
        let (n, r) = (self.sensor.pixels, self.sensor.inner_radius_m);
        let truth: Vec<Vec<f64>> = frames.iter().map(|f| truth_image(&f.frac, self.grid.ng, n, r, &setup.grid.active)).collect();
        let method = self.method.method(setup.recon.sigma2);
        let an = analyse(&setup.recon, &self.sensor, &raw.frames, &raw.empty, &raw.full, method, self.cfg.concentration_model)?;
        self.write_plane(&tag, setup, &raw, frames, &truth, &an, dir, plots)?;
        let (mut metrics, scores) = score_plane(&an.eps, &truth, &an.residual, &setup.grid.active_idx);
        if let Some(water) = self.water_truth(frames, &setup.grid.active) {
            let idx = &setup.grid.active_idx;
            write_pixel_table(&dir.join(format!("truth_water_{tag}.csv")), &["water_fraction"], n, &raw.labels, idx, |j, _, p, v| v[0] = water[j][p])?;
            let dry = self.dry_reading(k, frames, setup)?;
            let scores = score_wetting(&an.eps, &dry, &water, idx);
            metrics.set_wetting(&scores);
            let signal: Vec<Vec<f64>> = an.eps.iter().zip(&dry).map(|(w, d)| w.iter().zip(d).map(|(a, b)| a - b).collect()).collect();
            let (signal, water) = (mean_rms(&signal).0, mean_rms(&water).0);
            let active = &setup.grid.active;
            let top = |v: &[f64]| v.iter().cloned().fold(1e-6, f64::max);
            plot_map(
                &plots.join(format!("ect_{tag}_wet_signal.png")),
                &format!("ECT {tag}: water signal (wet - dry), eps_p"),
                &signal,
                n,
                r,
                active,
                top(&signal),
            )?;
            plot_map(&plots.join(format!("ect_{tag}_true_water.png")), &format!("ECT {tag}: true water fraction"), &water, n, r, active, top(&water))?;
        }
        let plane =
            EctPlane { plane: k + 1, sensor: &self.sensor, recon: &setup.recon, empty: &raw.empty, full: &raw.full, frames: &raw.frames, times_s: &times };
        score_outside(analyses.0, &plane, &truth, analyses.1)?;
        totals.add(frames.len(), raw.solve_s, an.recon_s, scores);
        Ok(metrics)
    }

    /// The reading (eps_p images) of plane `k`'s frames with every particle
    /// dry: the same solids fractions, noise and analysis.
    fn dry_reading(&self, k: usize, frames: &[PlaneFrame], setup: &Setup) -> Result<Vec<Vec<f64>>> {
        let dry: Vec<PlaneFrame> = frames.iter().map(|f| PlaneFrame { time_s: f.time_s, frac: f.frac.clone(), wet: None }).collect();
        let noise = Noise { level: self.cfg.noise, calibration_frames: self.cfg.calibration_frames };
        let raw = emulate_plane(&setup.forward, &dry, noise, self.seed, k)?;
        let method = self.method.method(setup.recon.sigma2);
        Ok(analyse(&setup.recon, &self.sensor, &raw.frames, &raw.empty, &raw.full, method, self.cfg.concentration_model)?.eps)
    }

    /// The true water volume fraction per pixel and frame, when the frames
    /// are wet.
    fn water_truth(&self, frames: &[PlaneFrame], active: &[bool]) -> Option<Vec<Vec<f64>>> {
        let (n, r) = (self.sensor.pixels, self.sensor.inner_radius_m);
        frames.iter().map(|f| f.wet.as_ref().map(|w| truth_image(&w.water, self.grid.ng, n, r, active))).collect()
    }

    /// IMAGE.csv and the truth in its layout, tomograms, mean/RMS maps and
    /// profiles of one plane.
    #[allow(clippy::too_many_arguments)]
    fn write_plane(
        &self,
        tag: &str,
        setup: &Setup,
        raw: &PlaneCaps,
        frames: &[PlaneFrame],
        truth: &[Vec<f64>],
        an: &Analysis,
        dir: &Path,
        plots: &Path,
    ) -> Result<()> {
        let (n, r) = (self.sensor.pixels, self.sensor.inner_radius_m);
        let active = &setup.grid.active;
        write_image_csv(&dir.join(format!("image_{tag}.csv")), n, &setup.recon, &raw.labels, an)?;
        write_pixel_table(&dir.join(format!("truth_{tag}.csv")), &["eps_p"], n, &raw.labels, &setup.grid.active_idx, |j, _, p, v| v[0] = truth[j][p])?;
        let vmax = self.sensor.packed_fraction;
        for (j, frame) in frames.iter().enumerate().take(self.cfg.tomograms) {
            let title = format!("ECT {tag} frame {j} (t = {:.3} s): eps_p", frame.time_s);
            plot_map(&plots.join(format!("ect_{tag}_tomogram_{j:03}.png")), &title, &an.eps[j], n, r, active, vmax)?;
        }
        write_series(dir, plots, tag, ImageGeometry { n, r, active }, &an.eps, Some(truth), vmax)
    }
}

impl Observer for EctEmulator {
    fn name(&self) -> &str {
        "ect"
    }
    fn sample_interval_s(&self) -> f64 {
        1.0 / self.cfg.frame_rate_hz
    }
    fn sample(&mut self, ctx: &SampleContext) -> Result<()> {
        if ctx.time_s + 1e-12 < self.cfg.start_s {
            return Ok(());
        }
        let wet = match (self.cfg.moisture, ctx.wetness) {
            (MoistureModel::Ignore, _) | (_, None) => None,
            (model, Some(w)) => {
                let (es, ew) = (self.sensor.particle_permittivity, self.cfg.water_permittivity);
                Some((w.water_volume_fraction.iter().map(|&phi| model.particle_permittivity(es, ew, phi)).collect::<Vec<f64>>(), w))
            }
        };
        for (k, &z) in self.cfg.planes_m.iter().enumerate() {
            let len = self.sensor.length_m;
            let frame = match &wet {
                None => PlaneFrame { time_s: ctx.time_s, frac: self.grid.slab_fraction(ctx.particles, z, len), wet: None },
                Some((eps, w)) => {
                    let (frac, cells) = self.grid.slab_wet(ctx.particles, z, len, eps, &w.water_volume_fraction, self.sensor.particle_permittivity);
                    PlaneFrame { time_s: ctx.time_s, frac, wet: Some(cells) }
                }
            };
            self.frames[k].push(frame);
        }
        Ok(())
    }
}

impl Instrument for EctEmulator {
    fn finish(&mut self, dir: &Path, plots: &Path) -> Result<Metrics> {
        Ok(self.finish_with(dir, plots, &mut Analyses::default())?.0)
    }

    fn finish_with(&mut self, dir: &Path, plots: &Path, analyses: &mut Analyses) -> Result<(Metrics, AnalysisMetrics)> {
        std::fs::create_dir_all(dir)?;
        let mut outside = AnalysisMetrics::new();
        std::fs::create_dir_all(plots)?;
        let clock = Stopwatch::start();
        let setup = self.setup()?;
        let mut totals = Totals::default();
        let mut planes = Vec::new();
        for (k, frames) in self.frames.iter().enumerate() {
            if !frames.is_empty() {
                planes.push((k + 1, self.finish_plane(k, frames, &setup, dir, plots, &mut totals, (analyses, &mut outside))?));
            }
        }
        let metrics = EctMetrics::new(setup.forward.fem.n_nodes(), setup.s_from_cache, &totals, planes, clock.elapsed().wall_s);
        Ok((metrics_of(&metrics), outside))
    }
}
