//! f32 micro-kernel for the small fixed-shape products of the
//! symmetry-adapted Landweber iteration ([`super::symmetry`], docs/ect.md
//! "Reconstruction"): `out = base + scale (A b)` for blocks A of about
//! 17 x 203 (and their transposes) applied to many frames at once.
//!
//! Frames are the SIMD lanes: a frame block is stored as tiles of
//! [`LANES`] = 16 frames, each tile a row-major (rows x 16) array, so one row
//! of a tile is two 8-lane vectors. The matrix is packed in panels of up to
//! [`MR_MAX`] = 6 rows, stored column by column (k x mr), so the kernel
//! keeps 6 x 2 accumulators in registers, broadcasts one matrix entry per
//! pair of fused multiply-adds and streams the tile rows (register tiling:
//! the packed block stays in cache while the tiles of a frame block pass
//! through).
//!
//! Two implementations perform the same operations in the same order: the
//! AVX2 + FMA one through [`crate::simd`] (used when [`Avx2::get`] gives a
//! token) and the scalar one with `f32::mul_add` where the vector one fuses,
//! so the results are bit-identical (tested). Every frame lane is computed
//! independently of the others, so results do not depend on how frames are
//! grouped into blocks or threads.

use crate::simd::Avx2;

/// Frames per tile (two 8-lane vectors of f32).
pub const LANES: usize = 16;
/// Largest row panel (6 x 2 accumulators + 2 tile vectors + 1 broadcast = 15
/// of the 16 vector registers).
pub const MR_MAX: usize = 6;

/// Rows `r0 .. r0 + mr` of a packed matrix, stored column by column
/// (`data[j * mr + i]` = A(r0 + i, j)).
struct Panel {
    r0: usize,
    mr: usize,
    data: Vec<f32>,
}

/// An m x k matrix packed in row panels for the kernel.
pub struct Packed {
    pub m: usize,
    pub k: usize,
    panels: Vec<Panel>,
}

impl Packed {
    /// Pack `a(i, j)` (m x k). Panels are balanced (17 rows -> 6, 6, 5).
    pub fn new(m: usize, k: usize, a: impl Fn(usize, usize) -> f32) -> Packed {
        let np = m.div_ceil(MR_MAX).max(1);
        let mut panels = Vec::with_capacity(np);
        let mut r0 = 0;
        for p in 0..np {
            let mr = (m - r0).div_ceil(np - p);
            let mut data = vec![0.0f32; k * mr];
            for j in 0..k {
                for i in 0..mr {
                    data[j * mr + i] = a(r0 + i, j);
                }
            }
            if mr > 0 {
                panels.push(Panel { r0, mr, data });
            }
            r0 += mr;
        }
        Packed { m, k, panels }
    }

    /// One tile: out (m x LANES) = base (m x LANES) + scale * A b, with b
    /// (k x LANES). `base` = None means in place (out is the base). `simd`:
    /// the AVX2 token, or None for the scalar path (same result).
    pub fn apply_tile(&self, simd: Option<Avx2>, b: &[f32], out: &mut [f32], base: Option<&[f32]>, scale: f32) {
        assert!(b.len() >= self.k * LANES && out.len() >= self.m * LANES);
        if let Some(bs) = base {
            assert!(bs.len() >= self.m * LANES);
        }
        let b = &b[..self.k * LANES];
        for p in &self.panels {
            let rows = p.r0 * LANES..(p.r0 + p.mr) * LANES;
            let o = &mut out[rows.clone()];
            let bs = base.map(|x| &x[rows]);
            match simd {
                #[cfg(target_arch = "x86_64")]
                Some(t) => avx::panel(t, p.mr, &p.data, b, o, bs, scale),
                _ => scalar_panel(p.mr, &p.data, b, o, bs, scale),
            }
        }
    }
}

/// The scalar panel: acc = sum_j A(i, j) b(j, lane) by fused multiply-adds
/// in j order, then out = scale acc + base (fused), as the vector kernel.
fn scalar_panel(mr: usize, a: &[f32], b: &[f32], out: &mut [f32], base: Option<&[f32]>, scale: f32) {
    let mut acc = [[0.0f32; LANES]; MR_MAX];
    for (aj, bj) in a.chunks_exact(mr).zip(b.chunks_exact(LANES)) {
        for (acc_i, &s) in acc.iter_mut().zip(aj) {
            for (x, &bl) in acc_i.iter_mut().zip(bj) {
                *x = s.mul_add(bl, *x);
            }
        }
    }
    for (i, acc_i) in acc.iter().enumerate().take(mr) {
        for (l, &x) in acc_i.iter().enumerate() {
            let b0 = match base {
                Some(bs) => bs[i * LANES + l],
                None => out[i * LANES + l],
            };
            out[i * LANES + l] = scale.mul_add(x, b0);
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::LANES;
    use crate::simd::{Avx2, Avx2Kernel};

    /// One panel of `mr` rows (1..=6), run in an AVX2 + FMA frame.
    struct Panel<'a> {
        mr: usize,
        a: &'a [f32],
        b: &'a [f32],
        out: &'a mut [f32],
        base: Option<&'a [f32]>,
        scale: f32,
    }

    impl Avx2Kernel for Panel<'_> {
        type Output = ();
        #[inline(always)]
        fn run(self, t: Avx2) {
            let Panel { mr, a, b, out, base, scale } = self;
            match mr {
                1 => kern::<1>(t, a, b, out, base, scale),
                2 => kern::<2>(t, a, b, out, base, scale),
                3 => kern::<3>(t, a, b, out, base, scale),
                4 => kern::<4>(t, a, b, out, base, scale),
                5 => kern::<5>(t, a, b, out, base, scale),
                _ => kern::<6>(t, a, b, out, base, scale),
            }
        }
    }

    pub fn panel(t: Avx2, mr: usize, a: &[f32], b: &[f32], out: &mut [f32], base: Option<&[f32]>, scale: f32) {
        t.call(Panel { mr, a, b, out, base, scale })
    }

    /// MR rows x 16 lanes: 2 MR accumulators, one broadcast per two FMAs.
    #[inline(always)]
    fn kern<const MR: usize>(t: Avx2, a: &[f32], b: &[f32], out: &mut [f32], base: Option<&[f32]>, scale: f32) {
        let mut acc0 = [t.zero8(); MR];
        let mut acc1 = [t.zero8(); MR];
        for (aj, bj) in a.chunks_exact(MR).zip(b.chunks_exact(LANES)) {
            let b0 = t.load(&bj[..8]);
            let b1 = t.load(&bj[8..]);
            for i in 0..MR {
                let s = t.splat8(aj[i]);
                acc0[i] = s.mul_add(b0, acc0[i]);
                acc1[i] = s.mul_add(b1, acc1[i]);
            }
        }
        let sc = t.splat8(scale);
        for i in 0..MR {
            let row = i * LANES;
            let (c0, c1) = match base {
                Some(bs) => (t.load(&bs[row..]), t.load(&bs[row + 8..])),
                None => (t.load(&out[row..]), t.load(&out[row + 8..])),
            };
            sc.mul_add(acc0[i], c0).store(&mut out[row..]);
            sc.mul_add(acc1[i], c1).store(&mut out[row + 8..]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn random(n: usize, rng: &mut rand_xoshiro::Xoshiro256PlusPlus) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// Every panel height (1..=6 rows, through m = 1..=17) and both the
    /// in-place and the separate-base form: the kernel against a naive f64
    /// product, and the scalar path against the AVX2 one bit for bit.
    #[test]
    fn kernel_matches_naive_product_and_both_paths_agree() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        for m in 1..=17 {
            let k = 23 + m;
            let a = random(m * k, &mut rng);
            let b = random(k * LANES, &mut rng);
            let base = random(m * LANES, &mut rng);
            let scale = -0.75f32;
            let packed = Packed::new(m, k, |i, j| a[i * k + j]);
            assert_eq!(packed.panels.iter().map(|p| p.mr).sum::<usize>(), m);
            assert!(packed.panels.iter().all(|p| p.mr <= MR_MAX));
            let mut scalar = vec![0f32; m * LANES];
            packed.apply_tile(None, &b, &mut scalar, Some(&base), scale);
            let mut in_place = base.clone();
            packed.apply_tile(None, &b, &mut in_place, None, scale);
            assert_eq!(scalar, in_place, "in place and separate base must agree");
            for i in 0..m {
                for l in 0..LANES {
                    let exact: f64 = base[i * LANES + l] as f64 + scale as f64 * (0..k).map(|j| a[i * k + j] as f64 * b[j * LANES + l] as f64).sum::<f64>();
                    // k <= 40 products of values in [-1, 1], f32 accumulation:
                    // the rounding error is below k eps32 |terms| ~ 40 x 6e-8 x 40.
                    assert!((scalar[i * LANES + l] as f64 - exact).abs() < 1e-4, "m {m} row {i} lane {l}: {} vs {exact}", scalar[i * LANES + l]);
                }
            }
            if let Some(t) = Avx2::get() {
                let mut vector = vec![0f32; m * LANES];
                packed.apply_tile(Some(t), &b, &mut vector, Some(&base), scale);
                assert_eq!(vector, scalar, "m {m}: AVX2 kernel must equal the scalar path bit for bit");
                let mut vector_in_place = base.clone();
                packed.apply_tile(Some(t), &b, &mut vector_in_place, None, scale);
                assert_eq!(vector_in_place, scalar);
            }
        }
    }
}
