//! The soft-sphere contact law, `docs/model.md` section Contacts, [2.14]-[2.31]:
//! linear spring / dash-pot in the normal direction, a tangential spring with
//! history that is rotated with the contact plane, and a Coulomb slider.
//!
//! Choices (`docs/model.md`, Contacts):
//! - The normal force is **not** clipped at zero: a damped linear contact ends
//!   when the overlap returns to zero, so the restitution of [2.17] is exact
//!   (and the force may be slightly attractive just before separation, as in
//!   LIGGGHTS' `hooke/stiffness`).
//! - Stick/slip test on the full trial force |-k_t d_t - eta_t v_t| <= mu |F_n|
//!   as in [2.24]; while sliding the force is -mu |F_n| t_ab with t_ab the
//!   tangential slip direction, and the spring is reset to (mu/k_t)|F_n| t_ab [2.28].
//! - Lever arm r (not r - delta/2) for torque and contact-point velocity [2.20], [2.13].
//! - Time centring: the integrator's stored velocities lag the positions by
//!   half a step (symplectic Euler is leapfrog), so the dash-pots see the
//!   velocity extrapolated by half a kick of the last force, and the
//!   tangential spring is integrated with the stored (drift) velocity, from
//!   the estimated instant the contact began (tests/dem_collision.rs
//!   measures the restitution this returns).

use crate::config::case::{PairLaw, TangentialRule, TangentialStiffness};
pub use crate::V3;
use std::f64::consts::PI;

/// Constants of one pair type, with the mass dependence factored out:
/// eta_n = c_n sqrt(m_ab k_n) [2.17], eta_t = c_t sqrt(m_ab k_t) [2.26].
#[derive(Debug, Clone, Copy)]
pub struct LawConst {
    pub k_n: f64,
    pub k_t: f64,
    pub c_n: f64,
    pub c_t: f64,
    pub mu: f64,
    /// c_n sqrt(k_n) and c_t sqrt(k_t): eta = these x sqrt(m_ab).
    pub sn: f64,
    pub st: f64,
}

/// Damping prefactor 2 b / sqrt(pi^2 + b^2), b = -ln e; 2 at e = 0 (critical).
fn damping_prefactor(e: f64) -> f64 {
    if e <= 0.0 {
        2.0
    } else {
        let b = -e.ln();
        2.0 * b / (PI * PI + b * b).sqrt()
    }
}

impl LawConst {
    pub fn from_law(law: &PairLaw) -> Self {
        let k_t = match law.k_t {
            Some(TangentialStiffness::Value(v)) => v,
            Some(TangentialStiffness::Named(TangentialRule::Matched)) => matched_k_t(law.k_n, law.e_n, law.e_t),
            Some(TangentialStiffness::Named(TangentialRule::TwoSevenths)) | None => 2.0 / 7.0 * law.k_n,
        };
        let c_n = damping_prefactor(law.e_n);
        let c_t = damping_prefactor(law.e_t) * (2.0f64 / 7.0).sqrt();
        LawConst { k_n: law.k_n, k_t, c_n, c_t, mu: law.mu, sn: c_n * law.k_n.sqrt(), st: c_t * k_t.sqrt() }
    }

    /// Normal damping coefficient eta_n [2.17], kg/s.
    #[inline]
    pub fn eta_n(&self, m_ab: f64) -> f64 {
        self.c_n * (m_ab * self.k_n).sqrt()
    }

    /// Tangential damping coefficient eta_t [2.26], kg/s.
    #[inline]
    pub fn eta_t(&self, m_ab: f64) -> f64 {
        self.c_t * (m_ab * self.k_t).sqrt()
    }

    /// Duration of a normal contact t_c = pi / sqrt(k_n/m_ab - (eta_n/(2 m_ab))^2), s.
    /// For e_n = 0 (critical damping, the contact never ends) this returns the
    /// undamped half-period pi sqrt(m_ab/k_n), the time scale a step must resolve.
    pub fn contact_time(&self, m_ab: f64) -> f64 {
        let w0sq = self.k_n / m_ab;
        let g = self.eta_n(m_ab) / (2.0 * m_ab);
        let wd2 = w0sq - g * g;
        if wd2 <= 1e-12 * w0sq {
            PI / w0sq.sqrt()
        } else {
            PI / wd2.sqrt()
        }
    }
}

/// Tangential stiffness that gives a sticking contact the same damped period
/// as the normal one (Deen et al. 2007): k_t = 2/7 k_n (pi^2 + ln^2 e_t)/(pi^2 + ln^2 e_n).
pub fn matched_k_t(k_n: f64, e_n: f64, e_t: f64) -> f64 {
    let b = |e: f64| if e <= 0.0 { f64::INFINITY } else { -e.ln() };
    let (bn, bt) = (b(e_n), b(e_t));
    if !bn.is_finite() || !bt.is_finite() {
        return 2.0 / 7.0 * k_n;
    }
    2.0 / 7.0 * k_n * (PI * PI + bt * bt) / (PI * PI + bn * bn)
}

/// Per-contact memory: the tangential spring d_t [2.28] and the contact
/// normal it was last expressed in (for the rotation H [2.29]-[2.31]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct History {
    pub spring: V3,
    pub normal: V3,
}

impl History {
    #[inline]
    pub fn is_active(&self) -> bool {
        // Component-wise (the same test as `normal != V3::zeros()`, without
        // the generic iterator code it compiles to).
        let n = &self.normal;
        n.x != 0.0 || n.y != 0.0 || n.z != 0.0
    }
}

/// Result of one pair evaluation: force on `a`, and n x F_t whose product with
/// a radius gives the torque on either partner [2.13].
#[derive(Debug, Clone, Copy, Default)]
pub struct PairForce {
    pub force: V3,
    pub n_cross_ft: V3,
}

/// Rotate the stored spring from the old normal n0 onto the plane normal to n
/// (Rodrigues with k = n0 x n, |k| = sin phi, n0.n = cos phi), then remove any
/// normal component that rounding left.
#[inline(always)]
fn rotate_spring(spring: V3, n0: V3, n: V3) -> V3 {
    let k = n0.cross(&n);
    let c = n0.dot(&n);
    let mut s = if c > -0.5 {
        spring * c + k.cross(&spring) + k * (k.dot(&spring) / (1.0 + c))
    } else {
        // A normal that flipped within one step is not a continuing contact.
        V3::zeros()
    };
    s -= n * n.dot(&s);
    s
}

/// The geometry and relative motion of one contact (a with b; a wall is b).
#[derive(Debug, Clone, Copy)]
pub struct Contact {
    /// Unit normal from a to b [2.14].
    pub n: V3,
    /// Overlap delta_n > 0 [2.16], m.
    pub delta: f64,
    /// Relative contact-point velocity [2.20] at the time of the positions, m/s.
    pub v_ab: V3,
    /// The relative contact-point velocity that moved the particles over the
    /// last step (the integrator's stored velocities), m/s: the tangential
    /// spring is integrated with it, as the positions are, so that normal and
    /// tangential springs see the same history.
    pub v_drift: V3,
    /// Square root of the reduced mass m_ab [2.18], sqrt(kg) (precomputed
    /// per pair type when monodisperse).
    pub sqrt_m: f64,
}

/// Contact force on `a` for the contact `c` over a collision step `dt` (s);
/// updates the pair's history.
#[inline(always)]
pub fn contact_force(law: &LawConst, c: &Contact, hist: &mut History, dt: f64) -> PairForce {
    let Contact { n, delta, v_ab, v_drift, sqrt_m } = *c;
    let vn = v_ab.dot(&n);
    let v_t = v_ab - n * vn; // [2.21]-[2.22]
                             // Normal force [2.15].
    let fn_scalar = -law.k_n * delta - law.sn * sqrt_m * vn;
    let f_n = n * fn_scalar;
    let f_n_mag = fn_scalar.abs();
    // Tangential spring: rotate with the contact plane, then integrate [2.28].
    let u = v_drift - n * v_drift.dot(&n);
    let spring = if hist.is_active() {
        rotate_spring(hist.spring, hist.normal, n) + u * dt
    } else {
        // The contact began delta / v_n before now, not a whole step ago.
        let vn_d = v_drift.dot(&n);
        let tau = if vn_d > 0.0 { (delta / vn_d).min(dt) } else { dt };
        u * tau
    };
    let eta_t = law.st * sqrt_m;
    let trial = -law.k_t * spring - v_t * eta_t;
    let limit = law.mu * f_n_mag;
    let (f_t, spring) = if trial.norm_squared() <= limit * limit {
        (trial, spring) // sticking
    } else {
        // Sliding: direction of slip, or of the trial force when at rest.
        let vt_mag = v_t.norm();
        let t = if vt_mag > 0.0 {
            v_t / vt_mag
        } else {
            let tm = trial.norm();
            if tm > 0.0 {
                -trial / tm
            } else {
                V3::zeros()
            }
        };
        let f_t = -t * limit;
        let spring = if law.k_t > 0.0 { t * (limit / law.k_t) } else { V3::zeros() };
        (f_t, spring)
    };
    hist.spring = spring;
    hist.normal = n;
    PairForce { force: f_n + f_t, n_cross_ft: n.cross(&f_t) }
}
