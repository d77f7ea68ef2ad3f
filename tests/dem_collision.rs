//! Binary collisions against the analytic linear spring-dashpot solution
//! (physics.md section 4): restitution [2.17], contact time, the Coulomb
//! impulse while sliding [2.24] and tangential restitution while sticking.
//! The 1% tolerances are the spec's ("within 1% at 50 steps per contact").

mod common;
use common::law;
use spoutlab::config::case::{Integrator, PairLaw};
use spoutlab::dem::probe::{mass, pp_impact, pw_impact, pw_tangential_ratio, D};

#[test]
fn head_on_restitution_and_contact_time_pp_and_pw() {
    for integ in [Integrator::SymplecticEuler, Integrator::VelocityVerlet] {
        for &e in &[0.2, 0.5, 0.97, 1.0] {
            let l = law(e, 0.33, 0.1, 1.0e4, true);
            for &phase in &[0.1, 0.5, 0.9] {
                let (imp, tc) = pp_impact(&l, 50.0, phase, 1.0, 0.0, integ).unwrap();
                assert!((imp.e_n - e).abs() <= 0.01 * e, "pp {integ:?} e_n={e} phase={phase}: measured {}", imp.e_n);
                assert!((imp.t_contact - tc).abs() <= 0.01 * tc, "pp {integ:?} e_n={e}: t_contact {} vs t_c {tc}", imp.t_contact);
                let (imp, tc) = pw_impact(&l, 50.0, phase, 1.0, 0.0, integ).unwrap();
                assert!((imp.e_n - e).abs() <= 0.01 * e, "pw {integ:?} e_n={e} phase={phase}: measured {}", imp.e_n);
                assert!((imp.t_contact - tc).abs() <= 0.01 * tc, "pw {integ:?} e_n={e}: t_contact {} vs t_c {tc}", imp.t_contact);
            }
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

#[test]
fn oblique_sliding_gives_coulomb_impulse() {
    let m = mass(D);
    for &e in &[0.97, 0.9] {
        // Particle-wall: v_t = 5 m/s, v_n = 1 m/s, mu = 0.3. The contact point
        // slows by 3.5 mu (1+e) v_n ~ 2 m/s < 5 m/s: sliding throughout, so the
        // tangential impulse is mu (1 + e_n) m v_n.
        let mu = 0.3;
        let l = law(e, 0.33, mu, 1.0e4, true);
        let (imp, _) = pw_impact(&l, 50.0, 0.5, 1.0, 5.0, Integrator::SymplecticEuler).unwrap();
        let jt = m * (5.0 - imp.v_after.x);
        let expect = mu * (1.0 + e) * m;
        assert!((jt - expect).abs() <= 0.01 * expect, "pw sliding e_n={e}: impulse {jt} vs {expect}");
        // The same impulse spins the sphere: dw = r J / I = 5 J / (2 m r).
        let w_expect = 5.0 * jt / (2.0 * m * D / 2.0);
        assert!((imp.w_after.y - w_expect).abs() <= 1e-9 * w_expect, "angular impulse {} vs {w_expect}", imp.w_after.y);

        // Particle-particle: both spheres spin about z so the contact points
        // slip at 5 m/s along y. Only the tangential force has a torque
        // (r n x F_t), so J_t = I |dw| / r whatever the line of centres does.
        let mu = 0.1;
        let l = law(e, 0.33, mu, 1.0e4, true);
        let w = 5.0 / D;
        let (imp, _) = pp_impact(&l, 50.0, 0.5, 1.0, w, Integrator::SymplecticEuler).unwrap();
        let jt = 0.4 * m * (D / 2.0) * (w - imp.w_after.z).abs();
        let expect = mu * (1.0 + e) * (m / 2.0);
        assert!((jt - expect).abs() <= 0.01 * expect, "pp sliding e_n={e}: impulse {jt} vs {expect}");
        // Momentum is conserved exactly (the pair force is applied once).
        assert!((imp.v_after + imp.v1_after).norm() < 1e-12, "pp momentum");
    }
}

#[test]
fn oblique_sticking_returns_tangential_restitution() {
    // mu = 10 keeps the contact stuck; with the matched k_t the contact
    // point's tangential velocity reverses with ratio -e_t over one contact.
    for &e_t in &[0.33, 0.7] {
        let l = PairLaw { e_t, ..law(0.97, e_t, 10.0, 1.0e4, true) };
        for &phase in &[0.1, 0.5, 0.9] {
            let ratio = pw_tangential_ratio(&l, 50.0, phase, 1.0, 0.1, Integrator::SymplecticEuler).unwrap();
            assert!((ratio - e_t).abs() <= 0.01 * e_t, "sticking e_t={e_t} phase={phase}: ratio {ratio}");
        }
    }
}
