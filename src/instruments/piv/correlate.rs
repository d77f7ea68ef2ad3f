//! FFT cross-correlation of interrogation areas (rustfft, plans built once
//! per window size and shared by all threads).
//!
//! Two real windows are packed into one complex FFT (a + i b) and split by
//! Hermitian symmetry; the correlation planes of two window pairs come back
//! from one inverse FFT (R1 + i R2). The correlation
//! R(l) = sum_x a(x) b(x + l) peaks at l = displacement from A to B.

use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

pub struct Correlator {
    pub n: usize,
    fwd: Arc<dyn Fft<f32>>,
    inv: Arc<dyn Fft<f32>>,
}

/// Per-thread buffers.
pub struct Scratch {
    z: Vec<Complex32>,
    t: Vec<Complex32>,
    s: Vec<Complex32>,
    fft: Vec<Complex32>,
    pub plane1: Vec<f32>,
    pub plane2: Vec<f32>,
}

/// A correlation peak with its sub-pixel location.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    pub dx: f64,
    pub dy: f64,
    /// Peak height (correlation units).
    pub strength: f64,
    pub ok: bool,
}

impl Peak {
    pub const NONE: Peak = Peak { dx: 0.0, dy: 0.0, strength: 0.0, ok: false };
}

impl Correlator {
    pub fn new(n: usize) -> Self {
        let mut p = FftPlanner::<f32>::new();
        Correlator { n, fwd: p.plan_fft_forward(n), inv: p.plan_fft_inverse(n) }
    }

    pub fn scratch(&self) -> Scratch {
        let nn = self.n * self.n;
        let len = self.fwd.get_inplace_scratch_len().max(self.inv.get_inplace_scratch_len());
        Scratch {
            z: vec![Complex32::default(); nn],
            t: vec![Complex32::default(); nn],
            s: vec![Complex32::default(); nn],
            fft: vec![Complex32::default(); len],
            plane1: vec![0.0; nn],
            plane2: vec![0.0; nn],
        }
    }

    fn transpose(n: usize, src: &[Complex32], dst: &mut [Complex32]) {
        #[cfg(target_arch = "x86_64")]
        {
            if n % 4 == 0 && super::interp::use_avx2_fma() {
                // SAFETY: AVX present (checked); src, dst hold n * n elements
                unsafe { transpose_avx(n, &src[..n * n], &mut dst[..n * n]) };
                return;
            }
        }
        const B: usize = 8;
        for rb in (0..n).step_by(B) {
            for cb in (0..n).step_by(B) {
                for r in rb..(rb + B).min(n) {
                    for c in cb..(cb + B).min(n) {
                        dst[c * n + r] = src[r * n + c];
                    }
                }
            }
        }
    }

    /// Forward 2D FFT of s.z, result in s.t in transposed layout [kx][ky].
    fn fwd2(&self, s: &mut Scratch) {
        self.fwd.process_with_scratch(&mut s.z, &mut s.fft);
        Self::transpose(self.n, &s.z, &mut s.t);
        self.fwd.process_with_scratch(&mut s.t, &mut s.fft);
    }

    /// Cross-spectrum conj(A) B of the windows packed in s.t, accumulated
    /// into s.s times `mul` (1 or i). The windows are real, so
    /// C(-k) = conj(C(k)) exactly (the split below is sign-symmetric in
    /// IEEE arithmetic): each conjugate pair (k, -k) is evaluated once.
    fn cross(&self, s: &mut Scratch, imag: bool) {
        let n = self.n;
        let t = &s.t[..n * n];
        let out = &mut s.s[..n * n];
        #[inline(always)]
        fn c_of(zk: Complex32, zm: Complex32) -> (f32, f32) {
            // a = (zk + zm)/2, b = -i (zk - zm)/2, c = conj(a) b
            let zm = zm.conj();
            let (ar, ai) = (0.5 * (zk.re + zm.re), 0.5 * (zk.im + zm.im));
            let (br, bi) = (0.5 * (zk.im - zm.im), -0.5 * (zk.re - zm.re));
            (ar * br + ai * bi, ar * bi - ai * br)
        }
        #[inline(always)]
        fn put(o: &mut Complex32, cr: f32, ci: f32, imag: bool) {
            if imag {
                o.re -= ci;
                o.im += cr;
            } else {
                *o = Complex32::new(cr, ci);
            }
        }
        for kx in 0..=n / 2 {
            let mx = if kx == 0 { 0 } else { n - kx };
            if mx == kx {
                // self-mirrored row: pairs (ky, n - ky) within the row
                let row = &t[kx * n..kx * n + n];
                let orow = &mut out[kx * n..kx * n + n];
                for ky in 0..=n / 2 {
                    let my = if ky == 0 { 0 } else { n - ky };
                    let (cr, ci) = c_of(row[ky], row[my]);
                    put(&mut orow[ky], cr, ci, imag);
                    if my != ky {
                        put(&mut orow[my], cr, -ci, imag);
                    }
                }
            } else {
                let row = &t[kx * n..kx * n + n];
                let mrow = &t[mx * n..mx * n + n];
                let (lo, hi) = out.split_at_mut(mx * n);
                let orow = &mut lo[kx * n..kx * n + n];
                let omrow = &mut hi[..n];
                for ky in 0..n {
                    let my = if ky == 0 { 0 } else { n - ky };
                    let (cr, ci) = c_of(row[ky], mrow[my]);
                    put(&mut orow[ky], cr, ci, imag);
                    put(&mut omrow[my], cr, -ci, imag);
                }
            }
        }
    }

    /// Correlate window pair 1 (a1, b1) and optionally pair 2; planes land in
    /// s.plane1 / s.plane2, row-major [y lag][x lag] with wrap-around lags.
    /// Windows must be mean-subtracted, n*n each.
    pub fn correlate(&self, s: &mut Scratch, a1: &[f32], b1: &[f32], second: Option<(&[f32], &[f32])>) {
        let n = self.n;
        for i in 0..n * n {
            s.z[i] = Complex32::new(a1[i], b1[i]);
        }
        self.fwd2(s);
        self.cross(s, false);
        if let Some((a2, b2)) = second {
            for i in 0..n * n {
                s.z[i] = Complex32::new(a2[i], b2[i]);
            }
            self.fwd2(s);
            self.cross(s, true);
        }
        // inverse: rows of s.s are along ky
        self.inv.process_with_scratch(&mut s.s, &mut s.fft);
        Self::transpose(n, &s.s, &mut s.z);
        self.inv.process_with_scratch(&mut s.z, &mut s.fft);
        for i in 0..n * n {
            s.plane1[i] = s.z[i].re;
            s.plane2[i] = s.z[i].im;
        }
    }
}

/// n x n complex transpose in 4 x 4 blocks (a Complex32 moved as one f64
/// lane: a pure data movement, values unchanged).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn transpose_avx(n: usize, src: &[Complex32], dst: &mut [Complex32]) {
    use std::arch::x86_64::*;
    assert!(n % 4 == 0 && src.len() >= n * n && dst.len() >= n * n);
    let sp = src.as_ptr() as *const f64;
    let dp = dst.as_mut_ptr() as *mut f64;
    for r in (0..n).step_by(4) {
        for c in (0..n).step_by(4) {
            // SAFETY: r + 3 < n, c + 3 < n (n % 4 == 0), asserted lengths
            let r0 = _mm256_loadu_pd(sp.add(r * n + c));
            let r1 = _mm256_loadu_pd(sp.add((r + 1) * n + c));
            let r2 = _mm256_loadu_pd(sp.add((r + 2) * n + c));
            let r3 = _mm256_loadu_pd(sp.add((r + 3) * n + c));
            let t0 = _mm256_unpacklo_pd(r0, r1); // a0 b0 a2 b2
            let t1 = _mm256_unpackhi_pd(r0, r1); // a1 b1 a3 b3
            let t2 = _mm256_unpacklo_pd(r2, r3); // c0 d0 c2 d2
            let t3 = _mm256_unpackhi_pd(r2, r3); // c1 d1 c3 d3
            _mm256_storeu_pd(dp.add(c * n + r), _mm256_permute2f128_pd::<0x20>(t0, t2));
            _mm256_storeu_pd(dp.add((c + 1) * n + r), _mm256_permute2f128_pd::<0x20>(t1, t3));
            _mm256_storeu_pd(dp.add((c + 2) * n + r), _mm256_permute2f128_pd::<0x31>(t0, t2));
            _mm256_storeu_pd(dp.add((c + 3) * n + r), _mm256_permute2f128_pd::<0x31>(t1, t3));
        }
    }
}

/// Locate the highest peak of a wrap-around correlation plane of side n and
/// fit it with the three-point Gaussian estimator in x and y separately
/// (parabolic where a neighbour is not positive). Lags beyond `max_lag`
/// are not searched.
///
/// `unbias`: divide the three values of each fit by the overlap fraction
/// 1 - |l| / n of their lag l (see [`gauss3_overlap`]).
pub fn find_peak(plane: &[f32], n: usize, max_lag: usize, unbias: bool) -> Peak {
    let (mut best, mut bi) = (f32::NEG_INFINITY, usize::MAX);
    let ok = |i: usize| i <= max_lag || i >= n - max_lag;
    for y in 0..n {
        if !ok(y) {
            continue;
        }
        let row = &plane[y * n..y * n + n];
        for (x, &v) in row.iter().enumerate() {
            if v > best && ok(x) {
                best = v;
                bi = y * n + x;
            }
        }
    }
    if bi == usize::MAX || !(best > 0.0) || !best.is_finite() {
        return Peak::NONE;
    }
    let lag = |i: usize| -> isize {
        if i < n / 2 {
            i as isize
        } else {
            i as isize - n as isize
        }
    };
    let (px, py) = (bi % n, bi / n);
    let at = |x: usize, y: usize| plane[y * n + x] as f64;
    let c0 = best as f64;
    let ddx = gauss3_overlap(at((px + n - 1) % n, py), c0, at((px + 1) % n, py), lag(px), n, unbias);
    let ddy = gauss3_overlap(at(px, (py + n - 1) % n), c0, at(px, (py + 1) % n), lag(py), n, unbias);
    Peak { dx: lag(px) as f64 + ddx, dy: lag(py) as f64 + ddy, strength: c0, ok: true }
}

/// Fixed-order sum of 8 lanes.
#[inline(always)]
fn sum8(s: &[f32; 8]) -> f32 {
    ((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]))
}

/// R(l) = sum_x a(x) b(x + l) for one lag, a: n x n, b: bw x bw with the
/// window's (0, 0) at b[(m) * bw + m]; (ox, oy) = m + l. Eight lanes of
/// fused multiply-adds (correctly rounded, so the AVX2 + FMA path gives the
/// same value), summed in a fixed order.
#[inline(always)]
fn lag_value(a: &Win, b: &[f32], n: usize, bw: usize, ox: usize, oy: usize) -> f32 {
    let mut acc = [0f32; 8];
    let ch = n / 8;
    let mut tail = 0f32;
    let am = a.mean;
    for y in 0..n {
        let ar = &a.data[y * a.stride..y * a.stride + n];
        let br = &b[(y + oy) * bw + ox..(y + oy) * bw + ox + n];
        for c in 0..ch {
            let aa: &[f32; 8] = ar[c * 8..c * 8 + 8].try_into().unwrap();
            let bb: &[f32; 8] = br[c * 8..c * 8 + 8].try_into().unwrap();
            for l in 0..8 {
                acc[l] = (aa[l] - am).mul_add(bb[l], acc[l]);
            }
        }
        for c in ch * 8..n {
            tail = (ar[c] - am).mul_add(br[c], tail);
        }
    }
    sum8(&acc) + tail
}

/// Window of frame A for the direct correlation: row y at
/// `data[y * stride..y * stride + n]`, `mean` subtracted on the fly (the
/// window proper need not be copied; `mean` = 0 for an already centred
/// copy: x - 0 = x exactly).
#[derive(Clone, Copy)]
pub struct Win<'a> {
    pub data: &'a [f32],
    pub stride: usize,
    pub mean: f32,
}

/// Lags of the first sweep: the 3 x 3 neighbourhood of lag 0, or (plus) its
/// centre and four edge neighbours; index (ly + 1) * 3 + lx + 1.
fn first_lags(plus: bool) -> &'static [usize] {
    if plus {
        &[1, 3, 4, 5, 7]
    } else {
        &[0, 1, 2, 3, 4, 5, 6, 7, 8]
    }
}

fn direct_peak_impl(a: &Win, b: &[f32], n: usize, m: usize, fit: Fit) -> Option<Peak> {
    let bw = n + 2 * m;
    let mut first = [f32::NAN; 9];
    for &q in first_lags(fit.plus) {
        first[q] = lag_value(a, b, n, bw, m - 1 + q % 3, m - 1 + q / 3);
    }
    direct_peak_with(a, b, n, m, &first, fit, lag_value)
}

/// Search from the 3 x 3 lags around 0 (`first[(ly + 1) * 3 + lx + 1]`,
/// already evaluated), evaluating further lags with `lagv` as needed.
#[inline(always)]
fn direct_peak_with(
    a: &Win,
    b: &[f32],
    n: usize,
    m: usize,
    first: &[f32; 9],
    fit: Fit,
    lagv: impl Fn(&Win, &[f32], usize, usize, usize, usize) -> f32,
) -> Option<Peak> {
    let bw = n + 2 * m;
    let side = 2 * m + 1;
    let mut cache = [f32::NAN; 81];
    debug_assert!(side * side <= cache.len());
    for q in 0..9 {
        cache[(m - 1 + q / 3) * side + m - 1 + q % 3] = first[q];
    }
    // lag (lx, ly) in -m..=m stored at (ly + m) * side + lx + m
    let get = |lx: isize, ly: isize, cache: &mut [f32; 81]| -> f32 {
        let (ix, iy) = ((lx + m as isize) as usize, (ly + m as isize) as usize);
        let k = iy * side + ix;
        if cache[k].is_nan() {
            cache[k] = lagv(a, b, n, bw, ix, iy);
        }
        cache[k]
    };
    let (mut cx, mut cy) = (0isize, 0isize);
    let lim = m as isize - 1;
    loop {
        if cx.abs() > lim || cy.abs() > lim {
            return None;
        }
        let c0 = get(cx, cy, &mut cache);
        let (mut bx, mut by, mut best) = (cx, cy, c0);
        for dy in -1..=1isize {
            for dx in -1..=1isize {
                if (dx == 0 && dy == 0) || (fit.plus && dx != 0 && dy != 0) {
                    continue;
                }
                let v = get(cx + dx, cy + dy, &mut cache);
                if v > best {
                    best = v;
                    bx = cx + dx;
                    by = cy + dy;
                }
            }
        }
        if bx == cx && by == cy {
            if !(c0 > 0.0) || !c0.is_finite() {
                return None;
            }
            let c0 = c0 as f64;
            let ddx = gauss3_overlap(get(cx - 1, cy, &mut cache) as f64, c0, get(cx + 1, cy, &mut cache) as f64, cx, n, fit.unbias);
            let ddy = gauss3_overlap(get(cx, cy - 1, &mut cache) as f64, c0, get(cx, cy + 1, &mut cache) as f64, cy, n, fit.unbias);
            return Some(Peak { dx: cx as f64 + ddx, dy: cy as f64 + ddy, strength: c0, ok: true });
        }
        cx = bx;
        cy = by;
    }
}

/// AVX2 + FMA [`lag_value`]: same lanes, same order (bit-identical).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lag_value_avx2(a: &Win, b: &[f32], n: usize, bw: usize, ox: usize, oy: usize) -> f32 {
    use std::arch::x86_64::*;
    let ch = n / 8;
    let mut acc = _mm256_setzero_ps();
    let mut tail = 0f32;
    let am = a.mean;
    let amv = _mm256_set1_ps(am);
    for y in 0..n {
        let ar = &a.data[y * a.stride..y * a.stride + n];
        let br = &b[(y + oy) * bw + ox..(y + oy) * bw + ox + n];
        for c in 0..ch {
            // SAFETY: c * 8 + 8 <= n = ar.len() = br.len()
            let aa = _mm256_sub_ps(_mm256_loadu_ps(ar.as_ptr().add(c * 8)), amv);
            let bb = _mm256_loadu_ps(br.as_ptr().add(c * 8));
            acc = _mm256_fmadd_ps(aa, bb, acc);
        }
        for c in ch * 8..n {
            tail = (ar[c] - am).mul_add(br[c], tail);
        }
    }
    let mut l = [0f32; 8];
    _mm256_storeu_ps(l.as_mut_ptr(), acc);
    sum8(&l) + tail
}

/// Lag indices q = (ly + 1) * 3 + lx + 1 of the 3 x 3 neighbourhood of lag 0:
/// all nine, and the five of the climb over the edge neighbours (0,
/// (+-1, 0), (0, +-1)).
#[cfg(target_arch = "x86_64")]
const LAGS_3X3: [usize; 9] = [0, 1, 2, 3, 4, 5, 6, 7, 8];
#[cfg(target_arch = "x86_64")]
const LAGS_PLUS: [usize; 5] = [1, 3, 4, 5, 7];

/// The lags `qs` (indices as in [`LAGS_3X3`]) in one sweep over the window
/// (one independent accumulator per lag instead of one dependent chain),
/// each summed in exactly the order of [`lag_value_avx2`]; `out[q]` for q
/// in `qs`, NaN where not evaluated.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lags_avx2<const K: usize>(a: &Win, b: &[f32], n: usize, m: usize, qs: [usize; K]) -> [f32; 9] {
    use std::arch::x86_64::*;
    let bw = n + 2 * m;
    let ch = n / 8;
    let mut acc = [_mm256_setzero_ps(); K];
    let mut tail = [0f32; K];
    let am = a.mean;
    let amv = _mm256_set1_ps(am);
    for y in 0..n {
        let ar = &a.data[y * a.stride..y * a.stride + n];
        for c in 0..ch {
            // SAFETY: c * 8 + 8 <= n; b rows y + m - 1 + dy < n + 2m, columns
            // m - 1 + dx + c * 8 + 8 <= n + 2m
            let aa = _mm256_sub_ps(_mm256_loadu_ps(ar.as_ptr().add(c * 8)), amv);
            for (i, q) in qs.iter().enumerate() {
                let (ox, oy) = (m - 1 + q % 3, m - 1 + q / 3);
                let bb = _mm256_loadu_ps(b.as_ptr().add((y + oy) * bw + ox + c * 8));
                acc[i] = _mm256_fmadd_ps(aa, bb, acc[i]);
            }
        }
        for (i, q) in qs.iter().enumerate() {
            let (ox, oy) = (m - 1 + q % 3, m - 1 + q / 3);
            let br = &b[(y + oy) * bw + ox..(y + oy) * bw + ox + n];
            for c in ch * 8..n {
                tail[i] = (ar[c] - am).mul_add(br[c], tail[i]);
            }
        }
    }
    let mut out = [f32::NAN; 9];
    for (i, q) in qs.iter().enumerate() {
        let mut l = [0f32; 8];
        _mm256_storeu_ps(l.as_mut_ptr(), acc[i]);
        out[*q] = sum8(&l) + tail[i];
    }
    out
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn direct_peak_avx2(a: &Win, b: &[f32], n: usize, m: usize, fit: Fit) -> Option<Peak> {
    let first = if fit.plus { lags_avx2(a, b, n, m, LAGS_PLUS) } else { lags_avx2(a, b, n, m, LAGS_3X3) };
    direct_peak_with(a, b, n, m, &first, fit, |a, b, n, bw, ox, oy| unsafe { lag_value_avx2(a, b, n, bw, ox, oy) })
}

/// Direct (spatial-domain) correlation for a pass whose windows are already
/// deformed by a predictor, so the residual displacement is small:
/// R(l) = sum_{x in window} a(x) b(x + l), with `a` the zero-mean n x n
/// window of frame A and `b` an (n + 2m) x (n + 2m) array whose (m, m)
/// element is the window's (0, 0) (the caller pads the window of frame B
/// periodically, which gives exactly the circular correlation of the FFT
/// path at these lags; an extended search area instead breaks the l / -l
/// symmetry and raised the random error ~10x in a trial). Only the lags needed
/// are evaluated: a hill climb from lag 0 over 3 x 3 neighbourhoods to the
/// local maximum, then the same three-point Gaussian fit as [`find_peak`].
/// Returns None when the climb reaches |lag| = m - 1 (the caller falls back
/// to the FFT correlation) or the peak is not positive. Lanes are summed in
/// a fixed order, so the value does not depend on the SIMD path.
///
/// `fit.plus`: the climb looks at the four edge neighbours only (5 lags
/// per step instead of 9; the Gaussian fit uses only those), for a
/// first-pass refinement whose estimate only feeds the predictor;
/// `fit.unbias` as in [`find_peak`].
pub fn direct_peak(a: &Win, b: &[f32], n: usize, m: usize, fit: Fit) -> Option<Peak> {
    assert!(n > 0 && a.stride >= n && a.data.len() >= (n - 1) * a.stride + n && b.len() >= (n + 2 * m) * (n + 2 * m) && m >= 2 && m <= 4);
    #[cfg(target_arch = "x86_64")]
    {
        if super::interp::use_avx2_fma() {
            // SAFETY: AVX2 and FMA support checked just above.
            return unsafe { direct_peak_avx2(a, b, n, m, fit) };
        }
    }
    direct_peak_impl(a, b, n, m, fit)
}

/// Options of the direct correlation's peak search and fit.
#[derive(Debug, Clone, Copy)]
pub struct Fit {
    /// Climb over the four edge neighbours only (5 lags per step).
    pub plus: bool,
    /// Overlap-corrected fit ([`gauss3_overlap`]).
    pub unbias: bool,
}

/// [`gauss3`] of the values at lags l - 1, l, l + 1 (one axis) of an
/// n-point window correlation, each divided by the overlap fraction
/// 1 - |lag| / n of its lag when `unbias`. Why: only the part of a window
/// whose shifted position stays inside the other window correlates (the
/// wrapped part of the circular correlation is uncorrelated), so the
/// expected correlation is the particle-image correlation times
/// (1 - |lx| / n)(1 - |ly| / n) (Westerweel 1997, Meas. Sci. Technol. 8;
/// Raffel et al. 2018). That weight is symmetric about lag 0, so it adds
/// 2 ln(1 - 1/n) to both neighbours' logarithms and widens the fitted
/// curvature: the estimate of a displacement d near 0 is
/// d sigma^-2 / (sigma^-2 - 2 ln(1 - 1/n)) ~ 0.92 d for 32 px windows and
/// correlation peaks of sigma^2 ~ 1.3 px^2 (3 px particles), measured
/// 0.924 without the correction. Iterative deformation carries that 8% of
/// the predictor's error into every pass; divided out, the fit is unbiased
/// in expectation. The weight of the other axis is common to the three
/// values and cancels.
pub fn gauss3_overlap(cm: f64, c0: f64, cp: f64, l: isize, n: usize, unbias: bool) -> f64 {
    if !unbias {
        return gauss3(cm, c0, cp);
    }
    let w = |k: isize| 1.0 - (k.unsigned_abs() as f64) / n as f64;
    gauss3(cm / w(l - 1), c0 / w(l), cp / w(l + 1))
}

/// Three-point Gaussian sub-pixel offset of a peak c0 with neighbours cm,
/// cp (parabolic where a neighbour is not positive), clamped to +-0.5.
fn gauss3(cm: f64, c0: f64, cp: f64) -> f64 {
    if cm > 0.0 && cp > 0.0 {
        let (lm, l0, lp) = (cm.ln(), c0.ln(), cp.ln());
        let den = 2.0 * (lm - 2.0 * l0 + lp);
        if den < 0.0 {
            return ((lm - lp) / den).clamp(-0.5, 0.5);
        }
    }
    let den = 2.0 * (cm - 2.0 * c0 + cp);
    if den < 0.0 {
        ((cm - cp) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}
