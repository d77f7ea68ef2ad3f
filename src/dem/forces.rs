//! One force evaluation of the DEM system, optionally fused with the
//! symplectic-Euler kick and drift [2.35]:
//!
//! 1. pack the kinematics each pair reads (two records per particle: the
//!    position/radius read by every listed pair's distance test, and the
//!    motion read only by pairs in contact);
//! 2. pair loop, parallel over the CSR rows of the half neighbour list: each
//!    pair once, by its lower index, which also sums its own pairs' forces
//!    (starting from its weight) while they are in registers;
//! 3. per-particle gather, parallel over particle blocks: reverse pairs,
//!    external force, drag, walls; then (fused) v += dt F/m, w += dt T/I,
//!    x += dt v.
//!
//! Every sum runs in a fixed order (own pairs ascending, reverse pairs
//! ascending, external, drag, walls) and every reduction is combined in a
//! fixed tree, so results are bit-identical for any thread count.

use crate::dem::contact::PairMass;
use crate::dem::contact::{contact_force, Contact, History, LawConst, PairForce, V3};
use crate::dem::damping::{harmonic_mean, DampingTable, PerParticleRestitution};
use crate::dem::neighbor::NeighborList;
use crate::dem::packed::{KinM, KinX, Mono, Own};
use crate::dem::particles::Particles;
use crate::dem::rows::Worst;
use crate::dem::split::{par_split, Pairs, Rows};
use crate::dem::system::DemSystem;
use crate::dem::walls::Wall;
use crate::error::NumericalError;
use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
mod lanes;

/// Results of the gather: worst wall overlap, wall contacts, wall contacts
/// begun, per-wall force (when tracked), largest squared displacement since
/// the last neighbour build (fused kick-drift only, m^2).
type GatherOut = (Worst, usize, u64, Vec<V3>, f64);

impl DemSystem {
    /// Evaluate all forces and torques at the current state.
    pub fn compute_forces(&mut self) -> Result<(), NumericalError> {
        self.evaluate(None)
    }

    /// Evaluate forces and torques; with `kick = Some((dt_kick, dt_drift))`
    /// also apply v += dt_kick F/m, w += dt_kick T/I, x += dt_drift v per
    /// particle right after its force is complete (the same arithmetic as
    /// the separate kick-drift). A pair overlap beyond the guard is reported
    /// before anything moves; a wall overlap beyond it is found in the fused
    /// gather, so its diagnosis shows the position after the drift.
    pub(super) fn evaluate(&mut self, kick: Option<(f64, f64)>) -> Result<(), NumericalError> {
        self.pack();
        let (worst_pair, pp_started) = self.pair_forces();
        let kick = if worst_pair.value > self.max_overlap_over_d { None } else { kick };
        let (worst_wall, wall_contacts, pw_started, wall_force, max_sq) = self.gather(kick);
        let dt = self.dt;
        if self.track_wall_force {
            self.wall_force = wall_force;
            self.wall_force.resize(self.walls.len(), V3::zeros());
            self.wall_impulse.resize(self.walls.len(), V3::zeros());
            for (j, f) in self.wall_impulse.iter_mut().zip(&self.wall_force) {
                *j += f * dt;
            }
        }
        let worst = worst_pair.max(worst_wall);
        self.stats.wall_contacts = wall_contacts;
        self.stats.pp_collisions += pp_started;
        self.stats.pw_collisions += pw_started;
        if worst.value > self.stats.max_overlap_over_d {
            self.stats.max_overlap_over_d = worst.value;
        }
        if worst.value > self.max_overlap_over_d {
            return Err(self.diagnose_overlap(worst));
        }
        self.forces_valid = true;
        if kick.is_some() {
            self.finish_drift(max_sq)?;
        }
        Ok(())
    }

    /// Pack the pair loop's per-particle records. The stored velocities lag
    /// the positions by half a step (symplectic Euler = leapfrog): the
    /// dash-pots use them plus half a kick of the last force (the contact
    /// law centres them, `contact.rs`), the tangential spring is integrated
    /// with the stored ones, as the positions are.
    fn pack(&mut self) {
        let half = 0.5 * self.dt;
        let p = &self.p;
        let n = p.len();
        self.kin_x.resize(n, KinX::default());
        self.kin_m.resize(n, KinM::default());
        self.own.resize(n, Own::default());
        self.reach.resize(n, 0.0);
        let v_max = self.kin_x.par_iter_mut().zip(self.kin_m.par_iter_mut()).zip(self.reach.par_iter_mut()).enumerate().with_min_len(1024).map(
            |(i, ((kx, km), reach))| {
                let r = p.radius[i];
                *kx = KinX { x: p.pos[i], r };
                let dv = p.force[i] * (half * p.inv_mass[i]);
                *km = KinM { m: p.mass[i], v: p.vel[i], wr: p.omega[i] * r, dv, dwr: p.torque[i] * (half * p.inv_inertia[i] * r) };
                // The normal approach rate of a contact is (v_a - v_b) . n (the
                // spin terms are normal to n), so a particle closes a gap by at
                // most |v| dt/2 within the kick window; the margin covers rounding.
                *reach = (p.vel[i] + dv).norm() * half * REACH_MARGIN;
                *reach
            },
        );
        // The largest reach (order-independent, so the same for any thread
        // count) screens the pairs first: 2 max(reach) for two particles.
        self.contact_reach = 2.0 * v_max.reduce(|| 0.0, f64::max);
    }

    /// Pair forces, each pair once, by its lower index; fills the pairs'
    /// `out`/`active`/`hist` and each particle's [`Own`] sum. Returns the
    /// worst pair overlap and the contacts begun.
    fn pair_forces(&mut self) -> (Worst, u64) {
        let n = self.p.len();
        let c = PairIn {
            kx: &self.kin_x,
            km: &self.kin_m,
            partner: &self.nl.partner,
            start: &self.nl.start,
            pp: self.pp,
            g: self.gravity,
            mono: self.mono,
            dt: self.dt,
            reach: self.contact_reach,
            reach_of: &self.reach,
            damping: &self.pp_damping,
            wet: self.restitution.as_ref(),
            prefetch: self.nl.scattered,
        };
        let pieces = (Pairs(&mut self.nl.hist[..]), Pairs(&mut self.nl.out[..]), Pairs(&mut self.nl.active[..]), Rows(&mut self.own[..], 1));
        let combine = |a: (Worst, u64), b: (Worst, u64)| (a.0.max(b.0), a.1 + b.1);
        // The choice of damping is made once per evaluation: the dry loop
        // is the same code as without per-particle restitution.
        if c.wet.is_some() {
            let leaf = |lo: usize, hi: usize, pieces: PairPieces| -> (Worst, u64) { pair_leaf::<WetE>(&c, lo, hi, pieces) };
            par_split(Some(&self.nl.start), 0, n, pieces, &leaf, &combine)
        } else {
            let leaf = |lo: usize, hi: usize, pieces: PairPieces| -> (Worst, u64) { pair_leaf::<Dry>(&c, lo, hi, pieces) };
            par_split(Some(&self.nl.start), 0, n, pieces, &leaf, &combine)
        }
    }

    /// Complete each particle's force and torque: own pairs (from the pair
    /// loop), reverse pairs, external, drag, walls; then the optional fused
    /// kick-drift.
    fn gather(&mut self, kick: Option<(f64, f64)>) -> GatherOut {
        let mut force = std::mem::take(&mut self.p.force);
        let mut torque = std::mem::take(&mut self.p.torque);
        let mut pos = std::mem::take(&mut self.p.pos);
        let mut vel = std::mem::take(&mut self.p.vel);
        let mut omega = std::mem::take(&mut self.p.omega);
        let n = force.len();
        let stride = self.walls.len().max(1);
        let c = GatherIn {
            half: 0.5 * self.dt,
            nw: self.walls.len(),
            stride,
            dt: self.dt,
            pw: self.pw,
            walls: &self.walls,
            wall_mask: &self.wall_mask,
            p: &self.p,
            nl: &self.nl,
            own: &self.own,
            built: &self.nl.pos_at_build,
            ext: &self.ext_force,
            drag_c: &self.drag_coef,
            drag_u: &self.drag_gas_vel,
            track: self.track_wall_force,
            kick,
            reach_of: &self.reach,
            mono: self.mono,
            wall_damping: &self.pw_damping,
            wet: self.restitution.as_ref(),
        };
        let pieces = (
            Rows(&mut force[..], 1),
            Rows(&mut torque[..], 1),
            Rows(&mut self.wall_hist[..], stride),
            Rows(&mut pos[..], 1),
            Rows(&mut vel[..], 1),
            Rows(&mut omega[..], 1),
        );
        let combine = |a: GatherOut, b: GatherOut| {
            let mut wf = a.3;
            for (x, y) in wf.iter_mut().zip(&b.3) {
                *x += y;
            }
            (a.0.max(b.0), a.1 + b.1, a.2 + b.2, wf, if !(b.4 <= a.4) { b.4 } else { a.4 })
        };
        let result = if c.wet.is_some() {
            let leaf = |lo: usize, hi: usize, pieces: GatherPieces| -> GatherOut { gather_leaf_wet(&c, lo, hi, pieces) };
            par_split(None, 0, n, pieces, &leaf, &combine)
        } else {
            let leaf = |lo: usize, hi: usize, pieces: GatherPieces| -> GatherOut { gather_leaf(&c, lo, hi, pieces) };
            par_split(None, 0, n, pieces, &leaf, &combine)
        };
        self.p.force = force;
        self.p.torque = torque;
        self.p.pos = pos;
        self.p.vel = vel;
        self.p.omega = omega;
        result
    }
}

/// Relative margin on a particle's reach for rounding in the approach rate.
const REACH_MARGIN: f64 = 1.0 + 1.0e-9;

/// Pieces of the pair loop's arrays one leaf task owns.
type PairPieces<'a> = (Pairs<'a, History>, Pairs<'a, PairForce>, Pairs<'a, u8>, Rows<'a, Own>);

/// Read-only inputs of the pair loop.
struct PairIn<'a> {
    kx: &'a [KinX],
    km: &'a [KinM],
    partner: &'a [u32],
    start: &'a [u32],
    pp: LawConst,
    g: V3,
    mono: Option<Mono>,
    dt: f64,
    /// Largest gap (m) at which any pair can touch within half a step.
    reach: f64,
    /// Per particle, how far (m) it can move within half a step.
    reach_of: &'a [f64],
    damping: &'a DampingTable,
    /// Per-particle restitution (wet particles); read only by the wet loop.
    wet: Option<&'a PerParticleRestitution>,
    /// Prefetch the partners' data ([`NeighborList::scattered`]).
    prefetch: bool,
}

/// How a contact finds its damping coefficients: [`Dry`] from the laws'
/// tables (or the monodisperse constants), [`WetE`] with the normal one from
/// per-particle restitution. The loops are generic over it, so the dry
/// loop carries no test for the wet case.
trait Damping {
    /// Pair of particles i, j of masses m_a, m_b (kg).
    fn pair(c: &PairIn, i: usize, j: usize, m_a: f64, m_b: f64) -> PairMass;
    /// Particle i of mass m (kg) on a wall.
    fn wall(c: &GatherIn, i: usize, m: f64) -> PairMass;
}

/// The dry system's damping.
struct Dry;
/// Per-particle normal restitution [4.18], dry tangential damping.
struct WetE;

impl Damping for Dry {
    #[inline(always)]
    fn pair(c: &PairIn, _: usize, _: usize, m_a: f64, m_b: f64) -> PairMass {
        match c.mono {
            Some(c) => c.pp,
            None => c.damping.pair_mass(m_a * m_b / (m_a + m_b)),
        }
    }
    #[inline(always)]
    fn wall(c: &GatherIn, _: usize, m: f64) -> PairMass {
        match c.mono {
            Some(c) => c.pw,
            None => c.wall_damping.pair_mass(m),
        }
    }
}

impl Damping for WetE {
    #[inline(always)]
    fn pair(c: &PairIn, i: usize, j: usize, m_a: f64, m_b: f64) -> PairMass {
        let dry = Dry::pair(c, i, j, m_a, m_b);
        match c.wet {
            Some(w) => PairMass { eta_n: w.pp.eta_n(harmonic_mean(w.e_n[i], w.e_n[j]), m_a * m_b / (m_a + m_b)), eta_t: dry.eta_t },
            None => dry,
        }
    }
    #[inline(always)]
    fn wall(c: &GatherIn, i: usize, m: f64) -> PairMass {
        let dry = Dry::wall(c, i, m);
        match c.wet {
            Some(w) => PairMass { eta_n: w.pw.eta_n(harmonic_mean(w.e_n[i], w.e_wall), m), eta_t: dry.eta_t },
            None => dry,
        }
    }
}

/// Separation of a listed pair (i, j): d = x_j - x_i (m), |d|^2 (m^2) and
/// the radius sum r_i + r_j (m).
#[derive(Clone, Copy)]
struct Gap {
    d: V3,
    dist2: f64,
    rs: f64,
}

#[inline(always)]
fn gap(c: &PairIn, a: &KinX, j: usize) -> Gap {
    let b = &c.kx[j];
    let d = b.x - a.x;
    Gap { d, dist2: d.norm_squared(), rs: a.r + b.r }
}

/// The separation of listed pair (i, j) when it needs the contact law: in
/// contact at the last evaluation (`was_active`), overlapping, or apart by
/// less than the two can close within half a step (the screen of
/// `DemSystem::pair_forces`); else None.
#[inline(always)]
fn pair_is_near(c: &PairIn, i: usize, a: &KinX, j: usize, was_active: bool) -> Option<Gap> {
    let g = gap(c, a, j);
    let Gap { dist2, rs, .. } = g;
    if dist2 >= rs * rs && !was_active {
        // Apart and not in contact at the last evaluation: skip unless the
        // two can close the gap within half a step.
        let far = rs + c.reach;
        if dist2 >= far * far {
            return None;
        }
        let near = rs + (c.reach_of[i] + c.reach_of[j]);
        if dist2 >= near * near {
            return None;
        }
    }
    Some(g)
}

/// The contact law on one listed pair (i, j) that passed the screen with
/// separation `g` ([`pair_is_near`]): writes
/// its force `o`, history `h` and flag `act`; returns its overlap (m) when
/// in contact. `started` counts a contact that begins.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_law<D: Damping>(
    c: &PairIn,
    i: usize,
    am: &KinM,
    (j, g): (usize, Gap),
    h: &mut History,
    o: &mut PairForce,
    act: &mut u8,
    started: &mut u64,
) -> Option<f64> {
    let bm = &c.km[j];
    let dist = g.dist2.sqrt();
    let nrm = g.d / dist;
    let delta = g.rs - dist;
    let pm = D::pair(c, i, j, am.m, bm.m);
    let v_drift = (am.v - bm.v) + (am.wr + bm.wr).cross(&nrm);
    let v_ab = v_drift + (am.dv - bm.dv) + (am.dwr + bm.dwr).cross(&nrm);
    let was_active = *act != 0;
    let Some(pf) = contact_force(&c.pp, &Contact { n: nrm, delta, v_ab, v_drift, active: was_active }, &pm, h, c.dt) else {
        // Touch memory only when the pair was in contact.
        if was_active {
            *o = PairForce::default();
        }
        *act = 0;
        return None;
    };
    *act = 1;
    *started += (!was_active) as u64;
    *o = pf;
    Some(delta)
}

/// A row's running largest overlap: monodisperse systems track the largest
/// overlap and divide once, others the largest delta / (2 min(r_a, r_b)).
struct RowWorst {
    delta: f64,
    j: u32,
}

impl RowWorst {
    const NONE: RowWorst = RowWorst { delta: f64::NEG_INFINITY, j: u32::MAX };

    /// Count the contact of i with j at overlap `delta` (m).
    #[inline(always)]
    fn add(&mut self, c: &PairIn, worst: &mut Worst, i: usize, j: u32, delta: f64) {
        if c.mono.is_some() {
            if delta > self.delta {
                self.delta = delta;
                self.j = j;
            }
        } else {
            let ratio = delta / (2.0 * c.kx[i].r.min(c.kx[j as usize].r));
            if ratio > worst.value {
                *worst = Worst { value: ratio, a: i as u32, b: j };
            }
        }
    }

    /// Fold the monodisperse row maximum into `worst`.
    #[inline(always)]
    fn finish(self, c: &PairIn, worst: &mut Worst, i: usize) {
        if let (Some(m), true) = (c.mono, self.j != u32::MAX) {
            *worst = worst.max(Worst { value: self.delta / m.d, a: i as u32, b: self.j });
        }
    }
}

/// The pair loop on rows `lo..hi` (see `DemSystem::pair_forces`), one pair
/// at a time.
#[inline(always)]
fn pair_leaf_body<D: Damping>(c: &PairIn, lo: usize, hi: usize, (Pairs(hist), Pairs(out), Pairs(act), Rows(own, _)): PairPieces) -> (Worst, u64) {
    let PairIn { kx, km, partner, start, g, .. } = *c;
    let base = start[lo] as usize;
    let mut worst = Worst::NONE;
    let mut started = 0u64;
    for i in lo..hi {
        let (s, e) = (start[i] as usize, start[i + 1] as usize);
        let row = &partner[s..e];
        let (hist, out, act) = (&mut hist[s - base..e - base], &mut out[s - base..e - base], &mut act[s - base..e - base]);
        let (a, am) = (&kx[i], &km[i]);
        let mut fs = g * am.m;
        let mut nct = V3::zeros();
        let mut row_worst = RowWorst::NONE;
        for k in 0..row.len() {
            let j = row[k] as usize;
            let Some(g) = pair_is_near(c, i, a, j, act[k] != 0) else {
                continue;
            };
            if let Some(delta) = pair_law::<D>(c, i, am, (j, g), &mut hist[k], &mut out[k], &mut act[k], &mut started) {
                fs += out[k].force;
                nct += out[k].n_cross_ft;
                row_worst.add(c, &mut worst, i, row[k], delta);
            }
        }
        row_worst.finish(c, &mut worst, i);
        own[i - lo] = Own { f: fs, nct };
    }
    (worst, started)
}

/// The pair loop on rows `lo..hi`: four contacts per evaluation on AVX2
/// lanes where [`crate::simd::enabled`], else one pair at a time; the same
/// bits either way.
fn pair_leaf<D: Damping>(c: &PairIn, lo: usize, hi: usize, pieces: PairPieces) -> (Worst, u64) {
    #[cfg(target_arch = "x86_64")]
    if let Some(t) = crate::simd::Avx2::get() {
        return t.call(lanes::Leaf::<D>::new(c, lo, hi, pieces));
    }
    pair_leaf_body::<D>(c, lo, hi, pieces)
}

/// Pieces of the per-particle arrays one gather task owns: force, torque,
/// wall histories, position, velocity, angular velocity.
type GatherPieces<'a> = (Rows<'a, V3>, Rows<'a, V3>, Rows<'a, History>, Rows<'a, V3>, Rows<'a, V3>, Rows<'a, V3>);

/// Read-only inputs of the gather.
struct GatherIn<'a> {
    half: f64,
    nw: usize,
    stride: usize,
    dt: f64,
    pw: LawConst,
    walls: &'a [Wall],
    wall_mask: &'a [u64],
    p: &'a Particles,
    nl: &'a NeighborList,
    own: &'a [Own],
    built: &'a [V3],
    ext: &'a [V3],
    drag_c: &'a [f64],
    drag_u: &'a [V3],
    track: bool,
    kick: Option<(f64, f64)>,
    /// Per particle, how far (m) it can move within half a step.
    reach_of: &'a [f64],
    mono: Option<Mono>,
    wall_damping: &'a DampingTable,
    /// Per-particle restitution (wet particles); read only by the wet loop.
    wet: Option<&'a PerParticleRestitution>,
}

/// Rows ahead of the gather whose reverse records are prefetched.
const GATHER_AHEAD: usize = 8;

/// The gather (and fused kick-drift) on particles `lo..hi` (see
/// `DemSystem::gather`).
#[inline(always)]
fn gather_leaf_body<D: Damping>(
    c: &GatherIn,
    lo: usize,
    hi: usize,
    (Rows(f, _), Rows(t, _), Rows(wh, _), Rows(xs, _), Rows(vs, _), Rows(ws, _)): GatherPieces,
) -> GatherOut {
    let GatherIn { half, nw, stride, dt, pw, walls, wall_mask, p, nl, own, built, ext, drag_c, drag_u, track, kick, reach_of, .. } = *c;
    let mut worst = Worst::NONE;
    let mut contacts = 0usize;
    let mut started = 0u64;
    let mut wall_f = if track { vec![V3::zeros(); nw] } else { Vec::new() };
    let mut max_sq = 0.0f64;
    for i in lo..hi {
        let l = i - lo;
        // The reverse records of a particle a few rows ahead: their pair
        // forces lie anywhere in `out`, so ask for them before they are due.
        if nl.scattered && i + GATHER_AHEAD < hi {
            let a = i + GATHER_AHEAD;
            for &k in &nl.rev_pair[nl.rev_start[a] as usize..nl.rev_start[a + 1] as usize] {
                if nl.active[k as usize] != 0 {
                    crate::simd::prefetch(&nl.out[k as usize]);
                }
            }
        }
        let ri = p.radius[i];
        // The previous force and torque, still in the output slots.
        let (f_prev, t_prev) = (f[l], t[l]);
        let Own { f: mut fs, mut nct } = own[i];
        for &k in &nl.rev_pair[nl.rev_start[i] as usize..nl.rev_start[i + 1] as usize] {
            if nl.active[k as usize] != 0 {
                let pf = &nl.out[k as usize];
                fs -= pf.force;
                nct += pf.n_cross_ft;
            }
        }
        let mut ts = nct * ri;
        if !ext.is_empty() {
            fs += ext[i];
        }
        let (x, v, w) = (xs[l], vs[l], ws[l]);
        if !drag_c.is_empty() {
            fs += (drag_u[i] - v) * drag_c[i];
        }
        let hrow = &mut wh[l * stride..l * stride + nw];
        let mut bits = wall_mask[i];
        while bits != 0 {
            let wi = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let slot = &mut hrow[wi];
            let contact = match walls[wi].gap(&x, ri + reach_of[i]) {
                Some(gap) => {
                    let delta = ri - gap.distance;
                    let v_i = v + f_prev * (half * p.inv_mass[i]);
                    let w_i = w + t_prev * (half * p.inv_inertia[i]);
                    let v_ab = v_i + (w_i * ri).cross(&gap.normal);
                    let v_drift = v + (w * ri).cross(&gap.normal);
                    let was_active = slot.is_active();
                    let pm = D::wall(c, i, p.mass[i]);
                    contact_force(&pw, &Contact { n: gap.normal, delta, v_ab, v_drift, active: was_active }, &pm, slot, dt).map(|pf| (pf, delta, was_active))
                }
                None => None,
            };
            match contact {
                Some((pf, delta, was_active)) => {
                    started += (!was_active) as u64;
                    fs += pf.force;
                    ts += pf.n_cross_ft * ri;
                    if track {
                        wall_f[wi] += pf.force;
                    }
                    contacts += 1;
                    let ratio = delta / (2.0 * ri);
                    if ratio > worst.value {
                        worst = Worst { value: ratio, a: i as u32, b: u32::MAX - wi as u32 };
                    }
                }
                None => {
                    if slot.is_active() {
                        *slot = History::default();
                    }
                }
            }
        }
        f[l] = fs;
        t[l] = ts;
        if let Some((dt_kick, dt_drift)) = kick {
            let v = v + fs * (dt_kick * p.inv_mass[i]);
            ws[l] = w + ts * (dt_kick * p.inv_inertia[i]);
            let x = x + v * dt_drift;
            vs[l] = v;
            xs[l] = x;
            let d2 = (x - built[i]).norm_squared();
            // NaN propagates (a comparison with NaN is false).
            if !(d2 <= max_sq) {
                max_sq = d2;
            }
        }
    }
    (worst, contacts, started, wall_f, max_sq)
}

crate::simd_multiversion!(
    /// [`gather_leaf_body`], compiled for AVX2 where available (the same bits).
    fn gather_leaf(c: &GatherIn, lo: usize, hi: usize, pieces: GatherPieces) -> GatherOut => gather_leaf_body::<Dry>
);

crate::simd_multiversion!(
    /// The gather with per-particle restitution.
    fn gather_leaf_wet(c: &GatherIn, lo: usize, hi: usize, pieces: GatherPieces) -> GatherOut => gather_leaf_body::<WetE>
);
