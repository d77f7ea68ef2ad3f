//! Step-consistent dash-pot coefficients (`docs/model.md`, Contacts,
//! "Contacts at any time step").
//!
//! The dash-pots see the approach rate at the time of the positions as the
//! stored (half-step) velocity plus half a kick of the last force. That
//! estimate lags the true rate by a fraction of a step, which makes the
//! discrete contact lose slightly more energy than the continuous one: its
//! restitution falls short of [2.17] by a systematic amount of order
//! (omega_0 dt)^2 (2.5% at e_n = 0.2 and 20 steps per contact), the same
//! for every phase of the contact within a step (the contact windows of
//! `contact.rs` remove the phase dependence).
//!
//! So the prefactors of eta_n [2.17] and eta_t [2.26] are scaled, per
//! contact law, reduced mass m_ab and step, by the factors for which the
//! discrete binary contact returns e_n and, sticking, the tangential
//! restitution of the continuous law (e_t with the matched k_t), averaged
//! over contact phases. They are found by running that contact in its reduced
//! form (relative normal and contact-point tangential motion, masses m_ab
//! and 2/7 m_ab) through the same [`contact_force`] as the simulation, and
//! solving for the scale by the secant method. The factors tend to 1 as the
//! step goes to zero. A [`DampingTable`] holds them over the reduced masses
//! of a system (one node when it is monodisperse).

use crate::dem::contact::{contact_force, damping_prefactor, Contact, History, LawConst, PairMass};
use crate::V3;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// Phases of the contact's start within a step over which the restitution
/// is averaged.
const PHASES: usize = 8;
/// Nodes of a table over the reduced masses of a polydisperse system.
const NODES: usize = 17;
/// Steps per contact of the reference (continuous-limit) tangential contact.
const FINE_STEPS: f64 = 2000.0;

/// Outcome of one reduced binary contact: final over initial normal
/// approach rate and contact-point tangential velocity (both negative for a
/// rebound).
fn reduced_contact(law: &LawConst, pm: &PairMass, m_ab: f64, dt: f64, phase: f64, v_t0: f64) -> (f64, f64) {
    let n = V3::new(0.0, 0.0, 1.0);
    let (v_n0, inv_m) = (1.0, 1.0 / m_ab);
    let kick_t = 3.5 * inv_m;
    let (mut delta, mut u_n, mut u_t) = (-(3.0 + phase) * v_n0 * dt, v_n0, v_t0);
    let (mut f_prev, mut hist) = (V3::zeros(), History::default());
    let t_c = law.contact_time(m_ab);
    let max_steps = (20.0 * t_c / dt) as usize + 20;
    let mut was_in = false;
    for _ in 0..max_steps {
        let v_drift = V3::new(u_t, 0.0, u_n);
        let v_ab = v_drift + V3::new(f_prev.x * kick_t, 0.0, f_prev.z * inv_m) * (0.5 * dt);
        let active = hist.is_active();
        let f = contact_force(law, &Contact { n, delta, v_ab, v_drift, active }, pm, &mut hist, dt).map_or(V3::zeros(), |p| p.force);
        u_n += dt * f.z * inv_m;
        u_t += dt * f.x * kick_t;
        delta += dt * u_n;
        f_prev = f;
        let in_contact = f != V3::zeros();
        if was_in && !in_contact && delta < 0.0 {
            break;
        }
        was_in |= in_contact;
    }
    (u_n / v_n0, if v_t0 != 0.0 { u_t / v_t0 } else { 0.0 })
}

/// Mean over phases of -(final/initial) for the normal (`tangential` false)
/// or the tangential velocity.
fn mean_restitution(law: &LawConst, pm: &PairMass, m_ab: f64, dt: f64, tangential: bool) -> f64 {
    let sum: f64 = (0..PHASES)
        .map(|j| {
            let (en, et) = reduced_contact(law, pm, m_ab, dt, (j as f64 + 0.5) / PHASES as f64, if tangential { 0.1 } else { 0.0 });
            -(if tangential { et } else { en })
        })
        .sum();
    sum / PHASES as f64
}

/// Solve g(s) = target for a decreasing g by the secant method from s = 1
/// (the continuous-time value), kept in [0, 2].
fn solve_scale(target: f64, g: impl Fn(f64) -> f64) -> f64 {
    let (mut s0, mut s1) = (1.0, 0.98);
    let (mut g0, mut g1) = (g(s0) - target, g(s1) - target);
    for _ in 0..30 {
        if g1.abs() < 1e-9 * target.max(1e-6) || g1 == g0 {
            break;
        }
        let s2 = (s1 - g1 * (s1 - s0) / (g1 - g0)).clamp(0.0, 2.0);
        s0 = s1;
        g0 = g1;
        s1 = s2;
        g1 = g(s1) - target;
    }
    s1
}

/// Restitution of the base damping of an elastic law (e = 1): the
/// discrete contact gains a little energy at its end, so the elastic law
/// gets the small damping that cancels that gain, scaled from this one.
const ELASTIC_BASE: f64 = 0.999;

/// Step-consistent damping prefactors (sn, st) for one law, reduced mass
/// (kg) and step (s): eta_n = sn sqrt(m_ab), eta_t = st sqrt(m_ab), for which
/// the discrete binary contact returns e_n and, sticking, e_t (mean over
/// contact phases). e = 0 (critical damping) keeps the continuous value.
pub fn prefactors(law: &LawConst, m_ab: f64, dt: f64) -> (f64, f64) {
    type Key = [u64; 8];
    static CACHE: OnceLock<Mutex<HashMap<Key, (f64, f64)>>> = OnceLock::new();
    let key = [law.k_n, law.k_t, law.sn, law.st, law.e_n, law.e_t, m_ab, dt].map(f64::to_bits);
    let cache = CACHE.get_or_init(Default::default);
    if let Some(v) = cache.lock().map(|c| c.get(&key).copied()).ok().flatten() {
        return v;
    }
    let sqrt_m = m_ab.sqrt();
    let sn = normal_prefactor(law, m_ab, dt);
    // The tangential test sticks throughout the compressive phase. Its
    // target is what the continuous law returns with this k_t (e_t itself
    // for the matched k_t): the same contact at a step small enough for the
    // discretisation not to matter.
    let sticky = LawConst { mu: 1e6, ..*law };
    let st = if law.e_t > 0.0 && law.e_t < 1.0 && law.k_t > 0.0 {
        let fine = law.contact_time(m_ab) / FINE_STEPS;
        let continuous = PairMass { eta_n: law.sn * sqrt_m, eta_t: law.st * sqrt_m };
        let target = mean_restitution(&sticky, &continuous, m_ab, fine, true);
        law.st * solve_scale(target, |s| mean_restitution(&sticky, &PairMass { eta_n: sn * sqrt_m, eta_t: law.st * s * sqrt_m }, m_ab, dt, true))
    } else {
        law.st
    };
    if let Ok(mut c) = cache.lock() {
        c.insert(key, (sn, st));
    }
    (sn, st)
}

/// The step-consistent normal prefactor sn of [`prefactors`] alone
/// (eta_n = sn sqrt(m_ab)), with the law's own tangential damping.
pub fn normal_prefactor(law: &LawConst, m_ab: f64, dt: f64) -> f64 {
    let sqrt_m = m_ab.sqrt();
    let sn_base = if law.e_n >= 1.0 { damping_prefactor(ELASTIC_BASE) * law.k_n.sqrt() } else { law.sn };
    if law.e_n > 0.0 {
        sn_base * solve_scale(law.e_n.min(1.0), |s| mean_restitution(law, &PairMass { eta_n: sn_base * s * sqrt_m, eta_t: law.st * sqrt_m }, m_ab, dt, false))
    } else {
        law.sn
    }
}

/// Nodes of a [`RestitutionTable`] over e_n.
const E_NODES: usize = 65;

/// Step-consistent normal prefactors over a range of e_n at one reduced
/// mass and step, for per-particle restitution (wet particles,
/// `docs/wet.md`): eta_n = sn(e) sqrt(m_ab), sn linear between nodes.
#[derive(Debug, Clone)]
pub struct RestitutionTable {
    e_lo: f64,
    de: f64,
    sn: Vec<f64>,
}

impl RestitutionTable {
    /// A table for e_n in [e_lo, e_hi] of `law` (its k_n, k_t, e_t) at the
    /// reduced mass `m_ab` (kg) and step `dt` (s).
    pub fn new(law: &LawConst, e_lo: f64, e_hi: f64, m_ab: f64, dt: f64) -> Self {
        let count = if e_hi - e_lo < 1e-12 { 1 } else { E_NODES };
        let de = if count > 1 { (e_hi - e_lo) / (count - 1) as f64 } else { 0.0 };
        let sn = (0..count)
            .map(|k| {
                let e = e_lo + de * k as f64;
                let c_n = damping_prefactor(e);
                normal_prefactor(&LawConst { e_n: e, c_n, sn: c_n * law.k_n.sqrt(), ..*law }, m_ab, dt)
            })
            .collect();
        RestitutionTable { e_lo, de, sn }
    }

    /// Normal damping coefficient (kg/s) of a contact of restitution `e`
    /// and reduced mass `m_ab` (kg); e outside the table takes its end.
    #[inline]
    pub fn eta_n(&self, e: f64, m_ab: f64) -> f64 {
        let sn = if self.sn.len() <= 1 {
            self.sn.first().copied().unwrap_or(0.0)
        } else {
            let x = ((e - self.e_lo) / self.de).clamp(0.0, (self.sn.len() - 1) as f64);
            let k = (x as usize).min(self.sn.len() - 2);
            let f = x - k as f64;
            self.sn[k] + f * (self.sn[k + 1] - self.sn[k])
        };
        sn * m_ab.sqrt()
    }
}

/// Per-particle normal restitution (wet particles, `docs/wet.md`): each
/// particle carries its e_n, a pair takes the harmonic mean of its two
/// [4.18], a wall contact the harmonic mean of the particle's and the wall
/// law's e_n. The tangential damping stays the dry law's.
#[derive(Debug, Clone)]
pub struct PerParticleRestitution {
    /// e_n of each particle, in particle order.
    pub e_n: Vec<f64>,
    /// e_n of the walls as partner in the harmonic mean.
    pub e_wall: f64,
    pub pp: RestitutionTable,
    pub pw: RestitutionTable,
}

/// Harmonic mean of two restitution coefficients [4.18]: 1/e = (1/e_a + 1/e_b)/2.
#[inline(always)]
pub fn harmonic_mean(e_a: f64, e_b: f64) -> f64 {
    let s = e_a + e_b;
    if s > 0.0 {
        2.0 * e_a * e_b / s
    } else {
        0.0
    }
}

/// Damping scales over the reduced masses of a system, interpolated
/// linearly in log m_ab between nodes (one node when monodisperse).
#[derive(Debug, Clone)]
pub struct DampingTable {
    ln_m0: f64,
    d_ln_m: f64,
    /// (sn, st) per node.
    nodes: Vec<(f64, f64)>,
}

impl DampingTable {
    /// No nodes yet (a system fills its tables at its first neighbour build).
    pub fn empty() -> Self {
        DampingTable { ln_m0: 0.0, d_ln_m: 0.0, nodes: Vec::new() }
    }

    /// A table for reduced masses in [m_min, m_max] (kg) at step `dt`.
    pub fn new(law: &LawConst, m_min: f64, m_max: f64, dt: f64) -> Self {
        let (lo, hi) = (m_min.ln(), m_max.ln());
        let count = if hi - lo < 1e-12 { 1 } else { NODES };
        let d = if count > 1 { (hi - lo) / (count - 1) as f64 } else { 0.0 };
        let nodes = (0..count).map(|k| prefactors(law, (lo + d * k as f64).exp(), dt)).collect();
        DampingTable { ln_m0: lo, d_ln_m: d, nodes }
    }

    /// The damping coefficients of a contact of reduced mass `m_ab` (kg).
    #[inline]
    pub fn pair_mass(&self, m_ab: f64) -> PairMass {
        let sqrt_m = m_ab.sqrt();
        let (s_n, s_t) = if self.nodes.len() <= 1 {
            self.nodes.first().copied().unwrap_or((0.0, 0.0))
        } else {
            let x = ((m_ab.ln() - self.ln_m0) / self.d_ln_m).clamp(0.0, (self.nodes.len() - 1) as f64);
            let k = (x as usize).min(self.nodes.len() - 2);
            let f = x - k as f64;
            let (a, b) = (self.nodes[k], self.nodes[k + 1]);
            (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1))
        };
        PairMass { eta_n: s_n * sqrt_m, eta_t: s_t * sqrt_m }
    }

    /// The table as numbers (checkpoints): ln m_0, d ln m, then (sn, st) per node.
    pub fn to_f64s(&self) -> Vec<f64> {
        let mut v = vec![self.ln_m0, self.d_ln_m];
        v.extend(self.nodes.iter().flat_map(|&(a, b)| [a, b]));
        v
    }

    /// A table from [`Self::to_f64s`].
    pub fn from_f64s(v: &[f64]) -> Result<Self, String> {
        if v.len() < 2 || !v.len().is_multiple_of(2) {
            return Err(format!("damping table of {} numbers", v.len()));
        }
        Ok(DampingTable { ln_m0: v[0], d_ln_m: v[1], nodes: v[2..].chunks(2).map(|c| (c[0], c[1])).collect() })
    }

    /// Whether `m_ab` lies inside the table's range.
    pub fn covers(&self, m_ab: f64) -> bool {
        let x = (m_ab.ln() - self.ln_m0) / self.d_ln_m.max(1e-300);
        if self.nodes.is_empty() {
            false
        } else if self.nodes.len() == 1 {
            (m_ab.ln() - self.ln_m0).abs() < 1e-12
        } else {
            (-1e-9..=(self.nodes.len() - 1) as f64 + 1e-9).contains(&x)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::case::PairLaw;

    #[test]
    fn scales_tend_to_one_and_match_the_restitution() {
        let m = 1.77e-5;
        for e in [0.2, 0.5, 0.97] {
            let law = LawConst::from_law(&PairLaw { e_n: e, e_t: 0.33, mu: 0.1, k_n: 1e4, k_t: None });
            let t_c = law.contact_time(m);
            let (coarse, _) = prefactors(&law, m, t_c / 13.7);
            let (fine, _) = prefactors(&law, m, t_c / 97.3);
            let (coarse, fine) = (coarse / law.sn, fine / law.sn);
            assert!(coarse < 1.0 && fine < 1.0 && fine > coarse, "e = {e}: {coarse} {fine}");
            assert!((1.0 - fine) < 0.1 * (1.0 - coarse) * 1.2, "second order: {coarse} {fine}");
            let t = DampingTable::new(&law, m, m, t_c / 13.7);
            let pm = t.pair_mass(m);
            let back = mean_restitution(&law, &pm, m, t_c / 13.7, false);
            assert!((back - e).abs() < 1e-6 * e, "e = {e}: {back}");
        }
    }
}
