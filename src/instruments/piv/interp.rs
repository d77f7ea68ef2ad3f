//! Image interpolation for window deformation (docs/piv.md, "Analysis"):
//! B-spline interpolation (Unser 1999; Thevenaz, Blu & Unser 2000) with a
//! one-time recursive prefilter per image (here) and polynomial separable
//! weights (the sampling itself is in `deform.rs`); and the bilinear
//! displacement field between vector positions ([`GridField`]).
//!
//! The prefilter turns an image f into coefficients c with
//! sum_k c_k beta_n(x - k) = f(x) at every pixel (mirror boundaries), one
//! causal + anticausal recursion per pole z of the B-spline (cubic:
//! z = sqrt(3) - 2; quintic: two poles), gain prod (1 - z)(1 - 1/z).
//!
//! Quintic B-splines (6 x 6 taps, approximation order 6) are the default:
//! the particle images of granular and tracer PIV are 2-4 px wide, where
//! cubic interpolation leaves a displacement bias of ~0.01 px at half-pixel
//! shifts and quintic about 5x less.

use super::image::Img;
#[cfg(target_arch = "x86_64")]
use crate::simd::{Avx2, Avx2Kernel, F32x8};
use rayon::prelude::*;
use thiserror::Error;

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

/// A name that is not an interpolation kind.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown interpolation `{0}`, expected linear, cubic or quintic")]
pub struct UnknownInterp(pub String);

impl std::str::FromStr for Interp {
    type Err = UnknownInterp;
    fn from_str(s: &str) -> Result<Self, UnknownInterp> {
        match s {
            "linear" => Ok(Interp::Linear),
            "cubic" => Ok(Interp::Cubic),
            "quintic" => Ok(Interp::Quintic),
            o => Err(UnknownInterp(o.to_string())),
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
            Interp::Quintic => &[-0.430_575_35, -0.043_096_29],
        }
    }

    /// Whether sampling needs B-spline coefficients instead of the image.
    pub fn needs_prefilter(self) -> bool {
        !self.poles().is_empty()
    }

    /// The factor between exact B-spline coefficients and those of
    /// [`prefilter_into`]: the gain prod (1 - z)(1 - 1/z) of one axis
    /// (cubic 6, quintic 120; 1 for Linear). The prefilter applies the gain
    /// along the columns only, so the coefficients, and every frame sampled
    /// from them, are the image's divided by this constant, which the
    /// correlation (mean-free, peak position) does not see.
    pub fn coefficient_scale(self) -> f32 {
        self.poles().iter().map(|z| (1.0 - z) * (1.0 - 1.0 / z)).product()
    }
}

/// Prefilter an image into B-spline coefficients for `interp` (a copy for
/// Linear), divided by [`Interp::coefficient_scale`], into `out` (resized;
/// its buffer is reused). Columns: the
/// recursion runs down blocks of 64 columns at once (one block buffer
/// reused; sequential: callers filter the two frames of a pair in
/// parallel); rows: strips of 32 rows are interleaved column-major so the
/// recursion along x runs 32 rows at once (parallel over strips).
/// Element-wise multiplications and additions only (never fused), in a
/// fixed order: identical with SIMD on or off and for any thread count.
/// Mirror boundaries (Unser 1999, Box 2); causal initialisation truncated
/// where |z|^k < 1e-7.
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
        recurse_poles(buf, nc, h, poles);
        for r in 0..h {
            out.data[r * w + c0..r * w + c0 + nc].copy_from_slice(&buf[r * nc..(r + 1) * nc]);
        }
    }
    // rows, in strips of ROWS
    out.data.par_chunks_mut(ROWS * w).for_each_init(
        || vec![0f32; ROWS * w],
        |buf, strip| {
            #[cfg(target_arch = "x86_64")]
            if strip.len() == ROWS * w {
                if let Some(t) = Avx2::get() {
                    struct Strip<'a>(&'a mut [f32], usize, &'a mut [f32], &'a [f32]);
                    impl Avx2Kernel for Strip<'_> {
                        type Output = ();
                        #[inline(always)]
                        fn run(self, t: Avx2) {
                            strip_avx2(t, self.0, self.1, self.2, self.3)
                        }
                    }
                    return t.call(Strip(strip, w, buf, poles));
                }
            }
            let nr = strip.len() / w;
            // buf[x * ROWS + q] = row q, column x (rows >= nr stay 0)
            buf.iter_mut().for_each(|v| *v = 0.0);
            for x in 0..w {
                for q in 0..nr {
                    buf[x * ROWS + q] = strip[q * w + x];
                }
            }
            recurse_poles(buf, ROWS, w, poles);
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

/// One full strip of ROWS rows: interleaved by 8 x 8 transposes, filtered,
/// de-interleaved (data movement only: the same values as the scalar path).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn strip_avx2(t: Avx2, strip: &mut [f32], w: usize, buf: &mut [f32], poles: &[f32]) {
    let full = w / 8 * 8;
    // buf in chunks of 8: chunk (x * ROWS + g * 8) / 8 = x * ROWS / 8 + g
    let per_x = ROWS / 8;
    {
        let (bufc, _) = buf.as_chunks_mut::<8>();
        for g in 0..ROWS / 8 {
            let rows: [&[[f32; 8]]; 8] = std::array::from_fn(|q| strip[(g * 8 + q) * w..(g * 8 + q) * w + full].as_chunks::<8>().0);
            for xc in 0..full / 8 {
                let mut m = [t.zero8(); 8];
                for q in 0..8 {
                    m[q] = t.load(&rows[q][xc][..]);
                }
                for (i, v) in F32x8::transpose8(m).iter().enumerate() {
                    v.store(&mut bufc[(xc * 8 + i) * per_x + g][..]);
                }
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
    {
        let (bufc, _) = buf.as_chunks::<8>();
        for g in 0..ROWS / 8 {
            for xc in 0..full / 8 {
                let mut m = [t.zero8(); 8];
                for i in 0..8 {
                    m[i] = t.load(&bufc[(xc * 8 + i) * per_x + g][..]);
                }
                for (q, v) in F32x8::transpose8(m).iter().enumerate() {
                    let o = (g * 8 + q) * w + xc * 8;
                    v.store(&mut strip[o..o + 8]);
                }
            }
        }
    }
    for x in full..w {
        for q in 0..ROWS {
            strip[q * w + x] = buf[x * ROWS + q];
        }
    }
}

/// All poles in turn (compiled for AVX2 where available: element-wise, the
/// same values either way).
fn recurse_poles(d: &mut [f32], lanes: usize, n: usize, poles: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if let Some(t) = Avx2::get() {
        struct Poles<'a>(&'a mut [f32], usize, usize, &'a [f32]);
        impl Avx2Kernel for Poles<'_> {
            type Output = ();
            #[inline(always)]
            fn run(self, _: Avx2) {
                for &z in self.3 {
                    recurse_interleaved(self.0, self.1, self.2, z);
                }
            }
        }
        return t.call(Poles(d, lanes, n, poles));
    }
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

/// The interval of increasing positions `xs` holding x and the fraction
/// along it: (i, f) with x = xs[i] + f (xs[i + 1] - xs[i]), clamped to
/// (0, 0) below the first and (n - 2, 1) above the last position.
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
    /// Displacement (u, v) at (x, y), px.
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

#[cfg(test)]
mod tests {
    use super::*;

    fn noise_image(w: usize, h: usize, seed: u64) -> Img {
        let mut img = Img::new(w, h);
        let mut s = seed;
        for v in img.data.iter_mut() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            *v = ((s >> 40) as f32) / 65536.0;
        }
        img
    }

    /// Mirror index into 0..n.
    fn mirror(i: isize, n: usize) -> usize {
        let p = 2 * (n as isize - 1);
        let m = i.rem_euclid(p);
        (if m >= n as isize { p - m } else { m }) as usize
    }

    /// The B-spline synthesis sum_k c_k beta(x - k) at pixel (x, y) of the
    /// coefficients (mirror-extended), in f64.
    fn synthesise(c: &Img, deg: usize, x: usize, y: usize) -> f64 {
        let r = (deg as isize + 1) / 2;
        let mut s = 0.0;
        for dy in -r..=r {
            for dx in -r..=r {
                let (kx, ky) = (mirror(x as isize + dx, c.w), mirror(y as isize + dy, c.h));
                s += c.at(kx, ky) as f64 * bspline(deg, dx as f64) * bspline(deg, dy as f64);
            }
        }
        s
    }

    #[test]
    fn prefiltered_coefficients_interpolate_the_image() {
        // The defining property of the prefilter: the B-spline built on the
        // coefficients (times the coefficient scale) passes through every
        // pixel value, borders included (mirror extension). f32 recursions
        // on values up to ~3e4 (the quintic's column gain 120 times 256)
        // and the 1e-7 truncation of the causal initialisation: a few ulp,
        // below 4e-5 of the value range (256).
        let img = noise_image(45, 37, 9);
        for (it, deg) in [(Interp::Cubic, 3usize), (Interp::Quintic, 5)] {
            let mut c = Img::default();
            prefilter_into(it, &img, &mut c);
            assert_eq!((c.w, c.h), (img.w, img.h));
            let scale = it.coefficient_scale() as f64;
            let mut worst = 0f64;
            for y in 0..img.h {
                for x in 0..img.w {
                    worst = worst.max((scale * synthesise(&c, deg, x, y) - img.at(x, y) as f64).abs());
                }
            }
            assert!(worst < 1e-2, "{it:?}: worst interpolation residual {worst}");
        }
        let mut c = Img::default();
        prefilter_into(Interp::Linear, &img, &mut c);
        assert_eq!(c, img, "linear interpolation samples the image itself");
    }

    #[test]
    fn prefilter_is_identical_with_and_without_simd() {
        // 70 rows: two full 32-row strips and a partial one
        let img = noise_image(83, 70, 4);
        for it in [Interp::Cubic, Interp::Quintic] {
            let (mut a, mut b) = (Img::default(), Img::default());
            crate::simd::with_enabled(true, || prefilter_into(it, &img, &mut a));
            crate::simd::with_enabled(false, || prefilter_into(it, &img, &mut b));
            assert!(a.data.iter().zip(&b.data).all(|(x, y)| x.to_bits() == y.to_bits()), "{it:?}");
        }
    }

    #[test]
    fn grid_field_is_exact_on_linear_fields_and_constant_outside() {
        let xs: Vec<f64> = (0..5).map(|i| 15.5 + 16.0 * i as f64).collect();
        let ys: Vec<f64> = (0..4).map(|j| 15.5 + 16.0 * j as f64).collect();
        let f = |x: f64, y: f64| (0.3 + 0.02 * x - 0.01 * y, -1.0 + 0.005 * x + 0.03 * y);
        let mut u = Vec::new();
        let mut v = Vec::new();
        for &y in &ys {
            for &x in &xs {
                u.push(f(x, y).0);
                v.push(f(x, y).1);
            }
        }
        let g = GridField { xs: xs.clone(), ys: ys.clone(), u, v };
        for (x, y) in [(15.5, 15.5), (20.25, 33.0), (60.0, 50.1), (79.5, 63.5), (47.5, 31.5)] {
            let (a, b) = g.at(x, y);
            let (ea, eb) = f(x, y);
            assert!((a - ea).abs() < 1e-12 && (b - eb).abs() < 1e-12, "({x}, {y}): {a}, {b} vs {ea}, {eb}");
        }
        // beyond the outermost vectors: the value at the nearest edge
        assert_eq!(g.at(0.0, 20.0), g.at(15.5, 20.0));
        assert_eq!(g.at(200.0, 100.0), g.at(79.5, 63.5));
        assert_eq!(locate(&xs, 31.5), (1, 0.0));
        assert_eq!(locate(&xs, 39.5), (1, 0.5));
    }

    #[test]
    fn interpolation_names_parse() {
        assert_eq!("quintic".parse::<Interp>(), Ok(Interp::Quintic));
        assert_eq!("spline".parse::<Interp>().unwrap_err().to_string(), "unknown interpolation `spline`, expected linear, cubic or quintic");
    }
}
