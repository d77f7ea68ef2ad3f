//! f64 arithmetic on four lanes ([`F64x4`]) for kernels that evaluate four
//! independent items at once (the DEM's contacts): the IEEE operations
//! (+, -, x, /, sqrt, each correctly rounded, so a lane gives the bits of
//! the scalar operation), min/max with the scalar NaN rule, comparisons
//! with Rust's (ordered) semantics as lane masks, and selects.
//!
//! Masks are [`F64x4`] values whose lanes are all ones (true) or all zeros
//! (false), as the AVX comparisons make them.

use super::{Avx2, F64x4};
use std::arch::x86_64::*;

/// `[f(0), f(1), f(2), f(3)]`, for per-lane work in SIMD kernels: unlike
/// `[T; 4]::map`, whose internals are not always inlined into the AVX2
/// frame, each call here is a direct closure call.
#[inline(always)]
pub fn each4<T>(mut f: impl FnMut(usize) -> T) -> [T; 4] {
    [f(0), f(1), f(2), f(3)]
}

// SAFETY (for every `unsafe` block below): the intrinsics need AVX, which
// the existence of an `Avx2` token (or of a vector made with one)
// guarantees.

impl Avx2 {
    /// All four lanes `x`.
    #[inline(always)]
    pub fn splat_f64(self, x: f64) -> F64x4 {
        F64x4(unsafe { _mm256_set1_pd(x) })
    }
    /// Lanes `a[0]..a[3]` (lane 0 first).
    #[inline(always)]
    pub fn f64s(self, a: [f64; 4]) -> F64x4 {
        F64x4(unsafe { _mm256_set_pd(a[3], a[2], a[1], a[0]) })
    }
    /// The 4x4 transpose of four rows of four values: lane l of output c is
    /// `rows[l][c]` (four records of four f64 read as columns).
    #[inline(always)]
    pub fn transpose4(self, rows: [&[f64; 4]; 4]) -> [F64x4; 4] {
        unsafe {
            let r: [__m256d; 4] = each4(|l| _mm256_loadu_pd(rows[l].as_ptr()));
            let t0 = _mm256_unpacklo_pd(r[0], r[1]); // r0c0 r1c0 r0c2 r1c2
            let t1 = _mm256_unpackhi_pd(r[0], r[1]); // r0c1 r1c1 r0c3 r1c3
            let t2 = _mm256_unpacklo_pd(r[2], r[3]);
            let t3 = _mm256_unpackhi_pd(r[2], r[3]);
            [
                F64x4(_mm256_permute2f128_pd::<0x20>(t0, t2)),
                F64x4(_mm256_permute2f128_pd::<0x20>(t1, t3)),
                F64x4(_mm256_permute2f128_pd::<0x31>(t0, t2)),
                F64x4(_mm256_permute2f128_pd::<0x31>(t1, t3)),
            ]
        }
    }
}

/// A record of six f64 held as a four-lane head and a two-lane tail (one
/// row of a transpose, see [`Avx2::rows6`]).
#[derive(Debug, Clone, Copy)]
pub struct Row6 {
    head: __m256d,
    tail: __m128d,
}

impl Row6 {
    /// Write the six numbers to `out`.
    #[inline(always)]
    pub fn store(self, out: &mut [f64; 6]) {
        unsafe {
            _mm256_storeu_pd(out.as_mut_ptr(), self.head);
            _mm_storeu_pd(out.as_mut_ptr().add(4), self.tail);
        }
    }
}

impl Avx2 {
    /// The transpose of six columns of four lanes: row l holds lane l of
    /// each column, in column order (four records of six f64).
    #[inline(always)]
    pub fn rows6(self, c: [F64x4; 6]) -> [Row6; 4] {
        unsafe {
            let t0 = _mm256_unpacklo_pd(c[0].0, c[1].0); // l0c0 l0c1 l2c0 l2c1
            let t1 = _mm256_unpackhi_pd(c[0].0, c[1].0); // l1c0 l1c1 l3c0 l3c1
            let t2 = _mm256_unpacklo_pd(c[2].0, c[3].0);
            let t3 = _mm256_unpackhi_pd(c[2].0, c[3].0);
            let u0 = _mm256_unpacklo_pd(c[4].0, c[5].0); // l0c4 l0c5 l2c4 l2c5
            let u1 = _mm256_unpackhi_pd(c[4].0, c[5].0);
            [
                Row6 { head: _mm256_permute2f128_pd::<0x20>(t0, t2), tail: _mm256_castpd256_pd128(u0) },
                Row6 { head: _mm256_permute2f128_pd::<0x20>(t1, t3), tail: _mm256_castpd256_pd128(u1) },
                Row6 { head: _mm256_permute2f128_pd::<0x31>(t0, t2), tail: _mm256_extractf128_pd::<1>(u0) },
                Row6 { head: _mm256_permute2f128_pd::<0x31>(t1, t3), tail: _mm256_extractf128_pd::<1>(u1) },
            ]
        }
    }
}

#[allow(clippy::should_implement_trait)]
impl F64x4 {
    /// The lanes, lane 0 first.
    #[inline(always)]
    pub fn to_array(self) -> [f64; 4] {
        let mut a = [0.0; 4];
        self.store(&mut a);
        a
    }
    #[inline(always)]
    pub fn add(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_add_pd(self.0, b.0) })
    }
    #[inline(always)]
    pub fn sub(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_sub_pd(self.0, b.0) })
    }
    #[inline(always)]
    pub fn mul(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_mul_pd(self.0, b.0) })
    }
    #[inline(always)]
    pub fn div(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_div_pd(self.0, b.0) })
    }
    #[inline(always)]
    pub fn sqrt(self) -> F64x4 {
        F64x4(unsafe { _mm256_sqrt_pd(self.0) })
    }
    /// -self (the sign bit flipped, as scalar negation).
    #[inline(always)]
    pub fn neg(self) -> F64x4 {
        F64x4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
    /// |self| (the sign bit cleared, as `f64::abs`).
    #[inline(always)]
    pub fn abs(self) -> F64x4 {
        F64x4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    /// `self.min(b)` per lane for a non-NaN `b`: b where self is NaN, as
    /// `f64::min` (the sign of a zero result may differ from it).
    #[inline(always)]
    pub fn min_num(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_min_pd(self.0, b.0) })
    }
    /// `self.max(b)` per lane for a non-NaN `b` (see [`F64x4::min_num`]).
    #[inline(always)]
    pub fn max_num(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_max_pd(self.0, b.0) })
    }
    /// Mask of self < b (false where either is NaN).
    #[inline(always)]
    pub fn lt(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, b.0) })
    }
    /// Mask of self <= b.
    #[inline(always)]
    pub fn le(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, b.0) })
    }
    /// Mask of self > b.
    #[inline(always)]
    pub fn gt(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, b.0) })
    }
    /// Mask of self >= b.
    #[inline(always)]
    pub fn ge(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, b.0) })
    }
    /// Bitwise and (of masks).
    #[inline(always)]
    pub fn and(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_and_pd(self.0, b.0) })
    }
    /// Per lane: `yes` where the mask `self` is true, else `no`.
    #[inline(always)]
    pub fn select(self, yes: F64x4, no: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_blendv_pd(no.0, yes.0, self.0) })
    }
    /// Bit l set where lane l of the mask is true.
    #[inline(always)]
    pub fn bits(self) -> u32 {
        unsafe { _mm256_movemask_pd(self.0) as u32 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_give_the_scalar_bits() {
        let Some(t) = Avx2::get() else { return };
        struct K;
        impl crate::simd::Avx2Kernel for K {
            type Output = ();
            #[inline(always)]
            fn run(self, t: Avx2) {
                let a = [1.0 / 3.0, -2.5e-7, f64::NAN, 7.0];
                let b = [0.1, 3.0, 1.0, -0.0];
                let (va, vb) = (t.f64s(a), t.f64s(b));
                let lanes = |v: F64x4| v.to_array().map(f64::to_bits);
                let each = |f: fn(f64, f64) -> f64| [0, 1, 2, 3].map(|l| f(a[l], b[l]).to_bits());
                assert_eq!(lanes(va.add(vb)), each(|x, y| x + y));
                assert_eq!(lanes(va.sub(vb)), each(|x, y| x - y));
                assert_eq!(lanes(va.mul(vb)), each(|x, y| x * y));
                assert_eq!(lanes(va.div(vb)), each(|x, y| x / y));
                assert_eq!(lanes(va.sqrt()), each(|x, _| x.sqrt()));
                assert_eq!(lanes(va.neg()), each(|x, _| -x));
                assert_eq!(lanes(va.abs()), each(|x, _| x.abs()));
                let zero = t.splat_f64(0.0);
                assert_eq!(lanes(va.min_num(zero))[..3], each(|x, _| x.min(0.0))[..3]);
                assert_eq!(lanes(va.max_num(zero))[..3], each(|x, _| x.max(0.0))[..3]);
                let mask = |f: fn(f64, f64) -> bool| (0..4).map(|l| (f(a[l], b[l]) as u32) << l).sum::<u32>();
                assert_eq!(va.lt(vb).bits(), mask(|x, y| x < y));
                assert_eq!(va.le(vb).bits(), mask(|x, y| x <= y));
                assert_eq!(va.gt(vb).bits(), mask(|x, y| x > y));
                assert_eq!(va.ge(vb).bits(), mask(|x, y| x >= y));
                assert_eq!(va.gt(vb).select(va, vb).to_array()[3], 7.0);
                let rows = [[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0], [9.0, 10.0, 11.0, 12.0], [13.0, 14.0, 15.0, 16.0]];
                let c = t.transpose4([&rows[0], &rows[1], &rows[2], &rows[3]]);
                for (col, v) in c.iter().enumerate() {
                    assert_eq!(v.to_array(), [0, 1, 2, 3].map(|r| rows[r][col]));
                }
                let cols = each4(|k| t.f64s(each4(|l| (10 * l + k) as f64)));
                let more = [t.f64s(each4(|l| (10 * l + 4) as f64)), t.f64s(each4(|l| (10 * l + 5) as f64))];
                let r6 = t.rows6([cols[0], cols[1], cols[2], cols[3], more[0], more[1]]);
                for (l, r) in r6.iter().enumerate() {
                    let mut out = [0.0; 6];
                    r.store(&mut out);
                    assert_eq!(out.to_vec(), (0..6).map(|k| (10 * l + k) as f64).collect::<Vec<_>>());
                }
            }
        }
        t.call(K);
    }
}
