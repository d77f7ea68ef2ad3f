//! The Birmingham method (Parker et al. 1993; docs/pept.md, Birmingham
//! method) for locating a PEPT tracer:
//! split the LoRs into samples of N lines (with an overlap), find the point
//! of least summed squared distance to the lines of a sample, discard the
//! furthest lines and refit until a fraction f_opt of them remains; the
//! location time is the mean time of the lines kept.
//!
//! The point minimising sum_i |P_i (x - a_i)|^2, P_i = I - u_i u_i^T (u_i the
//! unit direction, a_i a point of line i), solves (sum P_i) x = sum P_i a_i.
//! Trimming: the kept set shrinks geometrically (to 80 % per step) down to
//! h = round(f_opt N) lines, then concentration steps (re-select the h lines
//! nearest to the current point among all N, refit) run until the trimmed
//! sum of squares stops decreasing: a least-trimmed-squares solution, so the
//! result does not depend on the order in which lines were discarded.
//!
//! Error estimate: Cov(x) = s^2 (sum P_i)^-1 over the kept lines, with
//! s^2 = sum d_i^2 / (2h - 3) / c(q) the residual variance per transverse
//! degree of freedom, corrected for the trimming of a Rayleigh distance
//! distribution to its q-quantile, c(q) = [1 - (1-q)(1 - ln(1-q))] / q,
//! q = f_opt / g (g the good-line fraction when known, else 1);
//! error = sqrt(trace Cov). Samples are processed in parallel (rayon) and
//! collected in order, so the output does not depend on the thread count.

use super::lor::Lor;
use rayon::prelude::*;
use serde::Serialize;

/// A line prepared for fitting (SI): point `a`, unit direction `u`, u.a, time.
#[derive(Debug, Clone, Copy)]
pub struct Line {
    pub a: [f64; 3],
    pub u: [f64; 3],
    pub ua: f64,
    pub t: f64,
}

impl Line {
    pub fn from_lor(l: &Lor) -> Line {
        let a = [0.5 * (l.p1[0] + l.p2[0]), 0.5 * (l.p1[1] + l.p2[1]), 0.5 * (l.p1[2] + l.p2[2])];
        let d = [l.p2[0] - l.p1[0], l.p2[1] - l.p1[1], l.p2[2] - l.p1[2]];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let u = [d[0] / n, d[1] / n, d[2] / n];
        Line { a, u, ua: u[0] * a[0] + u[1] * a[1] + u[2] * a[2], t: l.t }
    }

    /// Squared distance from x to the line, m^2.
    #[inline(always)]
    pub fn dist2(&self, x: &[f64; 3]) -> f64 {
        let w = [x[0] - self.a[0], x[1] - self.a[1], x[2] - self.a[2]];
        let wu = w[0] * self.u[0] + w[1] * self.u[1] + w[2] * self.u[2];
        (w[0] * w[0] + w[1] * w[1] + w[2] * w[2] - wu * wu).max(0.0)
    }
}

pub fn prepare(lors: &[Lor]) -> Vec<Line> {
    lors.par_iter().with_min_len(4096).map(Line::from_lor).collect()
}

/// One tracer location (SI).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Location {
    /// Mean time of the lines kept, s.
    pub t: f64,
    pub pos: [f64; 3],
    /// Error estimate sqrt(trace Cov), m.
    pub error: f64,
    /// Lines kept.
    pub n_used: u32,
    /// Time of the sample's first and last line, s.
    pub t_first: f64,
    pub t_last: f64,
    /// False when rejected (degenerate fit or error above the limit).
    pub valid: bool,
}

/// Sum over lines of P_i (6 unique entries) and P_i a_i.
#[inline]
fn accumulate(lines: &[Line], idx: impl Iterator<Item = u32>) -> ([f64; 6], [f64; 3], usize) {
    let (mut s, mut b, mut n) = ([0.0f64; 6], [0.0f64; 3], 0usize);
    for i in idx {
        let l = &lines[i as usize];
        let u = l.u;
        s[0] += u[0] * u[0];
        s[1] += u[0] * u[1];
        s[2] += u[0] * u[2];
        s[3] += u[1] * u[1];
        s[4] += u[1] * u[2];
        s[5] += u[2] * u[2];
        b[0] += l.a[0] - u[0] * l.ua;
        b[1] += l.a[1] - u[1] * l.ua;
        b[2] += l.a[2] - u[2] * l.ua;
        n += 1;
    }
    let nf = n as f64;
    ([nf - s[0], -s[1], -s[2], nf - s[3], -s[4], nf - s[5]], b, n)
}

/// Inverse of the symmetric matrix [a0 a1 a2; a1 a3 a4; a2 a4 a5], or None when near-singular.
#[inline]
fn inv3(a: &[f64; 6]) -> Option<[f64; 6]> {
    let c00 = a[3] * a[5] - a[4] * a[4];
    let c01 = a[2] * a[4] - a[1] * a[5];
    let c02 = a[1] * a[4] - a[2] * a[3];
    let det = a[0] * c00 + a[1] * c01 + a[2] * c02;
    let tr = a[0] + a[3] + a[5];
    if !(det.is_finite() && det > 1e-12 * tr * tr * tr) {
        return None;
    }
    let c11 = a[0] * a[5] - a[2] * a[2];
    let c12 = a[1] * a[2] - a[0] * a[4];
    let c22 = a[0] * a[3] - a[1] * a[1];
    let id = 1.0 / det;
    Some([c00 * id, c01 * id, c02 * id, c11 * id, c12 * id, c22 * id])
}

#[inline]
fn solve(lines: &[Line], idx: &[(f64, u32)]) -> Option<([f64; 3], [f64; 6])> {
    let (a, b, _) = accumulate(lines, idx.iter().map(|p| p.1));
    let m = inv3(&a)?;
    let x = [m[0] * b[0] + m[1] * b[1] + m[2] * b[2], m[1] * b[0] + m[3] * b[1] + m[4] * b[2], m[2] * b[0] + m[4] * b[1] + m[5] * b[2]];
    Some((x, m))
}

/// Trimming consistency factor c(q) for Rayleigh distances (see module doc).
pub fn trim_factor(q: f64) -> f64 {
    if q >= 1.0 - 1e-12 {
        return 1.0;
    }
    let q = q.max(1e-6);
    (1.0 - (1.0 - q) * (1.0 - (1.0 - q).ln())) / q
}

/// Locate the tracer from one sample of lines, keeping `h` of them.
/// `q` is the expected fraction of the good lines that are kept (for the
/// error estimate). Returns the location and the squared distances of all
/// the sample's lines to it.
pub fn locate_sample(lines: &[Line], h: usize, q: f64, want_d2: bool) -> Option<(Location, Vec<f64>)> {
    let n = lines.len();
    let h = h.clamp(3, n);
    if n < 3 {
        return None;
    }
    let mut set: Vec<(f64, u32)> = (0..n as u32).map(|i| (0.0, i)).collect();
    let (mut x, mut minv) = solve(lines, &set)?;
    // progressive trimming
    let mut m = n;
    while m > h {
        let next = h.max((m as f64 * 0.8) as usize);
        for p in set.iter_mut().take(m) {
            p.0 = lines[p.1 as usize].dist2(&x);
        }
        set[..m].select_nth_unstable_by(next - 1, |a, b| a.0.total_cmp(&b.0));
        m = next;
        let r = solve(lines, &set[..m])?;
        x = r.0;
        minv = r.1;
    }
    // concentration steps over all lines
    let mut obj = f64::INFINITY;
    for _ in 0..20 {
        for (i, p) in set.iter_mut().enumerate() {
            *p = (lines[i].dist2(&x), i as u32);
        }
        if h < n {
            set.select_nth_unstable_by(h - 1, |a, b| a.0.total_cmp(&b.0));
        }
        let o: f64 = set[..h].iter().map(|p| p.0).sum();
        if o >= obj * (1.0 - 1e-12) {
            break;
        }
        obj = o;
        let r = solve(lines, &set[..h])?;
        x = r.0;
        minv = r.1;
    }
    // final residuals of the kept set at the final point
    let mut ss = 0.0;
    let mut tsum = 0.0;
    for p in &set[..h] {
        let l = &lines[p.1 as usize];
        ss += l.dist2(&x);
        tsum += l.t;
    }
    let s2 = ss / (2.0 * h as f64 - 3.0) / trim_factor(q);
    let err = (s2 * (minv[0] + minv[3] + minv[5])).sqrt();
    let loc = Location { t: tsum / h as f64, pos: x, error: err, n_used: h as u32, t_first: lines[0].t, t_last: lines[n - 1].t, valid: err.is_finite() };
    let d2 = if want_d2 { lines.iter().map(|l| l.dist2(&x)).collect() } else { Vec::new() };
    Some((loc, d2))
}

/// f_opt: a fixed fraction or estimated from the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fopt {
    Fixed(f64),
    Auto,
}

/// An f_opt that is neither a fraction in (0, 1] nor `auto`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FoptError {
    #[error("`{0}` is neither a number nor `auto`")]
    NotANumber(String),
    #[error("f_opt must lie in (0, 1], got {0}")]
    OutOfRange(f64),
}

impl Fopt {
    /// A fixed fraction of lines kept, in (0, 1].
    pub fn fixed(v: f64) -> Result<Fopt, FoptError> {
        if v > 0.0 && v <= 1.0 {
            Ok(Fopt::Fixed(v))
        } else {
            Err(FoptError::OutOfRange(v))
        }
    }
}

impl std::str::FromStr for Fopt {
    type Err = FoptError;
    fn from_str(s: &str) -> Result<Self, FoptError> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Fopt::Auto);
        }
        Fopt::fixed(s.parse().map_err(|_| FoptError::NotANumber(s.to_string()))?)
    }
}

/// `auto` or the fraction as given (`0.5`).
impl std::fmt::Display for Fopt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fopt::Auto => f.write_str("auto"),
            Fopt::Fixed(v) => write!(f, "{v}"),
        }
    }
}

/// Options of [`locate_all`].
#[derive(Debug, Clone, Copy)]
pub struct LocateOpts {
    pub sample: usize,
    pub overlap: usize,
    pub fopt: Fopt,
    /// Reject locations whose error estimate exceeds this (m); None: 5 x the median error.
    pub max_error: Option<f64>,
}

impl Default for LocateOpts {
    fn default() -> Self {
        LocateOpts { sample: 200, overlap: 0, fopt: Fopt::Fixed(0.5), max_error: None }
    }
}

/// What the data say about their good lines (automatic f_opt).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GoodFraction {
    /// Estimated fraction of lines that pass through the tracer.
    pub good_fraction: f64,
    /// Rayleigh scale of the good lines' distances to the location, m.
    pub sigma_m: f64,
    /// f_opt chosen from it.
    pub fopt: f64,
    pub samples_used: usize,
}

/// Fraction of the good lines kept by the automatic f_opt: it trims the
/// good lines' Rayleigh distance distribution at its 95 % quantile (2.45
/// sigma), where lines carry little information and randoms start to mix
/// in; the binomial scatter of the good count per sample is subtracted too
/// (see [`estimate_good_fraction`]).
pub const AUTO_KEEP: f64 = 0.95;

/// Estimate the good-line fraction: locate up to 200 evenly spread samples
/// at f_opt 0.5 (robust to up to half the lines being bad), pool the
/// distances of all their lines to the location, and fit the mixture
/// p(d) = w Rayleigh(d; sigma) + (1 - w) 2 d / D^2 on [0, D], D = 8 sigma (bad
/// lines cross the small disc around the tracer uniformly, so their
/// distance density grows linearly) by expectation-maximisation. The good
/// fraction is w times the share of lines inside D.
pub fn estimate_good_fraction(lines: &[Line], sample: usize, overlap: usize) -> Option<GoodFraction> {
    let starts = sample_starts(lines.len(), sample, overlap);
    if starts.is_empty() {
        return None;
    }
    let take = starts.len().min(200);
    let picks: Vec<usize> = (0..take).map(|k| starts[k * starts.len() / take]).collect();
    let dists: Vec<Vec<f64>> = picks
        .par_iter()
        .map(|&s| locate_sample(&lines[s..s + sample], sample / 2, 1.0, true).map(|r| r.1.iter().map(|d| d.sqrt()).collect()).unwrap_or_default())
        .collect();
    let all: Vec<f64> = dists.into_iter().flatten().collect();
    // at most ~20 000 distances (a fixed stride) are plenty for two parameters
    let stride = all.len().div_ceil(20_000).max(1);
    let mut d: Vec<f64> = all.into_iter().step_by(stride).collect();
    let total = d.len();
    if total < 20 {
        return None;
    }
    d.sort_by(|a, b| a.total_cmp(b));
    // start: the 25 % quantile is dominated by good lines; Rayleigh q25 = 0.7585 sigma
    let mut sigma = (d[total / 4] / 0.7585).max(1e-9);
    let mut w = 0.5;
    for _ in 0..200 {
        let dmax = 8.0 * sigma;
        let nw = d.partition_point(|&x| x < dmax);
        if nw < 10 {
            break;
        }
        let (mut sr, mut srd2) = (0.0, 0.0);
        let s2 = sigma * sigma;
        for &x in &d[..nw] {
            let pt = w * x / s2 * (-x * x / (2.0 * s2)).exp();
            let pr = (1.0 - w) * 2.0 * x / (dmax * dmax);
            let r = if pt + pr > 0.0 { pt / (pt + pr) } else { 0.0 };
            sr += r;
            srd2 += r * x * x;
        }
        let w_new = (sr / nw as f64).clamp(1e-6, 1.0);
        let sig_new = (srd2 / (2.0 * sr.max(1e-300))).sqrt();
        let done = (w_new - w).abs() < 1e-6 && (sig_new - sigma).abs() < 1e-6 * sigma;
        w = w_new;
        sigma = sig_new.max(1e-9);
        if done {
            break;
        }
    }
    let nw = d.partition_point(|&x| x < 8.0 * sigma);
    let g = (w * nw as f64 / total as f64).clamp(0.0, 1.0);
    // keep 95 % of the expected good lines, less two binomial standard
    // deviations of their count per sample, so that a sample with fewer good
    // lines than average still keeps (almost) no bad ones
    let nf = sample as f64;
    let h = AUTO_KEEP * g * nf - 2.0 * (nf * g * (1.0 - g)).max(0.0).sqrt();
    let fopt = (h / nf).clamp(0.05, 1.0);
    Some(GoodFraction { good_fraction: g, sigma_m: sigma, fopt, samples_used: take })
}

/// First line of each sample of `sample` lines overlapping by `overlap`;
/// a last incomplete sample is dropped.
pub fn sample_starts(n: usize, sample: usize, overlap: usize) -> Vec<usize> {
    if sample == 0 || overlap >= sample || n < sample {
        return Vec::new();
    }
    let step = sample - overlap;
    (0..=(n - sample) / step).map(|k| k * step).collect()
}

/// Result of [`locate_all`].
#[derive(Debug, Clone)]
pub struct Located {
    pub locations: Vec<Location>,
    pub fopt: f64,
    pub auto: Option<GoodFraction>,
    pub max_error_m: f64,
}

/// Locate the tracer in every sample of the lines (parallel over samples).
pub fn locate_all(lines: &[Line], o: &LocateOpts) -> Located {
    let (fopt, auto) = match o.fopt {
        Fopt::Fixed(f) => (f, None),
        Fopt::Auto => match estimate_good_fraction(lines, o.sample, o.overlap) {
            Some(g) => (g.fopt, Some(g)),
            None => (0.5, None),
        },
    };
    let g = auto.map(|a| a.good_fraction.max(1e-3)).unwrap_or(1.0);
    let q = (fopt / g).min(1.0);
    let h = ((fopt * o.sample as f64).round() as usize).max(3);
    let starts = sample_starts(lines.len(), o.sample, o.overlap);
    let res: Vec<Option<Location>> = starts.par_iter().with_min_len(8).map(|&s| locate_sample(&lines[s..s + o.sample], h, q, false).map(|r| r.0)).collect();
    let mut locs: Vec<Location> = res.into_iter().flatten().collect();
    let max_error = o.max_error.unwrap_or_else(|| {
        let mut e: Vec<f64> = locs.iter().map(|l| l.error).filter(|e| e.is_finite()).collect();
        if e.is_empty() {
            return f64::INFINITY;
        }
        let k = e.len() / 2;
        e.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
        5.0 * e[k]
    });
    for l in locs.iter_mut() {
        l.valid = l.valid && l.error <= max_error;
    }
    Located { locations: locs, fopt, auto, max_error_m: max_error }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A unit vector of isotropic direction.
    fn direction(rng: &mut Xoshiro256PlusPlus) -> [f64; 3] {
        let z: f64 = 2.0 * rng.random::<f64>() - 1.0;
        let phi = std::f64::consts::TAU * rng.random::<f64>();
        let r = (1.0 - z * z).sqrt();
        [r * phi.cos(), r * phi.sin(), z]
    }

    fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    }

    fn unit(v: [f64; 3]) -> [f64; 3] {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / n, v[1] / n, v[2] / n]
    }

    /// A line whose closest point to `x0` is `x0 + offset`, the offset made
    /// of `g1, g2` along two unit vectors perpendicular to its direction
    /// (so its distance to `x0` is sqrt(g1^2 + g2^2)), built from two end
    /// points 0.3 m either side as a LoR.
    fn line_near(rng: &mut Xoshiro256PlusPlus, x0: [f64; 3], g1: f64, g2: f64, t: f64) -> Line {
        let u = direction(rng);
        let e1 = unit(cross(u, if u[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] }));
        let e2 = cross(u, e1);
        let c: Vec<f64> = (0..3).map(|a| x0[a] + g1 * e1[a] + g2 * e2[a]).collect();
        let p1 = [c[0] - 0.3 * u[0], c[1] - 0.3 * u[1], c[2] - 0.3 * u[2]];
        let p2 = [c[0] + 0.3 * u[0], c[1] + 0.3 * u[1], c[2] + 0.3 * u[2]];
        Line::from_lor(&Lor { t, p1, p2 })
    }

    fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
        rng.sample::<f64, _>(StandardNormal)
    }

    #[test]
    fn lines_through_a_point_with_outliers_give_the_point() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let x0 = [0.012, -0.034, 0.056];
        // 90 exact lines and 10 that miss the point by 20-60 mm, shuffled in time
        let mut lines: Vec<Line> = (0..100)
            .map(|k| {
                let miss = if k % 10 == 3 { 0.02 + 0.04 * rng.random::<f64>() } else { 0.0 };
                line_near(&mut rng, x0, miss, 0.0, k as f64 * 1e-4)
            })
            .collect();
        let (loc, d2) = locate_sample(&lines, 90, 1.0, true).unwrap();
        for (p, x) in loc.pos.iter().zip(x0) {
            assert!((p - x).abs() < 1e-12, "{:?} vs {x0:?}", loc.pos);
        }
        assert_eq!(loc.n_used, 90);
        assert!(loc.error < 1e-12, "exact lines: error estimate {}", loc.error);
        assert_eq!(d2.iter().filter(|d| **d > 1e-6).count(), 10, "the outliers are the far lines");
        assert!((loc.t - (0..100).filter(|k| k % 10 != 3).map(|k| k as f64 * 1e-4).sum::<f64>() / 90.0).abs() < 1e-15, "time of the kept lines");
        // without trimming the outliers pull the fit away
        let (all, _) = locate_sample(&lines, 100, 1.0, false).unwrap();
        assert!((0..3).map(|a| (all.pos[a] - x0[a]).powi(2)).sum::<f64>().sqrt() > 1e-4);
        // the result does not depend on the order of the lines
        lines.reverse();
        let (rev, _) = locate_sample(&lines, 90, 1.0, false).unwrap();
        for a in 0..3 {
            assert!((rev.pos[a] - loc.pos[a]).abs() < 1e-12);
        }
    }

    #[test]
    fn discard_iteration_keeps_the_fopt_fraction_nearest_the_point() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let x0 = [0.0, 0.01, -0.02];
        let sigma = 1e-3;
        let lines: Vec<Line> = (0..2000)
            .map(|k| {
                let (g1, g2) = if k % 5 == 0 {
                    (0.03 * (2.0 * rng.random::<f64>() - 1.0), 0.03 * (2.0 * rng.random::<f64>() - 1.0))
                } else {
                    (sigma * normal(&mut rng), sigma * normal(&mut rng))
                };
                line_near(&mut rng, x0, g1, g2, k as f64 * 1e-4)
            })
            .collect();
        for f in [0.3, 0.6, 0.75] {
            let res = locate_all(&lines, &LocateOpts { sample: 200, overlap: 50, fopt: Fopt::Fixed(f), max_error: None });
            assert_eq!(res.locations.len(), sample_starts(2000, 200, 50).len());
            let h = (f * 200.0f64).round() as usize;
            for (l, s) in res.locations.iter().zip(sample_starts(2000, 200, 50)) {
                assert_eq!(l.n_used as usize, h, "f_opt {f}");
                // a least-trimmed-squares fixed point: the fit of the h lines nearest to it is itself
                let sample = &lines[s..s + 200];
                let mut near: Vec<(f64, u32)> = sample.iter().enumerate().map(|(i, ln)| (ln.dist2(&l.pos), i as u32)).collect();
                near.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (x, _) = solve(sample, &near[..h]).unwrap();
                for (a, b) in x.iter().zip(l.pos) {
                    assert!((a - b).abs() < 1e-12, "f_opt {f}: refit of the nearest lines moves the point");
                }
            }
        }
    }

    #[test]
    fn error_estimate_matches_the_spread_of_the_lines() {
        // Lines offset from x0 by a 2-D Gaussian of sigma per transverse
        // axis: the location covariance is sigma^2 (sum P_i)^-1, and the
        // estimate s^2 = sum d^2 / (2N - 3) recovers sigma^2.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let x0 = [0.02, 0.0, 0.01];
        let sigma = 1.5e-3;
        let n = 200;
        let samples = 500;
        let lines: Vec<Line> = (0..n * samples)
            .map(|k| {
                let (g1, g2) = (sigma * normal(&mut rng), sigma * normal(&mut rng));
                line_near(&mut rng, x0, g1, g2, k as f64 * 1e-5)
            })
            .collect();
        let res = locate_all(&lines, &LocateOpts { sample: n, overlap: 0, fopt: Fopt::Fixed(1.0), max_error: None });
        assert_eq!(res.locations.len(), samples);
        let mut ratio = 0.0;
        let mut err2 = 0.0;
        let mut est2 = 0.0;
        for (l, s) in res.locations.iter().zip(sample_starts(lines.len(), n, 0)) {
            let (a, _, _) = accumulate(&lines[s..s + n], 0..n as u32);
            let m = inv3(&a).unwrap();
            let expected = sigma * sigma * (m[0] + m[3] + m[5]);
            ratio += l.error * l.error / expected;
            est2 += l.error * l.error;
            err2 += (0..3).map(|a| (l.pos[a] - x0[a]).powi(2)).sum::<f64>();
        }
        ratio /= samples as f64;
        // s^2 / sigma^2 is chi-square(2N - 3) / (2N - 3): mean 1, sd 0.05 per sample, 0.002 for 500
        assert!((ratio - 1.0).abs() < 0.015, "estimated / true variance {ratio}");
        // calibrated: the mean squared error over 500 samples (sd 4 %) matches the estimate
        assert!((err2 / est2 - 1.0).abs() < 0.15, "squared error {err2} vs estimate {est2}");
    }

    #[test]
    fn trim_factor_is_the_trimmed_rayleigh_second_moment() {
        // distances of lines with a 2-D Gaussian offset are Rayleigh; the
        // mean d^2 of the nearest fraction q is 2 sigma^2 c(q)
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(13);
        let mut d2: Vec<f64> = (0..400_000).map(|_| normal(&mut rng).powi(2) + normal(&mut rng).powi(2)).collect();
        d2.sort_by(|a, b| a.total_cmp(b));
        for q in [0.3, 0.5, 0.8, 0.95, 1.0] {
            let k = ((q * d2.len() as f64) as usize).min(d2.len());
            let m = d2[..k].iter().sum::<f64>() / k as f64 / 2.0;
            assert!((m / trim_factor(q) - 1.0).abs() < 0.01, "q {q}: {m} vs {}", trim_factor(q));
        }
    }

    #[test]
    fn fopt_parses_fractions_and_auto() {
        assert_eq!("auto".parse::<Fopt>(), Ok(Fopt::Auto));
        assert_eq!("0.25".parse::<Fopt>(), Ok(Fopt::Fixed(0.25)));
        assert_eq!("x".parse::<Fopt>().unwrap_err().to_string(), "`x` is neither a number nor `auto`");
        assert_eq!("1.5".parse::<Fopt>().unwrap_err().to_string(), "f_opt must lie in (0, 1], got 1.5");
        assert_eq!(Fopt::Fixed(0.5).to_string(), "0.5");
    }
}
