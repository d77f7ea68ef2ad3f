//! x86-64 vector types over AVX2 + FMA intrinsics. Every constructor takes
//! the [`Avx2`] token, so a value of these types exists only on a CPU that
//! runs it; the operations are then safe. All methods are
//! `#[inline(always)]`: they compile to single instructions inside a
//! function built with `#[target_feature(enable = "avx2,fma")]` (the frame
//! of [`Avx2::call`]).

use super::{Avx2, Lanes};
use std::arch::x86_64::*;

/// Eight f32 lanes (`__m256`).
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub struct F32x8(pub(crate) __m256);
/// Four f32 lanes (`__m128`).
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub struct F32x4(pub(crate) __m128);
/// Four f64 lanes (`__m256d`).
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub struct F64x4(pub(crate) __m256d);
/// Eight i32 lanes (`__m256i`).
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub struct I32x8(pub(crate) __m256i);

// SAFETY (for every `unsafe` block below): the intrinsics need AVX, AVX2 or
// FMA, which the existence of an `Avx2` token (or of a vector made with one)
// guarantees; loads and stores go through slices whose length is checked.

impl Avx2 {
    #[inline(always)]
    pub fn zero8(self) -> F32x8 {
        F32x8(unsafe { _mm256_setzero_ps() })
    }
    #[inline(always)]
    pub fn splat8(self, x: f32) -> F32x8 {
        F32x8(unsafe { _mm256_set1_ps(x) })
    }
    /// The first 8 values of `s`.
    #[inline(always)]
    pub fn load(self, s: &[f32]) -> F32x8 {
        let s = &s[..8];
        F32x8(unsafe { _mm256_loadu_ps(s.as_ptr()) })
    }
    #[inline(always)]
    pub fn zero4(self) -> F32x4 {
        F32x4(unsafe { _mm_setzero_ps() })
    }
    #[inline(always)]
    pub fn splat4(self, x: f32) -> F32x4 {
        F32x4(unsafe { _mm_set1_ps(x) })
    }
    /// The first 4 values of `s`.
    #[inline(always)]
    pub fn load4(self, s: &[f32]) -> F32x4 {
        let s = &s[..4];
        F32x4(unsafe { _mm_loadu_ps(s.as_ptr()) })
    }
    /// The first 4 values of `s`.
    #[inline(always)]
    pub fn load_f64(self, s: &[f64]) -> F64x4 {
        let s = &s[..4];
        F64x4(unsafe { _mm256_loadu_pd(s.as_ptr()) })
    }
    #[inline(always)]
    pub fn splat_i32(self, x: i32) -> I32x8 {
        I32x8(unsafe { _mm256_set1_epi32(x) })
    }
    #[inline(always)]
    pub fn zero_i32(self) -> I32x8 {
        I32x8(unsafe { _mm256_setzero_si256() })
    }
    /// Lanes (a0, ..., a7).
    #[inline(always)]
    pub fn i32s(self, a: [i32; 8]) -> I32x8 {
        I32x8(unsafe { _mm256_setr_epi32(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]) })
    }
    /// The first 8 values of `s`.
    #[inline(always)]
    pub fn load_i32(self, s: &[i32]) -> I32x8 {
        let s = &s[..8];
        I32x8(unsafe { _mm256_loadu_si256(s.as_ptr() as *const __m256i) })
    }
    /// (lo, hi) halves joined.
    #[inline(always)]
    pub fn join(self, lo: F32x4, hi: F32x4) -> F32x8 {
        F32x8(unsafe { _mm256_set_m128(hi.0, lo.0) })
    }
}

// The named methods equal the operators below (`a.add(b)` is `a + b`);
// both spellings are kept so kernels read like the scalar code they mirror.
#[allow(clippy::should_implement_trait)]
impl F32x8 {
    /// Store into the first 8 values of `s`.
    #[inline(always)]
    pub fn store(self, s: &mut [f32]) {
        let s = &mut s[..8];
        unsafe { _mm256_storeu_ps(s.as_mut_ptr(), self.0) }
    }
    #[inline(always)]
    pub fn to_array(self) -> [f32; 8] {
        let mut a = [0f32; 8];
        self.store(&mut a);
        a
    }
    #[inline(always)]
    pub fn add(self, b: F32x8) -> F32x8 {
        F32x8(unsafe { _mm256_add_ps(self.0, b.0) })
    }
    #[inline(always)]
    pub fn sub(self, b: F32x8) -> F32x8 {
        F32x8(unsafe { _mm256_sub_ps(self.0, b.0) })
    }
    #[inline(always)]
    pub fn mul(self, b: F32x8) -> F32x8 {
        F32x8(unsafe { _mm256_mul_ps(self.0, b.0) })
    }
    /// self b + c, rounded once.
    #[inline(always)]
    pub fn mul_add(self, b: F32x8, c: F32x8) -> F32x8 {
        F32x8(unsafe { _mm256_fmadd_ps(self.0, b.0, c.0) })
    }
    #[inline(always)]
    pub fn floor(self) -> F32x8 {
        F32x8(unsafe { _mm256_floor_ps(self.0) })
    }
    /// Truncation toward zero to i32.
    #[inline(always)]
    pub fn to_i32_trunc(self) -> I32x8 {
        I32x8(unsafe { _mm256_cvttps_epi32(self.0) })
    }
    /// Interleave the low (high) halves of each 128-bit lane: `unpacklo_ps`.
    #[inline(always)]
    pub fn unpack_lo(self, b: F32x8) -> F32x8 {
        F32x8(unsafe { _mm256_unpacklo_ps(self.0, b.0) })
    }
    #[inline(always)]
    pub fn unpack_hi(self, b: F32x8) -> F32x8 {
        F32x8(unsafe { _mm256_unpackhi_ps(self.0, b.0) })
    }
    /// `shuffle_ps::<IMM>` within each 128-bit lane.
    #[inline(always)]
    pub fn shuffle<const IMM: i32>(self, b: F32x8) -> F32x8 {
        F32x8(unsafe { _mm256_shuffle_ps::<IMM>(self.0, b.0) })
    }
    /// `permute2f128_ps::<IMM>`: choose 128-bit halves of self and b.
    #[inline(always)]
    pub fn permute_halves<const IMM: i32>(self, b: F32x8) -> F32x8 {
        F32x8(unsafe { _mm256_permute2f128_ps::<IMM>(self.0, b.0) })
    }
}

impl F32x4 {
    #[inline(always)]
    pub fn store(self, s: &mut [f32]) {
        let s = &mut s[..4];
        unsafe { _mm_storeu_ps(s.as_mut_ptr(), self.0) }
    }
    /// self b + c, rounded once.
    #[inline(always)]
    pub fn mul_add(self, b: F32x4, c: F32x4) -> F32x4 {
        F32x4(unsafe { _mm_fmadd_ps(self.0, b.0, c.0) })
    }
    #[inline(always)]
    pub fn unpack_lo(self, b: F32x4) -> F32x4 {
        F32x4(unsafe { _mm_unpacklo_ps(self.0, b.0) })
    }
    #[inline(always)]
    pub fn unpack_hi(self, b: F32x4) -> F32x4 {
        F32x4(unsafe { _mm_unpackhi_ps(self.0, b.0) })
    }
    /// (self0, self1, b0, b1): `movelh_ps`.
    #[inline(always)]
    pub fn move_lh(self, b: F32x4) -> F32x4 {
        F32x4(unsafe { _mm_movelh_ps(self.0, b.0) })
    }
    /// (b2, b3, self2, self3): `movehl_ps(self, b)`.
    #[inline(always)]
    pub fn move_hl(self, b: F32x4) -> F32x4 {
        F32x4(unsafe { _mm_movehl_ps(self.0, b.0) })
    }
}

impl F64x4 {
    #[inline(always)]
    pub fn store(self, s: &mut [f64]) {
        let s = &mut s[..4];
        unsafe { _mm256_storeu_pd(s.as_mut_ptr(), self.0) }
    }
    #[inline(always)]
    pub fn unpack_lo(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_unpacklo_pd(self.0, b.0) })
    }
    #[inline(always)]
    pub fn unpack_hi(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_unpackhi_pd(self.0, b.0) })
    }
    /// `permute2f128_pd::<IMM>`: choose 128-bit halves of self and b.
    #[inline(always)]
    pub fn permute_halves<const IMM: i32>(self, b: F64x4) -> F64x4 {
        F64x4(unsafe { _mm256_permute2f128_pd::<IMM>(self.0, b.0) })
    }
}

#[allow(clippy::should_implement_trait)]
impl I32x8 {
    #[inline(always)]
    pub fn store(self, s: &mut [i32]) {
        let s = &mut s[..8];
        unsafe { _mm256_storeu_si256(s.as_mut_ptr() as *mut __m256i, self.0) }
    }
    #[inline(always)]
    pub fn add(self, b: I32x8) -> I32x8 {
        I32x8(unsafe { _mm256_add_epi32(self.0, b.0) })
    }
    /// Low 32 bits of the lane products.
    #[inline(always)]
    pub fn mul_lo(self, b: I32x8) -> I32x8 {
        I32x8(unsafe { _mm256_mullo_epi32(self.0, b.0) })
    }
    /// All-ones lanes where self > b.
    #[inline(always)]
    pub fn gt(self, b: I32x8) -> I32x8 {
        I32x8(unsafe { _mm256_cmpgt_epi32(self.0, b.0) })
    }
    /// All-ones lanes where self == b.
    #[inline(always)]
    pub fn eq(self, b: I32x8) -> I32x8 {
        I32x8(unsafe { _mm256_cmpeq_epi32(self.0, b.0) })
    }
    #[inline(always)]
    pub fn or(self, b: I32x8) -> I32x8 {
        I32x8(unsafe { _mm256_or_si256(self.0, b.0) })
    }
    /// One bit per byte (`movemask_epi8`): 0 when no lane has a bit set.
    #[inline(always)]
    pub fn byte_mask(self) -> i32 {
        unsafe { _mm256_movemask_epi8(self.0) }
    }
}

impl Lanes for Avx2 {
    type F32 = F32x8;
    const N: usize = 8;
    #[inline(always)]
    fn splat(self, x: f32) -> F32x8 {
        self.splat8(x)
    }
    #[inline(always)]
    fn add(self, a: F32x8, b: F32x8) -> F32x8 {
        a.add(b)
    }
    #[inline(always)]
    fn sub(self, a: F32x8, b: F32x8) -> F32x8 {
        a.sub(b)
    }
    #[inline(always)]
    fn mul(self, a: F32x8, b: F32x8) -> F32x8 {
        a.mul(b)
    }
    #[inline(always)]
    fn mul_add(self, a: F32x8, b: F32x8, c: F32x8) -> F32x8 {
        a.mul_add(b, c)
    }
}

macro_rules! operators {
    ($t:ty: $($tr:ident $m:ident),*) => {$(
        impl std::ops::$tr for $t {
            type Output = $t;
            #[inline(always)]
            fn $m(self, b: $t) -> $t {
                <$t>::$m(self, b)
            }
        }
    )*};
}
operators!(F32x8: Add add, Sub sub, Mul mul);
operators!(I32x8: Add add);

impl Avx2 {
    /// Four complex f32 values (re, im pairs) as four f64 lanes: for pure
    /// data movement (transposes) of complex buffers.
    #[inline(always)]
    pub fn load_c32(self, s: &[rustfft::num_complex::Complex32]) -> F64x4 {
        let s = &s[..4];
        // SAFETY: Complex<f32> is repr(C) { re, im }: 4 of them are 32
        // contiguous bytes, read unaligned.
        F64x4(unsafe { _mm256_loadu_pd(s.as_ptr() as *const f64) })
    }
}

impl F64x4 {
    /// Store as four complex f32 values (the inverse of [`Avx2::load_c32`]).
    #[inline(always)]
    pub fn store_c32(self, s: &mut [rustfft::num_complex::Complex32]) {
        let s = &mut s[..4];
        // SAFETY: as in `load_c32`, 32 contiguous bytes written unaligned.
        unsafe { _mm256_storeu_pd(s.as_mut_ptr() as *mut f64, self.0) }
    }
}

impl F32x8 {
    /// 8 x 8 transpose: lane p of `out[l]` = lane l of `m[p]` (data
    /// movement only).
    #[inline(always)]
    pub fn transpose8(m: [F32x8; 8]) -> [F32x8; 8] {
        let t0 = m[0].unpack_lo(m[1]);
        let t1 = m[0].unpack_hi(m[1]);
        let t2 = m[2].unpack_lo(m[3]);
        let t3 = m[2].unpack_hi(m[3]);
        let t4 = m[4].unpack_lo(m[5]);
        let t5 = m[4].unpack_hi(m[5]);
        let t6 = m[6].unpack_lo(m[7]);
        let t7 = m[6].unpack_hi(m[7]);
        let u0 = t0.shuffle::<0x44>(t2);
        let u1 = t0.shuffle::<0xEE>(t2);
        let u2 = t1.shuffle::<0x44>(t3);
        let u3 = t1.shuffle::<0xEE>(t3);
        let u4 = t4.shuffle::<0x44>(t6);
        let u5 = t4.shuffle::<0xEE>(t6);
        let u6 = t5.shuffle::<0x44>(t7);
        let u7 = t5.shuffle::<0xEE>(t7);
        [
            u0.permute_halves::<0x20>(u4),
            u1.permute_halves::<0x20>(u5),
            u2.permute_halves::<0x20>(u6),
            u3.permute_halves::<0x20>(u7),
            u0.permute_halves::<0x31>(u4),
            u1.permute_halves::<0x31>(u5),
            u2.permute_halves::<0x31>(u6),
            u3.permute_halves::<0x31>(u7),
        ]
    }
}

impl F32x4 {
    /// 4 x 4 transpose: lane p of `out[l]` = lane l of `m[p]`.
    #[inline(always)]
    pub fn transpose4(m: [F32x4; 4]) -> [F32x4; 4] {
        let t0 = m[0].unpack_lo(m[1]);
        let t1 = m[2].unpack_lo(m[3]);
        let t2 = m[0].unpack_hi(m[1]);
        let t3 = m[2].unpack_hi(m[3]);
        [t0.move_lh(t1), t1.move_hl(t0), t2.move_lh(t3), t3.move_hl(t2)]
    }
}

impl super::LanesMem for Avx2 {
    #[inline(always)]
    fn load(self, s: &[f32]) -> F32x8 {
        Avx2::load(self, s)
    }
    #[inline(always)]
    fn store(self, v: F32x8, s: &mut [f32]) {
        v.store(s)
    }
}

impl Avx2 {
    /// Run the kernel `k` in a frame compiled for AVX2 + FMA; its
    /// `#[inline(always)]` body is inlined there (see [`super::Kernel`]).
    #[inline]
    pub fn call<K: super::Avx2Kernel>(self, k: K) -> K::Output {
        #[target_feature(enable = "avx2,fma")]
        fn frame<K: super::Avx2Kernel>(t: Avx2, k: K) -> K::Output {
            k.run(t)
        }
        // SAFETY: the token proves the CPU has AVX2 and FMA.
        unsafe { frame(self, k) }
    }
}
