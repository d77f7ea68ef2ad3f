//! The PEPT emulator: 18F decays of a tracer moving along a trajectory,
//! positron range, back-to-back 511 keV photons with acollinearity,
//! acceptance by both heads, hit blur, scattered and random coincidences,
//! time stamps (docs/pept.md, Emulator).
//!
//! Decays form a Poisson process in continuous time with rate
//! R(t) = A0 exp(-ln2 t / T_half) b eps^2, A0 the activity at t = 0 (Bq),
//! b = 0.967 the 18F positron branching ratio and eps the per-photon
//! detection efficiency; a decay becomes a true LoR when both photons hit
//! the heads. A true LoR is replaced by a scattered one with probability
//! `scatter_fraction` and by a random one with probability
//! `random_fraction`, so those are the fractions of the recorded lines
//! (the corrupted line is re-drawn until it is recorded).

use super::camera::Camera;
use super::lor::Lor;
use super::track::Trajectory;
use crate::io::table::TableWriter;
use anyhow::Result;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// 18F half-life, s (109.8 min).
pub const F18_HALF_LIFE_S: f64 = 109.8 * 60.0;
/// 18F beta+ branching ratio.
pub const F18_BRANCHING: f64 = 0.967;

/// Kind of a recorded line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum LorKind {
    True = 0,
    Scattered = 1,
    Random = 2,
}

/// Emulator settings (tracer and corruption; the camera is separate).
#[derive(Debug, Clone, Serialize)]
pub struct EmuParams {
    /// Tracer activity at t = 0, MBq.
    pub activity_mbq: f64,
    /// Half-life, s (18F by default).
    pub half_life_s: f64,
    /// Positron range: Gaussian per axis, rms, mm (18F in glass ~0.2 mm).
    pub positron_range_rms_mm: f64,
    /// Acollinearity of the photon pair, FWHM, degrees (~0.5 for 511 keV).
    pub acollinearity_fwhm_deg: f64,
    /// Fraction of recorded lines that are random coincidences.
    pub random_fraction: f64,
    /// Fraction of recorded lines with one photon Compton-scattered.
    pub scatter_fraction: f64,
    /// Mean path of a photon before it scatters (in the bed material), mm.
    pub scatter_distance_mm: f64,
    pub seed: u64,
}

impl Default for EmuParams {
    fn default() -> Self {
        EmuParams {
            activity_mbq: 2.0,
            half_life_s: F18_HALF_LIFE_S,
            positron_range_rms_mm: 0.2,
            acollinearity_fwhm_deg: 0.5,
            random_fraction: 0.0,
            scatter_fraction: 0.0,
            scatter_distance_mm: 60.0,
            seed: 1,
        }
    }
}

#[inline]
fn iso_dir(rng: &mut Xoshiro256PlusPlus) -> [f64; 3] {
    let z: f64 = 2.0 * rng.random::<f64>() - 1.0;
    let phi = std::f64::consts::TAU * rng.random::<f64>();
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = phi.sin_cos();
    [r * c, z, r * s]
}

#[inline]
fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Rotate unit vector `d` by polar angle with cosine `mu` and azimuth `phi`.
fn deflect(d: [f64; 3], mu: f64, phi: f64) -> [f64; 3] {
    // orthonormal basis (e1, e2) perpendicular to d
    let a = if d[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let e1 = normalize([a[1] * d[2] - a[2] * d[1], a[2] * d[0] - a[0] * d[2], a[0] * d[1] - a[1] * d[0]]);
    let e2 = [d[1] * e1[2] - d[2] * e1[1], d[2] * e1[0] - d[0] * e1[2], d[0] * e1[1] - d[1] * e1[0]];
    let st = (1.0 - mu * mu).max(0.0).sqrt();
    let (s, c) = phi.sin_cos();
    normalize([mu * d[0] + st * (c * e1[0] + s * e2[0]), mu * d[1] + st * (c * e1[1] + s * e2[1]), mu * d[2] + st * (c * e1[2] + s * e2[2])])
}

struct Ctx<'a> {
    cam: &'a Camera,
    p: &'a EmuParams,
    sig_pr: f64,
    sig_acol: f64,
    sig_hit: f64,
    mu_min: f64,
}

impl Ctx<'_> {
    fn source(&self, rng: &mut Xoshiro256PlusPlus, x: [f64; 3]) -> [f64; 3] {
        if self.sig_pr > 0.0 {
            [x[0] + self.sig_pr * normal(rng), x[1] + self.sig_pr * normal(rng), x[2] + self.sig_pr * normal(rng)]
        } else {
            x
        }
    }

    /// Two photon directions: d and the back-to-back partner with acollinearity.
    fn pair(&self, rng: &mut Xoshiro256PlusPlus) -> ([f64; 3], [f64; 3]) {
        let d = iso_dir(rng);
        let mut d2 = [-d[0], -d[1], -d[2]];
        if self.sig_acol > 0.0 {
            let mut n = [self.sig_acol * normal(rng), self.sig_acol * normal(rng), self.sig_acol * normal(rng)];
            let dn = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
            for a in 0..3 {
                n[a] -= dn * d[a];
            }
            d2 = normalize([d2[0] + n[0], d2[1] + n[1], d2[2] + n[2]]);
        }
        (d, d2)
    }

    /// Order the two hits as (head 1, head 2), or None when both are on one head.
    fn order(a: (u8, [f64; 3]), b: (u8, [f64; 3])) -> Option<([f64; 3], [f64; 3])> {
        match (a.0, b.0) {
            (1, 2) => Some((a.1, b.1)),
            (2, 1) => Some((b.1, a.1)),
            _ => None,
        }
    }

    fn true_lor(&self, rng: &mut Xoshiro256PlusPlus, x: [f64; 3]) -> Option<([f64; 3], [f64; 3])> {
        let src = self.source(rng, x);
        let (d, d2) = self.pair(rng);
        let a = self.cam.hit(src, d)?;
        let b = self.cam.hit(src, d2)?;
        Self::order(a, b)
    }

    fn random_lor(&self, rng: &mut Xoshiro256PlusPlus, x: [f64; 3]) -> Option<([f64; 3], [f64; 3])> {
        // two single photons from two different decays, one on each head
        let single = |want_neg: bool, rng: &mut Xoshiro256PlusPlus| {
            for _ in 0..100_000 {
                let src = self.source(rng, x);
                let mut d = iso_dir(rng);
                d[1] = if want_neg { -d[1].abs() } else { d[1].abs() };
                if let Some((_, h)) = self.cam.hit(src, d) {
                    return Some(h);
                }
            }
            None
        };
        let h1 = single(true, rng)?;
        let h2 = single(false, rng)?;
        Some((h1, h2))
    }

    fn scattered_lor(&self, rng: &mut Xoshiro256PlusPlus, x: [f64; 3]) -> Option<([f64; 3], [f64; 3])> {
        let lam = self.p.scatter_distance_mm * 1e-3;
        for _ in 0..100_000 {
            let src = self.source(rng, x);
            let (d, d2) = self.pair(rng);
            let (keep, sc) = if rng.random::<f64>() < 0.5 { (d, d2) } else { (d2, d) };
            let l = -lam * (1.0 - rng.random::<f64>()).ln();
            let q = [src[0] + l * sc[0], src[1] + l * sc[1], src[2] + l * sc[2]];
            // Klein-Nishina at 511 keV restricted to the energy window: eps = 1/(2 - mu)
            let mu = loop {
                let mu = self.mu_min + (1.0 - self.mu_min) * rng.random::<f64>();
                let e = 1.0 / (2.0 - mu);
                let kn = e * e * (e + 1.0 / e - (1.0 - mu * mu));
                if rng.random::<f64>() * 2.0 <= kn {
                    break mu;
                }
            };
            let phi = std::f64::consts::TAU * rng.random::<f64>();
            let dn = deflect(sc, mu, phi);
            let (Some(a), Some(b)) = (self.cam.hit(src, keep), self.cam.hit(q, dn)) else { continue };
            if let Some(h) = Self::order(a, b) {
                return Some(h);
            }
        }
        None
    }
}

/// Output of the emulator: lines (time-ordered) and what each one is.
#[derive(Debug, Clone, Default)]
pub struct Emulated {
    pub lors: Vec<Lor>,
    pub kind: Vec<LorKind>,
    /// Decays generated (before acceptance).
    pub decays: u64,
}

impl Emulated {
    /// Number of recorded lines of kind `k`.
    pub fn count(&self, k: LorKind) -> usize {
        self.kind.iter().filter(|x| **x == k).count()
    }

    /// Write the kind of each line, in the LoR file's order: a `kind` column
    /// of codes 0 true, 1 scattered, 2 random.
    pub fn write_kinds(&self, path: &Path) -> Result<()> {
        let mut w = TableWriter::create(path)?;
        w.header(["kind"])?;
        for k in &self.kind {
            w.row(&[*k as u8])?;
        }
        w.finish()
    }
}

/// Emulate the LoRs of a tracer following `traj` over its whole time span.
/// Work is split into fixed 50 ms chunks with their own seeded streams, so
/// the result does not depend on the thread count.
pub fn emulate(traj: &Trajectory, cam: &Camera, p: &EmuParams) -> Emulated {
    if traj.len() < 2 {
        return Emulated::default();
    }
    let e_lo = cam.def.energy_window_kev[0];
    let ctx = Ctx {
        cam,
        p,
        sig_pr: p.positron_range_rms_mm * 1e-3,
        sig_acol: p.acollinearity_fwhm_deg.to_radians() / (8.0 * 2f64.ln()).sqrt(),
        sig_hit: cam.sigma_m(),
        mu_min: (2.0 - 511.0 / e_lo).clamp(-1.0, 1.0),
    };
    let (t0, t1) = (traj.t[0], traj.t[traj.len() - 1]);
    let chunk = 0.05;
    let nchunks = ((t1 - t0) / chunk).ceil().max(1.0) as usize;
    let lam = 2f64.ln() / p.half_life_s;
    let eps = cam.def.photon_efficiency;
    let rate0 = p.activity_mbq * 1e6 * F18_BRANCHING * eps * eps;
    let tq = cam.def.time_resolution_ms * 1e-3;
    let parts: Vec<Emulated> = (0..nchunks)
        .into_par_iter()
        .map(|c| {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(p.seed ^ (0xA076_1D64_78BD_642Fu64.wrapping_mul(c as u64 + 1)));
            let ta = t0 + c as f64 * chunk;
            let tb = (ta + chunk).min(t1);
            let rmax = rate0 * (-lam * ta).exp();
            let mut out = Emulated::default();
            let mut t = ta;
            loop {
                t += -(1.0 - rng.random::<f64>()).ln() / rmax;
                if t >= tb {
                    break;
                }
                if rng.random::<f64>() > (-lam * (t - ta)).exp() {
                    continue;
                }
                out.decays += 1;
                let Some((x, _)) = traj.state(t) else { continue };
                let Some(mut h) = ctx.true_lor(&mut rng, x) else { continue };
                let u: f64 = rng.random();
                let kind = if u < p.random_fraction {
                    LorKind::Random
                } else if u < p.random_fraction + p.scatter_fraction {
                    LorKind::Scattered
                } else {
                    LorKind::True
                };
                match kind {
                    LorKind::Random => match ctx.random_lor(&mut rng, x) {
                        Some(r) => h = r,
                        None => continue,
                    },
                    LorKind::Scattered => match ctx.scattered_lor(&mut rng, x) {
                        Some(r) => h = r,
                        None => continue,
                    },
                    LorKind::True => {}
                }
                let (mut a, mut b) = h;
                a[0] += ctx.sig_hit * normal(&mut rng);
                a[2] += ctx.sig_hit * normal(&mut rng);
                b[0] += ctx.sig_hit * normal(&mut rng);
                b[2] += ctx.sig_hit * normal(&mut rng);
                let ts = if tq > 0.0 { (t / tq).round() * tq } else { t };
                out.lors.push(Lor { t: ts, p1: a, p2: b });
                out.kind.push(kind);
            }
            out
        })
        .collect();
    let mut all = Emulated::default();
    for mut e in parts {
        all.decays += e.decays;
        all.lors.append(&mut e.lors);
        all.kind.append(&mut e.kind);
    }
    all
}

/// Fraction of decays at `x` whose two photons both hit the heads
/// (geometric acceptance, Monte Carlo with `n` seeded draws).
pub fn acceptance(cam: &Camera, x: [f64; 3], n: usize, seed: u64) -> f64 {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut hits = 0usize;
    for _ in 0..n {
        let d = iso_dir(&mut rng);
        if let (Some(a), Some(b)) = (cam.hit(x, d), cam.hit(x, [-d[0], -d[1], -d[2]])) {
            if a.0 != b.0 {
                hits += 1;
            }
        }
    }
    hits as f64 / n as f64
}

/// Activity (MBq) that gives `rate` recorded LoRs per second for a tracer at `x`.
pub fn activity_for_rate(cam: &Camera, x: [f64; 3], rate: f64) -> f64 {
    let acc = acceptance(cam, x, 400_000, 7).max(1e-9);
    let eps = cam.def.photon_efficiency;
    rate / (acc * F18_BRANCHING * eps * eps) / 1e6
}
