//! The soft-sphere contact law, `docs/model.md` section Contacts, [2.14]-[2.31]:
//! linear spring / dash-pot in the normal direction, a tangential spring with
//! history that is rotated with the contact plane, and a Coulomb slider.
//!
//! Choices (`docs/model.md`, Contacts):
//! - The normal force is **not** clipped at zero: a damped linear contact ends
//!   when the overlap returns to zero, so the restitution of [2.17] holds
//!   (the force is slightly attractive just before separation, as in
//!   LIGGGHTS' `hooke/stiffness`). The Coulomb limit uses the compressive
//!   part only, mu max(-F_n, 0): an attractive normal force gives no friction.
//! - Stick/slip test on the full trial force |-k_t d_t - eta_t v_t| <= mu F_c
//!   as in [2.24]; while sliding the force is -mu F_c t_ab with t_ab the
//!   tangential slip direction, and the spring is reset to (mu/k_t) F_c t_ab [2.28].
//! - Lever arm r (not r - delta/2) for torque and contact-point velocity [2.20], [2.13].
//! - Default k_t: [`matched_k_t`], for which a sticking contact returns e_t
//!   (the Deen et al. 2007 rule, with the tangential half-period matched to
//!   the compressive phase of the contact, during which friction acts).
//!
//! Time integration of a contact, exact at any step (`docs/model.md`,
//! Contacts, "Contacts at any time step"): the force evaluated at the
//! positions of time t_n acts on the velocities over the kick window
//! [t_n - dt/2, t_n + dt/2] (leapfrog). Over that window the overlap is taken
//! as linear, delta(t) = delta_n + d'(t - t_n), d' the approach rate from the
//! stored velocities plus half a kick of the last forces, so
//! - the force is the window-average of the contact force over the part of
//!   the window where delta > 0, a fraction w of it: a contact that begins
//!   or ends inside a window gets the impulse of the part it was in contact
//!   (the spring at the mid-point of that part); a pair a little apart but
//!   closing, or just separated, is evaluated too;
//! - friction acts over the part where the normal force is compressive;
//! - the tangential spring is integrated with the drift velocity over the
//!   part of the last step in contact (positions drift linearly, so that
//!   part is exact);
//! - the dash-pot prefactors are the step-consistent ones of
//!   [`crate::dem::damping`], for which the discrete contact returns e_n and
//!   e_t at the system's step (the half-kick velocity lags the true one).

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
    /// The restitution coefficients the law is to return.
    pub e_n: f64,
    pub e_t: f64,
}

/// Damping prefactor 2 b / sqrt(pi^2 + b^2), b = -ln e; 2 at e = 0 (critical).
pub fn damping_prefactor(e: f64) -> f64 {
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
            Some(TangentialStiffness::Named(TangentialRule::Matched)) | None => matched_k_t(law.k_n, law.e_n, law.e_t),
            Some(TangentialStiffness::Named(TangentialRule::Deen)) => deen_k_t(law.k_n, law.e_n, law.e_t),
            Some(TangentialStiffness::Named(TangentialRule::TwoSevenths)) => 2.0 / 7.0 * law.k_n,
        };
        let c_n = damping_prefactor(law.e_n);
        let c_t = damping_prefactor(law.e_t) * (2.0f64 / 7.0).sqrt();
        LawConst { k_n: law.k_n, k_t, c_n, c_t, mu: law.mu, sn: c_n * law.k_n.sqrt(), st: c_t * k_t.sqrt(), e_n: law.e_n, e_t: law.e_t }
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

/// Duration of the compressive phase of a normal contact in units of
/// 1/omega_0 = sqrt(m_ab/k_n): the time omega_0 t_a at which the unclipped
/// force k_n delta + eta_n delta' of [2.15] reaches zero, after which it is
/// tensile and gives no friction. With zeta = eta_n / (2 sqrt(m_ab k_n)) and
/// w = sqrt(1 - zeta^2): t_a omega_0 = (pi - atan2(2 zeta w, w^2 - zeta^2)) / w;
/// 2 at critical damping (e_n = 0); pi at e_n = 1.
pub fn compressive_time(e_n: f64) -> f64 {
    let zeta = 0.5 * damping_prefactor(e_n);
    if zeta >= 1.0 - 1e-12 {
        return 2.0;
    }
    let w = (1.0 - zeta * zeta).sqrt();
    (PI - (2.0 * zeta * w).atan2(w * w - zeta * zeta)) / w
}

/// Tangential stiffness for which a sticking contact returns e_t (the
/// default, "matched"): its damped tangential half-period pi / omega_t
/// (tangential mass (2/7) m_ab, damping [2.26]) equals the compressive phase
/// t_a of the normal contact ([`compressive_time`]), the time during which
/// friction can act: k_t = 2/7 k_n (pi^2 + ln^2 e_t) / (omega_0 t_a)^2.
/// Without a tensile phase (e_n -> 1) this is the Deen et al. (2007) rule
/// [`deen_k_t`]. For e_t = 0 (no tangential half-period) it is 2/7 k_n.
pub fn matched_k_t(k_n: f64, e_n: f64, e_t: f64) -> f64 {
    if e_t <= 0.0 {
        return 2.0 / 7.0 * k_n;
    }
    let bt = -e_t.ln();
    let tau = compressive_time(e_n);
    2.0 / 7.0 * k_n * (PI * PI + bt * bt) / (tau * tau)
}

/// The Deen et al. (2007) tangential stiffness: the tangential damped period
/// equals the whole normal contact's, k_t = 2/7 k_n (pi^2 + ln^2 e_t)/(pi^2 + ln^2 e_n).
/// It returns e_t only if friction acts to the end of the contact.
pub fn deen_k_t(k_n: f64, e_n: f64, e_t: f64) -> f64 {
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
#[repr(C)]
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
#[repr(C)]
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
    /// Overlap delta_n [2.16] at the time of the positions, m; may be
    /// slightly negative for a pair that is closing or has just separated.
    pub delta: f64,
    /// Relative contact-point velocity [2.20] at the time of the positions
    /// (stored velocities plus half a kick of the last forces), m/s.
    pub v_ab: V3,
    /// The relative contact-point velocity that moved the particles over the
    /// last step (the integrator's stored velocities), m/s: the tangential
    /// spring is integrated with it, as the positions are.
    pub v_drift: V3,
    /// Whether the pair was in contact at the last evaluation (its history
    /// is active).
    pub active: bool,
}

/// Constants of one contact that depend on the reduced mass m_ab [2.18]
/// (computed once per pair type when the system is monodisperse).
#[derive(Debug, Clone, Copy, Default)]
pub struct PairMass {
    /// Normal and tangential damping coefficients, kg/s: [2.17] and [2.26]
    /// with the step-consistent prefactors of [`crate::dem::damping`].
    pub eta_n: f64,
    pub eta_t: f64,
}

/// Part [a, b] of the kick window [-half, half] (s, relative to t_n) where
/// the linear overlap delta + rate t is positive; empty when a >= b.
#[inline(always)]
fn active_window(delta: f64, rate: f64, half: f64) -> (f64, f64) {
    if rate > 0.0 {
        ((-delta / rate).max(-half), half)
    } else if rate < 0.0 {
        (-half, (-delta / rate).min(half))
    } else if delta > 0.0 {
        (-half, half)
    } else {
        (0.0, 0.0)
    }
}

/// Fraction of the last step [t_n - dt, t_n] in contact, and the time
/// (relative to t_n, s) up to which the spring was integrated: the overlap
/// moved linearly from delta - rate dt to delta with the drift rate.
#[inline(always)]
fn last_step_contact(delta: f64, rate: f64, dt: f64) -> (f64, f64) {
    let before = delta - rate * dt;
    match (before > 0.0, delta > 0.0) {
        (true, true) => (1.0, 0.0),
        (false, true) => (delta / (rate * dt), 0.0),
        (true, false) => (before / (before - delta), -delta / rate),
        // Not yet in contact: it begins -delta / rate from now (if closing).
        (false, false) => (0.0, if rate > 0.0 { -delta / rate } else { 0.0 }),
    }
}

/// Contact force on `a` for the contact `c` over a collision step `dt` (s),
/// or `None` when the pair is not in contact anywhere in the kick window
/// (its history is then cleared). Updates the pair's history.
///
/// Normal [2.15]: f = -w (k_n delta_mid + eta_n d'), where w is the window
/// fraction in contact, delta_mid the overlap at the middle of that part and
/// d' = v_ab . n the approach rate at the time of the positions. Tangential
/// [2.24]-[2.28] over the part of the window where f is compressive, the
/// Coulomb limit from the mean compressive force there.
#[inline(always)]
pub fn contact_force(law: &LawConst, c: &Contact, pm: &PairMass, hist: &mut History, dt: f64) -> Option<PairForce> {
    let Contact { n, delta, v_ab, v_drift, active } = *c;
    let PairMass { eta_n, eta_t } = *pm;
    let half = 0.5 * dt;
    let rate = v_ab.dot(&n);
    let v_t = v_ab - n * rate; // [2.21]-[2.22]
    let rate_d = v_drift.dot(&n);
    let u = v_drift - n * rate_d;
    let mut f = -(law.k_n * delta + eta_n * rate);
    // The common case: in contact over the whole window and the last step,
    // compressive to the window's end.
    // (Non-short-circuit `&`: half the contacts are separating, and a
    // branch on the sign of the rate would be mispredicted that often.)
    let separating_rate = rate.min(0.0);
    let compressive_to_end = law.k_n * (delta + separating_rate * half) + eta_n * separating_rate >= 0.0;
    let steady = active & (delta > rate.abs() * half) & (delta > rate_d * dt) & compressive_to_end;
    let (spring, trial, compressive) = if steady {
        let spring = rotate_spring(hist.spring, hist.normal, n) + u * dt;
        (spring, -(spring * law.k_t + v_t * eta_t), (-f).max(0.0))
    } else {
        // Normal force over the part of the window in contact.
        let (mut a, mut b) = (-half, half);
        if delta <= rate.abs() * half {
            (a, b) = active_window(delta, rate, half);
            if a >= b {
                *hist = History::default();
                return None;
            }
            let w = (b - a) / dt;
            f = -w * (law.k_n * (delta + rate * 0.5 * (a + b)) + eta_n * rate);
        }
        // Friction acts while the normal force is compressive: while
        // separating (rate < 0) that ends where k_n delta(t) + eta_n rate = 0.
        if rate < 0.0 && law.k_n * (delta + rate * b) + eta_n * rate < 0.0 {
            b = b.min(-delta / rate - eta_n / law.k_n);
        }
        let (w, mid) = if a < b { ((b - a) / dt, 0.5 * (a + b)) } else { (0.0, 0.0) };
        // Mean compressive force over that part of the window (>= 0).
        let compressive = (w * (law.k_n * (delta + rate * mid) + eta_n * rate)).max(0.0);
        // Tangential spring: rotated with the contact plane [2.29]-[2.31],
        // then integrated with the drift velocity over the part of the last
        // step in contact [2.28]; it holds for time t_ref (from now).
        let (frac, t_ref) = last_step_contact(delta, rate_d, dt);
        let spring = if active { rotate_spring(hist.spring, hist.normal, n) } else { V3::zeros() } + u * (dt * frac);
        // Trial force with the spring at the mid-point of the friction window.
        (spring, -(spring * law.k_t + v_t * (law.k_t * (mid - t_ref) + eta_t)) * w, compressive)
    };
    let limit = law.mu * compressive;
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
        let spring = if law.k_t > 0.0 { t * (limit / law.k_t) } else { V3::zeros() };
        (-t * limit, spring)
    };
    hist.spring = spring;
    hist.normal = n;
    Some(PairForce { force: n * f + f_t, n_cross_ft: n.cross(&f_t) })
}
