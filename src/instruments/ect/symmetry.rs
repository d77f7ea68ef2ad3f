//! Exact block-diagonalisation of S under the two mirror symmetries the
//! sensor (N electrodes, N divisible by 4, electrode 1 on +x) shares with
//! the square pixel grid: y -> -y and x -> -x (the Klein four-group). In
//! the symmetry-adapted bases S splits into four blocks of about 66/4 x
//! 812/4, so the two products of a Landweber iteration cost 4x fewer
//! multiply-adds; the projection onto [0, 1] is done in pixel space after
//! an orthonormal 4-point Hadamard transform per pixel orbit. Used only when
//! S is symmetric to 1e-9 (relative); otherwise the plain path runs.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};

pub struct SymModel {
    /// Pixel orbits: 4 active-pixel indices (x, a x, b x, ab x).
    orbits: Vec<[usize; 4]>,
    /// Per irrep (s_a, s_b) in order (+,+), (-,+), (+,-), (-,-): pair basis
    /// vectors as sparse (pair index, coefficient) lists.
    pair_basis: [Vec<Vec<(usize, f64)>>; 4],
    /// Per irrep: S block (n_pair_rho x n_orbits), f32, and its transpose.
    blocks: [Mat<f32>; 4],
    blocks_t: [Mat<f32>; 4],
}

const SIGNS: [(f64, f64); 4] = [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];

impl SymModel {
    /// `s`: n_pairs x n_act (active pixels `active` of an n x n grid).
    pub fn new(s: MatRef<'_, f64>, ne: usize, n: usize, active: &[usize]) -> Option<SymModel> {
        if ne % 4 != 0 || n % 2 != 0 {
            return None;
        }
        let na = active.len();
        let mut act_of = vec![usize::MAX; n * n];
        for (k, &p) in active.iter().enumerate() {
            act_of[p] = k;
        }
        let pa = |p: usize| (n - 1 - p / n) * n + p % n;
        let pb = |p: usize| (p / n) * n + (n - 1 - p % n);
        let mut seen = vec![false; na];
        let mut orbits = Vec::new();
        for (k, &p) in active.iter().enumerate() {
            if seen[k] {
                continue;
            }
            let o = [p, pa(p), pb(p), pa(pb(p))].map(|q| act_of[q]);
            if o.iter().any(|&q| q == usize::MAX) {
                return None;
            }
            let mut uniq = o.to_vec();
            uniq.sort();
            uniq.dedup();
            if uniq.len() != 4 {
                return None;
            }
            for &q in &o {
                seen[q] = true;
            }
            orbits.push(o);
        }
        // Pairs.
        let mut pairs = Vec::new();
        for i in 0..ne {
            for j in i + 1..ne {
                pairs.push((i, j));
            }
        }
        let pidx = |i: usize, j: usize| -> usize {
            let (a, b) = if i < j { (i, j) } else { (j, i) };
            pairs.iter().position(|&q| q == (a, b)).unwrap()
        };
        let ea = |k: usize| (ne - k) % ne;
        let eb = |k: usize| (ne / 2 + ne - k) % ne;
        let ga = |m: usize| pidx(ea(pairs[m].0), ea(pairs[m].1));
        let gb = |m: usize| pidx(eb(pairs[m].0), eb(pairs[m].1));
        // Symmetry check of S.
        let smax = (0..s.nrows()).flat_map(|m| (0..na).map(move |k| (m, k))).map(|(m, k)| s[(m, k)].abs()).fold(0.0, f64::max);
        for m in 0..pairs.len() {
            for o in &orbits {
                let (ma, mb) = (ga(m), gb(m));
                let mab = ga(mb);
                let checks = [(ma, o[1]), (mb, o[2]), (mab, o[3])];
                for (mm, q) in checks {
                    if (s[(mm, q)] - s[(m, o[0])]).abs() > 1e-9 * smax {
                        return None;
                    }
                }
            }
        }
        let mut pair_basis: [Vec<Vec<(usize, f64)>>; 4] = Default::default();
        let mut pseen = vec![false; pairs.len()];
        for m in 0..pairs.len() {
            if pseen[m] {
                continue;
            }
            let orb = [m, ga(m), gb(m), ga(gb(m))];
            for &q in &orb {
                pseen[q] = true;
            }
            for (r, &(sa, sb)) in SIGNS.iter().enumerate() {
                let chi = [1.0, sa, sb, sa * sb];
                let mut v: Vec<(usize, f64)> = Vec::new();
                for (g, &q) in orb.iter().enumerate() {
                    match v.iter_mut().find(|x| x.0 == q) {
                        Some(x) => x.1 += chi[g],
                        None => v.push((q, chi[g])),
                    }
                }
                v.retain(|x| x.1.abs() > 1e-12);
                let nn: f64 = v.iter().map(|x| x.1 * x.1).sum::<f64>().sqrt();
                if nn > 0.0 {
                    for x in v.iter_mut() {
                        x.1 /= nn;
                    }
                    pair_basis[r].push(v);
                }
            }
        }
        let no = orbits.len();
        let mk = |r: usize| -> Mat<f32> {
            let (sa, sb) = SIGNS[r];
            let chi = [1.0, sa, sb, sa * sb];
            Mat::<f32>::from_fn(pair_basis[r].len(), no, |i, j| {
                let mut acc = 0.0;
                for &(m, c) in &pair_basis[r][i] {
                    for g in 0..4 {
                        acc += c * s[(m, orbits[j][g])] * chi[g] * 0.5;
                    }
                }
                acc as f32
            })
        };
        let blocks = [mk(0), mk(1), mk(2), mk(3)];
        let blocks_t = [blocks[0].transpose().to_owned(), blocks[1].transpose().to_owned(), blocks[2].transpose().to_owned(), blocks[3].transpose().to_owned()];
        Some(SymModel { orbits, pair_basis, blocks, blocks_t })
    }

    /// Projected (or plain) Landweber from the start image `g0` (n_act x F,
    /// already clipped); same iteration as the plain path, in the adapted basis.
    pub fn landweber(&self, lam: MatRef<'_, f64>, g0: &Mat<f64>, iterations: usize, alpha: f64, project: bool) -> Result<Mat<f64>, (usize, f64)> {
        let f = lam.ncols();
        let no = self.orbits.len();
        let lh: Vec<Mat<f32>> = (0..4)
            .map(|r| Mat::<f32>::from_fn(self.pair_basis[r].len(), f, |i, j| self.pair_basis[r][i].iter().map(|&(m, c)| c * lam[(m, j)]).sum::<f64>() as f32))
            .collect();
        // Adapted coefficients of the start image.
        let mut gh: Vec<Mat<f32>> = (0..4).map(|_| Mat::<f32>::zeros(no, f)).collect();
        for jj in 0..f {
            for (o, orb) in self.orbits.iter().enumerate() {
                let y = hadamard([0, 1, 2, 3].map(|g| g0[(orb[g], jj)] as f32));
                for r in 0..4 {
                    gh[r][(o, jj)] = y[r];
                }
            }
        }
        let mut rh: Vec<Mat<f32>> = (0..4).map(|r| Mat::<f32>::zeros(self.pair_basis[r].len(), f)).collect();
        let a = alpha as f32;
        let mut r0 = f64::NAN;
        for it in 0..iterations {
            for r in 0..4 {
                rh[r].as_mut().copy_from(lh[r].as_ref());
                matmul(rh[r].as_mut(), Accum::Add, self.blocks[r].as_ref(), gh[r].as_ref(), -1.0f32, Par::Seq);
            }
            if it == 0 || it % 10 == 9 {
                let rn = rh.iter().map(|m| (m.norm_l2() as f64).powi(2)).sum::<f64>().sqrt();
                if it == 0 {
                    r0 = rn.max(1e-30);
                } else if !rn.is_finite() || rn > 1e3 * r0.max(1e-12) {
                    return Err((it, rn / r0));
                }
            }
            for r in 0..4 {
                matmul(gh[r].as_mut(), Accum::Add, self.blocks_t[r].as_ref(), rh[r].as_ref(), a, Par::Seq);
            }
            if project {
                // Fused: to pixel values, clip, back (contiguous columns).
                let (m01, m23) = gh.split_at_mut(2);
                let (m0, m1) = m01.split_at_mut(1);
                let (m2, m3) = m23.split_at_mut(1);
                for jj in 0..f {
                    let (c0, c1, c2, c3) = (m0[0].col_as_slice_mut(jj), m1[0].col_as_slice_mut(jj), m2[0].col_as_slice_mut(jj), m3[0].col_as_slice_mut(jj));
                    for o in 0..no {
                        let x = hadamard([c0[o], c1[o], c2[o], c3[o]]).map(|v| v.clamp(0.0, 1.0));
                        let y = hadamard(x);
                        c0[o] = y[0];
                        c1[o] = y[1];
                        c2[o] = y[2];
                        c3[o] = y[3];
                    }
                }
            }
        }
        let mut out = Mat::<f64>::zeros(g0.nrows(), f);
        for jj in 0..f {
            for (o, orb) in self.orbits.iter().enumerate() {
                let x = hadamard([gh[0][(o, jj)], gh[1][(o, jj)], gh[2][(o, jj)], gh[3][(o, jj)]]);
                for g in 0..4 {
                    // Clipped images stay in [0, 1] exactly (the transform adds f32 round-off).
                    out[(orb[g], jj)] = if project { (x[g] as f64).clamp(0.0, 1.0) } else { x[g] as f64 };
                }
            }
        }
        if out.norm_l2().is_finite() {
            Ok(out)
        } else {
            Err((iterations, f64::INFINITY))
        }
    }
}

/// Orthonormal 4-point transform between orbit members (x, a x, b x, ab x)
/// and irrep coefficients ((+,+), (-,+), (+,-), (-,-)); it is its own inverse.
#[inline(always)]
fn hadamard(x: [f32; 4]) -> [f32; 4] {
    [
        0.5 * (x[0] + x[1] + x[2] + x[3]),
        0.5 * (x[0] - x[1] + x[2] - x[3]),
        0.5 * (x[0] + x[1] - x[2] - x[3]),
        0.5 * (x[0] - x[1] - x[2] + x[3]),
    ]
}
