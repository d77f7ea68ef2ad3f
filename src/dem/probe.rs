//! Controlled contact experiments with a known analytic answer: binary
//! head-on, oblique sliding and sticking impacts, and an elastic gas in a box.
//! Used by the tests (against [2.17], [2.24], e_t) and by
//! `spoutlab sweep dem-step` (error against collision step and integrator).

use crate::config::case::{Integrator, PairLaw};
use crate::dem::contact::{LawConst, V3};
use crate::dem::particles::Particles;
use crate::dem::walls::Wall;
use crate::dem::DemSystem;
use crate::error::NumericalError;
use std::f64::consts::PI;

/// Particles of the probes: 3 mm glass (the seed's chapter 5 beads).
pub const D: f64 = 3.0e-3;
pub const RHO: f64 = 2505.0;

pub fn mass(d: f64) -> f64 {
    RHO * PI * d * d * d / 6.0
}

/// Outcome of one binary collision.
#[derive(Debug, Clone, Copy)]
pub struct Impact {
    /// Normal restitution from the normal velocities before and after.
    pub e_n: f64,
    /// Contact duration from linearly interpolated gap crossings, s (NaN if
    /// the contact never ended).
    pub t_contact: f64,
    /// Particle 0's velocity and angular velocity after the collision.
    pub v_after: V3,
    pub w_after: V3,
    /// Particle 1's velocity after (pairs), else zero.
    pub v1_after: V3,
    /// Largest overlap over d during the contact.
    pub max_overlap_over_d: f64,
}

/// A system of the given particles and walls without gravity, overlap guard
/// relaxed to 0.5 d (probes deliberately go to large overlaps).
#[allow(clippy::too_many_arguments)]
pub fn system(p: Particles, walls: Vec<Wall>, pp: &PairLaw, pw: &PairLaw, g: V3, dt: f64, integ: Integrator, lo: V3, hi: V3) -> DemSystem {
    DemSystem::new(
        p,
        walls,
        crate::dem::DemParams {
            pp: LawConst::from_law(pp),
            pw: LawConst::from_law(pw),
            gravity: g,
            dt,
            integrator: integ,
            max_overlap_over_d: 0.5,
            bbox: (lo, hi),
            skin_over_d: 0.2,
        },
    )
}

pub fn plane(point: [f64; 3], normal: [f64; 3]) -> Wall {
    Wall::Plane { point: V3::from(point), normal: V3::from(normal) }
}

/// Run until the contact has ended (or `max_t` elapsed), tracking the gap.
pub fn run_impact(sys: &mut DemSystem, gap: impl Fn(&DemSystem) -> f64, vn: impl Fn(&DemSystem) -> f64, max_t: f64) -> Result<Impact, NumericalError> {
    let vn0 = vn(sys);
    let mut g_prev = gap(sys);
    let (mut t_start, mut t_end) = (f64::NAN, f64::NAN);
    let dt = sys.dt;
    let mut max_ov = 0.0f64;
    while sys.time < max_t {
        sys.step()?;
        let g = gap(sys);
        max_ov = max_ov.max(-g / D);
        if g_prev > 0.0 && g <= 0.0 && t_start.is_nan() {
            t_start = sys.time - dt * g.abs() / (g_prev - g);
        }
        if g_prev <= 0.0 && g > 0.0 && !t_start.is_nan() {
            t_end = sys.time - dt * g / (g - g_prev);
            break;
        }
        g_prev = g;
    }
    // The kick window of the next evaluation may still hold the last part
    // of the contact: step until no contact is left (free flight after).
    if !t_end.is_nan() {
        for _ in 0..4 {
            sys.step()?;
        }
    }
    Ok(Impact {
        e_n: -vn(sys) / vn0,
        t_contact: t_end - t_start,
        v_after: sys.p.vel[0],
        w_after: sys.p.omega[0],
        v1_after: if sys.p.len() > 1 { sys.p.vel[1] } else { V3::zeros() },
        max_overlap_over_d: max_ov,
    })
}

/// Two equal spheres approaching along x at relative speed `v` (m/s), with
/// optional equal spins `w_z` (rad/s) about z; the contact begins `phase` of
/// a step after a whole number of steps. Returns the impact and t_c.
pub fn pp_impact(l: &PairLaw, steps_per_contact: f64, phase: f64, v: f64, w_z: f64, integ: Integrator) -> Result<(Impact, f64), NumericalError> {
    let m = mass(D);
    let tc = LawConst::from_law(l).contact_time(m / 2.0);
    let dt = tc / steps_per_contact;
    let gap0 = (10.0 + phase) * v * dt;
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05 - D / 2.0 - gap0 / 2.0, 0.05, 0.05), V3::new(v / 2.0, 0.0, 0.0));
    p.push(0, D / 2.0, RHO, V3::new(0.05 + D / 2.0 + gap0 / 2.0, 0.05, 0.05), V3::new(-v / 2.0, 0.0, 0.0));
    p.omega[0] = V3::new(0.0, 0.0, w_z);
    p.omega[1] = V3::new(0.0, 0.0, w_z);
    let mut sys = system(p, vec![], l, l, V3::zeros(), dt, integ, V3::zeros(), V3::repeat(0.1));
    let imp =
        run_impact(&mut sys, |s| (s.p.pos[1] - s.p.pos[0]).norm() - D, |s| (s.p.vel[0] - s.p.vel[1]).dot(&(s.p.pos[1] - s.p.pos[0]).normalize()), 60.0 * tc)?;
    Ok((imp, tc))
}

/// A sphere hitting the plane z = 0 with normal speed `v_n` and tangential
/// speed `v_t` along x (m/s). Returns the impact and t_c.
pub fn pw_impact(l: &PairLaw, steps_per_contact: f64, phase: f64, v_n: f64, v_t: f64, integ: Integrator) -> Result<(Impact, f64), NumericalError> {
    let m = mass(D);
    let tc = LawConst::from_law(l).contact_time(m);
    let dt = tc / steps_per_contact;
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05, 0.05, D / 2.0 + (10.0 + phase) * v_n * dt), V3::new(v_t, 0.0, -v_n));
    let mut sys = system(p, vec![plane([0.0; 3], [0.0, 0.0, 1.0])], l, l, V3::zeros(), dt, integ, V3::zeros(), V3::repeat(0.2));
    let imp = run_impact(&mut sys, |s| s.p.pos[0].z - D / 2.0, |s| -s.p.vel[0].z, 60.0 * tc)?;
    Ok((imp, tc))
}

/// Contact-point tangential velocity ratio -after/before of a wall impact
/// (the measured e_t of a sticking contact).
pub fn pw_tangential_ratio(l: &PairLaw, steps_per_contact: f64, phase: f64, v_n: f64, v_t: f64, integ: Integrator) -> Result<f64, NumericalError> {
    let (imp, _) = pw_impact(l, steps_per_contact, phase, v_n, v_t, integ)?;
    let n = V3::new(0.0, 0.0, -1.0);
    let after = imp.v_after + (imp.w_after * (D / 2.0)).cross(&n);
    Ok(-after.x / v_t)
}

/// Result of the elastic-gas probe.
#[derive(Debug, Clone, Copy)]
pub struct GasRun {
    /// Relative change of kinetic + spring energy.
    pub energy_drift: f64,
    pub collisions_per_particle: f64,
    pub particle_steps: f64,
    pub wall_s: f64,
}

/// 64 spheres (seeded velocities in [-1, 1] m/s) in a closed 2 cm box, no
/// gravity, run until every particle has had `collisions` collisions.
pub fn elastic_gas(l: &PairLaw, steps_per_contact: f64, collisions: u64, integ: Integrator) -> Result<GasRun, NumericalError> {
    let m = mass(D);
    let dt = LawConst::from_law(l).contact_time(m / 2.0) / steps_per_contact;
    let side = 0.02;
    let mut p = Particles::default();
    let mut rng = 12345u64;
    let mut u = || {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((rng >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for iz in 0..4 {
        for iy in 0..4 {
            for ix in 0..4 {
                let c = |k: usize| 0.0025 + k as f64 * 0.005;
                p.push(0, D / 2.0, RHO, V3::new(c(ix), c(iy), c(iz)), V3::new(u(), u(), u()));
            }
        }
    }
    let walls = vec![
        plane([0.0; 3], [1.0, 0.0, 0.0]),
        plane([side, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        plane([0.0; 3], [0.0, 1.0, 0.0]),
        plane([0.0, side, 0.0], [0.0, -1.0, 0.0]),
        plane([0.0; 3], [0.0, 0.0, 1.0]),
        plane([0.0, 0.0, side], [0.0, 0.0, -1.0]),
    ];
    let mut sys = system(p, walls, l, l, V3::zeros(), dt, integ, V3::zeros(), V3::repeat(side));
    let e0 = sys.p.kinetic_energy() + sys.spring_energy();
    let n = sys.p.len() as u64;
    let t0 = std::time::Instant::now();
    while (2 * sys.stats.pp_collisions + sys.stats.pw_collisions) < collisions * n {
        sys.step()?;
    }
    // Measure when no contact is under way: every particle is in free
    // flight, so the stored velocities are the velocities at the time of the
    // positions for either integrator and no energy sits in a spring.
    while sys.pair_contacts() > 0 || sys.stats.wall_contacts > 0 {
        sys.step()?;
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let e1 = sys.p.kinetic_energy() + sys.spring_energy();
    Ok(GasRun {
        energy_drift: (e1 - e0) / e0,
        collisions_per_particle: (2 * sys.stats.pp_collisions + sys.stats.pw_collisions) as f64 / n as f64,
        particle_steps: (sys.stats.steps * n) as f64,
        wall_s,
    })
}
