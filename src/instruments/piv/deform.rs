//! Symmetric window deformation of a frame pair (Scarano 2002): frame A is
//! sampled at x - d(x)/2 and frame B at x + d(x)/2 for every pixel x, with
//! d the predictor field (px) interpolated bilinearly between its vectors,
//! from B-spline coefficient images (see [`super::interp::prefilter_into`]).
//!
//! Speed: the predictor is expanded once per pass to full image columns
//! (one row of f32 per grid row), both frames share each row's
//! displacements, the B-spline weights are evaluated as polynomials of the
//! fractional position (no table), and on AVX2 + FMA eight pixels are done
//! at a time. Where the eight pixels share floor(x) and floor(y) (almost
//! everywhere: the predictor is smooth), pixel p's tap (j, l) is element
//! p of one contiguous 8-wide load, so the whole 2D sum runs with pixels as
//! lanes (K^2 fused multiply-adds per 8 pixels, no transposes); other
//! blocks load each pixel's K tap rows as one vector each and transpose.
//!
//! Determinism: every value is the same sequence of correctly rounded f32
//! operations (fused multiply-add, `f32::mul_add` on the portable path) in
//! a fixed order on every path, so the output is bit-identical on AVX2 and
//! portable code and for any thread count (test
//! `deform_avx2_matches_portable` below).

use super::image::Img;
use super::interp::{locate, use_avx2_fma, GridField, Interp};
use rayon::prelude::*;

/// The B-spline weight polynomials, written once and expanded for one f32
/// (portable path) and for eight AVX lanes, so both execute the same
/// correctly rounded operations in the same order. `$c` splats a constant,
/// `$sub`, `$mul` are element-wise, `$fma(a, b, c)` = a b + c rounded once.
macro_rules! bspline_weights_body {
    ($K:expr, $t:expr, $zero:expr, $c:path, $sub:path, $mul:path, $fma:path) => {{
        let t = $t;
        let s = $sub($c(1.0), t);
        let mut w = [$zero; $K];
        // Horner forms of the quintic's inner taps:
        // w1(t) = 13/60 - 5/12 t + 1/6 t^2 + 1/6 t^3 - 1/6 t^4 + 1/24 t^5,
        // w2(t) = 11/20 - 1/2 t^2 + 1/4 t^4 - 1/12 t^5
        macro_rules! p1 {
            ($x:expr) => {{
                let x = $x;
                let q = $fma(x, $c(1.0 / 24.0), $c(-1.0 / 6.0));
                let q = $fma(x, q, $c(1.0 / 6.0));
                let q = $fma(x, q, $c(1.0 / 6.0));
                let q = $fma(x, q, $c(-5.0 / 12.0));
                $fma(x, q, $c(13.0 / 60.0))
            }};
        }
        macro_rules! p2 {
            ($x:expr) => {{
                let x = $x;
                let x2 = $mul(x, x);
                let q = $fma(x, $c(-1.0 / 12.0), $c(0.25));
                let q = $fma(x2, q, $c(-0.5));
                $fma(x2, q, $c(11.0 / 20.0))
            }};
        }
        match $K {
            2 => {
                w[0] = s;
                w[1] = t;
            }
            4 => {
                // beta3: (1-t)^3/6, 2/3 - t^2 (2 - t)/2, mirror, t^3/6
                w[0] = $mul($mul($mul(s, s), s), $c(1.0 / 6.0));
                w[1] = $fma($mul($mul($c(-0.5), t), t), $sub($c(2.0), t), $c(2.0 / 3.0));
                w[2] = $fma($mul($mul($c(-0.5), s), s), $sub($c(2.0), s), $c(2.0 / 3.0));
                w[3] = $mul($mul($mul(t, t), t), $c(1.0 / 6.0));
            }
            _ => {
                // beta5: w0 = (1-t)^5/120, w3 = w2(1-t), w4 = w1(1-t), w5 = t^5/120
                let (s2, t2) = ($mul(s, s), $mul(t, t));
                w[0] = $mul($mul($mul(s2, s2), s), $c(1.0 / 120.0));
                w[1] = p1!(t);
                w[2] = p2!(t);
                w[3] = p2!(s);
                w[4] = p1!(s);
                w[5] = $mul($mul($mul(t2, t2), t), $c(1.0 / 120.0));
            }
        }
        w
    }};
}

#[inline(always)]
fn splat1(x: f32) -> f32 {
    x
}
#[inline(always)]
fn sub1(a: f32, b: f32) -> f32 {
    a - b
}
#[inline(always)]
fn mul1(a: f32, b: f32) -> f32 {
    a * b
}
/// a b + c, rounded once (hardware FMA in the AVX2 + FMA functions, where
/// this is inlined; a correctly rounded library call otherwise).
#[inline(always)]
fn fma1(a: f32, b: f32, c: f32) -> f32 {
    a.mul_add(b, c)
}

/// B-spline weights of the K taps floor(x) - offset + k at fractional
/// position t = x - floor(x) in [0, 1): degree 1, 3 or 5 (K = 2, 4, 6),
/// polynomials in f32, symmetric in t <-> 1 - t.
#[inline(always)]
pub(crate) fn bspline_weights<const K: usize>(t: f32) -> [f32; K] {
    bspline_weights_body!(K, t, 0f32, splat1, sub1, mul1, fma1)
}

/// [`bspline_weights`] on eight lanes (bit-identical per lane).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn bspline_weights_avx2<const K: usize>(t: std::arch::x86_64::__m256) -> [std::arch::x86_64::__m256; K] {
    use std::arch::x86_64::*;
    bspline_weights_body!(K, t, _mm256_setzero_ps(), _mm256_set1_ps, _mm256_sub_ps, _mm256_mul_ps, _mm256_fmadd_ps)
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

/// One pixel at column col of row r, sampled at (col + s du, r + s dv):
/// a[l] = sum_j wy_j c(y0 + j, x0 + l) (j ascending, from 0, fused
/// multiply-adds), value = a_0 wx_0 + a_1 wx_1 + ... (l ascending): the
/// reference order every SIMD block reproduces.
#[inline(always)]
fn pixel<const K: usize>(c: &Img, col: usize, r: usize, off: isize, s: f32, du: f32, dv: f32) -> f32 {
    let (sx, sy) = (s * du, s * dv);
    let (fx, fy) = (sx.floor(), sy.floor());
    let wx = bspline_weights::<K>(sx - fx);
    let wy = bspline_weights::<K>(sy - fy);
    let x0 = col as isize + fx as isize - off;
    let y0 = r as isize + fy as isize - off;
    let (w, h) = (c.w as isize, c.h as isize);
    let mut a = [0f32; K];
    for j in 0..K {
        let row = mirror(y0 + j as isize, h) * c.w;
        for l in 0..K {
            a[l] = wy[j].mul_add(c.data[row + mirror(x0 + l as isize, w)], a[l]);
        }
    }
    let mut v = a[0] * wx[0];
    for l in 1..K {
        v = a[l].mul_add(wx[l], v);
    }
    v
}

/// Sample one output row of one frame (portable path), pixels from..w.
#[inline(always)]
fn row_portable<const K: usize>(c: &Img, r: usize, off: isize, s: f32, du: &[f32], dv: &[f32], from: usize, out: &mut [f32]) {
    for col in from..c.w {
        out[col] = pixel::<K>(c, col, r, off, s, du[col], dv[col]);
    }
}

/// AVX2 + FMA row: blocks of eight pixels whose taps lie inside the image
/// in SIMD (pixels as lanes where the block shares floor(x), floor(y);
/// per-pixel tap vectors otherwise), the others through [`pixel`] (same
/// arithmetic).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn row_avx2<const K: usize>(c: &Img, r: usize, off: isize, s: f32, du: &[f32], dv: &[f32], out: &mut [f32]) {
    use std::arch::x86_64::*;
    let w = c.w;
    let full = w / 8 * 8;
    let lanes = if K <= 4 { 4 } else { 8 };
    let d = c.data.as_ptr();
    let sv = _mm256_set1_ps(s);
    let lane_ix = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    // x0 in [0, w - lanes], y0 in [0, h - K]
    let xmax = _mm256_set1_epi32((w - lanes) as i32);
    let ymax = _mm256_set1_epi32(c.h as i32 - K as i32);
    let zero = _mm256_setzero_si256();
    let wv = _mm256_set1_epi32(w as i32);
    for c0 in (0..full).step_by(8) {
        // SAFETY: c0 + 8 <= full <= du.len(), dv.len(), out.len()
        let sx = _mm256_mul_ps(sv, _mm256_loadu_ps(du.as_ptr().add(c0)));
        let sy = _mm256_mul_ps(sv, _mm256_loadu_ps(dv.as_ptr().add(c0)));
        let (fx, fy) = (_mm256_floor_ps(sx), _mm256_floor_ps(sy));
        let x0 = _mm256_add_epi32(_mm256_cvttps_epi32(fx), _mm256_add_epi32(lane_ix, _mm256_set1_epi32(c0 as i32 - off as i32)));
        let y0 = _mm256_add_epi32(_mm256_cvttps_epi32(fy), _mm256_set1_epi32(r as i32 - off as i32));
        let bad = _mm256_or_si256(
            _mm256_or_si256(_mm256_cmpgt_epi32(zero, x0), _mm256_cmpgt_epi32(x0, xmax)),
            _mm256_or_si256(_mm256_cmpgt_epi32(zero, y0), _mm256_cmpgt_epi32(y0, ymax)),
        );
        if _mm256_movemask_epi8(bad) != 0 {
            for p in 0..8 {
                out[c0 + p] = pixel::<K>(c, c0 + p, r, off, s, du[c0 + p], dv[c0 + p]);
            }
            continue;
        }
        let wx = bspline_weights_avx2::<K>(_mm256_sub_ps(sx, fx));
        let wy = bspline_weights_avx2::<K>(_mm256_sub_ps(sy, fy));
        let mut base = [0i32; 8];
        _mm256_storeu_si256(base.as_mut_ptr() as *mut __m256i, _mm256_add_epi32(_mm256_mullo_epi32(y0, wv), x0));
        // same floor(x), floor(y) in all lanes <=> base[p] = base[0] + p
        let uniform = _mm256_movemask_epi8(_mm256_cmpeq_epi32(
            _mm256_loadu_si256(base.as_ptr() as *const __m256i),
            _mm256_add_epi32(_mm256_set1_epi32(base[0]), lane_ix),
        )) == -1;
        let v = if uniform {
            // pixels as lanes: tap (j, l) of pixel p = coef[base0 + j w + l + p];
            // j outer keeps K independent accumulators (a_l summed over j in
            // ascending order, as in `pixel`)
            let b0 = base[0] as usize;
            let mut a = [_mm256_setzero_ps(); K];
            for j in 0..K {
                let row = d.add(b0 + j * w);
                for l in 0..K {
                    // SAFETY: reads columns x0_7 + l <= (w - lanes) + (K - 1) < w
                    // (K <= lanes) of rows y0 + j <= h - 1
                    a[l] = _mm256_fmadd_ps(wy[j], _mm256_loadu_ps(row.add(l)), a[l]);
                }
            }
            let mut v = _mm256_mul_ps(a[0], wx[0]);
            for l in 1..K {
                v = _mm256_fmadd_ps(a[l], wx[l], v);
            }
            v
        } else {
            let mut wys = [[0f32; 8]; K];
            for j in 0..K {
                _mm256_storeu_ps(wys[j].as_mut_ptr(), wy[j]);
            }
            // at[l] lane p = a_l of pixel p
            let mut at = [_mm256_setzero_ps(); 8];
            if K == 6 {
                let mut acc = [_mm256_setzero_ps(); 8];
                for p in 0..8 {
                    let b0 = base[p] as usize;
                    let mut a = _mm256_setzero_ps();
                    for j in 0..K {
                        // SAFETY: 0 <= x0 <= w - 8, 0 <= y0 <= h - K => in bounds
                        a = _mm256_fmadd_ps(_mm256_broadcast_ss(&wys[j][p]), _mm256_loadu_ps(d.add(b0 + j * w)), a);
                    }
                    acc[p] = a;
                }
                at = transpose8(acc);
            } else {
                let mut acc = [_mm_setzero_ps(); 8];
                for p in 0..8 {
                    let b0 = base[p] as usize;
                    let mut a = _mm_setzero_ps();
                    for j in 0..K {
                        // SAFETY: 0 <= x0 <= w - 4, 0 <= y0 <= h - K => in bounds
                        a = _mm_fmadd_ps(_mm_broadcast_ss(&wys[j][p]), _mm_loadu_ps(d.add(b0 + j * w)), a);
                    }
                    acc[p] = a;
                }
                let [l0, l1, l2, l3] = transpose4([acc[0], acc[1], acc[2], acc[3]]);
                let [h0, h1, h2, h3] = transpose4([acc[4], acc[5], acc[6], acc[7]]);
                at[0] = _mm256_set_m128(h0, l0);
                at[1] = _mm256_set_m128(h1, l1);
                at[2] = _mm256_set_m128(h2, l2);
                at[3] = _mm256_set_m128(h3, l3);
            }
            let mut v = _mm256_mul_ps(at[0], wx[0]);
            for l in 1..K {
                v = _mm256_fmadd_ps(at[l], wx[l], v);
            }
            v
        };
        _mm256_storeu_ps(out.as_mut_ptr().add(c0), v);
    }
    row_portable::<K>(c, r, off, s, du, dv, full, out);
}

/// 4 x 4 transpose: out[l] lane p = m[p] lane l.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn transpose4(m: [std::arch::x86_64::__m128; 4]) -> [std::arch::x86_64::__m128; 4] {
    use std::arch::x86_64::*;
    let t0 = _mm_unpacklo_ps(m[0], m[1]); // a0 b0 a1 b1
    let t1 = _mm_unpacklo_ps(m[2], m[3]); // c0 d0 c1 d1
    let t2 = _mm_unpackhi_ps(m[0], m[1]); // a2 b2 a3 b3
    let t3 = _mm_unpackhi_ps(m[2], m[3]); // c2 d2 c3 d3
    [_mm_movelh_ps(t0, t1), _mm_movehl_ps(t1, t0), _mm_movelh_ps(t2, t3), _mm_movehl_ps(t3, t2)]
}

/// 8 x 8 transpose: out[l] lane p = m[p] lane l.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn transpose8(m: [std::arch::x86_64::__m256; 8]) -> [std::arch::x86_64::__m256; 8] {
    use std::arch::x86_64::*;
    let t0 = _mm256_unpacklo_ps(m[0], m[1]);
    let t1 = _mm256_unpackhi_ps(m[0], m[1]);
    let t2 = _mm256_unpacklo_ps(m[2], m[3]);
    let t3 = _mm256_unpackhi_ps(m[2], m[3]);
    let t4 = _mm256_unpacklo_ps(m[4], m[5]);
    let t5 = _mm256_unpackhi_ps(m[4], m[5]);
    let t6 = _mm256_unpacklo_ps(m[6], m[7]);
    let t7 = _mm256_unpackhi_ps(m[6], m[7]);
    let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
    let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
    let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
    let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
    let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
    let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
    let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
    let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
    [
        _mm256_permute2f128_ps::<0x20>(u0, u4),
        _mm256_permute2f128_ps::<0x20>(u1, u5),
        _mm256_permute2f128_ps::<0x20>(u2, u6),
        _mm256_permute2f128_ps::<0x20>(u3, u7),
        _mm256_permute2f128_ps::<0x31>(u0, u4),
        _mm256_permute2f128_ps::<0x31>(u1, u5),
        _mm256_permute2f128_ps::<0x31>(u2, u6),
        _mm256_permute2f128_ps::<0x31>(u3, u7),
    ]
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

/// Deform both frames of a pair by -/+ half the predictor `field` (px):
/// `out_a(x) = A(x - d/2)`, `out_b(x) = B(x + d/2)` sampled from the
/// coefficient images `ca`, `cb` (prefiltered for `interp`; mirror
/// boundaries). Outputs are resized to the frames' size. Parallel over rows.
pub fn deform_pair(ca: &Img, cb: &Img, interp: Interp, field: &GridField, out_a: &mut Img, out_b: &mut Img) {
    let (w, h) = (ca.w, ca.h);
    let ex = Expanded::new(field, w);
    for o in [&mut *out_a, &mut *out_b] {
        o.w = w;
        o.h = h;
        o.data.resize(w * h, 0.0);
    }
    let (k, off) = interp.support();
    let avx = use_avx2_fma();
    out_a.data.par_chunks_mut(w).zip(out_b.data.par_chunks_mut(w)).enumerate().for_each_init(
        || (vec![0f32; w], vec![0f32; w]),
        |(du, dv), (r, (ra, rb))| {
            ex.row(&field.ys, r, du, dv);
            for (coef, s, out) in [(ca, -0.5f32, ra), (cb, 0.5f32, rb)] {
                match (k, avx) {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: AVX2 and FMA presence checked by use_avx2_fma().
                    (2, true) => unsafe { row_avx2::<2>(coef, r, off, s, du, dv, out) },
                    #[cfg(target_arch = "x86_64")]
                    (4, true) => unsafe { row_avx2::<4>(coef, r, off, s, du, dv, out) },
                    #[cfg(target_arch = "x86_64")]
                    (_, true) => unsafe { row_avx2::<6>(coef, r, off, s, du, dv, out) },
                    (2, _) => row_portable::<2>(coef, r, off, s, du, dv, 0, out),
                    (4, _) => row_portable::<4>(coef, r, off, s, du, dv, 0, out),
                    _ => row_portable::<6>(coef, r, off, s, du, dv, 0, out),
                }
            }
        },
    );
}

/// Portable-only deformation (the reference for the AVX2 path's test).
#[cfg(test)]
fn deform_pair_portable(ca: &Img, cb: &Img, interp: Interp, field: &GridField) -> (Img, Img) {
    let (w, h) = (ca.w, ca.h);
    let ex = Expanded::new(field, w);
    let (k, off) = interp.support();
    let (mut oa, mut ob) = (Img::new(w, h), Img::new(w, h));
    let (mut du, mut dv) = (vec![0f32; w], vec![0f32; w]);
    for r in 0..h {
        ex.row(&field.ys, r, &mut du, &mut dv);
        for (coef, s, out) in [(ca, -0.5f32, &mut oa), (cb, 0.5f32, &mut ob)] {
            let row = &mut out.data[r * w..(r + 1) * w];
            match k {
                2 => row_portable::<2>(coef, r, off, s, &du, &dv, 0, row),
                4 => row_portable::<4>(coef, r, off, s, &du, &dv, 0, row),
                _ => row_portable::<6>(coef, r, off, s, &du, &dv, 0, row),
            }
        }
    }
    (oa, ob)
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
                    2 => bspline_weights::<2>(t).to_vec(),
                    4 => bspline_weights::<4>(t).to_vec(),
                    _ => bspline_weights::<6>(t).to_vec(),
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
    fn deform_avx2_matches_portable() {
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
            deform_pair(&img, &img, it, &field, &mut a, &mut b);
            let (pa, pb) = deform_pair_portable(&img, &img, it, &field);
            assert!(a.data.iter().zip(&pa.data).all(|(x, y)| x.to_bits() == y.to_bits()), "{it:?} frame A");
            assert!(b.data.iter().zip(&pb.data).all(|(x, y)| x.to_bits() == y.to_bits()), "{it:?} frame B");
        }
    }
}
