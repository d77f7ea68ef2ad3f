//! The PEPT instrument inside `spoutlab run`: record the chosen tracer
//! particles every `record_interval_s`, then (in `finish`) chain their
//! trajectories into one long measurement, emulate the LoRs, locate, track,
//! map and score against the truth, including the all-particle Eulerian
//! velocity map accumulated during the run.

use super::birmingham::{locate_all, prepare, Fopt, LocateOpts};
use super::camera::{load_camera, Camera};
use super::emulate::{emulate, EmuParams, LorKind};
use super::maps::{map_error, occupancy, Grid, Plane, VelocityMap};
use super::post::{build_track, TrackOpts};
use super::scoring::{location_metrics, score_locations, score_velocities};
use super::track::Trajectory;
use super::{locations, lor, plots};
use crate::config::domain_bounds;
use crate::config::{case::Domain, Case};
use crate::error::InputError;
use crate::instruments::FloatMetrics;
use crate::instruments::{Instrument, Observer, SampleContext};
use crate::io::atomic::write_atomic;
use crate::plot::{chart, Axes, Series};
use crate::report::Metrics;
use anyhow::Result;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Deserialize;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum FoptValue {
    Num(f64),
    Text(String),
}

fn d_camera() -> String {
    super::camera::DEFAULT_CAMERA_NAME.to_string()
}
fn d_tracers() -> usize {
    8
}
fn d_activity() -> f64 {
    2.0
}
fn d_record() -> f64 {
    1e-3
}
fn d_pr() -> f64 {
    0.2
}
fn d_acol() -> f64 {
    0.5
}
fn d_scd() -> f64 {
    60.0
}
fn d_sample() -> usize {
    100
}
fn d_fopt() -> FoptValue {
    FoptValue::Text("auto".into())
}
fn d_cell() -> f64 {
    10.0
}
fn d_truth_every() -> f64 {
    5e-3
}

/// The case's `[instruments.pept]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeptConfig {
    /// Camera definition name (instruments/<name>.toml) or path.
    #[serde(default = "d_camera")]
    pub camera: String,
    /// Tracer particle ids; when empty, `tracers` ids are drawn with the case seed.
    #[serde(default)]
    pub tracer_ids: Vec<u32>,
    /// Number of tracers to draw (their trajectories are chained).
    #[serde(default = "d_tracers")]
    pub tracers: usize,
    /// Activity of the tracer at the start of the measurement, MBq.
    #[serde(default = "d_activity")]
    pub activity_mbq: f64,
    /// Interval at which tracer positions are recorded, s.
    #[serde(default = "d_record")]
    pub record_interval_s: f64,
    /// Simulated time before which nothing is recorded (skip a transient), s.
    #[serde(default)]
    pub start_s: f64,
    #[serde(default = "d_pr")]
    pub positron_range_rms_mm: f64,
    #[serde(default = "d_acol")]
    pub acollinearity_fwhm_deg: f64,
    #[serde(default)]
    pub random_fraction: f64,
    #[serde(default)]
    pub scatter_fraction: f64,
    #[serde(default = "d_scd")]
    pub scatter_distance_mm: f64,
    /// Birmingham method: LoRs per sample, overlap, f_opt (number or "auto").
    #[serde(default = "d_sample")]
    pub sample_size: usize,
    #[serde(default)]
    pub overlap: usize,
    #[serde(default = "d_fopt")]
    fopt: FoptValue,
    /// Map cell size, mm.
    #[serde(default = "d_cell")]
    pub cell_mm: f64,
    /// Interval at which all particles feed the Eulerian truth map, s.
    #[serde(default = "d_truth_every")]
    pub truth_map_interval_s: f64,
}

struct Recorded {
    t: Vec<f64>,
    pos: Vec<Vec<[f64; 3]>>,
    vel: Vec<Vec<[f64; 3]>>,
}

pub struct PeptInstrument {
    cfg: PeptConfig,
    fopt: Fopt,
    camera: Camera,
    seed: u64,
    tracer_idx: Vec<usize>,
    tracer_ids: Vec<u32>,
    rec: Recorded,
    grid_xz: Grid,
    grid_rz: Option<Grid>,
    truth_xz: VelocityMap,
    truth_rz: Option<VelocityMap>,
    next_truth: f64,
}

pub fn build(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<PeptInstrument, InputError> {
    let cfg: PeptConfig = crate::instruments::parse_table(path, table, field)?;
    let bad = |f: &str, m: String| InputError::new(path, format!("{field}.{f}"), m);
    let pos = |f: &str, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(bad(f, format!("must be a positive finite number, got {v}"))) };
    pos("activity_mbq", cfg.activity_mbq)?;
    pos("record_interval_s", cfg.record_interval_s)?;
    pos("cell_mm", cfg.cell_mm)?;
    pos("truth_map_interval_s", cfg.truth_map_interval_s)?;
    pos("scatter_distance_mm", cfg.scatter_distance_mm)?;
    if !(cfg.start_s.is_finite() && cfg.start_s >= 0.0) {
        return Err(bad("start_s", "must be >= 0".into()));
    }
    for (f, v) in [("positron_range_rms_mm", cfg.positron_range_rms_mm), ("acollinearity_fwhm_deg", cfg.acollinearity_fwhm_deg)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(bad(f, format!("must be >= 0, got {v}")));
        }
    }
    if !(cfg.random_fraction >= 0.0 && cfg.scatter_fraction >= 0.0 && cfg.random_fraction + cfg.scatter_fraction < 1.0) {
        return Err(bad("random_fraction", "random_fraction and scatter_fraction must be >= 0 with a sum below 1".into()));
    }
    if cfg.sample_size < 10 {
        return Err(bad("sample_size", format!("must be at least 10, got {}", cfg.sample_size)));
    }
    if cfg.overlap >= cfg.sample_size {
        return Err(bad("overlap", "must be smaller than sample_size".into()));
    }
    if cfg.tracer_ids.is_empty() && cfg.tracers == 0 {
        return Err(bad("tracers", "must be at least 1".into()));
    }
    let fopt = match &cfg.fopt {
        FoptValue::Num(v) => format!("{v}").parse::<Fopt>(),
        FoptValue::Text(s) => s.parse::<Fopt>(),
    }
    .map_err(|e| bad("fopt", e))?;
    let (def, _) = load_camera(&cfg.camera, Some(path)).map_err(|e| if e.field.is_empty() { bad("camera", e.to_string()) } else { e })?;
    let (lo, hi) = domain_bounds(&case.domain);
    let camera = Camera::on_bed(def, 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
    let c = cfg.cell_mm * 1e-3;
    let ztop = hi[2].min(camera.z_range[1]);
    let nx = ((hi[0] - lo[0]) / c).ceil().max(1.0) as usize;
    let nz = ((ztop - lo[2]) / c).ceil().max(1.0) as usize;
    let grid_xz = Grid { plane: Plane::Xz, lo: [lo[0], lo[2]], cell: [(hi[0] - lo[0]) / nx as f64, c], n: [nx, nz] };
    let grid_rz = match case.domain {
        Domain::Cylinder { diameter_m, .. } => {
            let nr = ((0.5 * diameter_m) / c).ceil().max(1.0) as usize;
            Some(Grid {
                plane: Plane::Rz { xc: 0.5 * diameter_m, yc: 0.5 * diameter_m },
                lo: [0.0, lo[2]],
                cell: [0.5 * diameter_m / nr as f64, c],
                n: [nr, nz],
            })
        }
        _ => None,
    };
    Ok(PeptInstrument {
        fopt,
        camera,
        seed: case.seed ^ 0x005E_ED0F_9E97,
        tracer_idx: Vec::new(),
        tracer_ids: cfg.tracer_ids.clone(),
        rec: Recorded { t: Vec::new(), pos: Vec::new(), vel: Vec::new() },
        truth_xz: VelocityMap::new(grid_xz),
        truth_rz: grid_rz.map(VelocityMap::new),
        grid_xz,
        grid_rz,
        next_truth: cfg.start_s,
        cfg,
    })
}

impl PeptInstrument {
    fn pick_tracers(&mut self, ctx: &SampleContext) -> Result<()> {
        let p = ctx.particles;
        if self.tracer_ids.is_empty() {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.seed);
            let n = self.cfg.tracers.min(p.len());
            let mut chosen: Vec<u32> = Vec::new();
            while chosen.len() < n {
                let i = rng.random_range(0..p.len()) as u32;
                if !chosen.contains(&p.id[i as usize]) {
                    chosen.push(p.id[i as usize]);
                }
            }
            self.tracer_ids = chosen;
        }
        for &id in &self.tracer_ids {
            let i = if (id as usize) < p.len() && p.id[id as usize] == id { Some(id as usize) } else { p.id.iter().position(|&x| x == id) };
            match i {
                Some(i) => self.tracer_idx.push(i),
                None => anyhow::bail!(InputError::new(
                    "<case>",
                    "instruments.pept.tracer_ids",
                    format!("no particle with id {id} (the scene has {} particles)", p.len())
                )),
            }
        }
        self.rec.pos = vec![Vec::new(); self.tracer_idx.len()];
        self.rec.vel = vec![Vec::new(); self.tracer_idx.len()];
        Ok(())
    }

    /// The chained measurement: tracer k's recorded trajectory shifted to start where tracer k-1's ended.
    fn chained(&self) -> (Trajectory, f64) {
        let mut tr = Trajectory::default();
        let n = self.rec.t.len();
        if n < 2 {
            return (tr, 0.0);
        }
        let t0 = self.rec.t[0];
        let seg_len = self.rec.t[n - 1] - t0 + self.cfg.record_interval_s;
        for (k, id) in self.tracer_ids.iter().enumerate() {
            for j in 0..n {
                let p = self.rec.pos[k][j];
                let v = self.rec.vel[k][j];
                tr.push(self.rec.t[j] - t0 + k as f64 * seg_len, p, v, k as u32, *id);
            }
        }
        (tr, seg_len)
    }
}

impl Observer for PeptInstrument {
    fn name(&self) -> &str {
        "pept"
    }
    fn sample_interval_s(&self) -> f64 {
        self.cfg.record_interval_s
    }
    fn sample(&mut self, ctx: &SampleContext) -> Result<()> {
        if ctx.time_s + 1e-12 < self.cfg.start_s {
            return Ok(());
        }
        if self.tracer_idx.is_empty() {
            self.pick_tracers(ctx)?;
        }
        let p = ctx.particles;
        self.rec.t.push(ctx.time_s);
        for (k, &i) in self.tracer_idx.iter().enumerate() {
            self.rec.pos[k].push([p.pos[i].x, p.pos[i].y, p.pos[i].z]);
            self.rec.vel[k].push([p.vel[i].x, p.vel[i].y, p.vel[i].z]);
        }
        if ctx.time_s + 1e-12 >= self.next_truth {
            self.next_truth += self.cfg.truth_map_interval_s;
            for i in 0..p.len() {
                let x = [p.pos[i].x, p.pos[i].y, p.pos[i].z];
                let v = [p.vel[i].x, p.vel[i].y, p.vel[i].z];
                self.truth_xz.add(x, v, 1.0);
                if let Some(m) = self.truth_rz.as_mut() {
                    m.add(x, v, 1.0);
                }
            }
        }
        Ok(())
    }
}

impl Instrument for PeptInstrument {
    fn finish(&mut self, dir: &Path, plots_dir: &Path) -> Result<Metrics> {
        let mut report = FloatMetrics::default();
        self.finish_into(dir, plots_dir, &mut report)?;
        Ok(report.into_metrics())
    }
}

impl PeptInstrument {
    fn finish_into(&mut self, dir: &Path, plots_dir: &Path, report: &mut FloatMetrics) -> Result<()> {
        std::fs::create_dir_all(dir)?;
        let m = &mut report.metrics;
        let (traj, seg_len) = self.chained();
        if traj.len() < 2 {
            m.insert("lors".into(), 0.0);
            return Ok(());
        }
        let ep = EmuParams {
            activity_mbq: self.cfg.activity_mbq,
            positron_range_rms_mm: self.cfg.positron_range_rms_mm,
            acollinearity_fwhm_deg: self.cfg.acollinearity_fwhm_deg,
            random_fraction: self.cfg.random_fraction,
            scatter_fraction: self.cfg.scatter_fraction,
            scatter_distance_mm: self.cfg.scatter_distance_mm,
            seed: self.seed,
            ..Default::default()
        };
        let t_emu = Instant::now();
        let em = emulate(&traj, &self.camera, &ep);
        m.insert("emulate_s".into(), t_emu.elapsed().as_secs_f64());
        lor::write_lors(&dir.join("lors.csv"), &em.lors)?;
        let kinds: String = std::iter::once("kind\n".to_string()).chain(em.kind.iter().map(|k| format!("{}\n", *k as u8))).collect();
        write_atomic(&dir.join("lors_kind.csv"), kinds.as_bytes())?;
        traj.write_csv(&dir.join("truth_trajectory.csv"))?;
        let joins: Vec<f64> = traj.joins().iter().map(|j| j.1).collect();
        let meta = serde_json::json!({
            "camera": self.camera.def.name,
            "frame": "bed (domain) coordinates in mm, lower corner at the origin; y is the axis between the heads",
            "head_planes_y_mm": [self.camera.y1 * 1e3, self.camera.y2 * 1e3],
            "head_x_mm": [self.camera.x_range[0] * 1e3, self.camera.x_range[1] * 1e3],
            "head_z_mm": [self.camera.z_range[0] * 1e3, self.camera.z_range[1] * 1e3],
            "emulator": ep,
            "chained": self.tracer_ids.len() > 1,
            "note": "long measurement emulated by concatenating the trajectories of several simulated particles (ergodic equivalent); segment k of truth_trajectory.csv is particle particle_id, and the position jumps at each join",
            "tracer_ids": self.tracer_ids,
            "segment_length_s": seg_len,
            "join_times_ms": joins.iter().map(|j| j * 1e3).collect::<Vec<_>>(),
            "lors": em.lors.len(),
            "decays": em.decays,
            "kind_codes": {"0": "true", "1": "scattered", "2": "random"},
        });
        write_atomic(&dir.join("meta.json"), serde_json::to_string_pretty(&meta)?.as_bytes())?;
        let ntrue = em.kind.iter().filter(|k| **k == LorKind::True).count();
        m.insert("lors".into(), em.lors.len() as f64);
        m.insert("decays".into(), em.decays as f64);
        m.insert("lor_rate_per_s".into(), em.lors.len() as f64 / (traj.t[traj.len() - 1] - traj.t[0]).max(1e-12));
        m.insert("true_lor_fraction".into(), ntrue as f64 / em.lors.len().max(1) as f64);
        m.insert("measurement_s".into(), seg_len * self.tracer_ids.len() as f64);
        m.insert("segments".into(), self.tracer_ids.len() as f64);
        // locate
        let lines = prepare(&em.lors);
        let o = LocateOpts { sample: self.cfg.sample_size, overlap: self.cfg.overlap, fopt: self.fopt, max_error: None };
        let t_loc = Instant::now();
        let res = locate_all(&lines, &o);
        let dt_loc = t_loc.elapsed().as_secs_f64();
        locations::write_locations(&dir.join("locations.csv"), &res.locations)?;
        m.insert("locate_s".into(), dt_loc);
        m.insert("locations".into(), res.locations.len() as f64);
        m.insert("locations_per_s".into(), res.locations.len() as f64 / dt_loc.max(1e-9));
        m.insert("locations_valid".into(), res.locations.iter().filter(|l| l.valid).count() as f64);
        m.insert("fopt_used".into(), res.fopt);
        if let Some(a) = res.auto {
            m.insert("good_fraction_estimated".into(), a.good_fraction);
        }
        let sc = score_locations(&res.locations, &traj, true);
        location_metrics("location_", &sc, m);
        // track, velocity
        let track = build_track(&res.locations, &TrackOpts { joins: joins.clone(), ..Default::default() });
        locations::write_track(&dir.join("track.csv"), &track)?;
        locations::write_velocities(&dir.join("velocities.csv"), &track.velocities)?;
        let vs = score_velocities(&track.velocities, &traj);
        m.insert("velocity_samples".into(), vs.n as f64);
        m.insert("velocity_rms_3d_mm_s".into(), vs.rms_3d_mm_s);
        m.insert("velocity_mean_speed_rel_error".into(), vs.mean_speed_rel_error);
        m.insert("track_removed_fov".into(), track.removed_fov as f64);
        m.insert("track_exits".into(), track.exits as f64);
        // maps
        let pept_xz = VelocityMap::from_velocities(self.grid_xz, &track.velocities);
        let occ_xz = occupancy(&self.grid_xz, &track.points);
        pept_xz.write_csv(&dir.join("map_xz.csv"), Some(&occ_xz), 1)?;
        self.truth_xz.write_csv(&dir.join("truth_map_xz.csv"), None, 1)?;
        let (e_xz, cov_xz) = map_error(&pept_xz, &self.truth_xz, 3);
        m.insert("map_xz_rel_error".into(), e_xz);
        m.insert("map_xz_coverage".into(), cov_xz);
        std::fs::create_dir_all(plots_dir)?;
        plots::maps(plots_dir, "pept_map_xz", "PEPT", &pept_xz, Some(&occ_xz), 3)?;
        plots::maps(plots_dir, "pept_truth_map_xz", "All-particle truth:", &self.truth_xz, None, 1)?;
        let mut conv: Vec<(f64, f64, f64)> = Vec::new();
        let nseg = self.tracer_ids.len();
        let mut ks: Vec<usize> = std::iter::successors(Some(1usize), |k| Some(k * 2)).take_while(|k| *k < nseg).collect();
        ks.push(nseg);
        for &k in &ks {
            let tmax = k as f64 * seg_len;
            let sub: Vec<_> = track.velocities.iter().filter(|v| v.t < tmax).cloned().collect();
            let (e, _) = map_error(&VelocityMap::from_velocities(self.grid_xz, &sub), &self.truth_xz, 3);
            let e_rz = match (self.grid_rz, &self.truth_rz) {
                (Some(g), Some(t)) => map_error(&VelocityMap::from_velocities(g, &sub), t, 3).0,
                _ => f64::NAN,
            };
            conv.push((tmax, e, e_rz));
        }
        if let (Some(g), Some(t)) = (self.grid_rz, &self.truth_rz) {
            let pept_rz = VelocityMap::from_velocities(g, &track.velocities);
            let occ_rz = occupancy(&g, &track.points);
            pept_rz.write_csv(&dir.join("map_rz.csv"), Some(&occ_rz), 1)?;
            t.write_csv(&dir.join("truth_map_rz.csv"), None, 1)?;
            let (e, c) = map_error(&pept_rz, t, 3);
            m.insert("map_rz_rel_error".into(), e);
            m.insert("map_rz_coverage".into(), c);
            plots::maps(plots_dir, "pept_map_rz", "PEPT", &pept_rz, Some(&occ_rz), 3)?;
            plots::maps(plots_dir, "pept_truth_map_rz", "All-particle truth:", t, None, 1)?;
        }
        let mut s = String::from("measurement_s,map_xz_rel_error,map_rz_rel_error\n");
        for c in &conv {
            s.push_str(&format!("{:.4},{:.5},{:.5}\n", c.0, c.1, c.2));
        }
        write_atomic(&dir.join("map_convergence.csv"), s.as_bytes())?;
        let mut series = vec![Series::line("(x, z) map", conv.iter().map(|c| (c.0, c.1)).collect())];
        if self.grid_rz.is_some() {
            series.push(Series::line("(r, z) map", conv.iter().map(|c| (c.0, c.2)).collect()));
        }
        chart(
            &plots_dir.join("pept_map_convergence.png"),
            "PEPT velocity map vs all-particle Eulerian truth",
            "measurement duration [s]",
            "relative error",
            &series,
            Axes { log_x: true, log_y: true },
        )?;
        plots::positions(plots_dir, "pept_positions", &res.locations, Some(&track), Some(&traj), Some(2.0 * seg_len))?;
        Ok(())
    }
}
