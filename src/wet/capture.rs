//! Droplet-particle capture [4.12]-[4.15] (`docs/wet.md`, Capture): a
//! droplet whose path over a flow step passes within r_p + r_d of a
//! particle is removed; its mass and momentum go to the particle,
//! v_p' = (m_p v_p + m_d v_d) / (m_p + m_d), angular velocity and position
//! unchanged, and its heat mixes into the particle's.

use super::properties::CP_WATER;
use crate::dem::DemSystem;
use crate::V3;

/// Mass and velocity of a particle after absorbing a droplet [4.12]-[4.14].
#[inline]
pub fn absorb(m_p: f64, v_p: V3, m_d: f64, v_d: V3) -> (f64, V3) {
    let m = m_p + m_d;
    (m, (v_p * m_p + v_d * m_d) / m)
}

/// Temperature after a droplet of mass `m_d` (kg) at `t_d` (K) joins a
/// particle of heat capacity `c_p` (J/K) at `t_p`: the heat-capacity-weighted mean.
#[inline]
pub fn mix_temperature(c_p: f64, t_p: f64, m_d: f64, t_d: f64) -> f64 {
    let c_d = m_d * CP_WATER;
    (c_p * t_p + c_d * t_d) / (c_p + c_d)
}

/// The first particle (smallest path parameter s in [0, 1]) that the
/// segment x0 -> x1 of a droplet of radius `r_d` (m) touches, with the
/// particles at their current positions; candidates from the DEM cell
/// lists (`dem.nl`), queried at points along the path close enough that
/// no particle within reach is missed; `r_max` (m) is the largest particle
/// radius. `None`: no contact.
pub fn first_hit(dem: &DemSystem, x0: V3, x1: V3, r_d: f64, r_max: f64, scratch: &mut Vec<u32>) -> Option<(usize, f64)> {
    let p = &dem.p;
    let len = (x1 - x0).norm();
    // A particle within r_p + r_d + skin/2 of the path is within one cell
    // of a query point when the points are at most 2 (cell - r_max - r_d - skin/2) apart.
    let spacing = (2.0 * (dem.nl.cell_size() - r_max - r_d - 0.5 * dem.nl.skin)).max(1e-3 * r_max).max(1e-12);
    let n = (len / spacing).ceil().max(1.0) as usize;
    scratch.clear();
    for q in 0..=n {
        let x = x0 + (x1 - x0) * (q as f64 / n as f64);
        dem.nl.for_near(&x, |j| scratch.push(j));
    }
    scratch.sort_unstable();
    scratch.dedup();
    let d = x1 - x0;
    let dd = d.norm_squared();
    let mut best: Option<(usize, f64)> = None;
    for &j in scratch.iter() {
        let j = j as usize;
        let rr = p.radius[j] + r_d;
        let m = x0 - p.pos[j];
        let c = m.norm_squared() - rr * rr;
        let s = if c <= 0.0 {
            0.0
        } else if dd > 0.0 {
            let b = m.dot(&d);
            let disc = b * b - dd * c;
            if b >= 0.0 || disc < 0.0 {
                continue;
            }
            let s = (-b - disc.sqrt()) / dd;
            if s > 1.0 {
                continue;
            }
            s
        } else {
            continue;
        };
        if best.is_none_or(|(bj, bs)| s < bs || (s == bs && j < bj)) {
            best = Some((j, s));
        }
    }
    best
}
