//! True tracer trajectories (docs/pept.md, Ground truth): sampled
//! positions (m) and velocities (m/s) with cubic Hermite interpolation in
//! continuous time, split into segments (a long measurement chains the
//! trajectories of several particles, one segment each), their CSV form,
//! and the analytic paths of `spoutlab pept synth`.

use super::lor::{header_time_unit, TimeUnit};
use crate::error::InputError;
use crate::io::table::{self, fmt::Fixed, TableWriter};
use anyhow::Result;
use std::path::Path;

/// Columns of a truth trajectory file.
const TRUTH_HEADER: [&str; 9] = ["t_ms", "x_mm", "y_mm", "z_mm", "vx_mm_s", "vy_mm_s", "vz_mm_s", "segment", "particle_id"];

/// A sampled trajectory. Samples are time-ordered; `segment[k]` changes
/// where one chained particle's trajectory ends and the next begins (the
/// position jumps there; interpolation never crosses a join).
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// s
    pub t: Vec<f64>,
    /// m
    pub pos: Vec<[f64; 3]>,
    /// m/s
    pub vel: Vec<[f64; 3]>,
    pub segment: Vec<u32>,
    /// Simulated particle id of each segment (or 0 for analytic paths).
    pub particle: Vec<u32>,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.t.len()
    }
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    pub fn push(&mut self, t: f64, pos: [f64; 3], vel: [f64; 3], segment: u32, particle: u32) {
        self.t.push(t);
        self.pos.push(pos);
        self.vel.push(vel);
        self.segment.push(segment);
        self.particle.push(particle);
    }

    /// Index k with t[k] <= t < t[k+1] inside one segment.
    fn bracket(&self, t: f64) -> Option<usize> {
        let n = self.t.len();
        if n < 2 || t < self.t[0] || t > self.t[n - 1] {
            return None;
        }
        let k = self.t.partition_point(|&x| x <= t).saturating_sub(1).min(n - 2);
        if self.segment[k] != self.segment[k + 1] {
            // in the gap at a join: the tracer is between two particles' paths
            return None;
        }
        Some(k)
    }

    /// Position (m) and velocity (m/s) at time `t`, cubic Hermite between
    /// samples (exact for motion with constant acceleration between them).
    pub fn state(&self, t: f64) -> Option<([f64; 3], [f64; 3])> {
        let k = self.bracket(t)?;
        let h = self.t[k + 1] - self.t[k];
        if h <= 0.0 {
            return Some((self.pos[k], self.vel[k]));
        }
        let s = (t - self.t[k]) / h;
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        let d00 = (6.0 * s2 - 6.0 * s) / h;
        let d10 = 3.0 * s2 - 4.0 * s + 1.0;
        let d01 = (-6.0 * s2 + 6.0 * s) / h;
        let d11 = 3.0 * s2 - 2.0 * s;
        let (p0, p1, v0, v1) = (self.pos[k], self.pos[k + 1], self.vel[k], self.vel[k + 1]);
        let mut p = [0.0; 3];
        let mut v = [0.0; 3];
        for a in 0..3 {
            p[a] = h00 * p0[a] + h10 * h * v0[a] + h01 * p1[a] + h11 * h * v1[a];
            v[a] = d00 * p0[a] + d10 * v0[a] + d01 * p1[a] + d11 * v1[a];
        }
        Some((p, v))
    }

    /// Segment id at time t (the sample at or before t).
    pub fn segment_at(&self, t: f64) -> Option<u32> {
        if self.t.is_empty() || t < self.t[0] {
            return None;
        }
        let k = self.t.partition_point(|&x| x <= t).saturating_sub(1);
        Some(self.segment[k])
    }

    /// Times where one segment ends and the next starts: (end of the old, start of the new), s.
    pub fn joins(&self) -> Vec<(f64, f64)> {
        (1..self.t.len()).filter(|&k| self.segment[k] != self.segment[k - 1]).map(|k| (self.t[k - 1], self.t[k])).collect()
    }

    /// Write as CSV: t_ms,x_mm,y_mm,z_mm (4 decimals), vx_mm_s,vy_mm_s,vz_mm_s
    /// (3 decimals), segment, particle_id.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let mut w = TableWriter::create(path)?;
        w.header(TRUTH_HEADER)?;
        let mm = |v: f64| Fixed::<4>(v * 1e3);
        let mm_s = |v: f64| Fixed::<3>(v * 1e3);
        for k in 0..self.len() {
            let (p, v) = (self.pos[k], self.vel[k]);
            w.row(&(mm(self.t[k]), mm(p[0]), mm(p[1]), mm(p[2]), mm_s(v[0]), mm_s(v[1]), mm_s(v[2]), self.segment[k], self.particle[k]))?;
        }
        w.finish()
    }

    /// Fill missing (NaN) velocities from central differences of the
    /// positions inside a segment (one-sided at its ends; 0 for a lone sample).
    fn fill_velocities(&mut self) {
        let n = self.len();
        for k in 0..n {
            if self.vel[k][0].is_nan() {
                let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
                let dt = self.t[b] - self.t[a];
                self.vel[k] = if dt > 0.0 && self.segment[a] == self.segment[b] {
                    [(self.pos[b][0] - self.pos[a][0]) / dt, (self.pos[b][1] - self.pos[a][1]) / dt, (self.pos[b][2] - self.pos[a][2]) / dt]
                } else {
                    [0.0; 3]
                };
            }
        }
    }
}

/// Read a truth trajectory CSV: columns t, x, y, z (mm; t in the header's
/// unit `t_ms`/`t_s`, else `unit`), then optional vx, vy, vz (mm/s),
/// segment and particle id. A `pept` library style `<prefix>_truth.csv`
/// (t,x,y,z in s and mm) reads with `unit = S`. Missing velocities are taken
/// from finite differences.
pub fn read_truth(path: &Path, unit: TimeUnit) -> Result<Trajectory, InputError> {
    let tab = table::read_numeric(path, 4, None)?;
    let ts = header_time_unit(&tab.header, unit).to_s();
    let mut tr = Trajectory::default();
    for (r, &ln) in tab.rows.iter().zip(&tab.lines) {
        let t = r[0] * ts;
        if tr.t.last().is_some_and(|&last| t < last) {
            return Err(InputError::new(path, format!("line {ln}, column 1"), "time goes backwards"));
        }
        let v = if r.len() >= 7 { [r[4] * 1e-3, r[5] * 1e-3, r[6] * 1e-3] } else { [f64::NAN; 3] };
        let seg = if r.len() >= 8 { r[7] as u32 } else { 0 };
        let pid = if r.len() >= 9 { r[8] as u32 } else { 0 };
        tr.push(t, [r[1] * 1e-3, r[2] * 1e-3, r[3] * 1e-3], v, seg, pid);
    }
    if tr.is_empty() {
        return Err(InputError::new(path, "", "no rows"));
    }
    tr.fill_velocities();
    Ok(tr)
}

/// Analytic tracer paths (camera frame, centre of the field of view at the
/// origin, y between the heads), SI units.
#[derive(Debug, Clone)]
pub enum AnalyticPath {
    /// Circle of `radius` (m) about `centre` in the x-y plane at `freq` rev/s.
    Circle { centre: [f64; 3], radius: f64, freq: f64 },
    /// Straight line from `from` to `to` (m) over `duration` s.
    Line { from: [f64; 3], to: [f64; 3], duration: f64 },
    /// Circle in x-y plus constant rise: `pitch` m per revolution, starting at z = z0.
    Helix { centre: [f64; 3], radius: f64, freq: f64, pitch: f64 },
    /// Fixed point (m).
    Static { at: [f64; 3] },
}

impl AnalyticPath {
    /// Position (m) and velocity (m/s) at t (s).
    pub fn state(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        use std::f64::consts::PI;
        match *self {
            AnalyticPath::Circle { centre, radius, freq } => {
                let w = 2.0 * PI * freq;
                let (s, c) = (w * t).sin_cos();
                ([centre[0] + radius * c, centre[1] + radius * s, centre[2]], [-radius * w * s, radius * w * c, 0.0])
            }
            AnalyticPath::Helix { centre, radius, freq, pitch } => {
                let w = 2.0 * PI * freq;
                let (s, c) = (w * t).sin_cos();
                ([centre[0] + radius * c, centre[1] + radius * s, centre[2] + pitch * freq * t], [-radius * w * s, radius * w * c, pitch * freq])
            }
            AnalyticPath::Line { from, to, duration } => {
                let f = (t / duration).clamp(0.0, 1.0);
                let v = [(to[0] - from[0]) / duration, (to[1] - from[1]) / duration, (to[2] - from[2]) / duration];
                ([from[0] + f * (to[0] - from[0]), from[1] + f * (to[1] - from[1]), from[2] + f * (to[2] - from[2])], v)
            }
            AnalyticPath::Static { at } => (at, [0.0; 3]),
        }
    }

    /// Sample the path every `dt` s over [0, duration] into a trajectory.
    pub fn sample(&self, duration: f64, dt: f64) -> Trajectory {
        let n = (duration / dt).ceil() as usize;
        let mut tr = Trajectory::default();
        for k in 0..=n {
            let t = (k as f64 * dt).min(duration);
            let (p, v) = self.state(t);
            tr.push(t, p, v, 0, 0);
        }
        tr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_state_is_exact_for_constant_acceleration_and_stops_at_joins() {
        // x = 0.3 t + 2 t^2 (a = 4 m/s^2), sampled every 10 ms in two segments
        let mut tr = Trajectory::default();
        for k in 0..20 {
            let t = k as f64 * 0.01;
            let seg = u32::from(k >= 10);
            tr.push(t, [0.3 * t + 2.0 * t * t, 0.0, 0.0], [0.3 + 4.0 * t, 0.0, 0.0], seg, 7);
        }
        let t = 0.0437;
        let (p, v) = tr.state(t).unwrap();
        assert!((p[0] - (0.3 * t + 2.0 * t * t)).abs() < 1e-14);
        assert!((v[0] - (0.3 + 4.0 * t)).abs() < 1e-12);
        assert!(tr.state(0.095).is_none(), "between segments");
        assert_eq!(tr.joins(), vec![(0.09, 0.1)]);
        assert_eq!(tr.segment_at(0.15), Some(1));
    }

    #[test]
    fn truth_file_round_trip_and_velocities_from_differences() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("truth.csv");
        let tr = AnalyticPath::Line { from: [0.0; 3], to: [0.1, 0.0, 0.2], duration: 1.0 }.sample(1.0, 0.1);
        tr.write_csv(&p).unwrap();
        let back = read_truth(&p, TimeUnit::S).unwrap();
        assert_eq!(back.len(), 11);
        assert!((back.vel[3][2] - 0.2).abs() < 1e-9 && (back.t[10] - 1.0).abs() < 1e-12);
        std::fs::write(&p, "t_s,x,y,z\n0,0,0,0\n0.5,10,0,0\n1,20,0,0\n").unwrap();
        let back = read_truth(&p, TimeUnit::Ms).unwrap();
        assert!((back.vel[1][0] - 0.02).abs() < 1e-15 && (back.vel[0][0] - 0.02).abs() < 1e-15);
        std::fs::write(&p, "t,x,y,z\n1,0,0,0\n0.5,10,0,0\n").unwrap();
        assert!(read_truth(&p, TimeUnit::Ms).unwrap_err().to_string().ends_with("line 3, column 1: time goes backwards"));
    }
}
