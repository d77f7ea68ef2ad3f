//! Scoring PEPT results against the truth (docs/pept.md, Metrics) with the
//! crate's one metrics library ([`crate::score`]): location error per axis
//! and 3-D against the true trajectory at each location's time, velocity
//! error at each regression window's mean time, velocity-map error against
//! the all-particle Eulerian truth, and the typed metrics of a run.

use super::birmingham::{Located, Location};
use super::emulate::{Emulated, LorKind};
use super::lor::TimeUnit;
use super::maps::{Grid, VelocityMap};
use super::post::{Track, VelocitySample};
use super::track::{read_truth, Trajectory};
use crate::io::atomic::write_atomic;
use crate::io::table::{fmt::Fixed, TableWriter};
use crate::score::{error_stats, ErrorStats};
use anyhow::Result;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Location error against the truth, mm.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct LocationScore {
    /// Locations scored (those inside the truth's time span).
    pub n: usize,
    /// Mean of (located - true) per axis, mm.
    pub bias_mm: [f64; 3],
    /// RMS of (located - true) per axis, mm.
    pub rms_mm: [f64; 3],
    /// RMS of the 3-D distance to the truth, mm.
    pub rms_3d_mm: f64,
    /// Median and 95th percentile of the 3-D distance, mm.
    pub median_3d_mm: f64,
    pub p95_3d_mm: f64,
    /// Mean of the error estimate over the same locations, mm.
    pub mean_error_estimate_mm: f64,
}

fn mm(s: ErrorStats) -> (f64, f64) {
    (s.bias * 1e3, s.rms * 1e3)
}

/// Score `locs` (only the valid ones when `valid_only`) against the truth at each location's time.
pub fn score_locations(locs: &[Location], truth: &Trajectory, valid_only: bool) -> LocationScore {
    let mut m = [Vec::new(), Vec::new(), Vec::new()];
    let mut t = [Vec::new(), Vec::new(), Vec::new()];
    let mut e3 = Vec::new();
    let mut est = 0.0;
    for l in locs.iter().filter(|l| !valid_only || l.valid) {
        let Some((p, _)) = truth.state(l.t) else { continue };
        let mut s = 0.0;
        for a in 0..3 {
            m[a].push(l.pos[a]);
            t[a].push(p[a]);
            s += (l.pos[a] - p[a]).powi(2);
        }
        e3.push(s.sqrt() * 1e3);
        est += l.error * 1e3;
    }
    let n = e3.len();
    if n == 0 {
        return LocationScore { rms_3d_mm: f64::NAN, ..Default::default() };
    }
    let mut sc = LocationScore { n, mean_error_estimate_mm: est / n as f64, ..Default::default() };
    for a in 0..3 {
        let (b, r) = mm(error_stats(&m[a], &t[a]));
        sc.bias_mm[a] = b;
        sc.rms_mm[a] = r;
    }
    sc.rms_3d_mm = crate::score::rms(&e3);
    e3.sort_by(|a, b| a.total_cmp(b));
    sc.median_3d_mm = e3[n / 2];
    sc.p95_3d_mm = e3[((n as f64 * 0.95) as usize).min(n - 1)];
    sc
}

impl LocationScore {
    /// One line for the terminal; `what` names the locations scored (`all`, `valid`).
    pub fn summary(&self, what: &str) -> String {
        let (b, r) = (self.bias_mm, self.rms_mm);
        format!(
            "  error vs truth ({what}, {} scored, mm): bias x {:+.3} y {:+.3} z {:+.3} | RMS x {:.3} y {:.3} z {:.3} | 3-D RMS {:.3}, median {:.3}, p95 {:.3} | mean error estimate {:.3}",
            self.n, b[0], b[1], b[2], r[0], r[1], r[2], self.rms_3d_mm, self.median_3d_mm, self.p95_3d_mm, self.mean_error_estimate_mm
        )
    }
}

/// Velocity error against the truth at each window's mean time.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct VelocityScore {
    /// Velocity samples scored.
    pub n: usize,
    /// RMS and mean of (measured - true) per axis, mm/s.
    pub rms_mm_s: [f64; 3],
    pub bias_mm_s: [f64; 3],
    /// RMS of |v - v_true|, mm/s.
    pub rms_3d_mm_s: f64,
    /// Mean measured speed over mean true speed, minus 1.
    pub mean_speed_rel_error: f64,
    /// Mean true speed, mm/s.
    pub mean_true_speed_mm_s: f64,
}

pub fn score_velocities(vs: &[VelocitySample], truth: &Trajectory) -> VelocityScore {
    let mut m = [Vec::new(), Vec::new(), Vec::new()];
    let mut t = [Vec::new(), Vec::new(), Vec::new()];
    let (mut sm, mut st) = (0.0, 0.0);
    let mut e3 = Vec::new();
    for v in vs {
        let Some((_, vt)) = truth.state(v.t) else { continue };
        let mut s = 0.0;
        for a in 0..3 {
            m[a].push(v.vel[a]);
            t[a].push(vt[a]);
            s += (v.vel[a] - vt[a]).powi(2);
        }
        e3.push(s.sqrt() * 1e3);
        sm += (v.vel[0].powi(2) + v.vel[1].powi(2) + v.vel[2].powi(2)).sqrt();
        st += (vt[0].powi(2) + vt[1].powi(2) + vt[2].powi(2)).sqrt();
    }
    let n = e3.len();
    if n == 0 {
        return VelocityScore { rms_3d_mm_s: f64::NAN, mean_speed_rel_error: f64::NAN, ..Default::default() };
    }
    let mut sc = VelocityScore {
        n,
        rms_3d_mm_s: crate::score::rms(&e3),
        mean_speed_rel_error: sm / st - 1.0,
        mean_true_speed_mm_s: st / n as f64 * 1e3,
        ..Default::default()
    };
    for a in 0..3 {
        let (b, r) = mm(error_stats(&m[a], &t[a]));
        sc.bias_mm_s[a] = b;
        sc.rms_mm_s[a] = r;
    }
    sc
}

impl VelocityScore {
    /// One line for the terminal.
    pub fn summary(&self) -> String {
        let r = self.rms_mm_s;
        format!(
            "  velocity vs truth: {} samples, RMS x/y/z {:.1}/{:.1}/{:.1} mm/s, 3D {:.1} mm/s, mean speed error {:+.2}% (true mean speed {:.1} mm/s)",
            self.n,
            r[0],
            r[1],
            r[2],
            self.rms_3d_mm_s,
            100.0 * self.mean_speed_rel_error,
            self.mean_true_speed_mm_s
        )
    }
}

/// A velocity map against the truth's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapScore {
    /// |v_meas - v_true| / |v_true| over the cells both maps fill (all three
    /// components, Euclidean norms over the cells); NaN when none.
    pub rel_error: f64,
    /// Fraction of the truth's cells the measurement fills.
    pub coverage: f64,
}

/// Score `meas` against `truth` over the cells where the truth has a sample
/// and the measurement at least `min_count`.
pub fn map_error(meas: &VelocityMap, truth: &VelocityMap, min_count: u64) -> MapScore {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut truth_cells = 0usize;
    let mut both = 0usize;
    for k in 0..truth.grid.cells() {
        if let Some(vt) = truth.mean(k, 1) {
            truth_cells += 1;
            if let Some(vm) = meas.mean(k, min_count) {
                both += 1;
                a.extend_from_slice(&vm);
                b.extend_from_slice(&vt);
            }
        }
    }
    let rel_error = if a.is_empty() { f64::NAN } else { crate::score::relative_error(&a, &b) };
    MapScore { rel_error, coverage: if truth_cells > 0 { both as f64 / truth_cells as f64 } else { f64::NAN } }
}

/// PEPT samples a map cell needs before it is compared with the truth.
pub const MAP_MIN_SAMPLES: u64 = 3;

/// The map error after part of a chained measurement.
#[derive(Debug, Clone, Copy)]
pub struct ConvergencePoint {
    /// Measurement duration used (the first k segments), s.
    pub measurement_s: f64,
    pub xz_rel_error: f64,
    /// NaN without an (r, z) map.
    pub rz_rel_error: f64,
}

/// Map error against measurement duration: the velocities of the first
/// 1, 2, 4, ... and finally all `segments` chained segments of `seg_len` s.
pub fn map_convergence(
    velocities: &[VelocitySample],
    seg_len: f64,
    segments: usize,
    xz: (Grid, &VelocityMap),
    rz: Option<(Grid, &VelocityMap)>,
) -> Vec<ConvergencePoint> {
    let mut ks: Vec<usize> = std::iter::successors(Some(1usize), |k| Some(k * 2)).take_while(|k| *k < segments).collect();
    ks.push(segments);
    ks.iter()
        .map(|&k| {
            let tmax = k as f64 * seg_len;
            let sub: Vec<VelocitySample> = velocities.iter().filter(|v| v.t < tmax).cloned().collect();
            let xz_rel_error = map_error(&VelocityMap::from_velocities(xz.0, &sub), xz.1, MAP_MIN_SAMPLES).rel_error;
            let rz_rel_error = rz.map(|(g, t)| map_error(&VelocityMap::from_velocities(g, &sub), t, MAP_MIN_SAMPLES).rel_error).unwrap_or(f64::NAN);
            ConvergencePoint { measurement_s: tmax, xz_rel_error, rz_rel_error }
        })
        .collect()
}

/// `map_convergence.csv`: measurement_s (4 decimals), map_xz_rel_error, map_rz_rel_error (5 decimals).
pub fn write_convergence(path: &Path, points: &[ConvergencePoint]) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    w.header(["measurement_s", "map_xz_rel_error", "map_rz_rel_error"])?;
    for c in points {
        w.row(&(Fixed::<4>(c.measurement_s), Fixed::<5>(c.xz_rel_error), Fixed::<5>(c.rz_rel_error)))?;
    }
    w.finish()
}

/// `pept score`: which files, and what to score.
#[derive(Debug, Clone)]
pub struct ScoreJob {
    pub locations: PathBuf,
    pub time_unit: TimeUnit,
    pub truth: PathBuf,
    pub truth_time_unit: TimeUnit,
    /// Only the locations flagged valid.
    pub valid_only: bool,
    /// Write the score as JSON here.
    pub json: Option<PathBuf>,
}

/// Score a locations file against a truth file.
pub fn score_file(job: &ScoreJob) -> Result<LocationScore> {
    let locs = super::locations::read_locations(&job.locations, job.time_unit)?;
    let truth = read_truth(&job.truth, job.truth_time_unit)?;
    let sc = score_locations(&locs, &truth, job.valid_only);
    if let Some(j) = &job.json {
        write_atomic(j, serde_json::to_string_pretty(&sc)?.as_bytes())?;
    }
    Ok(sc)
}

/// The metrics of `[instruments.pept]` in `report.json` (`instruments.pept.metrics`).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PeptMetrics {
    #[serde(flatten)]
    pub emulation: EmulationMetrics,
    #[serde(flatten)]
    pub locate: LocateMetrics,
    #[serde(flatten)]
    pub location: LocationMetrics,
    #[serde(flatten)]
    pub track: TrackMetrics,
    #[serde(flatten)]
    pub maps: MapMetrics,
}

/// The metrics of a run that recorded fewer than two tracer samples.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct NothingRecorded {
    /// Recorded lines of response (0).
    pub lors: usize,
}

/// What the emulator produced.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct EmulationMetrics {
    /// Recorded lines of response.
    pub lors: usize,
    /// 18F decays generated (before acceptance).
    pub decays: usize,
    /// Recorded lines per second of measurement, 1/s.
    pub lor_rate_per_s: f64,
    /// Fraction of the recorded lines that are true coincidences.
    pub true_lor_fraction: f64,
    /// Duration of the chained measurement, s.
    pub measurement_s: f64,
    /// Chained tracer trajectories.
    pub segments: usize,
    /// Wall time of the emulator, s.
    pub emulate_s: f64,
}

impl EmulationMetrics {
    /// From the emulated lines of a `segments` x `seg_len` s measurement along `traj`.
    pub fn new(em: &Emulated, traj: &Trajectory, segments: usize, seg_len: f64, emulate_s: f64) -> Self {
        let n = em.lors.len();
        EmulationMetrics {
            lors: n,
            decays: em.decays as usize,
            lor_rate_per_s: n as f64 / (traj.t[traj.len() - 1] - traj.t[0]).max(1e-12),
            true_lor_fraction: em.count(LorKind::True) as f64 / n.max(1) as f64,
            measurement_s: seg_len * segments as f64,
            segments,
            emulate_s,
        }
    }
}

/// How the Birmingham method ran.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct LocateMetrics {
    /// Wall time of the location (excluding line preparation and I/O), s.
    pub locate_s: f64,
    /// Locations (one per sample of lines).
    pub locations: usize,
    /// Locations per second of `locate_s`, 1/s.
    pub locations_per_s: f64,
    /// Locations flagged valid.
    pub locations_valid: usize,
    /// f_opt the locations used (the fixed value, or the automatic choice).
    pub fopt_used: f64,
    /// Good-line fraction estimated by the automatic f_opt (absent for a fixed f_opt).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub good_fraction_estimated: Option<f64>,
}

impl LocateMetrics {
    pub fn new(res: &Located, locate_s: f64) -> Self {
        let n = res.locations.len();
        LocateMetrics {
            locate_s,
            locations: n,
            locations_per_s: n as f64 / locate_s.max(1e-9),
            locations_valid: res.locations.iter().filter(|l| l.valid).count(),
            fopt_used: res.fopt,
            good_fraction_estimated: res.auto.map(|a| a.good_fraction),
        }
    }
}

/// Location error of the valid locations against the true trajectory ([`LocationScore`]).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct LocationMetrics {
    /// Mean of (located - true) along x, mm.
    pub location_bias_x_mm: f64,
    /// Mean of (located - true) along y, mm.
    pub location_bias_y_mm: f64,
    /// Mean of (located - true) along z, mm.
    pub location_bias_z_mm: f64,
    /// RMS of (located - true) along x, mm.
    pub location_rms_x_mm: f64,
    /// RMS of (located - true) along y, mm.
    pub location_rms_y_mm: f64,
    /// RMS of (located - true) along z, mm.
    pub location_rms_z_mm: f64,
    /// RMS of the 3-D distance |located - true|, mm.
    pub location_rms_3d_mm: f64,
    /// Median of the 3-D distance, mm.
    pub location_median_3d_mm: f64,
    /// 95th percentile of the 3-D distance, mm.
    pub location_p95_3d_mm: f64,
    /// Locations scored.
    pub location_scored: usize,
}

impl From<&LocationScore> for LocationMetrics {
    fn from(s: &LocationScore) -> Self {
        LocationMetrics {
            location_bias_x_mm: s.bias_mm[0],
            location_bias_y_mm: s.bias_mm[1],
            location_bias_z_mm: s.bias_mm[2],
            location_rms_x_mm: s.rms_mm[0],
            location_rms_y_mm: s.rms_mm[1],
            location_rms_z_mm: s.rms_mm[2],
            location_rms_3d_mm: s.rms_3d_mm,
            location_median_3d_mm: s.median_3d_mm,
            location_p95_3d_mm: s.p95_3d_mm,
            location_scored: s.n,
        }
    }
}

/// The track and its regression velocities against the truth ([`VelocityScore`]).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct TrackMetrics {
    /// Velocity samples scored.
    pub velocity_samples: usize,
    /// RMS of |v - v_true|, mm/s.
    pub velocity_rms_3d_mm_s: f64,
    /// Mean measured speed over mean true speed, minus 1.
    pub velocity_mean_speed_rel_error: f64,
    /// Locations removed at field-of-view exits/returns and chained-trajectory joins.
    pub track_removed_fov: usize,
    /// Field-of-view exits detected.
    pub track_exits: usize,
}

impl TrackMetrics {
    pub fn new(track: &Track, vs: &VelocityScore) -> Self {
        TrackMetrics {
            velocity_samples: vs.n,
            velocity_rms_3d_mm_s: vs.rms_3d_mm_s,
            velocity_mean_speed_rel_error: vs.mean_speed_rel_error,
            track_removed_fov: track.removed_fov,
            track_exits: track.exits,
        }
    }
}

/// Velocity maps against the all-particle Eulerian truth ([`MapScore`],
/// cells with at least [`MAP_MIN_SAMPLES`] PEPT samples).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct MapMetrics {
    /// Relative error |m - t| / |t| of the (x, z) velocity map over the
    /// cells both maps cover (-).
    pub map_xz_rel_error: f64,
    /// Fraction of the truth's (x, z) cells the PEPT map covers (-).
    pub map_xz_coverage: f64,
    /// Relative error of the (r, z) map (round columns only, -).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub map_rz_rel_error: Option<f64>,
    /// Coverage of the (r, z) map (round columns only, -).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub map_rz_coverage: Option<f64>,
}

impl MapMetrics {
    pub fn new(xz: MapScore, rz: Option<MapScore>) -> Self {
        MapMetrics {
            map_xz_rel_error: xz.rel_error,
            map_xz_coverage: xz.coverage,
            map_rz_rel_error: rz.map(|s| s.rel_error),
            map_rz_coverage: rz.map(|s| s.coverage),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instruments::pept::maps::Plane;

    #[test]
    fn metrics_serialise_under_their_report_names() {
        let m = PeptMetrics {
            emulation: EmulationMetrics { lors: 10, decays: 40, lor_rate_per_s: 5.0, true_lor_fraction: 0.9, measurement_s: 2.0, segments: 2, emulate_s: 0.1 },
            locate: LocateMetrics { locate_s: 0.01, locations: 3, locations_per_s: 300.0, locations_valid: 2, fopt_used: 0.5, good_fraction_estimated: None },
            location: LocationMetrics::from(&LocationScore { n: 2, rms_3d_mm: 0.4, ..Default::default() }),
            track: TrackMetrics {
                velocity_samples: 1,
                velocity_rms_3d_mm_s: 3.0,
                velocity_mean_speed_rel_error: f64::NAN,
                track_removed_fov: 0,
                track_exits: 0,
            },
            maps: MapMetrics::new(MapScore { rel_error: 0.2, coverage: 0.5 }, None),
        };
        let v = crate::report::metrics_of(&m);
        assert_eq!(v.len(), 29);
        assert_eq!(v["lors"], serde_json::json!(10));
        assert_eq!(v["location_rms_3d_mm"], serde_json::json!(0.4));
        assert_eq!(v["velocity_mean_speed_rel_error"], serde_json::Value::Null);
        assert!(!v.contains_key("map_rz_rel_error") && !v.contains_key("good_fraction_estimated"));
    }

    #[test]
    fn map_error_is_relative_over_common_cells() {
        let g = Grid { plane: Plane::Xz, lo: [0.0, 0.0], cell: [1.0, 1.0], n: [2, 2] };
        let mut truth = VelocityMap::new(g);
        let mut meas = VelocityMap::new(g);
        for (x, z) in [(0.5, 0.5), (1.5, 0.5), (0.5, 1.5)] {
            truth.add([x, 0.0, z], [0.0, 0.0, 1.0], 1.0);
        }
        for _ in 0..3 {
            meas.add([0.5, 0.0, 0.5], [0.0, 0.0, 1.1], 1.0);
            meas.add([1.5, 0.0, 1.5], [0.0, 0.0, 5.0], 1.0);
        }
        meas.add([1.5, 0.0, 0.5], [0.0, 0.0, 1.0], 1.0);
        let s = map_error(&meas, &truth, 3);
        // one common cell with 3 samples: |1.1 - 1| / 1; 1 of 3 truth cells covered
        assert!((s.rel_error - 0.1).abs() < 1e-12 && (s.coverage - 1.0 / 3.0).abs() < 1e-12, "{s:?}");
    }
}
