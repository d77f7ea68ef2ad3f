//! Binary collisions against the analytic linear spring-dashpot solution
//! (`docs/model.md`, Contacts): restitution [2.17] and contact time, the
//! Coulomb impulse while sliding [2.24] and the tangential restitution while
//! sticking, at collision steps that do not divide the contact time (the
//! steps per contact are not integers and the contact begins at 25 phases
//! of a step), for both integrators, particle-particle and particle-wall.

mod common;
use common::law;
use spoutlab::config::case::{Integrator, PairLaw};
use spoutlab::dem::contact::LawConst;
use spoutlab::dem::particles::Particles;
use spoutlab::dem::probe::{self, mass, pp_impact, pw_impact, pw_tangential_ratio, D};
use spoutlab::dem::walls::Wall;
use spoutlab::V3;

const INTEGRATORS: [Integrator; 2] = [Integrator::SymplecticEuler, Integrator::VelocityVerlet];

/// Steps per contact from 20 to 60, none of them whole.
fn steps_20_to_60() -> Vec<f64> {
    (0..11).map(|k| 20.0 + 0.37 + 3.93 * k as f64).collect()
}

/// 25 phases of the contact's start within a step.
fn phases() -> Vec<f64> {
    (0..25).map(|j| (j as f64 + 0.5) / 25.0).collect()
}

/// The default law of a case (k_t unset: the matched stiffness).
fn default_law(e_n: f64, e_t: f64, mu: f64) -> PairLaw {
    PairLaw { e_n, e_t, mu, k_n: 1.0e4, k_t: None }
}

/// Largest relative restitution error of p-p and p-w head-on impacts over
/// the phases, and the largest contact-time error.
fn worst_head_on(l: &PairLaw, spc: f64, integ: Integrator) -> (f64, f64) {
    let (mut e_err, mut t_err) = (0.0f64, 0.0f64);
    for ph in phases() {
        for (imp, tc) in [pp_impact(l, spc, ph, 1.0, 0.0, integ).unwrap(), pw_impact(l, spc, ph, 1.0, 0.0, integ).unwrap()] {
            e_err = e_err.max((imp.e_n - l.e_n).abs() / l.e_n);
            t_err = t_err.max((imp.t_contact - tc).abs() / tc);
        }
    }
    (e_err, t_err)
}

#[test]
fn head_on_restitution_at_any_step_20_to_60() {
    for integ in INTEGRATORS {
        for e in [0.2, 0.5, 0.8, 0.97] {
            let l = default_law(e, 0.33, 0.1);
            for spc in steps_20_to_60() {
                let (e_err, t_err) = worst_head_on(&l, spc, integ);
                assert!(e_err <= 0.01, "{integ:?} e_n = {e}, {spc:.2} steps per contact: restitution error {:.3}%", 100.0 * e_err);
                // The contact time is read off the gap crossings (linear
                // interpolation between steps): a step's worth of resolution.
                assert!(t_err <= 1.5 / spc, "{integ:?} e_n = {e}, {spc:.2} steps: contact time error {:.3}%", 100.0 * t_err);
            }
        }
    }
}

#[test]
fn head_on_restitution_at_the_seeds_own_step() {
    // 3 mm glass, k_n = 1e4 N/m, dt_coll = 1e-5 s: about 13 steps per contact.
    let m = mass(D);
    for integ in INTEGRATORS {
        for e in [0.2, 0.5, 0.8, 0.97] {
            let l = default_law(e, 0.33, 0.1);
            let spc = LawConst::from_law(&l).contact_time(m / 2.0) / 1.0e-5;
            assert!((12.0..16.0).contains(&spc), "{spc}");
            let (e_err, _) = worst_head_on(&l, spc, integ);
            assert!(e_err <= 0.03, "{integ:?} e_n = {e}, {spc:.2} steps per contact: restitution error {:.3}%", 100.0 * e_err);
        }
    }
}

#[test]
fn zero_restitution_does_not_rebound() {
    // Critical damping: the overlap decays to zero without ever separating.
    let l = law(0.0, 0.33, 0.1, 1.0e4, true);
    let (pp, _) = pp_impact(&l, 50.0, 0.5, 1.0, 0.0, Integrator::SymplecticEuler).unwrap();
    let (pw, _) = pw_impact(&l, 50.0, 0.5, 1.0, 0.0, Integrator::SymplecticEuler).unwrap();
    for (name, imp) in [("pp", pp), ("pw", pw)] {
        assert!(imp.t_contact.is_nan(), "{name}: e_n = 0 contact ended, the particles separated");
        assert!(imp.e_n.abs() < 1e-6, "{name}: e_n = 0 rebound speed ratio {}", imp.e_n);
    }
}

/// The compressive normal impulse of a head-on contact over m_ab v_0, from
/// the analytic solution delta(t) = (v_0/w) e^{-beta t} sin(w t): the force
/// k delta + eta delta' is compressive until t_a, where
/// tan(w t_a) = -2 beta w / (w^2 - beta^2); the impulse up to t_a is
/// m_ab (v_0 - delta'(t_a)). Friction acts on this part only.
fn compressive_impulse(e_n: f64) -> f64 {
    let b = -e_n.ln();
    let zeta = b / (std::f64::consts::PI.powi(2) + b * b).sqrt();
    let w = (1.0 - zeta * zeta).sqrt();
    let t_a = (std::f64::consts::PI - (2.0 * zeta * w).atan2(w * w - zeta * zeta)) / w;
    let rate = (-zeta * t_a).exp() * ((w * t_a).cos() - zeta / w * (w * t_a).sin());
    1.0 - rate
}

#[test]
fn compressive_impulse_reference_is_the_analytic_one() {
    // Undamped: the whole impulse 2 m v_0 is compressive; e_n = 0.2: the
    // tensile end of the unclipped contact takes about 10%.
    assert!((compressive_impulse(1.0 - 1e-12) - 2.0).abs() < 1e-6);
    let r = compressive_impulse(0.2) / 1.2;
    assert!(r > 1.09 && r < 1.12, "{r}");
}

#[test]
fn sliding_gives_the_coulomb_impulse_of_the_compressive_force() {
    let m = mass(D);
    for integ in INTEGRATORS {
        for e in [0.2, 0.97] {
            let jc = compressive_impulse(e);
            for spc in [20.37, 33.1, 58.7] {
                for ph in [0.13, 0.51, 0.88] {
                    // Particle-wall: v_t = 5 m/s, v_n = 1 m/s, mu = 0.3: the
                    // contact point slows by at most 3.5 mu J_c / m ~ 1.4 m/s,
                    // so it slides throughout.
                    let mu = 0.3;
                    let l = default_law(e, 0.33, mu);
                    let (imp, _) = pw_impact(&l, spc, ph, 1.0, 5.0, integ).unwrap();
                    let jt = m * (5.0 - imp.v_after.x);
                    let expect = mu * jc * m;
                    assert!((jt - expect).abs() <= 0.01 * expect, "pw {integ:?} e_n={e} {spc} steps, phase {ph}: impulse {jt:e} vs {expect:e}");
                    let w_expect = 5.0 * jt / (2.0 * m * D / 2.0);
                    assert!((imp.w_after.y - w_expect).abs() <= 1e-9 * w_expect, "angular impulse {} vs {w_expect}", imp.w_after.y);

                    // Particle-particle: both spheres spin about z so the
                    // contact points slip at 5 m/s along y; J_t = I |dw| / r.
                    let mu = 0.1;
                    let l = default_law(e, 0.33, mu);
                    let w = 5.0 / D;
                    let (imp, _) = pp_impact(&l, spc, ph, 1.0, w, integ).unwrap();
                    let jt = 0.4 * m * (D / 2.0) * (w - imp.w_after.z).abs();
                    let expect = mu * jc * (m / 2.0);
                    assert!((jt - expect).abs() <= 0.01 * expect, "pp {integ:?} e_n={e} {spc} steps, phase {ph}: impulse {jt:e} vs {expect:e}");
                    assert!((imp.v_after + imp.v1_after).norm() < 1e-12, "pp momentum");
                }
            }
        }
    }
}

#[test]
fn sticking_with_the_default_stiffness_returns_e_t() {
    // mu = 10 keeps the contact stuck while the normal force is compressive.
    for integ in INTEGRATORS {
        for e_n in [0.97, 0.5] {
            for e_t in [0.33, 0.7] {
                let l = default_law(e_n, e_t, 10.0);
                for spc in [20.37, 27.9, 41.3, 58.7] {
                    for ph in [0.07, 0.29, 0.53, 0.81] {
                        let ratio = pw_tangential_ratio(&l, spc, ph, 1.0, 0.1, integ).unwrap();
                        assert!((ratio - e_t).abs() <= 0.01 * e_t, "{integ:?} e_n={e_n} e_t={e_t}, {spc} steps, phase {ph}: ratio {ratio}");
                    }
                }
            }
        }
    }
}

/// A sphere moving at 1 m/s along `dir` (unit) towards the wall point
/// `touch`, its surface `(10 + phase)` steps of travel away. Returns e_n.
fn curved_or_solid_wall_e_n(l: &PairLaw, wall: &Wall, touch: V3, dir: V3, spc: f64, ph: f64, integ: Integrator) -> f64 {
    let (m, r) = (mass(D), D / 2.0);
    let dt = LawConst::from_law(l).contact_time(m) / spc;
    let mut p = Particles::default();
    p.push(0, r, probe::RHO, touch - dir * (r + (10.0 + ph) * dt), dir);
    let mut sys = probe::system(p, vec![wall.clone()], l, l, V3::zeros(), dt, integ, V3::zeros(), V3::repeat(0.2));
    let imp = probe::run_impact(&mut sys, |s| (touch - s.p.pos[0]).dot(&dir) - r, |s| s.p.vel[0].dot(&dir), 1.0).unwrap();
    imp.e_n
}

#[test]
fn head_on_restitution_on_cylinder_and_solid_walls() {
    // The inner surface of a vertical cylinder (radial impact) and the top
    // and a side face of an internal solid box, at steps that do not divide
    // the contact time: the same exactness as a plane.
    let (cx, cy, radius) = (0.1, 0.1, 0.05);
    let cyl = Wall::Cylinder { cx, cy, radius };
    let boxw = Wall::Solid { min: V3::new(0.07, 0.07, 0.0), max: V3::new(0.13, 0.13, 0.04) };
    for integ in INTEGRATORS {
        for e in [0.2, 0.8, 0.97] {
            let l = default_law(e, 0.33, 0.1);
            for spc in [21.3, 37.9] {
                for ph in [0.11, 0.47, 0.83] {
                    let cases = [
                        ("cylinder", &cyl, V3::new(cx + radius, cy, 0.1), V3::x()),
                        ("box top", &boxw, V3::new(0.1, 0.1, 0.04), -V3::z()),
                        ("box side", &boxw, V3::new(0.07, 0.1, 0.02), V3::x()),
                    ];
                    for (name, wall, touch, dir) in cases {
                        let got = curved_or_solid_wall_e_n(&l, wall, touch, dir, spc, ph, integ);
                        assert!((got - e).abs() <= 0.01 * e, "{name} {integ:?} e_n = {e}, {spc} steps per contact, phase {ph}: e_n {got}");
                    }
                }
            }
        }
    }
}
