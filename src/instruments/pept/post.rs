//! Post-processing of located positions: removal of the readings around
//! field-of-view exits and returns, cubic smoothing spline in time
//! ([`super::spline`]), and velocity by linear least-squares regression over
//! 6 consecutive positions [5.1] (instruments.md, PEPT, Analysis).

use super::birmingham::Location;
use super::spline;
use serde::Serialize;

/// Settings of [`build_track`].
#[derive(Debug, Clone)]
pub struct TrackOpts {
    /// A time step between consecutive locations longer than this many
    /// median steps is a field-of-view exit (the tracer left, the line rate dropped).
    pub gap_factor: f64,
    /// Locations dropped just before an exit and just after a return.
    pub drop: usize,
    /// Smooth positions with the spline before the regression.
    pub spline: bool,
    /// Chi-square target of the spline per point (Reinsch's S / n), 1 by default.
    pub spline_s_per_point: f64,
    /// Points per velocity regression [5.1] (6).
    pub window: usize,
    /// Times where chained trajectories join (s); tracks never span one and a
    /// location whose sample straddles one is dropped.
    pub joins: Vec<f64>,
}

impl Default for TrackOpts {
    fn default() -> Self {
        TrackOpts { gap_factor: 3.0, drop: 2, spline: true, spline_s_per_point: 1.0, window: 6, joins: Vec::new() }
    }
}

/// One kept position of the track.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TrackPoint {
    /// s
    pub t: f64,
    /// Located position, m.
    pub raw: [f64; 3],
    /// Smoothed position (spline), m (= raw without spline).
    pub pos: [f64; 3],
    /// Duration this point stands for (half the steps to its neighbours), s.
    pub dt: f64,
    pub segment: u32,
}

/// A velocity from one regression window [5.1].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct VelocitySample {
    /// Mean time of the window, s.
    pub t: f64,
    /// Mean position of the window (the cell it is assigned to), m.
    pub pos: [f64; 3],
    /// Slope of the linear least-squares fit, m/s.
    pub vel: [f64; 3],
    /// Time step at the window's centre (its weight in time averages), s.
    pub dt: f64,
    pub segment: u32,
}

#[derive(Debug, Clone, Default)]
pub struct Track {
    pub points: Vec<TrackPoint>,
    pub velocities: Vec<VelocitySample>,
    /// Locations removed at exits/returns and straddling joins.
    pub removed_fov: usize,
    pub removed_invalid: usize,
    pub exits: usize,
    /// Noise estimate per axis used by the spline, m.
    pub sigma: [f64; 3],
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = v.len() / 2;
    v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    v[k]
}

/// Linear least-squares slope and mean of y against t [5.1].
pub fn regression(t: &[f64], y: &[f64]) -> (f64, f64) {
    let n = t.len() as f64;
    let tm = t.iter().sum::<f64>() / n;
    let ym = y.iter().sum::<f64>() / n;
    let (mut stt, mut sty) = (0.0, 0.0);
    for (a, b) in t.iter().zip(y) {
        stt += (a - tm) * (a - tm);
        sty += (a - tm) * (b - ym);
    }
    (if stt > 0.0 { sty / stt } else { 0.0 }, ym)
}

/// Velocities from sliding windows of `w` consecutive points of each segment [5.1].
pub fn regression_velocities(points: &[TrackPoint], w: usize) -> Vec<VelocitySample> {
    let mut out = Vec::new();
    let mut s = 0;
    while s < points.len() {
        let mut e = s;
        while e < points.len() && points[e].segment == points[s].segment {
            e += 1;
        }
        let seg = &points[s..e];
        if seg.len() >= w && w >= 2 {
            for k in 0..=seg.len() - w {
                let win = &seg[k..k + w];
                let t: Vec<f64> = win.iter().map(|p| p.t).collect();
                let mut vel = [0.0; 3];
                let mut pos = [0.0; 3];
                for a in 0..3 {
                    let y: Vec<f64> = win.iter().map(|p| p.pos[a]).collect();
                    let (v, m) = regression(&t, &y);
                    vel[a] = v;
                    pos[a] = m;
                }
                let c = w / 2;
                let dt = win[c].t - win[c - 1].t;
                out.push(VelocitySample { t: t.iter().sum::<f64>() / w as f64, pos, vel, dt, segment: win[0].segment });
            }
        }
        s = e;
    }
    out
}

/// From locations to a track: drop rejected locations and those at
/// field-of-view exits/returns, split into segments at gaps and joins,
/// smooth each segment with the spline, and compute regression velocities.
pub fn build_track(locs: &[Location], o: &TrackOpts) -> Track {
    let mut tr = Track::default();
    let mut kept: Vec<&Location> = Vec::with_capacity(locs.len());
    for l in locs {
        if !l.valid {
            tr.removed_invalid += 1;
            continue;
        }
        if o.joins.iter().any(|&j| j > l.t_first && j <= l.t_last) {
            tr.removed_fov += 1;
            continue;
        }
        kept.push(l);
    }
    kept.sort_by(|a, b| a.t.total_cmp(&b.t));
    if kept.is_empty() {
        return tr;
    }
    let dts: Vec<f64> = kept.windows(2).map(|w| w[1].t - w[0].t).collect();
    let dt_med = median(dts.clone());
    let dur_med = median(kept.iter().map(|l| l.t_last - l.t_first).collect());
    // break kinds between k and k+1: 0 none, 1 gap (exit/return), 2 join
    let n = kept.len();
    let mut brk = vec![0u8; n.saturating_sub(1)];
    for k in 0..n.saturating_sub(1) {
        if o.joins.iter().any(|&j| j > kept[k].t && j <= kept[k + 1].t) {
            brk[k] = 2;
        } else if dts[k] > o.gap_factor * dt_med {
            brk[k] = 1;
        }
    }
    let mut drop = vec![false; n];
    for k in 0..n {
        // a sample that took much longer than usual: the tracer was partly out of view
        if kept[k].t_last - kept[k].t_first > o.gap_factor * dur_med {
            drop[k] = true;
        }
    }
    for k in 0..brk.len() {
        if brk[k] == 1 {
            tr.exits += 1;
            for j in 0..o.drop {
                if k >= j {
                    drop[k - j] = true;
                }
                if k + 1 + j < n {
                    drop[k + 1 + j] = true;
                }
            }
        }
    }
    let mut seg = 0u32;
    for k in 0..n {
        if k > 0 && brk[k - 1] != 0 {
            seg += 1;
        }
        if drop[k] {
            tr.removed_fov += 1;
            continue;
        }
        tr.points.push(TrackPoint { t: kept[k].t, raw: kept[k].pos, pos: kept[k].pos, dt: 0.0, segment: seg });
    }
    // drop duplicate times inside a segment (the spline needs increasing knots)
    tr.points.dedup_by(|b, a| a.segment == b.segment && b.t - a.t <= 1e-12);
    // time weights
    let m = tr.points.len();
    for k in 0..m {
        let same_prev = k > 0 && tr.points[k - 1].segment == tr.points[k].segment;
        let same_next = k + 1 < m && tr.points[k + 1].segment == tr.points[k].segment;
        let left = if same_prev { 0.5 * (tr.points[k].t - tr.points[k - 1].t) } else { f64::NAN };
        let right = if same_next { 0.5 * (tr.points[k + 1].t - tr.points[k].t) } else { f64::NAN };
        tr.points[k].dt = match (left.is_nan(), right.is_nan()) {
            (false, false) => left + right,
            (false, true) => 2.0 * left,
            (true, false) => 2.0 * right,
            (true, true) => {
                if dt_med.is_finite() {
                    dt_med
                } else {
                    0.0
                }
            }
        };
    }
    // noise per axis from third differences inside segments
    for a in 0..3 {
        let mut d3 = Vec::new();
        for w in tr.points.windows(4) {
            if w[0].segment == w[3].segment {
                d3.push((w[3].raw[a] - 3.0 * w[2].raw[a] + 3.0 * w[1].raw[a] - w[0].raw[a]).abs());
            }
        }
        tr.sigma[a] = if d3.len() >= 5 { 1.4826 * median(d3) / 20f64.sqrt() } else { f64::NAN };
    }
    if o.spline {
        let mut s = 0;
        while s < m {
            let mut e = s;
            while e < m && tr.points[e].segment == tr.points[s].segment {
                e += 1;
            }
            if e - s >= 4 {
                let t: Vec<f64> = tr.points[s..e].iter().map(|p| p.t).collect();
                for a in 0..3 {
                    if tr.sigma[a].is_nan() || tr.sigma[a] <= 0.0 {
                        continue;
                    }
                    let y: Vec<f64> = tr.points[s..e].iter().map(|p| p.raw[a]).collect();
                    let sig = vec![tr.sigma[a]; y.len()];
                    let sp = spline::smooth(&t, &y, &sig, o.spline_s_per_point * y.len() as f64);
                    for (k, p) in tr.points[s..e].iter_mut().enumerate() {
                        p.pos[a] = sp.g[k];
                    }
                }
            }
            s = e;
        }
    }
    tr.velocities = regression_velocities(&tr.points, o.window);
    tr
}
