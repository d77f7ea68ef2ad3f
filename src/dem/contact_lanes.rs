//! Four contacts at once on AVX2 lanes: the common case of
//! [`crate::dem::contact::contact_force`] (a pair in contact over the whole
//! kick window and the last step, compressive to the window's end,
//! sticking or sliding), evaluated for four pairs of one row in [`F64x4`] lanes.
//!
//! Every lane performs the scalar law's correctly rounded operations in the
//! scalar law's order (nalgebra's dot is (x x' + y y') + z z', its cross
//! the textbook formula, its norm_squared a dot), so a lane gives the same
//! bits as `contact_force`; a lane outside the common case (starting,
//! ending, tensile in the window, sliding at rest, NaN) is reported not done and
//! its caller evaluates it with the scalar law from the unchanged history.
//! `tests/dem_lanes.rs` compares whole runs with SIMD on and off bit for bit.

use crate::dem::contact::{History, LawConst, PairForce, PairMass};
use crate::dem::packed::{KinM, KinX};
use crate::simd::{each4, Avx2, F64x4, Row6};

/// Three components of four vectors.
#[derive(Clone, Copy)]
struct V3x4 {
    x: F64x4,
    y: F64x4,
    z: F64x4,
}

impl V3x4 {
    #[inline(always)]
    fn add(self, b: V3x4) -> V3x4 {
        V3x4 { x: self.x.add(b.x), y: self.y.add(b.y), z: self.z.add(b.z) }
    }
    #[inline(always)]
    fn sub(self, b: V3x4) -> V3x4 {
        V3x4 { x: self.x.sub(b.x), y: self.y.sub(b.y), z: self.z.sub(b.z) }
    }
    /// self * s (component times scalar).
    #[inline(always)]
    fn scale(self, s: F64x4) -> V3x4 {
        V3x4 { x: self.x.mul(s), y: self.y.mul(s), z: self.z.mul(s) }
    }
    /// self / s (component by scalar).
    #[inline(always)]
    fn div(self, s: F64x4) -> V3x4 {
        V3x4 { x: self.x.div(s), y: self.y.div(s), z: self.z.div(s) }
    }
    #[inline(always)]
    fn neg(self) -> V3x4 {
        V3x4 { x: self.x.neg(), y: self.y.neg(), z: self.z.neg() }
    }
    /// (x b.x + y b.y) + z b.z, nalgebra's order.
    #[inline(always)]
    fn dot(self, b: V3x4) -> F64x4 {
        self.x.mul(b.x).add(self.y.mul(b.y)).add(self.z.mul(b.z))
    }
    #[inline(always)]
    fn cross(self, b: V3x4) -> V3x4 {
        V3x4 { x: self.y.mul(b.z).sub(self.z.mul(b.y)), y: self.z.mul(b.x).sub(self.x.mul(b.z)), z: self.x.mul(b.y).sub(self.y.mul(b.x)) }
    }
    /// Per lane: `yes` where `mask`, else `no`.
    #[inline(always)]
    fn select(mask: F64x4, yes: V3x4, no: V3x4) -> V3x4 {
        V3x4 { x: mask.select(yes.x, no.x), y: mask.select(yes.y, no.y), z: mask.select(yes.z, no.z) }
    }
}

const _: () = assert!(std::mem::size_of::<KinX>() == 4 * 8 && std::mem::size_of::<KinM>() == 13 * 8);
const _: () = assert!(std::mem::size_of::<History>() == 6 * 8 && std::mem::size_of::<PairForce>() == 6 * 8);

/// A [`KinX`] as its four numbers x, y, z, r.
#[inline(always)]
fn kin_x(k: &KinX) -> &[f64; 4] {
    // SAFETY: KinX is repr(C) { x: V3 (repr(C), three f64), r: f64 }: four
    // contiguous f64 (size checked above).
    unsafe { &*(k as *const KinX as *const [f64; 4]) }
}

/// Four numbers of a [`KinM`] from `at`: its layout is m, v, wr, dv, dwr.
#[inline(always)]
fn kin_m<const AT: usize>(k: &KinM) -> &[f64; 4] {
    const { assert!(AT + 4 <= 13) };
    // SAFETY: KinM is repr(C) of thirteen contiguous f64 (size checked above).
    unsafe { &*((k as *const KinM as *const f64).add(AT) as *const [f64; 4]) }
}

/// The four spring components and the normal's x of a [`History`].
#[inline(always)]
fn hist_head(h: &History) -> &[f64; 4] {
    // SAFETY: History is repr(C) { spring: V3, normal: V3 }: six f64.
    unsafe { &*(h as *const History as *const [f64; 4]) }
}

/// Four pairs (a, b) evaluated together, lane l for pair l.
pub(crate) struct Four<'a> {
    /// Positions and motion of both sides.
    pub a: [&'a KinX; 4],
    pub am: [&'a KinM; 4],
    pub b: [&'a KinX; 4],
    pub bm: [&'a KinM; 4],
    /// The pairs' histories before this evaluation.
    pub hist: [&'a History; 4],
    pub pm: [PairMass; 4],
    /// Bit l: pair l was in contact at the last evaluation.
    pub active: u32,
}

/// What [`steady_four`] found: bit l of `done` set when pair l is in the
/// common case, for which `hist[l]` and `out[l]` are the scalar law's new
/// [`History`] and [`PairForce`] (write them with [`store_history`] and
/// [`store_force`]); `delta` the overlaps (m) of all four.
pub(crate) struct FourOut {
    pub done: u32,
    pub hist: [Row6; 4],
    pub out: [Row6; 4],
    pub delta: F64x4,
}

/// Write a lane's new history.
#[inline(always)]
pub(crate) fn store_history(row: Row6, h: &mut History) {
    // SAFETY: History is repr(C) of six f64 (size checked above).
    row.store(unsafe { &mut *(h as *mut History as *mut [f64; 6]) })
}

/// Write a lane's new pair force.
#[inline(always)]
pub(crate) fn store_force(row: Row6, o: &mut PairForce) {
    // SAFETY: PairForce is repr(C) of six f64 (size checked above).
    row.store(unsafe { &mut *(o as *mut PairForce as *mut [f64; 6]) })
}

/// Rotate the stored springs onto the planes normal to `n` (see
/// `contact::rotate_spring`, the same operations).
#[inline(always)]
fn rotate_spring(t: Avx2, spring: V3x4, n0: V3x4, n: V3x4) -> V3x4 {
    let k = n0.cross(n);
    let c = n0.dot(n);
    let turned = spring.scale(c).add(k.cross(spring)).add(k.scale(k.dot(spring).div(t.splat_f64(1.0).add(c))));
    let zero = t.splat_f64(0.0);
    let zeros = V3x4 { x: zero, y: zero, z: zero };
    let s = V3x4::select(c.gt(t.splat_f64(-0.5)), turned, zeros);
    s.sub(n.scale(n.dot(s)))
}

/// Positions x (m) and radii r (m) of four particles.
#[inline(always)]
fn positions(t: Avx2, k: &[&KinX; 4]) -> (V3x4, F64x4) {
    let [x, y, z, r] = t.transpose4(each4(|l| kin_x(k[l])));
    (V3x4 { x, y, z }, r)
}

/// Motion of four particles: v, r w, dv, dwr (m/s; see [`KinM`]).
#[inline(always)]
fn motion(t: Avx2, k: &[&KinM; 4]) -> [V3x4; 4] {
    let [vx, vy, vz, wrx] = t.transpose4(each4(|l| kin_m::<1>(k[l])));
    let [wry, wrz, dvx, dvy] = t.transpose4(each4(|l| kin_m::<5>(k[l])));
    let [dvz, dwrx, dwry, dwrz] = t.transpose4(each4(|l| kin_m::<9>(k[l])));
    [V3x4 { x: vx, y: vy, z: vz }, V3x4 { x: wrx, y: wry, z: wrz }, V3x4 { x: dvx, y: dvy, z: dvz }, V3x4 { x: dwrx, y: dwry, z: dwrz }]
}

/// The four pairs of `q` with the law `law` at the step `dt` (s).
#[inline(always)]
pub(crate) fn steady_four(t: Avx2, law: &LawConst, dt: f64, q: &Four) -> FourOut {
    let s = |x: f64| t.splat_f64(x);
    let (ax, ar) = positions(t, &q.a);
    let (bx, br) = positions(t, &q.b);
    let d = bx.sub(ax);
    let rs = ar.add(br);
    let dist = d.dot(d).sqrt();
    let n = d.div(dist);
    let delta = rs.sub(dist);
    let [av, awr, adv, adwr] = motion(t, &q.am);
    let [bv, bwr, bdv, bdwr] = motion(t, &q.bm);
    let v_drift = av.sub(bv).add(awr.add(bwr).cross(n));
    let v_ab = v_drift.add(adv.sub(bdv)).add(adwr.add(bdwr).cross(n));
    let eta_n = t.f64s(each4(|l| q.pm[l].eta_n));
    let eta_t = t.f64s(each4(|l| q.pm[l].eta_t));
    let (half, dtv, k_n) = (s(0.5 * dt), s(dt), s(law.k_n));
    let rate = v_ab.dot(n);
    let v_t = v_ab.sub(n.scale(rate));
    let rate_d = v_drift.dot(n);
    let u = v_drift.sub(n.scale(rate_d));
    let f = k_n.mul(delta).add(eta_n.mul(rate)).neg();
    let separating_rate = rate.min_num(s(0.0));
    let compressive_to_end = k_n.mul(delta.add(separating_rate.mul(half))).add(eta_n.mul(separating_rate)).ge(s(0.0));
    let steady = delta.gt(rate.abs().mul(half)).and(delta.gt(rate_d.mul(dtv))).and(compressive_to_end);
    let [hsx, hsy, hsz, hnx] = t.transpose4(each4(|l| hist_head(q.hist[l])));
    let h_normal = V3x4 { x: hnx, y: t.f64s(each4(|l| q.hist[l].normal.y)), z: t.f64s(each4(|l| q.hist[l].normal.z)) };
    let spring = rotate_spring(t, V3x4 { x: hsx, y: hsy, z: hsz }, h_normal, n).add(u.scale(dtv));
    let trial = spring.scale(s(law.k_t)).add(v_t.scale(eta_t)).neg();
    let limit = s(law.mu).mul(f.neg().max_num(s(0.0)));
    let sticking = trial.dot(trial).le(limit.mul(limit));
    // Sliding along the slip direction t = v_t / |v_t|: f_t = -t limit, the
    // spring reset to t limit / k_t [2.28]. At rest (|v_t| = 0), or without
    // a tangential spring, the scalar law decides.
    let vt_mag = v_t.dot(v_t).sqrt();
    let slip = v_t.div(vt_mag);
    let slides = vt_mag.gt(s(0.0)).bits() & if law.k_t > 0.0 { 0b1111 } else { 0 };
    let f_t = V3x4::select(sticking, trial, slip.neg().scale(limit));
    let spring = V3x4::select(sticking, spring, slip.scale(limit.div(s(law.k_t))));
    let done = steady.bits() & (sticking.bits() | slides) & q.active;
    let force = n.scale(f).add(f_t);
    let n_cross_ft = n.cross(f_t);
    FourOut {
        done,
        hist: t.rows6([spring.x, spring.y, spring.z, n.x, n.y, n.z]),
        out: t.rows6([force.x, force.y, force.z, n_cross_ft.x, n_cross_ft.y, n_cross_ft.z]),
        delta,
    }
}
