//! Post-processing of located positions (docs/pept.md, Post-processing):
//! removal of the readings around field-of-view exits and returns, cubic
//! smoothing spline in time ([`super::spline`]), and velocity by linear
//! least-squares regression over 6 consecutive positions [5.1],
//! v = sum (t_i - t_m)(x_i - x_m) / sum (t_i - t_m)^2.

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

/// Break between two consecutive kept locations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Break {
    None,
    /// A gap longer than `gap_factor` median steps: the tracer left the field of view.
    Exit,
    /// A join of chained trajectories.
    Join,
}

/// The valid locations whose sample does not straddle a join, in time
/// order; counts the others into `tr`.
fn usable<'a>(locs: &'a [Location], joins: &[f64], tr: &mut Track) -> Vec<&'a Location> {
    let mut kept: Vec<&Location> = Vec::with_capacity(locs.len());
    for l in locs {
        if !l.valid {
            tr.removed_invalid += 1;
            continue;
        }
        if joins.iter().any(|&j| j > l.t_first && j <= l.t_last) {
            tr.removed_fov += 1;
            continue;
        }
        kept.push(l);
    }
    kept.sort_by(|a, b| a.t.total_cmp(&b.t));
    kept
}

/// Which locations to drop: samples that lasted over `gap_factor` median
/// durations (the tracer was partly out of view), and `drop` readings either
/// side of each exit; counts the exits into `tr`.
fn dropped(kept: &[&Location], brk: &[Break], o: &TrackOpts, tr: &mut Track) -> Vec<bool> {
    let n = kept.len();
    let dur_med = median(kept.iter().map(|l| l.t_last - l.t_first).collect());
    let mut drop: Vec<bool> = kept.iter().map(|l| l.t_last - l.t_first > o.gap_factor * dur_med).collect();
    for (k, b) in brk.iter().enumerate() {
        if *b == Break::Exit {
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
    drop
}

/// Time each point stands for: half the steps to its neighbours in the
/// same segment (twice the one step at a segment's end; `dt_fallback` for a
/// lone point).
fn time_weights(points: &mut [TrackPoint], dt_fallback: f64) {
    let m = points.len();
    for k in 0..m {
        let same_prev = k > 0 && points[k - 1].segment == points[k].segment;
        let same_next = k + 1 < m && points[k + 1].segment == points[k].segment;
        let left = if same_prev { 0.5 * (points[k].t - points[k - 1].t) } else { f64::NAN };
        let right = if same_next { 0.5 * (points[k + 1].t - points[k].t) } else { f64::NAN };
        points[k].dt = match (left.is_nan(), right.is_nan()) {
            (false, false) => left + right,
            (false, true) => 2.0 * left,
            (true, false) => 2.0 * right,
            (true, true) => dt_fallback,
        };
    }
}

/// Noise standard deviation per axis from third differences inside
/// segments (robust MAD estimate, as [`spline::noise_sigma`]); NaN with
/// fewer than 5 differences.
fn noise_per_axis(points: &[TrackPoint]) -> [f64; 3] {
    let mut sigma = [f64::NAN; 3];
    for (a, s) in sigma.iter_mut().enumerate() {
        let d3: Vec<f64> = points
            .windows(4)
            .filter(|w| w[0].segment == w[3].segment)
            .map(|w| (w[3].raw[a] - 3.0 * w[2].raw[a] + 3.0 * w[1].raw[a] - w[0].raw[a]).abs())
            .collect();
        if d3.len() >= 5 {
            *s = 1.4826 * median(d3) / 20f64.sqrt();
        }
    }
    sigma
}

/// Smooth each segment of 4 or more points with the spline, per axis with a
/// known noise, at chi-square target `s_per_point` x points.
fn smooth_segments(points: &mut [TrackPoint], sigma: [f64; 3], s_per_point: f64) {
    let m = points.len();
    let mut s = 0;
    while s < m {
        let mut e = s;
        while e < m && points[e].segment == points[s].segment {
            e += 1;
        }
        if e - s >= 4 {
            let t: Vec<f64> = points[s..e].iter().map(|p| p.t).collect();
            for (a, &sig_a) in sigma.iter().enumerate() {
                if sig_a.is_nan() || sig_a <= 0.0 {
                    continue;
                }
                let y: Vec<f64> = points[s..e].iter().map(|p| p.raw[a]).collect();
                let sig = vec![sig_a; y.len()];
                let sp = spline::smooth(&t, &y, &sig, s_per_point * y.len() as f64);
                for (k, p) in points[s..e].iter_mut().enumerate() {
                    p.pos[a] = sp.g[k];
                }
            }
        }
        s = e;
    }
}

/// From locations to a track: drop rejected locations and those at
/// field-of-view exits/returns, split into segments at gaps and joins,
/// smooth each segment with the spline, and compute regression velocities.
pub fn build_track(locs: &[Location], o: &TrackOpts) -> Track {
    let mut tr = Track::default();
    let kept = usable(locs, &o.joins, &mut tr);
    if kept.is_empty() {
        return tr;
    }
    let dts: Vec<f64> = kept.windows(2).map(|w| w[1].t - w[0].t).collect();
    let dt_med = median(dts.clone());
    let brk: Vec<Break> = kept
        .windows(2)
        .zip(&dts)
        .map(|(w, &dt)| {
            if o.joins.iter().any(|&j| j > w[0].t && j <= w[1].t) {
                Break::Join
            } else if dt > o.gap_factor * dt_med {
                Break::Exit
            } else {
                Break::None
            }
        })
        .collect();
    let drop = dropped(&kept, &brk, o, &mut tr);
    let mut seg = 0u32;
    for (k, l) in kept.iter().enumerate() {
        if k > 0 && brk[k - 1] != Break::None {
            seg += 1;
        }
        if drop[k] {
            tr.removed_fov += 1;
            continue;
        }
        tr.points.push(TrackPoint { t: l.t, raw: l.pos, pos: l.pos, dt: 0.0, segment: seg });
    }
    // duplicate times inside a segment go (the spline needs increasing knots)
    tr.points.dedup_by(|b, a| a.segment == b.segment && b.t - a.t <= 1e-12);
    time_weights(&mut tr.points, if dt_med.is_finite() { dt_med } else { 0.0 });
    tr.sigma = noise_per_axis(&tr.points);
    if o.spline {
        smooth_segments(&mut tr.points, tr.sigma, o.spline_s_per_point);
    }
    tr.velocities = regression_velocities(&tr.points, o.window);
    tr
}
