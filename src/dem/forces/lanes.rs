//! The pair loop with four contacts per evaluation on AVX2 lanes
//! ([`crate::dem::contact_lanes`]). Per block of whole rows holding at most
//! [`CHUNK`] listed pairs (a longer row alone takes the scalar loop):
//!
//! 1. screen the block's pairs ([`super::pair_is_near`]) into a candidate
//!    list, in row order; a candidate that was not in contact at the last
//!    evaluation (a contact beginning, or a near miss) takes the scalar
//!    law [`super::pair_law`] at once;
//! 2. evaluate the candidates in contact four at a time; a lane outside
//!    the common case goes through the scalar law from its unchanged
//!    history;
//! 3. add the contacts' forces to the row's sum in row order, as the scalar
//!    loop does, so the sum has the same bits.

use super::{gap, pair_is_near, pair_law, Damping, PairIn, PairPieces, RowWorst};
use crate::dem::contact_lanes::{steady_four, store_force, store_history, Four};
use crate::dem::packed::Own;
use crate::dem::rows::Worst;
use crate::dem::split::{Pairs, Rows};
use crate::simd::{each4, prefetch, Avx2, Avx2Kernel};
use crate::V3;
use std::marker::PhantomData;

/// Listed pairs screened per block of rows (a row of a dense bed holds about
/// 4-12, around a large particle of a polydisperse bed more).
const CHUNK: usize = 64;

/// Listed pairs ahead of the screen whose partners are prefetched.
const PAIR_AHEAD: usize = 16;

/// One leaf of the pair loop, run in the AVX2 frame.
pub(super) struct Leaf<'a, 'p, D> {
    c: &'a PairIn<'a>,
    lo: usize,
    hi: usize,
    pieces: PairPieces<'p>,
    damping: PhantomData<D>,
}

impl<'a, 'p, D> Leaf<'a, 'p, D> {
    pub(super) fn new(c: &'a PairIn<'a>, lo: usize, hi: usize, pieces: PairPieces<'p>) -> Self {
        Leaf { c, lo, hi, pieces, damping: PhantomData }
    }
}

impl<D: Damping> Avx2Kernel for Leaf<'_, '_, D> {
    type Output = (Worst, u64);
    #[inline(always)]
    fn run(self, t: Avx2) -> (Worst, u64) {
        leaf_body::<D>(t, self.c, self.lo, self.hi, self.pieces)
    }
}

#[inline(always)]
fn leaf_body<D: Damping>(t: Avx2, c: &PairIn, lo: usize, hi: usize, (Pairs(hist), Pairs(out), Pairs(act), Rows(own, _)): PairPieces) -> (Worst, u64) {
    let PairIn { kx, km, partner, start, pp, g, dt, .. } = *c;
    let base = start[lo] as usize;
    let end = start[hi] as usize - base;
    let mut worst = Worst::NONE;
    let mut started = 0u64;
    // Candidates of a block: row i and pair index p (from `base`).
    let mut cand = [(0usize, 0usize); CHUNK];
    let mut deltas = [0.0f64; CHUNK];
    // Candidates in contact at the last evaluation (their places in `cand`).
    let mut lane = [0usize; CHUNK];
    let mut i0 = lo;
    while i0 < hi {
        // A block of whole rows with at most CHUNK listed pairs; a longer
        // row alone goes through the scalar loop.
        let mut i1 = i0;
        while i1 < hi && (start[i1 + 1] - start[i0]) as usize <= CHUNK {
            i1 += 1;
        }
        if i1 == i0 {
            let (s0, e0) = (start[i0] as usize - base, start[i0 + 1] as usize - base);
            let pieces = (Pairs(&mut hist[s0..e0]), Pairs(&mut out[s0..e0]), Pairs(&mut act[s0..e0]), Rows(&mut own[i0 - lo..i0 - lo + 1], 1));
            let (w, n) = super::pair_leaf_body::<D>(c, i0, i0 + 1, pieces);
            (worst, started) = (worst.max(w), started + n);
            i0 += 1;
            continue;
        }
        // 1. Screen; a pair not in contact at the last evaluation cannot be
        // in the common case, so it takes the scalar law at once.
        let (mut n, mut m) = (0, 0);
        for i in i0..i1 {
            for p in start[i] as usize - base..start[i + 1] as usize - base {
                // The partner a few pairs ahead lies anywhere in the arrays:
                // ask for its position (and, in contact, its motion) early.
                if c.prefetch && p + PAIR_AHEAD < end {
                    let ja = partner[base + p + PAIR_AHEAD] as usize;
                    prefetch(&kx[ja]);
                    prefetch(&c.reach_of[ja]);
                    if act[p + PAIR_AHEAD] != 0 {
                        prefetch(&km[ja]);
                    }
                }
                let j = partner[base + p] as usize;
                let Some(g) = pair_is_near(c, i, &kx[i], j, act[p] != 0) else {
                    continue;
                };
                cand[n] = (i, p);
                if act[p] != 0 {
                    lane[m] = n;
                    m += 1;
                } else if let Some(delta) = pair_law::<D>(c, i, &km[i], (j, g), &mut hist[p], &mut out[p], &mut act[p], &mut started) {
                    deltas[n] = delta;
                }
                n += 1;
            }
        }
        // 2. The pairs in contact, four at a time.
        for q in (0..m).step_by(4) {
            let lanes = (m - q).min(4);
            // Missing lanes repeat the first pair; their results are dropped.
            let at = each4(|l| lane[q + if l < lanes { l } else { 0 }]);
            let ip = each4(|l| cand[at[l]]);
            let js = each4(|l| partner[base + ip[l].1] as usize);
            let four = Four {
                a: each4(|l| &kx[ip[l].0]),
                am: each4(|l| &km[ip[l].0]),
                b: each4(|l| &kx[js[l]]),
                bm: each4(|l| &km[js[l]]),
                hist: each4(|l| &hist[ip[l].1]),
                pm: each4(|l| D::pair(c, ip[l].0, js[l], km[ip[l].0].m, km[js[l]].m)),
                active: (1 << lanes) - 1,
            };
            let r = steady_four(t, &pp, dt, &four);
            let delta = r.delta.to_array();
            for l in 0..lanes {
                let (i, p) = ip[l];
                if r.done >> l & 1 == 1 {
                    store_history(r.hist[l], &mut hist[p]);
                    store_force(r.out[l], &mut out[p]);
                    deltas[at[l]] = delta[l];
                } else if let Some(delta) = pair_law::<D>(c, i, &km[i], (js[l], gap(c, &kx[i], js[l])), &mut hist[p], &mut out[p], &mut act[p], &mut started) {
                    deltas[at[l]] = delta;
                }
            }
        }
        // 3. Each row's sum in row order.
        let mut next = 0;
        for i in i0..i1 {
            let mut fs = g * km[i].m;
            let mut nct = V3::zeros();
            let mut row_worst = RowWorst::NONE;
            while next < n && cand[next].0 == i {
                let p = cand[next].1;
                if act[p] != 0 {
                    fs += out[p].force;
                    nct += out[p].n_cross_ft;
                    row_worst.add(c, &mut worst, i, partner[base + p], deltas[next]);
                }
                next += 1;
            }
            row_worst.finish(c, &mut worst, i);
            own[i - lo] = Own { f: fs, nct };
        }
        i0 = i1;
    }
    (worst, started)
}
