//! Binary collisions against the analytic linear spring-dashpot solution
//! (physics.md section 4): restitution [2.17], contact time, the Coulomb
//! impulse while sliding [2.24] and tangential restitution while sticking.
//! The 1% tolerances are the spec's ("within 1% at 50 steps per contact").

mod common;
use common::*;
use spoutlab::config::case::Integrator;
use spoutlab::dem::contact::V3;
use spoutlab::dem::particles::Particles;

/// Outcome of one simulated binary collision.
struct Impact {
    /// Normal restitution measured from the velocities before and after.
    e_n: f64,
    /// Contact duration from the linearly interpolated gap crossings, s.
    t_contact: f64,
    /// Particle 0's velocity and angular velocity after the collision.
    v_after: V3,
    w_after: V3,
    /// For pairs, particle 1's.
    v1_after: V3,
}

/// Run until the contact has ended (or `max_t` elapsed), tracking the gap.
fn run_impact(sys: &mut spoutlab::dem::DemSystem, gap: impl Fn(&spoutlab::dem::DemSystem) -> f64, vn: impl Fn(&spoutlab::dem::DemSystem) -> f64, max_t: f64) -> Impact {
    let vn0 = vn(sys);
    let mut g_prev = gap(sys);
    let (mut t_start, mut t_end) = (f64::NAN, f64::NAN);
    let dt = sys.dt;
    while sys.time < max_t {
        sys.step().expect("step");
        let g = gap(sys);
        if g_prev > 0.0 && g <= 0.0 && t_start.is_nan() {
            t_start = sys.time - dt * g.abs() / (g_prev - g);
        }
        if g_prev <= 0.0 && g > 0.0 && !t_start.is_nan() {
            t_end = sys.time - dt * g / (g - g_prev);
            break;
        }
        g_prev = g;
    }
    let vn1 = vn(sys);
    Impact {
        e_n: -vn1 / vn0,
        t_contact: t_end - t_start,
        v_after: sys.p.vel[0],
        w_after: sys.p.omega[0],
        v1_after: if sys.p.len() > 1 { sys.p.vel[1] } else { V3::zeros() },
    }
}

/// Two equal spheres approaching along x at relative speed `v`, the contact
/// beginning `phase` of a step after a whole number of steps.
fn pp_impact(e_n: f64, steps_per_contact: f64, phase: f64, v: f64, integ: Integrator) -> (Impact, f64) {
    let l = law(e_n, 0.33, 0.1, 1.0e4, true);
    let m = mass(D);
    let tc = t_c(&l, m / 2.0);
    let dt = tc / steps_per_contact;
    let gap0 = (10.0 + phase) * v * dt;
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05 - D / 2.0 - gap0 / 2.0, 0.05, 0.05), V3::new(v / 2.0, 0.0, 0.0));
    p.push(0, D / 2.0, RHO, V3::new(0.05 + D / 2.0 + gap0 / 2.0, 0.05, 0.05), V3::new(-v / 2.0, 0.0, 0.0));
    let mut sys = system(p, vec![], &l, &l, V3::zeros(), dt, integ, V3::zeros(), V3::repeat(0.1));
    let imp = run_impact(
        &mut sys,
        |s| (s.p.pos[1] - s.p.pos[0]).norm() - D,
        |s| (s.p.vel[0] - s.p.vel[1]).dot(&(s.p.pos[1] - s.p.pos[0]).normalize()),
        40.0 * tc,
    );
    (imp, tc)
}

/// A sphere falling onto the plane z = 0 at speed `v` (no gravity).
fn pw_impact(e_n: f64, steps_per_contact: f64, phase: f64, v: f64, integ: Integrator) -> (Impact, f64) {
    let l = law(e_n, 0.33, 0.3, 1.0e4, true);
    let m = mass(D);
    let tc = t_c(&l, m);
    let dt = tc / steps_per_contact;
    let gap0 = (10.0 + phase) * v * dt;
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05, 0.05, D / 2.0 + gap0), V3::new(0.0, 0.0, -v));
    let walls = vec![plane([0.0; 3], [0.0, 0.0, 1.0])];
    let mut sys = system(p, walls, &l, &l, V3::zeros(), dt, integ, V3::zeros(), V3::repeat(0.1));
    let imp = run_impact(&mut sys, |s| s.p.pos[0].z - D / 2.0, |s| -s.p.vel[0].z, 40.0 * tc);
    (imp, tc)
}

#[test]
fn head_on_restitution_and_contact_time_pp_and_pw() {
    for integ in [Integrator::SymplecticEuler, Integrator::VelocityVerlet] {
        for &e in &[0.2, 0.5, 0.97, 1.0] {
            for &phase in &[0.1, 0.5, 0.9] {
                let (imp, tc) = pp_impact(e, 50.0, phase, 1.0, integ);
                assert!((imp.e_n - e).abs() <= 0.01 * e, "pp {integ:?} e_n={e} phase={phase}: measured {}", imp.e_n);
                assert!((imp.t_contact - tc).abs() <= 0.01 * tc, "pp {integ:?} e_n={e}: t_contact {} vs t_c {tc}", imp.t_contact);
                let (imp, tc) = pw_impact(e, 50.0, phase, 1.0, integ);
                assert!((imp.e_n - e).abs() <= 0.01 * e, "pw {integ:?} e_n={e} phase={phase}: measured {}", imp.e_n);
                assert!((imp.t_contact - tc).abs() <= 0.01 * tc, "pw {integ:?} e_n={e}: t_contact {} vs t_c {tc}", imp.t_contact);
            }
        }
    }
}

#[test]
fn zero_restitution_does_not_rebound() {
    // Critical damping: the overlap decays to zero without ever separating.
    for pw in [false, true] {
        let (imp, _) = if pw { pw_impact(0.0, 50.0, 0.5, 1.0, Integrator::SymplecticEuler) } else { pp_impact(0.0, 50.0, 0.5, 1.0, Integrator::SymplecticEuler) };
        assert!(imp.t_contact.is_nan(), "e_n = 0 contact ended (pw={pw}): the particles separated");
        assert!(imp.e_n.abs() < 1e-6, "e_n = 0 rebound speed ratio {} (pw={pw})", imp.e_n);
    }
}

#[test]
fn oblique_sliding_gives_coulomb_impulse() {
    // Particle-wall: v_t = 5 m/s, v_n = 1 m/s, mu = 0.3. The contact point
    // slows by 3.5 mu (1+e) v_n ~ 2 m/s < 5 m/s: sliding throughout, so the
    // tangential impulse is mu (1 + e_n) m v_n.
    for &e in &[0.97, 0.9] {
        let mu = 0.3;
        let l = law(e, 0.33, mu, 1.0e4, true);
        let m = mass(D);
        let tc = t_c(&l, m);
        let dt = tc / 50.0;
        let mut p = Particles::default();
        p.push(0, D / 2.0, RHO, V3::new(0.05, 0.05, D / 2.0 + 10.5 * dt), V3::new(5.0, 0.0, -1.0));
        let mut sys = system(p, vec![plane([0.0; 3], [0.0, 0.0, 1.0])], &l, &l, V3::zeros(), dt, Integrator::SymplecticEuler, V3::zeros(), V3::repeat(0.2));
        let imp = run_impact(&mut sys, |s| s.p.pos[0].z - D / 2.0, |s| -s.p.vel[0].z, 40.0 * tc);
        let jt = m * (5.0 - imp.v_after.x);
        let expect = mu * (1.0 + e) * m * 1.0;
        assert!((jt - expect).abs() <= 0.01 * expect, "pw sliding e_n={e}: impulse {jt} vs {expect}");
        // The friction torque spins the sphere: Delta w = r J / I = 5 J / (2 m r).
        let w_expect = 5.0 * jt / (2.0 * m * D / 2.0);
        assert!((imp.w_after.y - w_expect).abs() <= 1e-9 * w_expect.abs(), "angular momentum about the contact point");
    }
    // Particle-particle: spin-driven slip (both spheres spin about z so the
    // contact points slip at 5 m/s along y) without tangential translation.
    for &e in &[0.97, 0.9] {
        let mu = 0.1;
        let l = law(e, 0.33, mu, 1.0e4, true);
        let m = mass(D);
        let tc = t_c(&l, m / 2.0);
        let dt = tc / 50.0;
        let gap0 = 10.5 * dt;
        let mut p = Particles::default();
        p.push(0, D / 2.0, RHO, V3::new(0.05 - D / 2.0 - gap0 / 2.0, 0.05, 0.05), V3::new(0.5, 0.0, 0.0));
        p.push(0, D / 2.0, RHO, V3::new(0.05 + D / 2.0 + gap0 / 2.0, 0.05, 0.05), V3::new(-0.5, 0.0, 0.0));
        let w = 5.0 / (2.0 * D / 2.0);
        p.omega[0] = V3::new(0.0, 0.0, w);
        p.omega[1] = V3::new(0.0, 0.0, w);
        let mut sys = system(p, vec![], &l, &l, V3::zeros(), dt, Integrator::SymplecticEuler, V3::zeros(), V3::repeat(0.1));
        let imp = run_impact(
            &mut sys,
            |s| (s.p.pos[1] - s.p.pos[0]).norm() - D,
            |s| (s.p.vel[0] - s.p.vel[1]).dot(&(s.p.pos[1] - s.p.pos[0]).normalize()),
            40.0 * tc,
        );
        // Angular impulse is exact whatever the line of centres does: only
        // the tangential force has a torque, r n x F_t, so J_t = I |dw| / r.
        let jt = 0.4 * m * (D / 2.0) * (w - imp.w_after.z).abs();
        let expect = mu * (1.0 + e) * (m / 2.0) * 1.0;
        assert!((jt - expect).abs() <= 0.01 * expect, "pp sliding e_n={e}: impulse {jt} vs {expect}");
        // Momentum is conserved exactly (Newton's third law, pair force once).
        assert!((imp.v_after + imp.v1_after).norm() < 1e-12, "pp momentum");
    }
}

#[test]
fn oblique_sticking_returns_tangential_restitution() {
    // mu = 10: the contact sticks; with the matched k_t the contact point's
    // tangential velocity reverses with ratio -e_t over one contact.
    for &e_t in &[0.33, 0.7] {
        for &phase in &[0.1, 0.5, 0.9] {
            let l = spoutlab::config::case::PairLaw { e_t, ..law(0.97, e_t, 10.0, 1.0e4, true) };
            let m = mass(D);
            let tc = t_c(&l, m);
            let dt = tc / 50.0;
            let r = D / 2.0;
            let mut p = Particles::default();
            p.push(0, r, RHO, V3::new(0.05, 0.05, r + (10.0 + phase) * dt), V3::new(0.1, 0.0, -1.0));
            let mut sys = system(p, vec![plane([0.0; 3], [0.0, 0.0, 1.0])], &l, &l, V3::zeros(), dt, Integrator::SymplecticEuler, V3::zeros(), V3::repeat(0.2));
            let n = V3::new(0.0, 0.0, -1.0);
            let cp = |v: V3, w: V3| v + (w * r).cross(&n);
            let before = cp(sys.p.vel[0], sys.p.omega[0]).x;
            let imp = run_impact(&mut sys, |s| s.p.pos[0].z - r, |s| -s.p.vel[0].z, 40.0 * tc);
            let after = cp(imp.v_after, imp.w_after).x;
            let ratio = -after / before;
            assert!((ratio - e_t).abs() <= 0.01 * e_t, "sticking e_t={e_t} phase={phase}: ratio {ratio}");
        }
    }
}

#[test]
#[ignore]
fn print_sticking() {
    for &spc in &[20.0, 50.0, 100.0, 200.0] {
        for &phase in &[0.1, 0.5, 0.9] {
            let e_t = 0.33;
            let l = spoutlab::config::case::PairLaw { e_t, ..law(0.97, e_t, 10.0, 1.0e4, true) };
            let m = mass(D);
            let tc = t_c(&l, m);
            let dt = tc / spc;
            let r = D / 2.0;
            let mut p = Particles::default();
            p.push(0, r, RHO, V3::new(0.05, 0.05, r + (10.0 + phase) * dt), V3::new(0.1, 0.0, -1.0));
            let mut sys = system(p, vec![plane([0.0; 3], [0.0, 0.0, 1.0])], &l, &l, V3::zeros(), dt, Integrator::SymplecticEuler, V3::zeros(), V3::repeat(0.2));
            let n = V3::new(0.0, 0.0, -1.0);
            let cp = |v: V3, w: V3| v + (w * r).cross(&n);
            let before = cp(sys.p.vel[0], sys.p.omega[0]).x;
            let imp = run_impact(&mut sys, |s| s.p.pos[0].z - r, |s| -s.p.vel[0].z, 40.0 * tc);
            let after = cp(imp.v_after, imp.w_after).x;
            println!("spc {spc} phase {phase}: e_t ratio {:.5}", -after / before / e_t);
        }
    }
}

#[test]
#[ignore]
fn print_table() {
    for integ in [Integrator::SymplecticEuler] {
        for &spc in &[20.0, 50.0, 100.0, 200.0] {
            for &e in &[0.2, 0.5, 0.97, 1.0] {
                for &phase in &[0.1, 0.5, 0.9] {
                    let (imp, tc) = pp_impact(e, spc, phase, 1.0, integ);
                    let (imp2, tc2) = pw_impact(e, spc, phase, 1.0, integ);
                    println!("spc {spc} e {e} phase {phase}: pp e {:.5} t {:.5} | pw e {:.5} t {:.5}", imp.e_n / e, imp.t_contact / tc, imp2.e_n / e, imp2.t_contact / tc2);
                }
            }
        }
    }
}
