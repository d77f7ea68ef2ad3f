//! Symmetric window deformation of a frame pair (Scarano 2002; docs/piv.md,
//! "Analysis"): frame A is sampled at x - d(x)/2 and frame B at x + d(x)/2
//! for every pixel x, with d the predictor field (px) interpolated
//! bilinearly between its vectors, from B-spline coefficient images
//! (`interp::prefilter_into`, mirror boundaries).
//!
//! Speed: the predictor is expanded once per pass to full image columns
//! (one row of f32 per grid row), both frames share each row's
//! displacements, the B-spline weights are evaluated as polynomials of the
//! fractional position, and with AVX2 eight pixels are done at a time.
//! Where the eight pixels share floor(x) and floor(y) (almost everywhere:
//! the predictor is smooth), pixel p's tap (j, l) is element p of one
//! contiguous 8-wide load, so the whole 2D sum runs with pixels as lanes
//! (K^2 fused multiply-adds per 8 pixels, no transposes); other blocks load
//! each pixel's K tap rows as one vector each and transpose.
//!
//! Determinism: every value is the same sequence of correctly rounded f32
//! operations (fused multiply-add, `f32::mul_add` on the scalar path) in a
//! fixed order on every path, so the output is bit-identical with SIMD on
//! or off and for any thread count.

use super::image::Img;
use super::interp::{locate, GridField, Interp};
#[cfg(target_arch = "x86_64")]
use crate::simd::{Avx2, Avx2Kernel, F32x4, F32x8};
use crate::simd::{Lanes, Scalar};
use rayon::prelude::*;

/// B-spline weights of the K taps floor(x) - offset + k at fractional
/// position t = x - floor(x) in [0, 1): degree 1, 3 or 5 (K = 2, 4, 6),
/// polynomials in f32 (Horner forms with fused multiply-adds), symmetric in
/// t <-> 1 - t. Written once over [`Lanes`]: the same operations per lane
/// for one f32 and for eight AVX2 lanes.
#[inline(always)]
pub(crate) fn bspline_weights<L: Lanes, const K: usize>(l: L, t: L::F32) -> [L::F32; K] {
    let s = l.sub(l.splat(1.0), t);
    let mut w = [l.splat(0.0); K];
    match K {
        2 => {
            w[0] = s;
            w[1] = t;
        }
        4 => {
            // beta3: (1-t)^3/6, 2/3 - t^2 (2 - t)/2, mirror, t^3/6
            w[0] = l.mul(l.mul(l.mul(s, s), s), l.splat(1.0 / 6.0));
            w[1] = l.mul_add(l.mul(l.mul(l.splat(-0.5), t), t), l.sub(l.splat(2.0), t), l.splat(2.0 / 3.0));
            w[2] = l.mul_add(l.mul(l.mul(l.splat(-0.5), s), s), l.sub(l.splat(2.0), s), l.splat(2.0 / 3.0));
            w[3] = l.mul(l.mul(l.mul(t, t), t), l.splat(1.0 / 6.0));
        }
        _ => {
            // beta5: w0 = (1-t)^5/120, w3 = w2(1-t), w4 = w1(1-t), w5 = t^5/120
            let (s2, t2) = (l.mul(s, s), l.mul(t, t));
            w[0] = l.mul(l.mul(l.mul(s2, s2), s), l.splat(1.0 / 120.0));
            w[1] = quintic_w1(l, t);
            w[2] = quintic_w2(l, t);
            w[3] = quintic_w2(l, s);
            w[4] = quintic_w1(l, s);
            w[5] = l.mul(l.mul(l.mul(t2, t2), t), l.splat(1.0 / 120.0));
        }
    }
    w
}

/// Inner tap of the quintic, Horner form:
/// w1(t) = 13/60 - 5/12 t + 1/6 t^2 + 1/6 t^3 - 1/6 t^4 + 1/24 t^5.
#[inline(always)]
fn quintic_w1<L: Lanes>(l: L, x: L::F32) -> L::F32 {
    let q = l.mul_add(x, l.splat(1.0 / 24.0), l.splat(-1.0 / 6.0));
    let q = l.mul_add(x, q, l.splat(1.0 / 6.0));
    let q = l.mul_add(x, q, l.splat(1.0 / 6.0));
    let q = l.mul_add(x, q, l.splat(-5.0 / 12.0));
    l.mul_add(x, q, l.splat(13.0 / 60.0))
}

/// Central tap of the quintic: w2(t) = 11/20 - 1/2 t^2 + 1/4 t^4 - 1/12 t^5.
#[inline(always)]
fn quintic_w2<L: Lanes>(l: L, x: L::F32) -> L::F32 {
    let x2 = l.mul(x, x);
    let q = l.mul_add(x, l.splat(-1.0 / 12.0), l.splat(0.25));
    let q = l.mul_add(x2, q, l.splat(-0.5));
    l.mul_add(x2, q, l.splat(11.0 / 20.0))
}

/// Mirror index into 0..n (the prefilter's boundary convention).
#[inline(always)]
fn mirror(i: isize, n: isize) -> usize {
    if (0..n).contains(&i) {
        return i as usize;
    }
    if n == 1 {
        return 0;
    }
    let p = 2 * (n - 1);
    let mut m = i.rem_euclid(p);
    if m >= n {
        m = p - m;
    }
    m as usize
}

/// One output row of one frame: the coefficient image `c`, row `r`, the
/// taps left of floor(x) `off`, the sign `s` (-1/2 for frame A, +1/2 for
/// B) and the predictor of every column of the row (`du`, `dv`, px).
#[derive(Clone, Copy)]
struct RowJob<'a> {
    c: &'a Img,
    r: usize,
    off: isize,
    s: f32,
    du: &'a [f32],
    dv: &'a [f32],
}

/// The pixel at column col, sampled at (col + s du, r + s dv):
/// a[l] = sum_j wy_j c(y0 + j, x0 + l) (j ascending, from 0, fused
/// multiply-adds), value = a_0 wx_0 + a_1 wx_1 + ... (l ascending): the
/// reference order every SIMD block reproduces.
#[inline(always)]
fn pixel<const K: usize>(job: &RowJob, col: usize) -> f32 {
    let RowJob { c, r, off, s, .. } = *job;
    let (sx, sy) = (s * job.du[col], s * job.dv[col]);
    let (fx, fy) = (sx.floor(), sy.floor());
    let wx = bspline_weights::<Scalar, K>(Scalar, sx - fx);
    let wy = bspline_weights::<Scalar, K>(Scalar, sy - fy);
    let x0 = col as isize + fx as isize - off;
    let y0 = r as isize + fy as isize - off;
    let (w, h) = (c.w as isize, c.h as isize);
    let mut a = [0f32; K];
    for (j, wyj) in wy.iter().enumerate() {
        let row = mirror(y0 + j as isize, h) * c.w;
        for (l, al) in a.iter_mut().enumerate() {
            *al = wyj.mul_add(c.data[row + mirror(x0 + l as isize, w)], *al);
        }
    }
    let mut v = a[0] * wx[0];
    for l in 1..K {
        v = a[l].mul_add(wx[l], v);
    }
    v
}

/// Sample one output row of one frame (scalar path), pixels from..w.
#[inline(always)]
fn row_scalar<const K: usize>(job: &RowJob, from: usize, out: &mut [f32]) {
    for (col, o) in out.iter_mut().enumerate().take(job.c.w).skip(from) {
        *o = pixel::<K>(job, col);
    }
}

/// AVX2 row: blocks of eight pixels whose taps lie inside the image in
/// SIMD (pixels as lanes where the block shares floor(x), floor(y);
/// per-pixel tap vectors otherwise), the others through [`pixel`] (the
/// same arithmetic).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn row_avx2<const K: usize>(t: Avx2, job: &RowJob, out: &mut [f32]) {
    let RowJob { c, r, off, s, du, dv } = *job;
    let w = c.w;
    let full = w / 8 * 8;
    let lanes = if K <= 4 { 4 } else { 8 };
    let data = &c.data[..];
    let sv = t.splat8(s);
    let lane_ix = t.i32s([0, 1, 2, 3, 4, 5, 6, 7]);
    // x0 in [0, w - lanes], y0 in [0, h - K]
    let xmax = t.splat_i32((w - lanes) as i32);
    let ymax = t.splat_i32(c.h as i32 - K as i32);
    let zero = t.zero_i32();
    let wv = t.splat_i32(w as i32);
    for c0 in (0..full).step_by(8) {
        let sx = sv.mul(t.load(&du[c0..]));
        let sy = sv.mul(t.load(&dv[c0..]));
        let (fx, fy) = (sx.floor(), sy.floor());
        let x0 = fx.to_i32_trunc().add(lane_ix.add(t.splat_i32(c0 as i32 - off as i32)));
        let y0 = fy.to_i32_trunc().add(t.splat_i32(r as i32 - off as i32));
        let bad = zero.gt(x0).or(x0.gt(xmax)).or(zero.gt(y0).or(y0.gt(ymax)));
        if bad.byte_mask() != 0 {
            for p in 0..8 {
                out[c0 + p] = pixel::<K>(job, c0 + p);
            }
            continue;
        }
        let wx = bspline_weights::<Avx2, K>(t, sx.sub(fx));
        let wy = bspline_weights::<Avx2, K>(t, sy.sub(fy));
        let basev = y0.mul_lo(wv).add(x0);
        let mut base = [0i32; 8];
        basev.store(&mut base);
        // same floor(x), floor(y) in all lanes <=> base[p] = base[0] + p
        let uniform = basev.eq(t.splat_i32(base[0]).add(lane_ix)).byte_mask() == -1;
        let v = if uniform {
            // pixels as lanes: tap (j, l) of pixel p = coef[base0 + j w + l + p];
            // j outer keeps K independent accumulators (a_l summed over j in
            // ascending order, as in `pixel`)
            let b0 = base[0] as usize;
            let mut a = [t.zero8(); K];
            for j in 0..K {
                // columns x0_0 .. x0_0 + K + 6 of row y0 + j (x0_7 + K - 1 < w)
                let row = &data[b0 + j * w..b0 + j * w + K + 7];
                for l in 0..K {
                    a[l] = wy[j].mul_add(t.load(&row[l..]), a[l]);
                }
            }
            let mut v = a[0].mul(wx[0]);
            for l in 1..K {
                v = a[l].mul_add(wx[l], v);
            }
            v
        } else {
            let mut wys = [[0f32; 8]; K];
            for j in 0..K {
                wy[j].store(&mut wys[j]);
            }
            // at[l] lane p = a_l of pixel p
            let mut at = [t.zero8(); 8];
            if K == 6 {
                let mut acc = [t.zero8(); 8];
                for p in 0..8 {
                    let b0 = base[p] as usize;
                    let mut a = t.zero8();
                    for j in 0..K {
                        a = t.splat8(wys[j][p]).mul_add(t.load(&data[b0 + j * w..]), a);
                    }
                    acc[p] = a;
                }
                at = F32x8::transpose8(acc);
            } else {
                let mut acc = [t.zero4(); 8];
                for p in 0..8 {
                    let b0 = base[p] as usize;
                    let mut a = t.zero4();
                    for j in 0..K {
                        a = t.splat4(wys[j][p]).mul_add(t.load4(&data[b0 + j * w..]), a);
                    }
                    acc[p] = a;
                }
                let lo = F32x4::transpose4([acc[0], acc[1], acc[2], acc[3]]);
                let hi = F32x4::transpose4([acc[4], acc[5], acc[6], acc[7]]);
                for l in 0..4 {
                    at[l] = t.join(lo[l], hi[l]);
                }
            }
            let mut v = at[0].mul(wx[0]);
            for l in 1..K {
                v = at[l].mul_add(wx[l], v);
            }
            v
        };
        v.store(&mut out[c0..]);
    }
    row_scalar::<K>(job, full, out);
}

/// The predictor expanded to image columns: `u[j * w + c]` is the field
/// of grid row j interpolated (linearly, clamped) at column c, px.
pub struct Expanded {
    w: usize,
    u: Vec<f32>,
    v: Vec<f32>,
}

impl Expanded {
    pub fn new(field: &GridField, w: usize) -> Self {
        let nx = field.xs.len();
        let ny = field.ys.len();
        let mut u = vec![0f32; ny * w];
        let mut v = vec![0f32; ny * w];
        for c in 0..w {
            let (i, fx) = locate(&field.xs, c as f64);
            let i1 = (i + 1).min(nx - 1);
            for j in 0..ny {
                u[j * w + c] = ((1.0 - fx) * field.u[j * nx + i] + fx * field.u[j * nx + i1]) as f32;
                v[j * w + c] = ((1.0 - fx) * field.v[j * nx + i] + fx * field.v[j * nx + i1]) as f32;
            }
        }
        Expanded { w, u, v }
    }

    /// Displacement of row r (y = r px) at every column: bilinear.
    fn row(&self, ys: &[f64], r: usize, du: &mut [f32], dv: &mut [f32]) {
        let (j, fy) = locate(ys, r as f64);
        let j1 = (j + 1).min(ys.len() - 1);
        let (a, b) = ((1.0 - fy) as f32, fy as f32);
        let w = self.w;
        let (u0, u1) = (&self.u[j * w..j * w + w], &self.u[j1 * w..j1 * w + w]);
        let (v0, v1) = (&self.v[j * w..j * w + w], &self.v[j1 * w..j1 * w + w]);
        for c in 0..w {
            du[c] = a * u0[c] + b * u1[c];
            dv[c] = a * v0[c] + b * v1[c];
        }
    }
}

/// Sample one row of one frame with K taps on the best lanes available.
#[inline(always)]
fn row<const K: usize>(simd: bool, job: &RowJob, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if simd {
        if let Some(t) = Avx2::get() {
            struct Row<'a, const K: usize>(&'a RowJob<'a>, &'a mut [f32]);
            impl<const K: usize> Avx2Kernel for Row<'_, K> {
                type Output = ();
                #[inline(always)]
                fn run(self, t: Avx2) {
                    row_avx2::<K>(t, self.0, self.1)
                }
            }
            return t.call(Row::<K>(job, out));
        }
    }
    let _ = simd;
    row_scalar::<K>(job, 0, out)
}

/// Deform both frames of a pair by -/+ half the predictor `field` (px):
/// `out_a(x) = A(x - d/2)`, `out_b(x) = B(x + d/2)` sampled from the
/// coefficient images `ca`, `cb` (prefiltered for `interp`; mirror
/// boundaries). Outputs are resized to the frames' size. Parallel over rows.
pub fn deform_pair(ca: &Img, cb: &Img, interp: Interp, field: &GridField, out_a: &mut Img, out_b: &mut Img) {
    deform_pair_on(crate::simd::enabled(), ca, cb, interp, field, out_a, out_b)
}

/// [`deform_pair`] with SIMD allowed (`simd`) or not.
fn deform_pair_on(simd: bool, ca: &Img, cb: &Img, interp: Interp, field: &GridField, out_a: &mut Img, out_b: &mut Img) {
    let (w, h) = (ca.w, ca.h);
    let ex = Expanded::new(field, w);
    for o in [&mut *out_a, &mut *out_b] {
        o.w = w;
        o.h = h;
        o.data.resize(w * h, 0.0);
    }
    let (k, off) = interp.support();
    out_a.data.par_chunks_mut(w).zip(out_b.data.par_chunks_mut(w)).enumerate().for_each_init(
        || (vec![0f32; w], vec![0f32; w]),
        |(du, dv), (r, (ra, rb))| {
            ex.row(&field.ys, r, du, dv);
            for (c, s, out) in [(ca, -0.5f32, ra), (cb, 0.5f32, rb)] {
                let job = RowJob { c, r, off, s, du: &du[..], dv: &dv[..] };
                match k {
                    2 => row::<2>(simd, &job, out),
                    4 => row::<4>(simd, &job, out),
                    _ => row::<6>(simd, &job, out),
                }
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_the_bsplines_and_sum_to_one() {
        // the polynomials against the truncated-power definition (f64)
        for (it, deg) in [(Interp::Linear, 1usize), (Interp::Cubic, 3), (Interp::Quintic, 5)] {
            for i in 0..=64 {
                let t = i as f32 / 64.0 * 0.999;
                let w: Vec<f32> = match it.support().0 {
                    2 => bspline_weights::<Scalar, 2>(Scalar, t).to_vec(),
                    4 => bspline_weights::<Scalar, 4>(Scalar, t).to_vec(),
                    _ => bspline_weights::<Scalar, 6>(Scalar, t).to_vec(),
                };
                let sum: f32 = w.iter().sum();
                assert!((sum - 1.0).abs() < 1e-6, "{it:?} t {t}: sum {sum}");
                for (k, wk) in w.iter().enumerate() {
                    let d = (k as isize - it.support().1) as f64 - t as f64;
                    let exact = super::super::interp::bspline(deg, d);
                    assert!((*wk as f64 - exact).abs() < 1e-6, "{it:?} tap {k} t {t}: {wk} vs {exact}");
                }
            }
        }
    }

    #[test]
    fn deformation_is_bit_identical_with_and_without_simd() {
        // random coefficients, a rough predictor reaching past the borders
        let (w, h) = (203, 61);
        let mut img = Img::new(w, h);
        let mut s = 12345u64;
        for v in img.data.iter_mut() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            *v = ((s >> 40) as f32) / 65536.0;
        }
        let xs: Vec<f64> = (0..7).map(|i| 15.5 + 30.0 * i as f64).collect();
        let ys: Vec<f64> = (0..3).map(|j| 15.5 + 15.0 * j as f64).collect();
        let n = xs.len() * ys.len();
        let u: Vec<f64> = (0..n).map(|k| 7.3 * ((k as f64) * 0.77).sin()).collect();
        let v: Vec<f64> = (0..n).map(|k| -5.1 * ((k as f64) * 1.3).cos()).collect();
        let field = GridField { xs, ys, u, v };
        for it in [Interp::Linear, Interp::Cubic, Interp::Quintic] {
            let (mut a, mut b) = (Img::new(1, 1), Img::new(1, 1));
            deform_pair_on(true, &img, &img, it, &field, &mut a, &mut b);
            let (mut pa, mut pb) = (Img::new(1, 1), Img::new(1, 1));
            deform_pair_on(false, &img, &img, it, &field, &mut pa, &mut pb);
            assert!(a.data.iter().zip(&pa.data).all(|(x, y)| x.to_bits() == y.to_bits()), "{it:?} frame A");
            assert!(b.data.iter().zip(&pb.data).all(|(x, y)| x.to_bits() == y.to_bits()), "{it:?} frame B");
        }
    }

    #[test]
    fn a_uniform_integer_predictor_shifts_the_coefficients() {
        // Linear interpolation (the coefficients are the image): d = (2, -4)
        // px samples A at x - (1, -2) and B at x + (1, -2); the bilinear
        // predictor of a constant field is constant up to f32 rounding
        // (~1e-7 px), so the values agree to ~1e-5 of the grey levels.
        let (w, h) = (40, 30);
        let mut img = Img::new(w, h);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i * 37) % 101) as f32;
        }
        let field = GridField { xs: vec![0.0, 39.0], ys: vec![0.0, 29.0], u: vec![2.0; 4], v: vec![-4.0; 4] };
        let (mut a, mut b) = (Img::default(), Img::default());
        deform_pair(&img, &img, Interp::Linear, &field, &mut a, &mut b);
        for r in 3..h - 3 {
            for c in 2..w - 2 {
                assert!((a.at(c, r) - img.at(c - 1, r + 2)).abs() < 1e-3, "A at ({c}, {r})");
                assert!((b.at(c, r) - img.at(c + 1, r - 2)).abs() < 1e-3, "B at ({c}, {r})");
            }
        }
    }

    #[test]
    fn bspline_deformation_reproduces_a_quadratic_at_subpixel_positions() {
        // B-splines of degree 3 and 5 reproduce polynomials up to their
        // degree exactly (approximation order 4 and 6). Away from the
        // borders (20 px: the mirror boundary's influence decays as
        // |z|^20 < 5e-8) the deformed frames times the coefficient scale
        // must equal the quadratic at x -/+ d/2; what is left is f32
        // rounding of values ~200 through the prefilter and 36 taps
        // (~1e-4 relative).
        let (w, h) = (72, 56);
        let p = |x: f64, y: f64| 100.0 + 0.5 * x + 0.3 * y + 0.01 * x * x - 0.005 * x * y + 0.002 * y * y;
        let mut img = Img::new(w, h);
        for r in 0..h {
            for c in 0..w {
                img.data[r * w + c] = p(c as f64, r as f64) as f32;
            }
        }
        let (du, dv) = (0.6, -0.3);
        let field = GridField { xs: vec![10.0, 60.0], ys: vec![10.0, 40.0], u: vec![du; 4], v: vec![dv; 4] };
        for it in [Interp::Cubic, Interp::Quintic] {
            let mut coef = Img::default();
            super::super::interp::prefilter_into(it, &img, &mut coef);
            let (mut a, mut b) = (Img::default(), Img::default());
            deform_pair(&coef, &coef, it, &field, &mut a, &mut b);
            let scale = it.coefficient_scale() as f64;
            let mut worst = 0f64;
            for r in 20..h - 20 {
                for c in 20..w - 20 {
                    let (x, y) = (c as f64, r as f64);
                    worst = worst.max((scale * a.at(c, r) as f64 - p(x - du / 2.0, y - dv / 2.0)).abs());
                    worst = worst.max((scale * b.at(c, r) as f64 - p(x + du / 2.0, y + dv / 2.0)).abs());
                }
            }
            assert!(worst < 2e-2, "{it:?}: worst error {worst} grey levels");
        }
    }
}
