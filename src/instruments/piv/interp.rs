//! Image interpolation for window deformation: B-spline interpolation
//! (Unser 1999; Thevenaz, Blu & Unser 2000) with a one-time recursive
//! prefilter per image (here) and polynomial separable weights (the
//! sampling itself is in `deform.rs`).
//!
//! Quintic B-splines (6 x 6 taps, approximation order 6) are the default:
//! the particle images of granular and tracer PIV are 2-4 px wide, where
//! cubic interpolation leaves a displacement bias of ~0.01 px at half-pixel
//! shifts (the OpenPIV peer's order-3 result) and quintic about 5x less.

use super::image::Img;
use rayon::prelude::*;

/// Interpolation kernel family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interp {
    /// Bilinear (2 x 2 taps, no prefilter).
    Linear,
    /// Cubic B-spline (4 x 4 taps, prefiltered).
    Cubic,
    /// Quintic B-spline (6 x 6 taps, prefiltered).
    Quintic,
}

impl std::str::FromStr for Interp {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "linear" => Ok(Interp::Linear),
            "cubic" => Ok(Interp::Cubic),
            "quintic" => Ok(Interp::Quintic),
            o => Err(format!("unknown interpolation `{o}`, expected linear, cubic or quintic")),
        }
    }
}

/// Centred B-spline of degree n at x.
#[cfg(test)]
pub(crate) fn bspline(n: usize, x: f64) -> f64 {
    // beta_n(x) = 1/n! sum_k (-1)^k C(n+1,k) (x + (n+1)/2 - k)_+^n
    let h = (n + 1) as f64 / 2.0;
    let mut fact = 1.0;
    for k in 2..=n {
        fact *= k as f64;
    }
    let mut s = 0.0;
    let mut c = 1.0; // binomial C(n+1, k)
    for k in 0..=n + 1 {
        let a = x + h - k as f64;
        if a > 0.0 {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            s += sign * c * a.powi(n as i32);
        }
        c = c * (n + 1 - k) as f64 / (k + 1) as f64;
    }
    s / fact
}

impl Interp {
    /// Taps per axis and taps left of floor(x).
    pub fn support(self) -> (usize, isize) {
        match self {
            Interp::Linear => (2, 0),
            Interp::Cubic => (4, 1),
            Interp::Quintic => (6, 2),
        }
    }

    /// Poles of the B-spline prefilter (none for Linear).
    fn poles(self) -> &'static [f32] {
        match self {
            Interp::Linear => &[],
            Interp::Cubic => &[-0.267_949_2],
            Interp::Quintic => &[-0.430_575_35, -0.043_096_288],
        }
    }

    /// Whether sampling needs B-spline coefficients instead of the image.
    pub fn needs_prefilter(self) -> bool {
        !self.poles().is_empty()
    }
}

/// Prefilter an image into B-spline coefficients for `interp` (a copy for
/// Linear), into `out` (resized; its buffer is reused). Columns: the
/// recursion runs down blocks of 64 columns at once (vectorised across
/// columns, one block buffer reused; sequential: callers filter the two
/// frames of a pair in parallel); rows: strips of 32 rows are interleaved
/// column-major (8 x 8 AVX transposes) so the recursion along x runs 32
/// rows at once (parallel over strips). Element-wise operations only, in a
/// fixed order: identical on any SIMD width and thread count. Mirror
/// boundaries (Unser 1999, Box 2); causal initialisation truncated where
/// |z|^k < 1e-7.
pub fn prefilter_into(interp: Interp, img: &Img, out: &mut Img) {
    let poles = interp.poles();
    let (w, h) = (img.w, img.h);
    out.w = w;
    out.h = h;
    if poles.is_empty() {
        out.data.clear();
        out.data.extend_from_slice(&img.data);
        return;
    }
    if out.data.len() != w * h {
        out.data.clear();
        out.data.resize(w * h, 0.0);
    }
    let gain: f32 = poles.iter().map(|z| (1.0 - z) * (1.0 - 1.0 / z)).product();
    let simd = use_avx2_fma();
    // columns, in blocks of CB columns (a 64 x 608 block is 156 kB: L2)
    const CB: usize = 64;
    let mut buf = vec![0f32; CB.min(w) * h];
    for c0 in (0..w).step_by(CB) {
        let nc = CB.min(w - c0);
        let buf = &mut buf[..nc * h];
        for r in 0..h {
            for (o, v) in buf[r * nc..(r + 1) * nc].iter_mut().zip(&img.data[r * w + c0..r * w + c0 + nc]) {
                *o = v * gain;
            }
        }
        recurse_poles(buf, nc, h, poles, simd);
        for r in 0..h {
            out.data[r * w + c0..r * w + c0 + nc].copy_from_slice(&buf[r * nc..(r + 1) * nc]);
        }
    }
    // rows, in strips of ROWS (four AVX registers per step hide the latency)
    out.data.par_chunks_mut(ROWS * w).for_each_init(
        || vec![0f32; ROWS * w],
        |buf, strip| {
            #[cfg(target_arch = "x86_64")]
            if simd && strip.len() == ROWS * w {
                // SAFETY: AVX2 and FMA checked by use_avx2_fma()
                unsafe { strip_avx2(strip, w, buf, poles) };
                return;
            }
            let nr = strip.len() / w;
            // buf[x * ROWS + q] = row q, column x (rows >= nr stay 0)
            buf.iter_mut().for_each(|v| *v = 0.0);
            for x in 0..w {
                for q in 0..nr {
                    buf[x * ROWS + q] = strip[q * w + x];
                }
            }
            recurse_poles(buf, ROWS, w, poles, false);
            for q in 0..nr {
                for x in 0..w {
                    strip[q * w + x] = buf[x * ROWS + q];
                }
            }
        },
    );
}

/// Rows filtered together by the prefilter (a multiple of 8).
const ROWS: usize = 32;

/// One full strip of ROWS rows: interleave by 8 x 8 AVX transposes, filter,
/// de-interleave (data movement only: the same values as the portable path).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn strip_avx2(strip: &mut [f32], w: usize, buf: &mut [f32], poles: &[f32]) {
    use super::deform::transpose8;
    use std::arch::x86_64::*;
    let full = w / 8 * 8;
    let (sp, bp) = (strip.as_mut_ptr(), buf.as_mut_ptr());
    // SAFETY (all pointer arithmetic): rows < ROWS, columns < w, strip has
    // ROWS * w and buf w * ROWS elements
    for x0 in (0..full).step_by(8) {
        for g in 0..ROWS / 8 {
            let m: [__m256; 8] = std::array::from_fn(|q| _mm256_loadu_ps(sp.add((g * 8 + q) * w + x0)));
            let t = transpose8(m);
            for (i, v) in t.iter().enumerate() {
                _mm256_storeu_ps(bp.add((x0 + i) * ROWS + g * 8), *v);
            }
        }
    }
    for x in full..w {
        for q in 0..ROWS {
            buf[x * ROWS + q] = strip[q * w + x];
        }
    }
    for &z in poles {
        recurse_interleaved(buf, ROWS, w, z);
    }
    for x0 in (0..full).step_by(8) {
        for g in 0..ROWS / 8 {
            let m: [__m256; 8] = std::array::from_fn(|i| _mm256_loadu_ps(bp.add((x0 + i) * ROWS + g * 8)));
            let t = transpose8(m);
            for (q, v) in t.iter().enumerate() {
                _mm256_storeu_ps(sp.add((g * 8 + q) * w + x0), *v);
            }
        }
    }
    for x in full..w {
        for q in 0..ROWS {
            strip[q * w + x] = buf[x * ROWS + q];
        }
    }
}

/// All poles in turn, compiled for AVX2 when `simd` (element-wise: the
/// same values either way).
fn recurse_poles(d: &mut [f32], lanes: usize, n: usize, poles: &[f32], simd: bool) {
    #[cfg(target_arch = "x86_64")]
    if simd {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn go(d: &mut [f32], lanes: usize, n: usize, poles: &[f32]) {
            for &z in poles {
                recurse_interleaved(d, lanes, n, z);
            }
        }
        // SAFETY: AVX2 and FMA checked by the caller (use_avx2_fma)
        unsafe { go(d, lanes, n, poles) };
        return;
    }
    let _ = simd;
    for &z in poles {
        recurse_interleaved(d, lanes, n, z);
    }
}

/// Causal + anticausal recursion of one pole along n samples of `lanes`
/// interleaved signals (`d[k * lanes + q]` = sample k of signal q), mirror
/// boundaries; the gain is applied by the caller. Plain multiplications
/// and additions (never fused), so vector width does not change a value.
#[inline(always)]
fn recurse_interleaved(d: &mut [f32], lanes: usize, n: usize, z: f32) {
    if n < 2 {
        return;
    }
    let horizon = (((1e-7f32).ln() / z.abs().ln()).ceil() as usize).min(n);
    let mut init = vec![0f32; lanes];
    let mut zk = 1f32;
    for k in 0..horizon {
        for (o, v) in init.iter_mut().zip(&d[k * lanes..(k + 1) * lanes]) {
            *o += zk * v;
        }
        zk *= z;
    }
    d[..lanes].copy_from_slice(&init);
    for k in 1..n {
        let (prev, cur) = d.split_at_mut(k * lanes);
        for (c, p) in cur[..lanes].iter_mut().zip(&prev[(k - 1) * lanes..]) {
            *c += z * p;
        }
    }
    let kk = z / (z * z - 1.0);
    for q in 0..lanes {
        d[(n - 1) * lanes + q] = kk * (z * d[(n - 2) * lanes + q] + d[(n - 1) * lanes + q]);
    }
    for k in (0..n - 1).rev() {
        let (cur, next) = d.split_at_mut((k + 1) * lanes);
        for (c, nx) in cur[k * lanes..].iter_mut().zip(&next[..lanes]) {
            *c = z * (nx - *c);
        }
    }
}

#[allow(dead_code)]
/// Causal + anticausal recursion of one pole with mirror boundaries
/// (Unser 1999, Box 2), in place; the gain is applied by the caller.
fn filter_1d(c: &mut [f64], z: f64) {
    let n = c.len();
    if n < 2 {
        return;
    }
    let horizon = ((1e-10f64).ln() / z.abs().ln()).ceil() as usize;
    let mut s = 0.0;
    let mut zk = 1.0;
    for v in c.iter().take(horizon.min(n)) {
        s += zk * v;
        zk *= z;
    }
    c[0] = s;
    for k in 1..n {
        c[k] += z * c[k - 1];
    }
    c[n - 1] = (z / (z * z - 1.0)) * (z * c[n - 2] + c[n - 1]);
    for k in (0..n - 1).rev() {
        c[k] = z * (c[k + 1] - c[k]);
    }
}

/// A displacement field on a regular grid of vector positions, bilinearly
/// interpolated between them and held constant beyond the outermost ones.
#[derive(Debug, Clone)]
pub struct GridField {
    /// Vector x positions (px), increasing; nx of them.
    pub xs: Vec<f64>,
    /// Vector y positions (px), increasing; ny of them.
    pub ys: Vec<f64>,
    /// Displacements (px), row-major ny x nx.
    pub u: Vec<f64>,
    pub v: Vec<f64>,
}

#[inline]
pub(crate) fn locate(xs: &[f64], x: f64) -> (usize, f64) {
    let n = xs.len();
    if n == 1 || x <= xs[0] {
        return (0, 0.0);
    }
    if x >= xs[n - 1] {
        return (n - 2, 1.0);
    }
    // uniform grids: direct index
    let step = (xs[n - 1] - xs[0]) / (n - 1) as f64;
    let mut i = (((x - xs[0]) / step).floor() as usize).min(n - 2);
    while i > 0 && xs[i] > x {
        i -= 1;
    }
    while i + 1 < n - 1 && xs[i + 1] <= x {
        i += 1;
    }
    (i, (x - xs[i]) / (xs[i + 1] - xs[i]))
}

impl GridField {
    pub fn at(&self, x: f64, y: f64) -> (f64, f64) {
        let nx = self.xs.len();
        let (i, fx) = locate(&self.xs, x);
        let (j, fy) = locate(&self.ys, y);
        let i1 = (i + 1).min(nx - 1);
        let j1 = (j + 1).min(self.ys.len() - 1);
        let g = |a: &[f64]| (1.0 - fy) * ((1.0 - fx) * a[j * nx + i] + fx * a[j * nx + i1]) + fy * ((1.0 - fx) * a[j1 * nx + i] + fx * a[j1 * nx + i1]);
        (g(&self.u), g(&self.v))
    }
}

/// AVX2 + FMA kernels in use (the deformation): as [`use_avx2`] and the
/// CPU has FMA.
pub(crate) fn use_avx2_fma() -> bool {
    static U: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *U.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            use_avx2() && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}

/// AVX2 kernels in use: the CPU has AVX2 and the environment variable
/// SPOUTLAB_NO_AVX2 is unset (set it to check that the portable path gives
/// bit-identical vectors).
pub(crate) fn use_avx2() -> bool {
    static U: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *U.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2") && std::env::var_os("SPOUTLAB_NO_AVX2").is_none()
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}
