//! ECT emulator on simulation snapshots (instruments.md, Forward emulation):
//! at every frame (1 / frame_rate_hz of simulated time) and sensor plane the
//! particles' solids volume fraction in the sensor slab (plane +- length/2)
//! is binned on a fine grid; the permittivity follows Maxwell-Garnett
//! (particles in gas); the full nonlinear field solve gives the
//! capacitances, plus Gaussian noise; empty (gas) and full (packed bed at
//! alpha) calibration frames come from the same solver. Truth: the
//! slab-averaged eps_p on the image pixels. Then the analysis of
//! [`super::series`] runs on the emulated CAPS exactly as on a real sensor's.

use super::caps;
use super::fem::{pair_vector, Fem};
use super::recon::{Concentration, Method, Recon};
use super::sensitivity::load_or_compute;
use super::sensor::{maxwell_garnett, Sensor};
use super::series::{analyse, plot_map, write_image_csv, write_series};
use crate::config::case::Domain;
use crate::config::Case;
use crate::error::InputError;
use crate::instruments::FloatMetrics;
use crate::instruments::{parse_table, Instrument, Observer, SampleContext};
use crate::io::atomic::write_atomic;
use crate::report::Metrics;
use crate::score::{correlation, error_stats, relative_error};
use anyhow::{anyhow, Result};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::Deserialize;
use std::path::{Path, PathBuf};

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
    /// Sensor: a name under instruments/ (`ect_seed` -> instruments/ect_seed.toml) or a path.
    #[serde(default = "default_sensor")]
    pub sensor: String,
    /// Heights of the sensor planes above the bottom (distributor), m.
    #[serde(default = "default_planes")]
    pub planes_m: Vec<f64>,
    /// Frames per second of simulated time.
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
}

/// Resolve a sensor name or path: a path as given (relative to the current
/// directory, then to the case's folder), else instruments/<name>.toml in the
/// current directory or next to the case's folder.
pub fn resolve_sensor(case_path: &Path, name: &str) -> Option<PathBuf> {
    let case_dir = case_path.parent().unwrap_or(Path::new("."));
    let mut cands = vec![PathBuf::from(name), case_dir.join(name)];
    if !name.ends_with(".toml") {
        cands.push(PathBuf::from("instruments").join(format!("{name}.toml")));
        cands.push(case_dir.join("..").join("instruments").join(format!("{name}.toml")));
        cands.push(case_dir.join("instruments").join(format!("{name}.toml")));
    }
    cands.into_iter().find(|p| p.is_file())
}

struct PlaneFrame {
    time_s: f64,
    /// Solids fraction per fine cell (ng x ng, row-major, row 0 at y = -R).
    frac: Vec<f64>,
}

pub struct EctEmulator {
    cfg: EctConfig,
    sensor: Sensor,
    /// Column axis in simulation coordinates, m.
    axis: (f64, f64),
    ng: usize,
    frames: Vec<Vec<PlaneFrame>>,
    seed: u64,
}

impl EctEmulator {
    pub fn from_case(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<EctEmulator, InputError> {
        let cfg: EctConfig = parse_table(path, table, field)?;
        let spath = resolve_sensor(path, &cfg.sensor).ok_or_else(|| {
            InputError::new(
                path,
                format!("{field}.sensor"),
                format!("no sensor file `{}` (looked for it as a path and as instruments/{}.toml)", cfg.sensor, cfg.sensor),
            )
        })?;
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
        let f = |k: &str| format!("{field}.{k}");
        if !(cfg.frame_rate_hz.is_finite() && cfg.frame_rate_hz > 0.0) {
            return Err(InputError::new(path, f("frame_rate_hz"), "must be > 0"));
        }
        if !(cfg.noise.is_finite() && cfg.noise >= 0.0 && cfg.noise < 1.0) {
            return Err(InputError::new(path, f("noise"), "must be in [0, 1)"));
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
        if !["lbp", "landweber", "tikhonov"].contains(&cfg.method.as_str()) {
            return Err(InputError::new(path, f("method"), format!("`{}`: expected lbp, landweber or tikhonov", cfg.method)));
        }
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
        let ng = sensor.pixels * cfg.grid_per_pixel;
        let nplanes = cfg.planes_m.len();
        Ok(EctEmulator { cfg, sensor, axis, ng, frames: (0..nplanes).map(|_| Vec::new()).collect(), seed: case.seed })
    }

    /// Solids fraction of the slab around height z on the fine grid.
    fn slab_fraction(&self, ctx: &SampleContext, z: f64) -> Vec<f64> {
        let r = self.sensor.inner_radius_m;
        let ng = self.ng;
        let w = 2.0 * r / ng as f64;
        let half = 0.5 * self.sensor.length_m;
        let (z0, z1) = (z - half, z + half);
        let mut vol = vec![0.0; ng * ng];
        let p = ctx.particles;
        for k in 0..p.len() {
            let a = p.radius[k];
            let c = p.pos[k];
            let lo = (z0 - c.z).max(-a);
            let hi = (z1 - c.z).min(a);
            if hi <= lo {
                continue;
            }
            let prim = |u: f64| a * a * u - u * u * u / 3.0;
            let v = std::f64::consts::PI * (prim(hi) - prim(lo));
            let (x, y) = (c.x - self.axis.0, c.y - self.axis.1);
            // Spread over the cells whose centres fall in the projected disc,
            // weighted by the chord length sqrt(a^2 - rho^2).
            let (c0, c1) = (((x - a + r) / w).floor().max(0.0) as usize, (((x + a + r) / w).floor() as i64).clamp(0, ng as i64 - 1) as usize);
            let (r0, r1) = (((y - a + r) / w).floor().max(0.0) as usize, (((y + a + r) / w).floor() as i64).clamp(0, ng as i64 - 1) as usize);
            let mut cells: Vec<(usize, f64)> = Vec::new();
            let mut wsum = 0.0;
            for row in r0..=r1 {
                for col in c0..=c1 {
                    let (cx, cy) = (-r + (col as f64 + 0.5) * w, -r + (row as f64 + 0.5) * w);
                    let rho2 = (cx - x).powi(2) + (cy - y).powi(2);
                    if rho2 < a * a {
                        let wt = (a * a - rho2).sqrt();
                        cells.push((row * ng + col, wt));
                        wsum += wt;
                    }
                }
            }
            if cells.is_empty() || wsum <= 0.0 {
                let col = ((x + r) / w).floor();
                let row = ((y + r) / w).floor();
                if col >= 0.0 && row >= 0.0 && (col as usize) < ng && (row as usize) < ng {
                    vol[row as usize * ng + col as usize] += v;
                }
            } else {
                for (i, wt) in cells {
                    vol[i] += v * wt / wsum;
                }
            }
        }
        let cell_v = w * w * self.sensor.length_m;
        vol.iter().map(|v| (v / cell_v).min(0.74)).collect()
    }
}

/// Truth: eps_p per image pixel = mean fine-cell fraction over the cells
/// whose centres are inside the circle.
fn truth_image(frac: &[f64], ng: usize, n: usize, r: f64, active: &[bool]) -> Vec<f64> {
    let gpp = ng / n;
    let w = 2.0 * r / ng as f64;
    let mut img = vec![0.0; n * n];
    for p in 0..n * n {
        if !active[p] {
            continue;
        }
        let (row, col) = (p / n, p % n);
        let (mut s, mut m) = (0.0, 0);
        for i in 0..gpp {
            for j in 0..gpp {
                let (fr, fc) = (row * gpp + i, col * gpp + j);
                let (x, y) = (-r + (fc as f64 + 0.5) * w, -r + (fr as f64 + 0.5) * w);
                if x * x + y * y < r * r {
                    s += frac[fr * ng + fc];
                    m += 1;
                }
            }
        }
        img[p] = if m > 0 { s / m as f64 } else { 0.0 };
    }
    img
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
        for k in 0..self.cfg.planes_m.len() {
            let frac = self.slab_fraction(ctx, self.cfg.planes_m[k]);
            self.frames[k].push(PlaneFrame { time_s: ctx.time_s, frac });
        }
        Ok(())
    }
}

impl Instrument for EctEmulator {
    fn finish(&mut self, dir: &Path, plots: &Path) -> Result<Metrics> {
        let mut report = FloatMetrics::default();
        self.finish_into(dir, plots, &mut report)?;
        Ok(report.into_metrics())
    }
}

impl EctEmulator {
    fn finish_into(&mut self, dir: &Path, plots: &Path, report: &mut FloatMetrics) -> Result<()> {
        std::fs::create_dir_all(dir)?;
        std::fs::create_dir_all(plots)?;
        let sensor = &self.sensor;
        let n = sensor.pixels;
        let r = sensor.inner_radius_m;
        let t_fem = std::time::Instant::now();
        let fem = Fem::new(sensor, sensor.mesh_h())?;
        let (model, cached) = load_or_compute(Path::new(&self.cfg.calibration_dir), sensor)?;
        let grid = model.grid.clone();
        let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &grid.active_idx);
        // Fine-cell lookup of every interior element (4 sub-points).
        let ng = self.ng;
        let w = 2.0 * r / ng as f64;
        let elem_cells: Vec<Vec<usize>> = fem
            .interior
            .iter()
            .map(|&e| {
                fem.mesh
                    .subpoints(e, 2)
                    .iter()
                    .map(|p| {
                        let col = (((p[0] + r) / w).floor() as i64).clamp(0, ng as i64 - 1) as usize;
                        let row = (((p[1] + r) / w).floor() as i64).clamp(0, ng as i64 - 1) as usize;
                        row * ng + col
                    })
                    .collect()
            })
            .collect();
        let (eg, es) = (sensor.gas_permittivity, sensor.particle_permittivity);
        let scale = sensor.length_m * 1e12; // F/m -> pF
        let solve_eps = |frac: &[f64]| -> Result<Vec<f64>> {
            let eps_int: Vec<f64> = elem_cells.iter().map(|cs| maxwell_garnett(eg, es, cs.iter().map(|&c| frac[c]).sum::<f64>() / cs.len() as f64)).collect();
            let sol = fem.solve(&fem.element_eps(&eps_int))?;
            Ok(pair_vector(&sol.c).iter().map(|c| c * scale).collect())
        };
        let n_int = fem.interior.len();
        let c_empty0: Vec<f64> = pair_vector(&fem.solve(&fem.element_eps(&vec![sensor.eps_low(); n_int]))?.c).iter().map(|c| c * scale).collect();
        let c_full0: Vec<f64> = pair_vector(&fem.solve(&fem.element_eps(&vec![sensor.eps_high(); n_int]))?.c).iter().map(|c| c * scale).collect();
        let method = match self.cfg.method.as_str() {
            "lbp" => Method::Lbp,
            "tikhonov" => Method::Tikhonov { mu: self.cfg.tikhonov_mu_rel.unwrap_or(super::recon::DEFAULT_TIKHONOV_REL) * recon.sigma2 },
            _ => Method::Landweber { iterations: self.cfg.iterations, alpha: self.cfg.relaxation.unwrap_or_else(|| recon.default_alpha()), project: true },
        };
        let mut fwd_s = 0.0;
        let mut n_solves = 0usize;
        let mut all_err = Vec::new();
        let mut all_cc = Vec::new();
        let mut all_rmse = Vec::new();
        let mut all_res = Vec::new();
        let mut recon_s = 0.0;
        let mut recon_frames = 0usize;
        report.metrics.insert("mesh_nodes".into(), fem.n_nodes() as f64);
        report.metrics.insert("s_from_cache".into(), if cached { 1.0 } else { 0.0 });
        for (k, frames) in self.frames.iter().enumerate() {
            let tag = format!("plane{}", k + 1);
            if frames.is_empty() {
                continue;
            }
            let t0 = std::time::Instant::now();
            let clean: Vec<Result<Vec<f64>>> = frames.par_iter().map(|f| solve_eps(&f.frac)).collect();
            let mut caps_clean = Vec::with_capacity(frames.len());
            for c in clean {
                caps_clean.push(c?);
            }
            fwd_s += t0.elapsed().as_secs_f64();
            n_solves += frames.len();
            // Noise, seeded per plane; sequential so it is thread-count independent.
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(self.seed ^ (0xEC7_0000 + k as u64));
            let range: Vec<f64> = c_full0.iter().zip(&c_empty0).map(|(h, l)| h - l).collect();
            let noisy = |v: &[f64], sig_scale: f64, rng: &mut rand_xoshiro::Xoshiro256PlusPlus| -> Vec<f64> {
                v.iter()
                    .zip(&range)
                    .map(|(c, rg)| {
                        let s = self.cfg.noise * rg.abs() * sig_scale;
                        if s > 0.0 {
                            c + Normal::new(0.0, s).unwrap().sample(rng)
                        } else {
                            *c
                        }
                    })
                    .collect()
            };
            let cal = 1.0 / (self.cfg.calibration_frames as f64).sqrt();
            let c_empty = noisy(&c_empty0, cal, &mut rng);
            let c_full = noisy(&c_full0, cal, &mut rng);
            let caps_noisy: Vec<Vec<f64>> = caps_clean.iter().map(|c| noisy(c, 1.0, &mut rng)).collect();
            let labels: Vec<String> = frames.iter().enumerate().map(|(i, f)| format!("f{:05}_t{:.4}", i, f.time_s)).collect();
            caps::write(&dir.join(format!("caps_{tag}.csv")), sensor.electrodes, &c_empty, &c_full, &labels, &caps_noisy)?;
            let truth: Vec<Vec<f64>> = frames.iter().map(|f| truth_image(&f.frac, ng, n, r, &grid.active)).collect();
            let an = analyse(&recon, sensor, &caps_noisy, &c_empty, &c_full, method, self.cfg.concentration_model).map_err(|e| anyhow!("{e}"))?;
            recon_s += an.recon_s;
            recon_frames += frames.len();
            write_image_csv(&dir.join(format!("image_{tag}.csv")), n, &recon, &labels, &an)?;
            // Truth file in the IMAGE.csv layout.
            let mut ts = String::from("label,row,col,eps_p\n");
            for (j, l) in labels.iter().enumerate() {
                for &p in &grid.active_idx {
                    ts.push_str(&format!("{l},{},{},{:.6}\n", p / n, p % n, truth[j][p]));
                }
            }
            write_atomic(&dir.join(format!("truth_{tag}.csv")), ts.as_bytes())?;
            let vmax = sensor.packed_fraction;
            for j in 0..self.cfg.tomograms.min(frames.len()) {
                plot_map(
                    &plots.join(format!("ect_{tag}_tomogram_{j:03}.png")),
                    &format!("ECT {tag} frame {j} (t = {:.3} s): eps_p", frames[j].time_s),
                    &an.eps[j],
                    n,
                    r,
                    &grid.active,
                    vmax,
                )?;
            }
            let (mm, mr) = write_series(dir, plots, &tag, n, r, &grid.active, &an.eps, Some(&truth), vmax)?;
            let (tm, trr) = super::series::mean_rms(&truth);
            let act = |v: &[f64]| grid.active_idx.iter().map(|&p| v[p]).collect::<Vec<f64>>();
            let mut put = |name: &str, v: f64| {
                if v.is_finite() {
                    report.metrics.insert(format!("{tag}_{name}"), v);
                }
            };
            put("mean_map_rel_error", relative_error(&act(&mm), &act(&tm)));
            put("mean_map_correlation", correlation(&act(&mm), &act(&tm)));
            put("mean_map_rms_error_eps_p", error_stats(&act(&mm), &act(&tm)).rms);
            put("mean_map_bias_eps_p", error_stats(&act(&mm), &act(&tm)).bias);
            put("rms_map_rel_error", relative_error(&act(&mr), &act(&trr)));
            put("rms_map_correlation", correlation(&act(&mr), &act(&trr)));
            put("rms_map_rms_error_eps_p", error_stats(&act(&mr), &act(&trr)).rms);
            put("true_mean_eps_p", act(&tm).iter().sum::<f64>() / grid.active_idx.len() as f64);
            put("measured_mean_eps_p", act(&mm).iter().sum::<f64>() / grid.active_idx.len() as f64);
            let mut fe = Vec::new();
            let mut fc = Vec::new();
            let mut fr = Vec::new();
            for j in 0..frames.len() {
                let (a, b) = (act(&an.eps[j]), act(&truth[j]));
                fe.push(relative_error(&a, &b));
                fc.push(correlation(&a, &b));
                fr.push(error_stats(&a, &b).rms);
            }
            let mean_f = |v: &[f64]| {
                let g: Vec<f64> = v.iter().cloned().filter(|x| x.is_finite()).collect();
                if g.is_empty() {
                    f64::NAN
                } else {
                    g.iter().sum::<f64>() / g.len() as f64
                }
            };
            put("frame_rel_error", mean_f(&fe));
            put("frame_correlation", mean_f(&fc));
            put("frame_rms_error_eps_p", mean_f(&fr));
            put("residual_percent", mean_f(&an.residual));
            put("frames", frames.len() as f64);
            all_err.extend(fe);
            all_cc.extend(fc);
            all_rmse.extend(fr);
            all_res.extend(an.residual.iter().cloned());
        }
        let _ = (all_err, all_cc);
        if n_solves > 0 {
            report.metrics.insert("forward_solve_ms_per_frame".into(), 1e3 * fwd_s / n_solves as f64);
        }
        if recon_frames > 0 && recon_s > 0.0 {
            report.metrics.insert("frames_per_s".into(), recon_frames as f64 / recon_s);
        }
        let rm: Vec<f64> = all_rmse.into_iter().filter(|x| x.is_finite()).collect();
        if !rm.is_empty() {
            report.metrics.insert("frame_rms_error_eps_p".into(), rm.iter().sum::<f64>() / rm.len() as f64);
        }
        let rs: Vec<f64> = all_res.into_iter().filter(|x| x.is_finite()).collect();
        if !rs.is_empty() {
            report.metrics.insert("residual_percent".into(), rs.iter().sum::<f64>() / rs.len() as f64);
        }
        report.metrics.insert("setup_s".into(), t_fem.elapsed().as_secs_f64() - fwd_s - recon_s);
        Ok(())
    }
}
