//! The PEPT instrument inside `spoutlab run` (docs/pept.md, Ground truth):
//! record the chosen tracer particles every `record_interval_s` and feed
//! all particles into the Eulerian truth maps every `truth_map_interval_s`;
//! then (in `finish`) chain the tracers' trajectories into one long
//! measurement, emulate its LoRs, analyse them like a camera's file, and
//! score locations, velocities and maps against the truth.

use super::analyse::{analyse, AnalyseOpts, Analysis};
use super::birmingham::{Fopt, LocateOpts};
use super::camera::{load_camera, Camera};
use super::emulate::{emulate, EmuParams, Emulated};
use super::lor::write_lors;
use super::maps::{bed_grids, occupancy, Grid, VelocityMap};
use super::outside::{score_outside, PeptLors};
use super::plots;
use super::post::TrackOpts;
use super::score::{
    map_convergence, map_error, score_locations, score_velocities, write_convergence, ConvergencePoint, EmulationMetrics, LocateMetrics, LocationMetrics,
    MapMetrics, NothingRecorded, PeptMetrics, TrackMetrics, MAP_MIN_SAMPLES,
};
use super::track::Trajectory;
use crate::config::domain_bounds;
use crate::config::{case::Domain, Case};
use crate::error::InputError;
use crate::instruments::plugin::{Analyses, AnalysisMetrics};
use crate::instruments::{Instrument, Observer, SampleContext};
use crate::io::atomic::write_atomic;
use crate::plot::{chart, Axes, Series};
use crate::report::{metrics_of, Metrics};
use crate::runtime::clock::Stopwatch;
use anyhow::Result;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Deserialize;
use std::path::Path;

mod checkpoint;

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
    /// Camera definition name (`instruments/<name>.toml`) or path.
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
    /// Positron range, rms per axis, mm.
    #[serde(default = "d_pr")]
    pub positron_range_rms_mm: f64,
    /// Acollinearity of the photon pair, FWHM, degrees.
    #[serde(default = "d_acol")]
    pub acollinearity_fwhm_deg: f64,
    /// Fractions of the recorded lines that are random and scattered coincidences.
    #[serde(default)]
    pub random_fraction: f64,
    #[serde(default)]
    pub scatter_fraction: f64,
    /// Mean photon path before a scatter, mm.
    #[serde(default = "d_scd")]
    pub scatter_distance_mm: f64,
    /// Birmingham method: LoRs per sample, LoRs shared by consecutive
    /// samples, f_opt (a fraction or "auto").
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

/// The tracers' samples: times (s), and per tracer positions (m) and velocities (m/s).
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

/// Check the case's `[instruments.pept]` table (`field`) and place the camera and the map grids on the bed.
pub fn build(path: &Path, case: &Case, table: &toml::Value, field: &str) -> Result<PeptInstrument, InputError> {
    let cfg: PeptConfig = crate::instruments::parse_table(path, table, field)?;
    let fopt = check(&cfg, |f, m| InputError::new(path, format!("{field}.{f}"), m))?;
    let def = load_camera(&cfg.camera, Some(path), &format!("{field}.camera"))?;
    let (lo, hi) = domain_bounds(&case.domain);
    let camera = Camera::on_bed(def, 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
    let column = match case.domain {
        Domain::Cylinder { diameter_m, .. } => Some(diameter_m),
        _ => None,
    };
    let (grid_xz, grid_rz) = bed_grids(lo, hi, hi[2].min(camera.z_range[1]), cfg.cell_mm * 1e-3, column);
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

/// The table's own checks; returns its f_opt. `bad(field, problem)` makes the error.
fn check(cfg: &PeptConfig, bad: impl Fn(&str, String) -> InputError) -> Result<Fopt, InputError> {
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
    match &cfg.fopt {
        FoptValue::Num(v) => Fopt::fixed(*v),
        FoptValue::Text(s) => s.parse::<Fopt>(),
    }
    .map_err(|e| bad("fopt", e.to_string()))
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

    /// The chained measurement: tracer k's recorded trajectory shifted to
    /// start where tracer k-1's ended; and the length of one segment, s.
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

    fn emu_params(&self) -> EmuParams {
        EmuParams {
            activity_mbq: self.cfg.activity_mbq,
            positron_range_rms_mm: self.cfg.positron_range_rms_mm,
            acollinearity_fwhm_deg: self.cfg.acollinearity_fwhm_deg,
            random_fraction: self.cfg.random_fraction,
            scatter_fraction: self.cfg.scatter_fraction,
            scatter_distance_mm: self.cfg.scatter_distance_mm,
            seed: self.seed,
            ..Default::default()
        }
    }

    /// The raw data and the truth: `lors.csv`, `lors_kind.csv`,
    /// `truth_trajectory.csv` and `meta.json` (camera placement, emulator
    /// settings, chaining).
    fn write_raw(&self, dir: &Path, traj: &Trajectory, seg_len: f64, em: &Emulated, ep: &EmuParams) -> Result<()> {
        write_lors(&dir.join("lors.csv"), &em.lors)?;
        em.write_kinds(&dir.join("lors_kind.csv"))?;
        traj.write_csv(&dir.join("truth_trajectory.csv"))?;
        let join_times_ms: Vec<f64> = traj.joins().iter().map(|j| j.1 * 1e3).collect();
        let c = &self.camera;
        let meta = serde_json::json!({
            "camera": c.def.name,
            "frame": "bed (domain) coordinates in mm, lower corner at the origin; y is the axis between the heads",
            "head_planes_y_mm": [c.y1 * 1e3, c.y2 * 1e3],
            "head_x_mm": [c.x_range[0] * 1e3, c.x_range[1] * 1e3],
            "head_z_mm": [c.z_range[0] * 1e3, c.z_range[1] * 1e3],
            "emulator": ep,
            "chained": self.tracer_ids.len() > 1,
            "note": "long measurement emulated by concatenating the trajectories of several simulated particles (ergodic equivalent); segment k of truth_trajectory.csv is particle particle_id, and the position jumps at each join",
            "tracer_ids": self.tracer_ids,
            "segment_length_s": seg_len,
            "join_times_ms": join_times_ms,
            "lors": em.lors.len(),
            "decays": em.decays,
            "kind_codes": {"0": "true", "1": "scattered", "2": "random"},
        });
        write_atomic(&dir.join("meta.json"), serde_json::to_string_pretty(&meta)?.as_bytes())
    }

    /// Velocity maps of the track against the truth maps: CSVs, plots, scores.
    fn maps(&self, dir: &Path, plots_dir: &Path, an: &Analysis) -> Result<MapMetrics> {
        let track = &an.track;
        let pept_xz = VelocityMap::from_velocities(self.grid_xz, &track.velocities);
        let occ_xz = occupancy(&self.grid_xz, &track.points);
        pept_xz.write_csv(&dir.join("map_xz.csv"), Some(&occ_xz), 1)?;
        self.truth_xz.write_csv(&dir.join("truth_map_xz.csv"), None, 1)?;
        let xz = map_error(&pept_xz, &self.truth_xz, MAP_MIN_SAMPLES);
        std::fs::create_dir_all(plots_dir)?;
        plots::maps(plots_dir, "pept_map_xz", "PEPT", &pept_xz, Some(&occ_xz), MAP_MIN_SAMPLES)?;
        plots::maps(plots_dir, "pept_truth_map_xz", "All-particle truth:", &self.truth_xz, None, 1)?;
        let rz = match (self.grid_rz, &self.truth_rz) {
            (Some(g), Some(t)) => {
                let pept_rz = VelocityMap::from_velocities(g, &track.velocities);
                let occ_rz = occupancy(&g, &track.points);
                pept_rz.write_csv(&dir.join("map_rz.csv"), Some(&occ_rz), 1)?;
                t.write_csv(&dir.join("truth_map_rz.csv"), None, 1)?;
                plots::maps(plots_dir, "pept_map_rz", "PEPT", &pept_rz, Some(&occ_rz), MAP_MIN_SAMPLES)?;
                plots::maps(plots_dir, "pept_truth_map_rz", "All-particle truth:", t, None, 1)?;
                Some(map_error(&pept_rz, t, MAP_MIN_SAMPLES))
            }
            _ => None,
        };
        Ok(MapMetrics::new(xz, rz))
    }

    /// Map error against measurement duration: `map_convergence.csv` and its plot.
    fn convergence(&self, dir: &Path, plots_dir: &Path, an: &Analysis, seg_len: f64) -> Result<()> {
        let rz = match (self.grid_rz, &self.truth_rz) {
            (Some(g), Some(t)) => Some((g, t)),
            _ => None,
        };
        let conv: Vec<ConvergencePoint> = map_convergence(&an.track.velocities, seg_len, self.tracer_ids.len(), (self.grid_xz, &self.truth_xz), rz);
        write_convergence(&dir.join("map_convergence.csv"), &conv)?;
        let mut series = vec![Series::line("(x, z) map", conv.iter().map(|c| (c.measurement_s, c.xz_rel_error)).collect())];
        if self.grid_rz.is_some() {
            series.push(Series::line("(r, z) map", conv.iter().map(|c| (c.measurement_s, c.rz_rel_error)).collect()));
        }
        chart(
            &plots_dir.join("pept_map_convergence.png"),
            "PEPT velocity map vs all-particle Eulerian truth",
            "measurement duration [s]",
            "relative error",
            &series,
            Axes { log_x: true, log_y: true },
        )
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
    /// Emulate the chained measurement, analyse it, and score it against
    /// the truth (docs/pept.md, Metrics).
    fn finish(&mut self, dir: &Path, plots_dir: &Path) -> Result<Metrics> {
        Ok(self.finish_with(dir, plots_dir, &mut Analyses::default())?.0)
    }

    fn finish_with(&mut self, dir: &Path, plots_dir: &Path, analyses: &mut Analyses) -> Result<(Metrics, AnalysisMetrics)> {
        std::fs::create_dir_all(dir)?;
        let (traj, seg_len) = self.chained();
        if traj.len() < 2 {
            return Ok((metrics_of(&NothingRecorded { lors: 0 }), AnalysisMetrics::new()));
        }
        let segments = self.tracer_ids.len();
        let ep = self.emu_params();
        let sw = Stopwatch::start();
        let em = emulate(&traj, &self.camera, &ep);
        let emulation = EmulationMetrics::new(&em, &traj, segments, seg_len, sw.elapsed().wall_s);
        self.write_raw(dir, &traj, seg_len, &em, &ep)?;
        let joins: Vec<f64> = traj.joins().iter().map(|j| j.1).collect();
        let opts = AnalyseOpts {
            locate: LocateOpts { sample: self.cfg.sample_size, overlap: self.cfg.overlap, fopt: self.fopt, max_error: None },
            track: TrackOpts { joins, ..Default::default() },
        };
        let an = analyse(&em.lors, &opts);
        an.write(dir)?;
        let raw = PeptLors { lors: &em.lors, sample: self.cfg.sample_size, overlap: self.cfg.overlap };
        let outside = score_outside(analyses, &raw, &traj, dir)?;
        let locate = LocateMetrics::new(&an.located, an.locate_time.wall_s);
        let location = LocationMetrics::from(&score_locations(&an.located.locations, &traj, true));
        let track = TrackMetrics::new(&an.track, &score_velocities(&an.track.velocities, &traj));
        let maps = self.maps(dir, plots_dir, &an)?;
        self.convergence(dir, plots_dir, &an, seg_len)?;
        plots::positions(plots_dir, "pept_positions", &an.located.locations, Some(&an.track), Some(&traj), Some(2.0 * seg_len))?;
        Ok((metrics_of(&PeptMetrics { emulation, locate, location, track, maps }), outside))
    }
}
