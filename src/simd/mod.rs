//! The one home of SIMD: CPU-feature detection (once per process), the one
//! switch that turns every SIMD path off, and thin vector types over the
//! x86-64 intrinsics that the numerical kernels use instead of raw
//! intrinsics.
//!
//! - [`level`] says which instruction set the kernels may use: AVX2 with FMA
//!   where the CPU has both and SIMD is not switched off, else scalar code.
//!   Switch it off with the environment variable `SPOUTLAB_NO_SIMD=1` (read
//!   once, at the first query) or [`set_enabled`]`(false)` (tests, the CLI).
//! - [`Avx2`] is a zero-sized token that exists only when [`level`] allows
//!   AVX2 + FMA: the safe vector types ([`F32x8`], [`F64x4`], [`I32x8`],
//!   [`F32x4`]) can only be made through it, so holding one proves the CPU
//!   runs it.
//! - [`Lanes`] abstracts "one f32" and "eight f32" so a kernel is written
//!   once, generic over the lane type, and instantiated for [`Scalar`] and
//!   for [`Avx2`]: a [`Kernel`] value run by [`dispatch`] (or an
//!   [`Avx2Kernel`] run by `Avx2::call`) has its `#[inline(always)]` body
//!   compiled inside a function built with `#[target_feature(enable =
//!   "avx2,fma")]`; auto-vectorised scalar loops use `simd_multiversion!`.
//!
//! Contract: every SIMD kernel performs the same correctly rounded
//! operations in the same order as its scalar counterpart (fused
//! multiply-adds are `f32::mul_add` / `f64::mul_add` on the scalar path), so
//! results are bit-identical with SIMD on or off; tests compare both.

use std::sync::atomic::{AtomicU8, Ordering};

#[cfg(target_arch = "x86_64")]
mod f64x4;
#[cfg(target_arch = "x86_64")]
mod x86;
#[cfg(target_arch = "x86_64")]
pub use f64x4::{each4, Row6};
#[cfg(target_arch = "x86_64")]
pub use x86::{F32x4, F32x8, F64x4, I32x8};

/// Instruction set the kernels may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Portable scalar code.
    Scalar,
    /// AVX2 and FMA (x86-64).
    Avx2Fma,
}

const UNKNOWN: u8 = 0;
const OFF: u8 = 1;
const ON: u8 = 2;
static STATE: AtomicU8 = AtomicU8::new(UNKNOWN);

fn cpu_has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The instruction set in use now.
pub fn level() -> Level {
    let mut s = STATE.load(Ordering::Relaxed);
    if s == UNKNOWN {
        let off = std::env::var_os("SPOUTLAB_NO_SIMD").is_some_and(|v| !v.is_empty() && v != "0");
        s = if off || !cpu_has_avx2_fma() { OFF } else { ON };
        STATE.store(s, Ordering::Relaxed);
    }
    if s == ON {
        Level::Avx2Fma
    } else {
        Level::Scalar
    }
}

/// Turn SIMD on (where the CPU supports it) or off for the whole process.
/// Results do not change (the bit-identity contract); speed does.
pub fn set_enabled(on: bool) {
    STATE.store(if on && cpu_has_avx2_fma() { ON } else { OFF }, Ordering::Relaxed);
}

/// Whether SIMD kernels run.
pub fn enabled() -> bool {
    level() == Level::Avx2Fma
}

/// Run `f` with SIMD set to `on`, then restore the previous setting (tests
/// comparing both paths; not for concurrent use with other settings).
pub fn with_enabled<T>(on: bool, f: impl FnOnce() -> T) -> T {
    let before = enabled();
    set_enabled(on);
    let out = f();
    set_enabled(before);
    out
}

/// Define `fn NAME(args) -> R` that runs the `#[inline(always)]` function
/// `BODY(args)` compiled for AVX2 + FMA when [`enabled`], else compiled for
/// the baseline CPU: one body, two instruction sets, chosen at run time.
/// Because Rust never fuses a multiply and an add on its own, plain scalar
/// code gives the same bits either way.
///
/// ```ignore
/// spoutlab::simd_multiversion!(fn leaf(c: &In, lo: usize) -> f64 => leaf_body);
/// ```
#[macro_export]
macro_rules! simd_multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty => $body:path) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                fn avx2($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                if $crate::simd::enabled() {
                    // SAFETY: `enabled()` is true only on a CPU with AVX2 and FMA.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

/// The scalar "lane set": one value per operation.
#[derive(Debug, Clone, Copy, Default)]
pub struct Scalar;

/// Proof that AVX2 + FMA may be used (only [`Avx2::get`] makes one).
#[derive(Debug, Clone, Copy)]
pub struct Avx2 {
    _private: (),
}

impl Avx2 {
    /// The token, when [`level`] is [`Level::Avx2Fma`].
    #[inline]
    pub fn get() -> Option<Avx2> {
        (level() == Level::Avx2Fma).then_some(Avx2 { _private: () })
    }
}

/// Operations on a set of f32 lanes, so one generic kernel serves the scalar
/// path and the 8-lane AVX2 path with the same operations in the same order.
pub trait Lanes: Copy {
    /// One vector of lanes.
    type F32: Copy;
    /// Lanes per vector.
    const N: usize;
    fn splat(self, x: f32) -> Self::F32;
    fn add(self, a: Self::F32, b: Self::F32) -> Self::F32;
    fn sub(self, a: Self::F32, b: Self::F32) -> Self::F32;
    fn mul(self, a: Self::F32, b: Self::F32) -> Self::F32;
    /// a b + c rounded once.
    fn mul_add(self, a: Self::F32, b: Self::F32, c: Self::F32) -> Self::F32;
}

impl Lanes for Scalar {
    type F32 = f32;
    const N: usize = 1;
    #[inline(always)]
    fn splat(self, x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn add(self, a: f32, b: f32) -> f32 {
        a + b
    }
    #[inline(always)]
    fn sub(self, a: f32, b: f32) -> f32 {
        a - b
    }
    #[inline(always)]
    fn mul(self, a: f32, b: f32) -> f32 {
        a * b
    }
    #[inline(always)]
    fn mul_add(self, a: f32, b: f32, c: f32) -> f32 {
        a.mul_add(b, c)
    }
}

/// Slice loads and stores for kernels generic over [`Lanes`] that read and
/// write memory: `load` takes the first `N` values of a slice, `store`
/// writes `N` values.
pub trait LanesMem: Lanes {
    fn load(self, s: &[f32]) -> Self::F32;
    fn store(self, v: Self::F32, s: &mut [f32]);
}

impl LanesMem for Scalar {
    #[inline(always)]
    fn load(self, s: &[f32]) -> f32 {
        s[0]
    }
    #[inline(always)]
    fn store(self, v: f32, s: &mut [f32]) {
        s[0] = v;
    }
}

/// A kernel written once over [`LanesMem`], run by [`dispatch`] on the best
/// lanes available. A kernel is a value whose `run` is `#[inline(always)]`,
/// so that on AVX2 its whole body is inlined into the frame compiled for
/// AVX2 + FMA and every vector operation becomes one instruction (a closure
/// called from such a frame is inlined only when LLVM finds it cheap; a
/// large kernel body left outside the frame calls each intrinsic as a
/// function).
pub trait Kernel {
    type Output;
    fn run<L: LanesMem>(self, l: L) -> Self::Output;
}

/// A kernel that needs AVX2 itself (shuffles, integer lanes, gathers of
/// tap rows): run by [`Avx2::call`] in the AVX2 + FMA frame, with the
/// token. `run` must be `#[inline(always)]` (see [`Kernel`]).
pub trait Avx2Kernel {
    type Output;
    fn run(self, t: Avx2) -> Self::Output;
}

/// Run `k` with AVX2 lanes where [`level`] allows it, else with [`Scalar`]
/// (the same values: the bit-identity contract).
#[inline]
pub fn dispatch<K: Kernel>(k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if let Some(t) = Avx2::get() {
        struct OnAvx2<K>(K);
        impl<K: Kernel> Avx2Kernel for OnAvx2<K> {
            type Output = K::Output;
            #[inline(always)]
            fn run(self, t: Avx2) -> K::Output {
                self.0.run(t)
            }
        }
        return t.call(OnAvx2(k));
    }
    k.run(Scalar)
}

/// Hint that `*p` will be read soon: a prefetch into the first-level cache
/// where the CPU has one (x86-64: `prefetcht0`, part of the base ISA), no
/// code elsewhere. No effect on any result; `p` is never dereferenced, so any
/// address is allowed.
#[inline(always)]
pub fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is part of x86-64's base ISA; a prefetch reads nothing
    // architecturally and cannot fault.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A generic kernel: Horner evaluation of a polynomial on lanes.
    #[inline(always)]
    fn horner<L: Lanes>(l: L, x: L::F32) -> L::F32 {
        let q = l.mul_add(x, l.splat(1.0 / 24.0), l.splat(-1.0 / 6.0));
        let q = l.mul_add(x, q, l.splat(1.0 / 6.0));
        l.sub(l.mul(q, x), l.splat(0.1))
    }

    #[test]
    fn switch_and_lanes_agree_bit_for_bit() {
        let xs: Vec<f32> = (0..16).map(|i| 0.013 + i as f32 * 0.0617).collect();
        let scalar: Vec<f32> = xs.iter().map(|&x| horner(Scalar, x)).collect();
        with_enabled(false, || assert_eq!(level(), Level::Scalar));
        #[cfg(target_arch = "x86_64")]
        if let Some(t) = Avx2::get() {
            struct Horner<'a>(&'a [f32]);
            impl Avx2Kernel for Horner<'_> {
                type Output = Vec<f32>;
                #[inline(always)]
                fn run(self, t: Avx2) -> Vec<f32> {
                    let mut out = vec![0f32; self.0.len()];
                    for (o, x) in out.chunks_exact_mut(8).zip(self.0.chunks_exact(8)) {
                        horner(t, t.load(x)).store(o);
                    }
                    out
                }
            }
            assert_eq!(t.call(Horner(&xs)), scalar, "AVX2 lanes must match the scalar path bit for bit");
        }
    }
}
