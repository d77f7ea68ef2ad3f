//! The DEM system: particles, walls, neighbour list, contact laws and the
//! collision-step integrator [2.35] (physics.md sections 3-4).
//!
//! One step (symplectic Euler): pair forces (parallel over CSR rows) ->
//! per-particle gather of pair, wall, gravity and external forces in a fixed
//! order -> v += dt F/m, x += dt v, w += dt T/I. Every reduction is
//! order-independent, so results are bit-identical for any thread count.

use crate::config::case::Integrator;
use crate::dem::contact::{contact_force, History, LawConst, PairForce, V3};
use crate::dem::neighbor::NeighborList;
use crate::dem::particles::Particles;
use crate::dem::rows::{par_rows2, Worst};
use crate::dem::walls::Wall;
use crate::error::NumericalError;
use rayon::prelude::*;

/// Running statistics of a DEM run.
#[derive(Debug, Clone, Copy, Default)]
pub struct DemStats {
    pub steps: u64,
    /// Largest overlap over the smaller diameter seen so far.
    pub max_overlap_over_d: f64,
    /// Particle-wall contacts active in the last evaluation.
    pub wall_contacts: usize,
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
    /// every collision sub-step (physics.md 5). Empty when unused.
    pub drag_coef: Vec<f64>,
    pub drag_gas_vel: Vec<V3>,
    /// Bounding box of the vessel; a particle outside it by more than its
    /// diameter has escaped.
    pub bbox: (V3, V3),
    pub stats: DemStats,
    max_disp_sq: f64,
    forces_valid: bool,
}

/// What one evaluation of the particle loop found.
#[derive(Clone, Copy)]
struct GatherCheck {
    worst_wall: Worst,
    bad: Worst,
    contacts: usize,
}

impl DemSystem {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        p: Particles,
        walls: Vec<Wall>,
        pp: LawConst,
        pw: LawConst,
        gravity: V3,
        dt: f64,
        integrator: Integrator,
        max_overlap_over_d: f64,
        bbox: (V3, V3),
        skin_over_d: f64,
    ) -> Self {
        let d_max = p.max_diameter().max(1e-12);
        let margin = V3::repeat(d_max);
        let nl = NeighborList::new(bbox.0 - margin, bbox.1 + margin, d_max, skin_over_d * d_max);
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
            max_disp_sq: 0.0,
            forces_valid: false,
        }
    }

    /// Particle-particle contacts active in the last evaluation.
    pub fn pair_contacts(&self) -> usize {
        self.nl.hist.iter().filter(|h| h.is_active()).count()
    }

    /// Advance one collision step.
    pub fn step(&mut self) -> Result<(), NumericalError> {
        if self.nl.needs_rebuild(self.max_disp_sq) {
            self.nl.build(&self.p.pos, &self.p.radius);
            self.max_disp_sq = 0.0;
        }
        let dt = self.dt;
        match self.integrator {
            Integrator::SymplecticEuler => {
                self.compute_forces()?;
                self.kick_drift(dt, dt)?;
            }
            Integrator::VelocityVerlet => {
                if !self.forces_valid {
                    self.compute_forces()?;
                }
                self.kick_drift(0.5 * dt, dt)?;
                if self.nl.needs_rebuild(self.max_disp_sq) {
                    self.nl.build(&self.p.pos, &self.p.radius);
                    self.max_disp_sq = 0.0;
                }
                self.compute_forces()?;
                self.kick(0.5 * dt);
            }
        }
        self.time += dt;
        self.stats.steps += 1;
        Ok(())
    }

    /// Evaluate all forces and torques at the current state.
    pub fn compute_forces(&mut self) -> Result<(), NumericalError> {
        let n = self.p.len();
        let dt = self.dt;
        let pp = self.pp;
        let (pos, vel, omega, radius, mass) = (&self.p.pos, &self.p.vel, &self.p.omega, &self.p.radius, &self.p.mass);
        let partner = &self.nl.partner;
        let start = &self.nl.start;
        // Pair forces, each pair once, owned by its lower index.
        let worst_pair = par_rows2(start, 0, n, &mut self.nl.hist, &mut self.nl.out, &|i, hist: &mut [History], out: &mut [PairForce]| {
            let base = start[i] as usize;
            let (xi, vi, wi, ri, mi) = (pos[i], vel[i], omega[i], radius[i], mass[i]);
            let mut worst = Worst::NONE;
            for k in 0..hist.len() {
                let j = partner[base + k] as usize;
                let d = pos[j] - xi;
                let rs = ri + radius[j];
                let dist2 = d.norm_squared();
                if dist2 >= rs * rs {
                    hist[k] = History::default();
                    out[k] = PairForce::default();
                    continue;
                }
                let dist = dist2.sqrt();
                let nrm = d / dist;
                let delta = rs - dist;
                let m_ab = mi * mass[j] / (mi + mass[j]);
                let v_ab = (vi - vel[j]) + (wi * ri + omega[j] * radius[j]).cross(&nrm);
                out[k] = contact_force(&pp, m_ab, nrm, delta, v_ab, &mut hist[k], dt);
                let ratio = delta / (2.0 * ri.min(radius[j]));
                worst = worst.max(Worst { value: ratio, a: i as u32, b: j as u32 });
            }
            worst
        });
        let check = self.gather();
        let worst = worst_pair.max(check.worst_wall);
        self.stats.wall_contacts = check.contacts;
        if worst.value > self.stats.max_overlap_over_d {
            self.stats.max_overlap_over_d = worst.value;
        }
        if check.bad.value > 0.0 {
            return Err(self.diagnose_bad(check.bad));
        }
        if worst.value > self.max_overlap_over_d {
            return Err(self.diagnose_overlap(worst));
        }
        self.forces_valid = true;
        Ok(())
    }

    /// Sum pair, wall, gravity and external forces per particle.
    fn gather(&mut self) -> GatherCheck {
        let mut force = std::mem::take(&mut self.p.force);
        let mut torque = std::mem::take(&mut self.p.torque);
        let nw = self.walls.len();
        let dt = self.dt;
        let pw = self.pw;
        let g = self.gravity;
        let walls = &self.walls;
        let p = &self.p;
        let nl = &self.nl;
        let ext = &self.ext_force;
        let (drag_c, drag_u) = (&self.drag_coef, &self.drag_gas_vel);
        let (lo, hi) = self.bbox;
        let wall_hist = &mut self.wall_hist;
        let chunk = nw.max(1);
        let wh: &mut [History] = wall_hist;
        let result = force
            .par_iter_mut()
            .zip(torque.par_iter_mut())
            .zip(wh.par_chunks_mut(chunk))
            .enumerate()
            .map(|(i, ((f, t), hrow))| {
                let ri = p.radius[i];
                let mut fs = g * p.mass[i];
                let mut ts = V3::zeros();
                let mut nct = V3::zeros();
                for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                    fs += nl.out[k].force;
                    nct += nl.out[k].n_cross_ft;
                }
                for &k in &nl.rev_pair[nl.rev_start[i] as usize..nl.rev_start[i + 1] as usize] {
                    fs -= nl.out[k as usize].force;
                    nct += nl.out[k as usize].n_cross_ft;
                }
                ts += nct * ri;
                if !ext.is_empty() {
                    fs += ext[i];
                }
                if !drag_c.is_empty() {
                    fs += (drag_u[i] - p.vel[i]) * drag_c[i];
                }
                let x = p.pos[i];
                let mut worst = Worst::NONE;
                let mut contacts = 0;
                for (w, wall) in walls.iter().enumerate() {
                    let slot = &mut hrow[w];
                    match wall.gap(&x, ri) {
                        Some(gap) if gap.distance < ri => {
                            let delta = ri - gap.distance;
                            let v_ab = p.vel[i] + (p.omega[i] * ri).cross(&gap.normal);
                            let pf = contact_force(&pw, p.mass[i], gap.normal, delta, v_ab, slot, dt);
                            fs += pf.force;
                            ts += pf.n_cross_ft * ri;
                            contacts += 1;
                            worst = worst.max(Worst { value: delta / (2.0 * ri), a: i as u32, b: u32::MAX - w as u32 });
                        }
                        _ => *slot = History::default(),
                    }
                }
                *f = fs;
                *t = ts;
                let escaped = (0..3).any(|k| x[k] < lo[k] - 2.0 * ri || x[k] > hi[k] + 2.0 * ri);
                let finite = fs.iter().all(|v| v.is_finite()) && x.iter().all(|v| v.is_finite());
                let bad = if !finite {
                    Worst { value: 2.0, a: i as u32, b: 0 }
                } else if escaped {
                    Worst { value: 1.0, a: i as u32, b: 0 }
                } else {
                    Worst::NONE
                };
                GatherCheck { worst_wall: worst, bad, contacts }
            })
            .reduce(
                || GatherCheck { worst_wall: Worst::NONE, bad: Worst::NONE, contacts: 0 },
                |a, b| GatherCheck {
                    worst_wall: a.worst_wall.max(b.worst_wall),
                    bad: a.bad.max(b.bad),
                    contacts: a.contacts + b.contacts,
                },
            );
        self.p.force = force;
        self.p.torque = torque;
        result
    }

    /// v += dt_kick F/m, w += dt_kick T/I, then x += dt_drift v.
    fn kick_drift(&mut self, dt_kick: f64, dt_drift: f64) -> Result<(), NumericalError> {
        let p = &mut self.p;
        let built = &self.nl.pos_at_build;
        let (force, torque, inv_m, inv_i) = (&p.force, &p.torque, &p.inv_mass, &p.inv_inertia);
        let max_sq = p
            .pos
            .par_iter_mut()
            .zip(p.vel.par_iter_mut())
            .zip(p.omega.par_iter_mut())
            .enumerate()
            .map(|(i, ((x, v), w))| {
                *v += force[i] * (dt_kick * inv_m[i]);
                *w += torque[i] * (dt_kick * inv_i[i]);
                *x += *v * dt_drift;
                (*x - built[i]).norm_squared()
            })
            .reduce(|| 0.0, f64::max);
        if !max_sq.is_finite() {
            let i = self.p.pos.iter().position(|x| !x.iter().all(|v| v.is_finite())).unwrap_or(0);
            return Err(NumericalError {
                diagnosis: format!("t = {:.6e} s: particle {} has a non-finite position after integration", self.time, self.p.id[i]),
            });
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

    fn diagnose_overlap(&self, w: Worst) -> NumericalError {
        let a = w.a as usize;
        let xa = self.p.pos[a];
        let what = if w.b >= u32::MAX - self.walls.len() as u32 {
            format!("wall {}", u32::MAX - w.b)
        } else {
            let b = w.b as usize;
            format!("particle {} at ({:.4e}, {:.4e}, {:.4e}) m", self.p.id[b], self.p.pos[b].x, self.p.pos[b].y, self.p.pos[b].z)
        };
        NumericalError {
            diagnosis: format!(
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
            ),
        }
    }

    fn diagnose_bad(&self, w: Worst) -> NumericalError {
        let a = w.a as usize;
        let x = self.p.pos[a];
        let kind = if w.value >= 2.0 { "a non-finite force or position" } else { "left the domain" };
        NumericalError {
            diagnosis: format!(
                "t = {:.6e} s (step {}): particle {} at ({:.4e}, {:.4e}, {:.4e}) m with velocity ({:.3e}, {:.3e}, {:.3e}) m/s has {}",
                self.time, self.stats.steps, self.p.id[a], x.x, x.y, x.z, self.p.vel[a].x, self.p.vel[a].y, self.p.vel[a].z, kind
            ),
        }
    }
}
