//! Scoring PEPT results against the true trajectory with the crate's one
//! metrics library ([`crate::score`]): location error per axis and 3D,
//! velocity error.

use super::birmingham::Location;
use super::post::VelocitySample;
use super::track::Trajectory;
use crate::score::{error_stats, ErrorStats};
use serde::Serialize;
use std::collections::BTreeMap;

/// Location error against the truth, mm.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct LocationScore {
    pub n: usize,
    pub bias_mm: [f64; 3],
    pub rms_mm: [f64; 3],
    pub rms_3d_mm: f64,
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

/// Velocity error against the truth at each window's mean time.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct VelocityScore {
    pub n: usize,
    pub rms_mm_s: [f64; 3],
    pub bias_mm_s: [f64; 3],
    /// RMS of |v - v_true|, mm/s.
    pub rms_3d_mm_s: f64,
    /// Mean measured speed over mean true speed, minus 1.
    pub mean_speed_rel_error: f64,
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

/// Flatten a location score into report metrics under `prefix`.
#[allow(clippy::needless_range_loop)]
pub fn location_metrics(prefix: &str, s: &LocationScore, out: &mut BTreeMap<String, f64>) {
    let ax = ["x", "y", "z"];
    for a in 0..3 {
        out.insert(format!("{prefix}bias_{}_mm", ax[a]), s.bias_mm[a]);
        out.insert(format!("{prefix}rms_{}_mm", ax[a]), s.rms_mm[a]);
    }
    out.insert(format!("{prefix}rms_3d_mm"), s.rms_3d_mm);
    out.insert(format!("{prefix}median_3d_mm"), s.median_3d_mm);
    out.insert(format!("{prefix}p95_3d_mm"), s.p95_3d_mm);
    out.insert(format!("{prefix}scored"), s.n as f64);
}
