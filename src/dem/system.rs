//! The DEM system: particles, walls, neighbour list, contact laws and the
//! collision-step integrator [2.35] (`docs/model.md`, Particle motion and Contacts).
//!
//! One step (symplectic Euler): pair forces (parallel over CSR rows) ->
//! per-particle gather of pair, wall, gravity and external forces in a fixed
//! order -> v += dt F/m, x += dt v, w += dt T/I. Every reduction is
//! order-independent, so results are bit-identical for any thread count.

use crate::config::case::Integrator;
use crate::dem::contact::{History, LawConst};
use crate::dem::damping::{DampingTable, PerParticleRestitution};
use crate::dem::neighbor::NeighborList;
use crate::dem::packed::{KinM, KinX, Mono, Own};
use crate::dem::particles::Particles;
use crate::dem::rows::{par_blocks3, Worst};
use crate::dem::walls::Wall;
use crate::error::NumericalError;
use crate::V3;
use rayon::prelude::*;

mod checkpoint;

/// Running statistics of a DEM run.
#[derive(Debug, Clone, Copy, Default)]
pub struct DemStats {
    pub steps: u64,
    /// Largest overlap over the smaller diameter seen so far.
    pub max_overlap_over_d: f64,
    /// Particle-wall contacts active in the last evaluation.
    pub wall_contacts: usize,
    /// Particle-particle contacts begun so far (collisions).
    pub pp_collisions: u64,
    /// Particle-wall contacts begun so far.
    pub pw_collisions: u64,
    /// Neighbour-list rebuilds so far and their wall time, s (list,
    /// wall masks, damping tables).
    pub rebuilds: u64,
    pub rebuild_s: f64,
}

pub struct DemSystem {
    pub p: Particles,
    pub walls: Vec<Wall>,
    pub pp: LawConst,
    pub pw: LawConst,
    pub gravity: V3,
    pub dt: f64,
    pub integrator: Integrator,
    /// Stop when an overlap exceeds this fraction of the smaller diameter.
    pub max_overlap_over_d: f64,
    /// Simulated time, s.
    pub time: f64,
    pub nl: NeighborList,
    /// Contact history per (particle, wall), row-major by particle.
    pub wall_hist: Vec<History>,
    /// Optional extra force per particle (gas drag, pressure gradient), N,
    /// added in the gather; empty when unused.
    pub ext_force: Vec<V3>,
    /// Optional linear drag per particle: F = drag_coef (drag_gas_vel - v)
    /// with drag_coef = V_p beta / (1 - eps_f) in kg/s [2.9] and the gas
    /// velocity interpolated at the particle, m/s; both set once per flow
    /// step by the coupling, used with the particle's current velocity in
    /// every collision sub-step (`docs/model.md`, Flow step). Empty when unused.
    pub drag_coef: Vec<f64>,
    pub drag_gas_vel: Vec<V3>,
    /// Bounding box of the vessel; a particle outside it by more than its
    /// diameter has escaped.
    pub bbox: (V3, V3),
    pub stats: DemStats,
    /// Diagnostic (read-only for the dynamics): when true, every force
    /// evaluation also sums the contact force each wall exerts on the
    /// particles into `wall_force` (one entry per wall, in `walls` order, N).
    /// The sums are combined in the same fixed tree as the other gather
    /// results, so they are bit-identical for any thread count.
    /// `wall_impulse` accumulates `wall_force * dt` over the evaluations
    /// (N s; each evaluation's force acts for one collision step), so a time
    /// average over a window is the change of `wall_impulse` over its length.
    pub track_wall_force: bool,
    pub wall_force: Vec<V3>,
    pub wall_impulse: Vec<V3>,
    /// Packed kinematics of the current evaluation and the pair loop's
    /// per-particle sums (scratch, see `forces.rs`).
    pub(super) kin_x: Vec<KinX>,
    pub(super) kin_m: Vec<KinM>,
    pub(super) own: Vec<Own>,
    /// Largest gap (m) at which a pair can touch within half a step: the
    /// twice the largest per-particle reach (set by each evaluation's pack).
    pub(super) contact_reach: f64,
    /// Per particle, how far (m) it can move within half a step: |v| dt/2
    /// with v the velocity at the time of the positions.
    pub(super) reach: Vec<f64>,
    /// Step-consistent damping over the reduced masses present (pairs, walls).
    pub(super) pp_damping: DampingTable,
    pub(super) pw_damping: DampingTable,
    /// Per-particle normal restitution (wet particles, `docs/wet.md`);
    /// `None` for a dry system, whose contacts use the laws' e_n.
    pub restitution: Option<PerParticleRestitution>,
    /// Constants of a monodisperse system, refreshed at each neighbour build.
    pub(super) mono: Option<Mono>,
    /// Per particle, the walls within reach (radius + skin) at the last
    /// neighbour build, as bits: the wall loop skips the others.
    pub(super) wall_mask: Vec<u64>,
    max_disp_sq: f64,
    pub(super) forces_valid: bool,
}

/// Factor on the largest mass of the damping tables made when masses change
/// during a run ([`DemSystem::particles_changed`]).
const MASS_HEADROOM: f64 = 1.25;

/// Settings of a DEM system that are not particle or wall state.
#[derive(Debug, Clone, Copy)]
pub struct DemParams {
    /// Particle-particle and particle-wall contact laws.
    pub pp: LawConst,
    pub pw: LawConst,
    /// Gravitational acceleration, m/s^2.
    pub gravity: V3,
    /// Collision time step, s.
    pub dt: f64,
    pub integrator: Integrator,
    /// Stop when an overlap exceeds this fraction of the smaller diameter.
    pub max_overlap_over_d: f64,
    /// Bounding box of the vessel (lower, upper corner), m.
    pub bbox: (V3, V3),
    /// Verlet skin over the largest diameter.
    pub skin_over_d: f64,
}

impl DemSystem {
    pub fn new(p: Particles, walls: Vec<Wall>, par: DemParams) -> Self {
        let DemParams { pp, pw, gravity, dt, integrator, max_overlap_over_d, bbox, skin_over_d } = par;
        let d_max = p.max_diameter().max(1e-12);
        let margin = V3::repeat(d_max);
        let nl = NeighborList::new(bbox.0 - margin, bbox.1 + margin, d_max, skin_over_d * d_max, p.len());
        let nw = walls.len();
        let n = p.len();
        DemSystem {
            p,
            walls,
            pp,
            pw,
            gravity,
            dt,
            integrator,
            max_overlap_over_d,
            time: 0.0,
            nl,
            wall_hist: vec![History::default(); n * nw.max(1)],
            ext_force: Vec::new(),
            drag_coef: Vec::new(),
            drag_gas_vel: Vec::new(),
            bbox,
            stats: DemStats::default(),
            track_wall_force: false,
            wall_force: Vec::new(),
            wall_impulse: Vec::new(),
            wall_mask: vec![0; n],
            kin_x: Vec::new(),
            kin_m: Vec::new(),
            own: Vec::new(),
            mono: None,
            pp_damping: DampingTable::empty(),
            pw_damping: DampingTable::empty(),
            restitution: None,
            contact_reach: 0.0,
            reach: Vec::new(),
            max_disp_sq: 0.0,
            forces_valid: false,
        }
    }

    /// Rebuild the damping tables when a particle mass lies outside them
    /// (pairs: m_ab from m_min/2 to m_max/2; walls: m_min to m_max).
    fn refresh_damping(&mut self) {
        let (lo, hi) = self.p.mass.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &m| (a.min(m), b.max(m)));
        if !(lo > 0.0 && hi.is_finite()) {
            return;
        }
        if !(self.pw_damping.covers(lo) && self.pw_damping.covers(hi)) {
            self.pp_damping = DampingTable::new(&self.pp, 0.5 * lo, 0.5 * hi, self.dt);
            self.pw_damping = DampingTable::new(&self.pw, lo, hi, self.dt);
        }
    }

    /// After particle masses or radii changed between steps (droplets
    /// captured, `docs/wet.md`): refresh the damping tables and the
    /// monodisperse constants; with `radii` also make the next step
    /// rebuild the neighbour list.
    pub fn particles_changed(&mut self, radii: bool) {
        // Tables with headroom above the heaviest particle, so that masses
        // growing step by step do not rebuild them every step.
        let (lo, hi) = self.p.mass.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &m| (a.min(m), b.max(m)));
        if lo > 0.0 && hi.is_finite() && !(self.pw_damping.covers(lo) && self.pw_damping.covers(hi)) {
            let top = hi * MASS_HEADROOM;
            self.pp_damping = DampingTable::new(&self.pp, 0.5 * lo, 0.5 * top, self.dt);
            self.pw_damping = DampingTable::new(&self.pw, lo, top, self.dt);
        }
        self.mono = Mono::of(&self.p.mass, &self.p.radius, &self.pp_damping, &self.pw_damping);
        if radii {
            self.max_disp_sq = f64::INFINITY;
        }
        self.forces_valid = false;
    }

    /// Particle-particle contacts active in the last evaluation.
    pub fn pair_contacts(&self) -> usize {
        self.nl.hist.iter().filter(|h| h.is_active()).count()
    }

    /// Visit every current overlap (listed pairs and walls) with
    /// `f(is_wall, delta, smaller_diameter, tangential_spring)`.
    fn for_each_overlap(&self, mut f: impl FnMut(bool, f64, f64, V3)) {
        let p = &self.p;
        let listed = self.nl.start.len() == p.len() + 1;
        let stride = self.walls.len().max(1);
        for i in 0..p.len() {
            let pairs = if listed { self.nl.start[i] as usize..self.nl.start[i + 1] as usize } else { 0..0 };
            for k in pairs {
                let j = self.nl.partner[k] as usize;
                let delta = p.radius[i] + p.radius[j] - (p.pos[j] - p.pos[i]).norm();
                if delta > 0.0 {
                    f(false, delta, 2.0 * p.radius[i].min(p.radius[j]), self.nl.hist[k].spring);
                }
            }
            for (w, wall) in self.walls.iter().enumerate() {
                if let Some(g) = wall.gap(&p.pos[i], p.radius[i]) {
                    let delta = p.radius[i] - g.distance;
                    if delta > 0.0 {
                        f(true, delta, 2.0 * p.radius[i], self.wall_hist[i * stride + w].spring);
                    }
                }
            }
        }
    }

    /// Elastic energy stored in the normal and tangential springs of all
    /// current contacts, sum of k_n delta^2/2 + k_t |d_t|^2/2, J.
    pub fn spring_energy(&self) -> f64 {
        let mut e = 0.0;
        self.for_each_overlap(|wall, delta, _, spring| {
            let law = if wall { &self.pw } else { &self.pp };
            e += 0.5 * law.k_n * delta * delta + 0.5 * law.k_t * spring.norm_squared();
        });
        e
    }

    /// Largest current overlap over the smaller diameter (pairs and walls).
    pub fn current_max_overlap(&self) -> f64 {
        let mut m = 0.0f64;
        self.for_each_overlap(|_, delta, d, _| m = m.max(delta / d));
        m
    }

    /// Advance one collision step.
    pub fn step(&mut self) -> Result<(), NumericalError> {
        self.maybe_rebuild()?;
        let dt = self.dt;
        match self.integrator {
            Integrator::SymplecticEuler => {
                // Force evaluation fused with the kick and drift.
                self.evaluate(Some((dt, dt)))?;
            }
            Integrator::VelocityVerlet => {
                if !self.forces_valid {
                    self.compute_forces()?;
                }
                self.kick_drift(0.5 * dt, dt)?;
                self.maybe_rebuild()?;
                self.compute_forces()?;
                self.kick(0.5 * dt);
            }
        }
        self.time += dt;
        self.stats.steps += 1;
        Ok(())
    }

    /// Rebuild the neighbour list if needed; on a rebuild also check that no
    /// particle has escaped the vessel or carries a non-finite state.
    fn maybe_rebuild(&mut self) -> Result<(), NumericalError> {
        if self.nl.needs_rebuild(self.max_disp_sq) {
            let t0 = std::time::Instant::now();
            let (lo, hi) = self.bbox;
            for i in 0..self.p.len() {
                let x = self.p.pos[i];
                let r = self.p.radius[i];
                let finite = x.iter().chain(self.p.vel[i].iter()).all(|v| v.is_finite());
                if !finite {
                    return Err(self.diagnose_bad(i, "a non-finite position or velocity"));
                }
                if (0..3).any(|k| x[k] < lo[k] - 2.0 * r || x[k] > hi[k] + 2.0 * r) {
                    return Err(self.diagnose_bad(i, "left the domain"));
                }
            }
            self.nl.build(&self.p.pos, &self.p.radius);
            let skin = self.nl.skin;
            let walls = &self.walls;
            let (pos, radius) = (&self.p.pos, &self.p.radius);
            self.wall_mask.par_iter_mut().enumerate().for_each(|(i, m)| {
                let reach = radius[i] + skin;
                let mut bits = 0u64;
                for (w, wall) in walls.iter().enumerate() {
                    if wall.gap(&pos[i], reach).is_some() {
                        bits |= 1 << w;
                    }
                }
                *m = bits;
            });
            self.max_disp_sq = 0.0;
            self.refresh_damping();
            self.mono = Mono::of(&self.p.mass, &self.p.radius, &self.pp_damping, &self.pw_damping);
            self.stats.rebuilds += 1;
            self.stats.rebuild_s += t0.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// v += dt_kick F/m, w += dt_kick T/I, then x += dt_drift v.
    fn kick_drift(&mut self, dt_kick: f64, dt_drift: f64) -> Result<(), NumericalError> {
        let p = &mut self.p;
        let built = &self.nl.pos_at_build;
        let (force, torque, inv_m, inv_i) = (&p.force, &p.torque, &p.inv_mass, &p.inv_inertia);
        let n = p.pos.len();
        let block = |lo: usize, hi: usize, xs: &mut [V3], vs: &mut [V3], ws: &mut [V3]| -> f64 {
            let mut m = 0.0f64;
            for i in lo..hi {
                let k = i - lo;
                vs[k] += force[i] * (dt_kick * inv_m[i]);
                ws[k] += torque[i] * (dt_kick * inv_i[i]);
                xs[k] += vs[k] * dt_drift;
                let d2 = (xs[k] - built[i]).norm_squared();
                // NaN propagates (a comparison with NaN is false).
                if !(d2 <= m) {
                    m = d2;
                }
            }
            m
        };
        let max_sq = par_blocks3(0, n, &mut p.pos, &mut p.vel, &mut p.omega, 1, &block, &|a: f64, b: f64| if !(b <= a) { b } else { a });
        self.finish_drift(max_sq)
    }

    /// After a drift: record the largest squared displacement since the last
    /// neighbour build (m^2), failing on a non-finite position.
    pub(super) fn finish_drift(&mut self, max_sq: f64) -> Result<(), NumericalError> {
        if !max_sq.is_finite() {
            let i = self.p.pos.iter().position(|x| !x.iter().all(|v| v.is_finite())).unwrap_or(0);
            return Err(self.diagnose_bad(i, "a non-finite position after integration"));
        }
        self.max_disp_sq = max_sq;
        self.forces_valid = false;
        Ok(())
    }

    fn kick(&mut self, dt_kick: f64) {
        let p = &mut self.p;
        let (force, torque, inv_m, inv_i) = (&p.force, &p.torque, &p.inv_mass, &p.inv_inertia);
        p.vel.par_iter_mut().zip(p.omega.par_iter_mut()).enumerate().for_each(|(i, (v, w))| {
            *v += force[i] * (dt_kick * inv_m[i]);
            *w += torque[i] * (dt_kick * inv_i[i]);
        });
    }

    pub(super) fn diagnose_overlap(&self, w: Worst) -> NumericalError {
        let a = w.a as usize;
        let xa = self.p.pos[a];
        let what = if w.b >= u32::MAX - self.walls.len() as u32 {
            format!("wall {}", u32::MAX - w.b)
        } else {
            let b = w.b as usize;
            format!("particle {} at ({:.4e}, {:.4e}, {:.4e}) m", self.p.id[b], self.p.pos[b].x, self.p.pos[b].y, self.p.pos[b].z)
        };
        NumericalError::new(format!(
                "t = {:.6e} s (step {}): overlap {:.3}% of d between particle {} at ({:.4e}, {:.4e}, {:.4e}) m, |v| = {:.3} m/s, and {}, exceeds guard.max_overlap_over_d = {}; reduce time.dt_coll_s or raise contact k_n",
                self.time,
                self.stats.steps,
                100.0 * w.value,
                self.p.id[a],
                xa.x,
                xa.y,
                xa.z,
                self.p.vel[a].norm(),
                what,
                self.max_overlap_over_d
        ))
    }

    fn diagnose_bad(&self, a: usize, kind: &str) -> NumericalError {
        let x = self.p.pos[a];
        let v = self.p.vel[a];
        NumericalError::new(format!(
            "t = {:.6e} s (step {}): particle {} at ({:.4e}, {:.4e}, {:.4e}) m with velocity ({:.3e}, {:.3e}, {:.3e}) m/s has {}",
            self.time, self.stats.steps, self.p.id[a], x.x, x.y, x.z, v.x, v.y, v.z, kind
        ))
    }
}
