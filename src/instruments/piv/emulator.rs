//! The PIV/DIA camera emulator as an instrument in a run (instruments.md):
//! records particle snapshots in frame pairs dt = 1 / frame rate apart,
//! then renders the frames, analyses them (PIV and DIA) exactly as real
//! frames would be, and scores them against the truth per interrogation
//! area: "visible" velocity (pixel-weighted over the visible beads),
//! "bulk" velocity (all beads of the IA's column) and the true
//! depth-averaged eps_3D.

use super::analyze::{analyze, Settings, VectorField};
use super::camera::{calibration_frames, expose, render, Bead, CameraDef, RenderMode, Rendered};
use super::image::{write_u16, Img};
use super::interp::Interp;
use super::metrics::score_vectors;
use super::truth::{ia_mean_f32, ia_truth, Frame};
use crate::config::case::Domain;
use crate::config::Case;
use crate::error::InputError;
use crate::instruments::dia::{self, Calibration};
use crate::instruments::FloatMetrics;
use crate::instruments::{Instrument, Observer, SampleContext};
use crate::report::Metrics;
use anyhow::{Context, Result};
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
    #[serde(default = "d_window")]
    pub window: usize,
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
    /// Low-signal window test (signal.rs): windows whose grey-level std in
    /// either frame is below this many grey levels are flagged; default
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

struct Snapshot {
    t: f64,
    beads: Vec<Bead>,
    ids: Vec<u32>,
    mass: Vec<f64>,
}

pub struct PivEmulator {
    cfg: PivTable,
    cam: CameraDef,
    mode: RenderMode,
    depth_m: f64,
    rho_p: f64,
    seed: u64,
    cal: Option<(Calibration, PathBuf)>,
    next_a: f64,
    pending: Option<Snapshot>,
    pairs: Vec<(Snapshot, Snapshot)>,
}

/// Resolve a camera name or path.
fn camera_path(case_path: &Path, s: &str) -> PathBuf {
    let p = PathBuf::from(s);
    if s.ends_with(".toml") {
        if p.is_absolute() || p.exists() {
            return p;
        }
        return case_path.parent().unwrap_or(Path::new(".")).join(p);
    }
    // a name: instruments/<name>.toml beside the case's project
    let mut dir = case_path.parent().map(|d| d.to_path_buf()).unwrap_or_default();
    for _ in 0..4 {
        let cand = dir.join("instruments").join(format!("{s}.toml"));
        if cand.exists() {
            return cand;
        }
        if !dir.pop() {
            break;
        }
    }
    PathBuf::from("instruments").join(format!("{s}.toml"))
}

pub fn from_case(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<Box<dyn Instrument>, InputError> {
    Ok(Box::new(build(path, case, table, field)?))
}

/// The emulator of a case's `[instruments.piv]` table (also used by the
/// phantom command, which feeds it frame pairs directly).
pub(super) fn build(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<PivEmulator, InputError> {
    let cfg: PivTable = crate::instruments::parse_table(path, table, field)?;
    let cam = CameraDef::load(&camera_path(path, &cfg.camera)).map_err(|e| InputError::new(path, format!("{field}.camera"), e.to_string()))?;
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
    if !(cfg.start_s >= 0.0) || !(cfg.pair_every_s > 2.0 * cam.dt()) {
        return Err(InputError::new(path, format!("{field}.pair_every_s"), format!("must exceed two frame separations ({} s)", 2.0 * cam.dt())));
    }
    if cfg.blur_samples == 0 || cfg.blur_samples > 64 {
        return Err(InputError::new(path, format!("{field}.blur_samples"), "must be 1..64"));
    }
    if !(cfg.median_threshold > 0.0) {
        return Err(InputError::new(path, format!("{field}.median_threshold"), "must be > 0"));
    }
    if cfg.min_window_std.is_some_and(|m| !(m >= 0.0)) {
        return Err(InputError::new(path, format!("{field}.min_window_std"), "must be >= 0 (grey levels)"));
    }
    let set = Settings { window: cfg.window, overlap: cfg.overlap, passes: cfg.passes, ..Settings::default() };
    set.check(cam.width_px, cam.height_px).map_err(|m| InputError::new(path, format!("{field}.window"), m))?;
    let cal = match &cfg.dia_calibration {
        Some(c) => {
            let mut p = PathBuf::from(c);
            if !p.exists() {
                let alt = path.parent().unwrap_or(Path::new(".")).join(c);
                if alt.exists() {
                    p = alt;
                }
            }
            Some((Calibration::load(&p).map_err(|e| InputError::new(path, format!("{field}.dia_calibration"), e.to_string()))?, p))
        }
        None => None,
    };
    let rho_p = case.species.first().map(|s| s.density_kg_m3).unwrap_or(2500.0);
    Ok(PivEmulator { next_a: cfg.start_s, cfg, cam, mode, depth_m, rho_p, seed: case.seed, cal, pending: None, pairs: Vec::new() })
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
            beads: v.iter().enumerate().map(|(k, p)| Bead { x: p.pos[0], y: p.pos[1], z: p.pos[2], r: p.r, vel: [0.0; 3], index: k as u32 }).collect(),
            ids: v.iter().map(|p| p.id).collect(),
            mass: v.iter().map(|p| p.mass).collect(),
        };
        self.pairs.push((snap(t_a, a), snap(t_b, b)));
    }
    pub(super) fn finish_pairs(&mut self, dir: &Path, plots: &Path, report: &mut FloatMetrics) -> Result<()> {
        finish(self, dir, plots, report)
    }
}

fn snapshot(t: f64, p: &crate::dem::particles::Particles) -> Snapshot {
    let n = p.len();
    let mut beads = Vec::with_capacity(n);
    for k in 0..n {
        beads.push(Bead { x: p.pos[k][0], y: p.pos[k][1], z: p.pos[k][2], r: p.radius[k], vel: [p.vel[k][0], p.vel[k][1], p.vel[k][2]], index: k as u32 });
    }
    Snapshot { t, beads, ids: p.id.clone(), mass: p.mass.clone() }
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
        if let Some(a) = self.pending.take() {
            let b = snapshot(ctx.time_s, ctx.particles);
            self.pairs.push((a, b));
            while self.next_a <= ctx.time_s + eps {
                self.next_a += self.cfg.pair_every_s;
            }
        } else if ctx.time_s + eps >= self.next_a {
            self.pending = Some(snapshot(ctx.time_s, ctx.particles));
        }
        Ok(())
    }
}

impl Instrument for PivEmulator {
    fn finish(&mut self, dir: &Path, plots: &Path) -> Result<Metrics> {
        let mut report = FloatMetrics::default();
        finish(self, dir, plots, &mut report)?;
        Ok(report.into_metrics())
    }
}

/// Per-IA truth and measurement of one pair.
struct PairResult {
    vf: VectorField,
    /// visible and bulk displacement, px (NaN where no bead)
    vis: Vec<[f64; 2]>,
    bulk: Vec<[f64; 2]>,
    eps_true: Vec<f64>,
    /// pixel-weighted spread of the visible beads' displacements, px
    vis_spread: Vec<f64>,
    /// visible bead pixels / IA pixels (both frames)
    coverage: Vec<f64>,
    /// intensity- and gradient-energy-weighted visible truth, px
    vis_iw: Vec<[f64; 2]>,
    vis_gw: Vec<[f64; 2]>,
    eps2d: Vec<f64>,
    dt: f64,
    m_real: f64,
    v_cov: f64,
    piv_s: f64,
}

fn process_pair(em: &PivEmulator, k: usize, a: &Snapshot, b: &Snapshot, flat: &Img, dark: &Img, dir: &Path) -> Result<PairResult> {
    let cam = &em.cam;
    let (w, h) = (cam.width_px, cam.height_px);
    let m = cam.magnification_px_per_m;
    let ra: Rendered = render(cam, &a.beads, em.depth_m, em.mode, em.cfg.blur_samples);
    let rb: Rendered = render(cam, &b.beads, em.depth_m, em.mode, em.cfg.blur_samples);
    let fa = expose(cam, &ra.img, em.seed.wrapping_mul(1_000_003).wrapping_add(2 * k as u64));
    let fb = expose(cam, &rb.img, em.seed.wrapping_mul(1_000_003).wrapping_add(2 * k as u64 + 1));
    if em.cfg.write_frames {
        write_u16(&dir.join("frames").join(format!("pair_{k:03}_a.tif")), &fa)?;
        write_u16(&dir.join("frames").join(format!("pair_{k:03}_b.tif")), &fb)?;
    }
    let set = em.settings();
    let t0 = std::time::Instant::now();
    let vf = analyze(&fa, &fb, &set).map_err(|e| anyhow::anyhow!("PIV analysis of pair {k}: {e}"))?;
    let piv_s = t0.elapsed().as_secs_f64();
    crate::io::atomic::write_atomic(&dir.join("vectors").join(format!("pair_{k:03}.csv")), vf.to_csv().as_bytes())?;
    let g = &vf.grid;
    let n = g.win;
    let fra = Frame { beads: &a.beads, ids: &a.ids, rendered: &ra };
    let frb = Frame { beads: &b.beads, ids: &b.ids, rendered: &rb };
    let t = ia_truth(cam, g, &fra, &frb, em.depth_m);
    // normalised frames for DIA
    let norm = |f: &Img| -> Vec<f32> { (0..w * h).map(|i| dia::normalise(f.data[i], flat.data[i], dark.data[i])).collect() };
    let (na, nb) = (norm(&fa), norm(&fb));
    let mut eps2d = Vec::with_capacity(g.nx * g.ny);
    for j in 0..g.ny {
        for ii in 0..g.nx {
            let (x0, y0) = (g.x0 + ii * g.step, g.y0 + j * g.step);
            eps2d.push(0.5 * (ia_mean_f32(&na, w, x0, y0, n) + ia_mean_f32(&nb, w, x0, y0, n)));
        }
    }
    // real mass in the region the IAs cover (bead centres, frame A)
    let (cx0, cy0) = (g.x0 as f64 - 0.5, g.y0 as f64 - 0.5);
    let (cx1, cy1) = (cx0 + ((g.nx - 1) * g.step + n) as f64, cy0 + ((g.ny - 1) * g.step + n) as f64);
    let mut m_real = 0.0;
    for (i, ba) in a.beads.iter().enumerate() {
        let (px, py) = cam.project(ba.x, ba.z);
        if px >= cx0 && px < cx1 && py >= cy0 && py < cy1 {
            m_real += a.mass[i];
        }
    }
    let v_cov = (cx1 - cx0) / m * (cy1 - cy0) / m * em.depth_m;
    Ok(PairResult {
        vf,
        vis: t.vis,
        bulk: t.bulk,
        eps_true: t.eps_true,
        vis_spread: t.vis_spread,
        coverage: t.coverage,
        vis_iw: t.vis_iw,
        vis_gw: t.vis_gw,
        eps2d,
        dt: b.t - a.t,
        m_real,
        v_cov,
        piv_s,
    })
}

fn finish(em: &mut PivEmulator, dir: &Path, plots: &Path, report: &mut FloatMetrics) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let met = &mut report.metrics;
    met.insert("pairs".into(), em.pairs.len() as f64);
    if em.pairs.is_empty() {
        eprintln!("warning: piv: no frame pair was recorded (start_s {} beyond the run's end?)", em.cfg.start_s);
        return Ok(());
    }
    let cam = em.cam.clone();
    let (flat, dark) = calibration_frames(&cam, 16, em.seed ^ 0xF1A7);
    if em.cfg.write_frames {
        write_u16(&dir.join("frames").join("flat.tif"), &flat)?;
        write_u16(&dir.join("frames").join("dark.tif"), &dark)?;
    }
    let pairs = std::mem::take(&mut em.pairs);
    let mut res = Vec::new();
    for (k, (a, b)) in pairs.iter().enumerate() {
        res.push(process_pair(em, k, a, b, &flat, &dark, dir)?);
    }
    let m = cam.magnification_px_per_m;
    // --- PIV vs visible truth, wall bias
    let (mut mu, mut mv, mut tu, mut tv, mut va) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut wb_u, mut wb_v, mut wb_tu, mut wb_tv) = (vec![], vec![], vec![], vec![]);
    let (mut gw_mu, mut gw_mv, mut gw_tu, mut gw_tv, mut gw_vu, mut gw_vv) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut piv_s = 0.0;
    let mut nvec = 0usize;
    for r in &res {
        piv_s += r.piv_s;
        nvec += r.vf.x.len();
        for k in 0..r.vf.x.len() {
            if r.vis[k][0].is_finite() {
                mu.push(r.vf.u[k]);
                mv.push(r.vf.v[k]);
                tu.push(r.vis[k][0]);
                tv.push(r.vis[k][1]);
                va.push(r.vf.valid[k]);
                if r.vis_gw[k][0].is_finite() {
                    gw_mu.push(r.vf.u[k]);
                    gw_mv.push(r.vf.v[k]);
                    gw_tu.push(r.vis_gw[k][0]);
                    gw_tv.push(r.vis_gw[k][1]);
                    gw_vu.push(r.vis[k][0]);
                    gw_vv.push(r.vis[k][1]);
                }
                if r.bulk[k][0].is_finite() {
                    wb_u.push(r.vis[k][0]);
                    wb_v.push(r.vis[k][1]);
                    wb_tu.push(r.bulk[k][0]);
                    wb_tv.push(r.bulk[k][1]);
                }
            }
        }
    }
    let s = score_vectors(&mu, &mv, &tu, &tv, &va);
    // diagnostic: against the gradient-energy-weighted visible truth, and
    // the gap between the two truths (truth.rs)
    let all = vec![true; gw_mu.len()];
    let sg = score_vectors(&gw_mu, &gw_mv, &gw_tu, &gw_tv, &all);
    let gap = score_vectors(&gw_vu, &gw_vv, &gw_tu, &gw_tv, &all);
    met.insert("piv_rms_vs_gradient_weighted_truth_px".into(), sg.rms_total);
    met.insert("truth_gap_pixel_vs_gradient_weighted_rms_px".into(), gap.rms_total);
    let dt = res.iter().map(|r| r.dt).sum::<f64>() / res.len() as f64;
    let px_to_ms = 1.0 / (m * dt); // [3.1] v = s / (M dt)
    met.insert("frame_separation_s".into(), dt);
    met.insert("piv_vectors".into(), nvec as f64);
    met.insert("piv_rms_px".into(), s.rms_total);
    met.insert("piv_rms_u_px".into(), s.rms_u);
    met.insert("piv_rms_v_px".into(), s.rms_v);
    met.insert("piv_bias_u_px".into(), s.bias_u);
    met.insert("piv_bias_v_px".into(), s.bias_v);
    met.insert("piv_rms_m_s".into(), s.rms_total * px_to_ms);
    met.insert("piv_bias_u_m_s".into(), s.bias_u * px_to_ms);
    met.insert("piv_bias_v_m_s".into(), s.bias_v * px_to_ms);
    met.insert("piv_frac_within_0p1px".into(), s.frac_within_0p1);
    met.insert("piv_frac_within_0p5px".into(), s.frac_within_0p5);
    met.insert("piv_valid_fraction".into(), s.valid_fraction);
    met.insert("piv_analysis_s".into(), piv_s);
    met.insert("piv_vectors_per_s".into(), nvec as f64 / piv_s.max(1e-9));
    let wb = score_vectors(&wb_u, &wb_v, &wb_tu, &wb_tv, &vec![true; wb_u.len()]);
    met.insert("wall_bias_rms_m_s".into(), wb.rms_total * px_to_ms);
    met.insert("wall_bias_mean_u_m_s".into(), wb.bias_u * px_to_ms);
    met.insert("wall_bias_mean_w_m_s".into(), -wb.bias_v * px_to_ms);
    met.insert("wall_bias_rms_px".into(), wb.rms_total);
    // peak locking: error vs fractional true displacement
    let mut lock = vec![(0.0f64, 0usize); 10];
    for k in 0..mu.len() {
        for (m_, t_) in [(mu[k], tu[k]), (mv[k], tv[k])] {
            let f = t_ - t_.floor();
            let b = ((f * 10.0) as usize).min(9);
            lock[b].0 += m_ - t_;
            lock[b].1 += 1;
        }
    }
    // --- DIA
    let e2all: Vec<f64> = res.iter().flat_map(|r| r.eps2d.iter().cloned()).collect();
    let e3all: Vec<f64> = res.iter().flat_map(|r| r.eps_true.iter().cloned()).collect();
    let (a_cal, b_cal, self_cal) = match &em.cal {
        Some((c, _)) => (c.a, c.b, false),
        None => match dia::fit_ab(&e2all, &e3all) {
            Ok((a, b, _)) => (a, b, true),
            Err(msg) => {
                eprintln!("warning: piv: DIA fit impossible on this run ({msg}); using A = 1, B = 1");
                (1.0, 1.0, true)
            }
        },
    };
    met.insert("dia_a".into(), a_cal);
    met.insert("dia_b".into(), b_cal);
    met.insert("dia_self_calibrated".into(), self_cal as u8 as f64);
    let e3m: Vec<f64> = e2all.iter().map(|x| dia::eps3d(*x, a_cal, b_cal)).collect();
    let es = crate::score::error_stats(&e3m, &e3all);
    met.insert("dia_eps3d_rms".into(), es.rms);
    met.insert("dia_eps3d_bias".into(), es.bias);
    met.insert("dia_eps3d_correlation".into(), crate::score::correlation(&e3m, &e3all));
    let m_real: f64 = res.iter().map(|r| r.m_real).sum::<f64>() / res.len() as f64;
    let v_cov = res[0].v_cov;
    let e_cal = dia::bed_mass_error(&e2all, a_cal, b_cal, em.rho_p, v_cov, m_real);
    let emax = e2all.iter().cloned().fold(0.0, f64::max);
    let b_lo = (emax * 1.0001).max(1e-6);
    let b_adj = dia::search_b(&e2all, a_cal, em.rho_p, v_cov, m_real, b_lo, 20.0 * b_cal.max(1.0));
    let e_adj = dia::bed_mass_error(&e2all, a_cal, b_adj, em.rho_p, v_cov, m_real);
    met.insert("dia_bed_mass_real_kg".into(), m_real);
    met.insert("dia_bed_mass_error_calibrated_b".into(), e_cal);
    met.insert("dia_b_adjusted".into(), b_adj);
    met.insert("dia_bed_mass_error".into(), e_adj);
    // --- flux [3.6]: vertical component, m/s x eps
    let vz_meas: Vec<Vec<f64>> = res.iter().map(|r| r.vf.v.iter().map(|v| -v / (m * r.dt)).collect()).collect();
    let eps_meas: Vec<Vec<f64>> = res.iter().map(|r| r.eps2d.iter().map(|x| dia::eps3d(*x, a_cal, b_adj)).collect()).collect();
    let vz_true: Vec<Vec<f64>> = res.iter().map(|r| r.bulk.iter().map(|b| if b[1].is_finite() { -b[1] / (m * r.dt) } else { 0.0 }).collect()).collect();
    let eps_t: Vec<Vec<f64>> = res.iter().map(|r| r.eps_true.clone()).collect();
    let phi_m = dia::flux(&vz_meas, &eps_meas);
    let phi_t = dia::flux(&vz_true, &eps_t);
    let fs = crate::score::error_stats(&phi_m, &phi_t);
    met.insert("flux_rms_m_s".into(), fs.rms);
    met.insert("flux_bias_m_s".into(), fs.bias);
    met.insert("flux_correlation".into(), crate::score::correlation(&phi_m, &phi_t));
    // --- files
    let g = &res[0].vf.grid;
    let mut csv = String::from("pair,t_s,x_px,y_px,dx_px,dy_px,valid,vis_dx_px,vis_dy_px,bulk_dx_px,bulk_dy_px,eps2d,eps3d_true,eps3d_dia,vis_spread_px,vis_coverage,vis_iw_dx_px,vis_iw_dy_px,vis_gw_dx_px,vis_gw_dy_px\n");
    for (k, r) in res.iter().enumerate() {
        for i in 0..r.vf.x.len() {
            let _ = writeln!(
                csv,
                "{k},{:.6},{:.2},{:.2},{:.5},{:.5},{},{},{},{},{},{:.6},{:.6},{:.6},{},{:.4},{},{},{},{}",
                pairs[k].0.t,
                r.vf.x[i],
                r.vf.y[i],
                r.vf.u[i],
                r.vf.v[i],
                r.vf.valid[i] as u8,
                nan0(r.vis[i][0]),
                nan0(r.vis[i][1]),
                nan0(r.bulk[i][0]),
                nan0(r.bulk[i][1]),
                r.eps2d[i],
                r.eps_true[i],
                dia::eps3d(r.eps2d[i], a_cal, b_adj),
                nan0(r.vis_spread[i]),
                r.coverage[i],
                nan0(r.vis_iw[i][0]),
                nan0(r.vis_iw[i][1]),
                nan0(r.vis_gw[i][0]),
                nan0(r.vis_gw[i][1])
            );
        }
    }
    crate::io::atomic::write_atomic(&dir.join("ia_truth.csv"), csv.as_bytes())?;
    let mut flux_csv = String::from("x_px,y_px,flux_meas_m_s,flux_true_m_s\n");
    for i in 0..phi_m.len() {
        let _ = writeln!(flux_csv, "{:.2},{:.2},{:.6e},{:.6e}", res[0].vf.x[i], res[0].vf.y[i], phi_m[i], phi_t[i]);
    }
    crate::io::atomic::write_atomic(&dir.join("flux.csv"), flux_csv.as_bytes())?;
    // --- plots
    super::plots::emulator_plots(
        plots,
        &res[0].vf,
        &res[0].vis,
        &cam,
        &e2all,
        &e3all,
        (a_cal, b_cal, b_adj),
        &|b| dia::bed_mass_error(&e2all, a_cal, b, em.rho_p, v_cov, m_real),
        b_lo,
        &phi_m,
        &phi_t,
        g,
        &lock,
    )?;
    Ok(())
}

/// A finite value, or an empty CSV field (no NaN in files).
struct Opt(f64);
impl std::fmt::Display for Opt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_finite() {
            write!(f, "{:.5}", self.0)
        } else {
            Ok(())
        }
    }
}
fn nan0(x: f64) -> Opt {
    Opt(x)
}
