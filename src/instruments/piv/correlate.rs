//! Correlation of one pair of interrogation windows and the sub-pixel peak
//! fit (docs/piv.md, "Analysis").
//!
//! - FFT correlation (rustfft, plans built once per window size and shared
//!   by all threads): two real windows are packed into one complex FFT
//!   (a + i b) and split by Hermitian symmetry; the planes of two window
//!   pairs come back from one inverse FFT (R1 + i R2). The circular
//!   correlation R(l) = sum_x a(x) b(x + l) peaks at l = the displacement
//!   from A to B, px.
//! - Direct correlation ([`direct_peak`]) for passes with a predictor: the
//!   same circular correlation evaluated only at the lags a hill climb from
//!   lag 0 needs.
//! - Peak fit: three-point Gaussian per axis, optionally on the
//!   overlap-corrected values ([`gauss3_overlap`]).
//!
//! The direct correlation's sums run in 8 lanes of fused multiply-adds
//! (`f32::mul_add` on the scalar path) summed in a fixed order, written
//! once over `Lanes`, so the value of every lag is bit-identical with
//! SIMD on or off.

use crate::simd::{dispatch, Kernel, LanesMem};
#[cfg(target_arch = "x86_64")]
use crate::simd::{Avx2, Avx2Kernel};
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// FFT plans for n x n windows.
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
    /// Displacement A -> B, px.
    pub dx: f64,
    pub dy: f64,
    /// Peak height (correlation units, grey levels^2).
    pub strength: f64,
    pub ok: bool,
}

impl Peak {
    pub const NONE: Peak = Peak { dx: 0.0, dy: 0.0, strength: 0.0, ok: false };
}

/// n x n complex transpose `dst[c][r] = src[r][c]`.
fn transpose(n: usize, src: &[Complex32], dst: &mut [Complex32]) {
    #[cfg(target_arch = "x86_64")]
    if n.is_multiple_of(4) {
        if let Some(t) = Avx2::get() {
            struct K<'a>(usize, &'a [Complex32], &'a mut [Complex32]);
            impl Avx2Kernel for K<'_> {
                type Output = ();
                #[inline(always)]
                fn run(self, t: Avx2) {
                    transpose_blocks4(t, self.0, self.1, self.2)
                }
            }
            return t.call(K(n, src, dst));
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

/// The transpose in 4 x 4 blocks, a complex value moved as one f64 lane
/// (data movement only: values unchanged).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn transpose_blocks4(t: Avx2, n: usize, src: &[Complex32], dst: &mut [Complex32]) {
    for r in (0..n).step_by(4) {
        for c in (0..n).step_by(4) {
            let r0 = t.load_c32(&src[r * n + c..]);
            let r1 = t.load_c32(&src[(r + 1) * n + c..]);
            let r2 = t.load_c32(&src[(r + 2) * n + c..]);
            let r3 = t.load_c32(&src[(r + 3) * n + c..]);
            let t0 = r0.unpack_lo(r1); // a0 b0 a2 b2
            let t1 = r0.unpack_hi(r1); // a1 b1 a3 b3
            let t2 = r2.unpack_lo(r3); // c0 d0 c2 d2
            let t3 = r2.unpack_hi(r3); // c1 d1 c3 d3
            t0.permute_halves::<0x20>(t2).store_c32(&mut dst[c * n + r..]);
            t1.permute_halves::<0x20>(t3).store_c32(&mut dst[(c + 1) * n + r..]);
            t0.permute_halves::<0x31>(t2).store_c32(&mut dst[(c + 2) * n + r..]);
            t1.permute_halves::<0x31>(t3).store_c32(&mut dst[(c + 3) * n + r..]);
        }
    }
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

    /// Forward 2D FFT of s.z, result in s.t in transposed layout [kx][ky].
    fn fwd2(&self, s: &mut Scratch) {
        self.fwd.process_with_scratch(&mut s.z, &mut s.fft);
        transpose(self.n, &s.z, &mut s.t);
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
        transpose(n, &s.s, &mut s.z);
        self.inv.process_with_scratch(&mut s.z, &mut s.fft);
        for i in 0..n * n {
            s.plane1[i] = s.z[i].re;
            s.plane2[i] = s.z[i].im;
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
    if bi == usize::MAX || !(best > 0.0 && best.is_finite()) {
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

/// Window of frame A for the direct correlation: row y at
/// `data[y * stride..y * stride + n]`, `mean` subtracted on the fly (the
/// window need not be copied; `mean` = 0 for an already centred copy:
/// x - 0 = x exactly).
#[derive(Clone, Copy)]
pub struct Win<'a> {
    pub data: &'a [f32],
    pub stride: usize,
    pub mean: f32,
}

/// The 8 lanes of a chunk accumulator summed in the fixed order.
#[inline(always)]
fn sum8(s: &[f32; 8]) -> f32 {
    ((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]))
}

/// R(l) = sum_x (a(x) - mean) b(x + l) at the K lags `offs` in one sweep
/// over the window (one accumulator per lag). `a`: n x n; `b`: bw x bw with
/// the window's (0, 0) at (m, m); a lag l is given as (ox, oy) = (m, m) + l.
/// Per lag: for each row, chunk c of 8 values adds `(a - mean) b` lane by
/// lane into one 8-lane accumulator (fused multiply-adds), the row's tail
/// (n mod 8 values) into a scalar; total = the lanes summed in a fixed
/// order + the tail.
#[inline(always)]
fn lags<L: LanesMem, const K: usize>(l: L, a: &Win, b: &[f32], n: usize, bw: usize, offs: [(usize, usize); K]) -> [f32; K] {
    let mut acc = [[l.splat(0.0); 8]; K];
    let mut tail = [0f32; K];
    let am = a.mean;
    let amv = l.splat(am);
    for y in 0..n {
        let (a8, at) = a.data[y * a.stride..y * a.stride + n].as_chunks::<8>();
        let mut b8: [&[[f32; 8]]; K] = [&[]; K];
        let mut bt: [&[f32]; K] = [&[]; K];
        for i in 0..K {
            let (ox, oy) = offs[i];
            (b8[i], bt[i]) = b[(y + oy) * bw + ox..(y + oy) * bw + ox + n].as_chunks::<8>();
            assert_eq!(b8[i].len(), a8.len());
        }
        for (c, x) in a8.iter().enumerate() {
            for q in 0..8 / L::N {
                let aa = l.sub(l.load(&x[q * L::N..]), amv);
                for i in 0..K {
                    acc[i][q] = l.mul_add(aa, l.load(&b8[i][c][q * L::N..]), acc[i][q]);
                }
            }
        }
        for i in 0..K {
            for (xa, xb) in at.iter().zip(bt[i]) {
                tail[i] = (xa - am).mul_add(*xb, tail[i]);
            }
        }
    }
    let mut out = [0f32; K];
    for i in 0..K {
        let mut s = [0f32; 8];
        for q in 0..8 / L::N {
            l.store(acc[i][q], &mut s[q * L::N..]);
        }
        out[i] = sum8(&s) + tail[i];
    }
    out
}

/// Lag offsets (ox, oy) of the 3 x 3 neighbourhood of lag 0 (index
/// q = (ly + 1) * 3 + lx + 1), and the five of the climb over the edge
/// neighbours: 0, (+-1, 0), (0, +-1).
const LAGS_3X3: [usize; 9] = [0, 1, 2, 3, 4, 5, 6, 7, 8];
const LAGS_PLUS: [usize; 5] = [1, 3, 4, 5, 7];

/// [`lags`] on the best lanes available.
fn lags_dispatch<const K: usize>(a: &Win, b: &[f32], n: usize, bw: usize, offs: [(usize, usize); K]) -> [f32; K] {
    struct Lags<'a, const K: usize>(&'a Win<'a>, &'a [f32], usize, usize, [(usize, usize); K]);
    impl<const K: usize> Kernel for Lags<'_, K> {
        type Output = [f32; K];
        #[inline(always)]
        fn run<L: LanesMem>(self, l: L) -> [f32; K] {
            lags(l, self.0, self.1, self.2, self.3, self.4)
        }
    }
    dispatch(Lags(a, b, n, bw, offs))
}

/// The first sweep: the lags `qs` of the 3 x 3 neighbourhood of lag 0,
/// `out[q]` for q in `qs`, NaN where not evaluated.
fn first_lags<const K: usize>(a: &Win, b: &[f32], n: usize, m: usize, qs: [usize; K]) -> [f32; 9] {
    let v = lags_dispatch(a, b, n, n + 2 * m, qs.map(|q| (m - 1 + q % 3, m - 1 + q / 3)));
    let mut out = [f32::NAN; 9];
    for (i, q) in qs.iter().enumerate() {
        out[*q] = v[i];
    }
    out
}

/// The climb from lag 0 (see [`direct_peak`]).
fn climb(a: &Win, b: &[f32], n: usize, m: usize, fit: Fit) -> Option<Peak> {
    let bw = n + 2 * m;
    let side = 2 * m + 1;
    let first = if fit.plus { first_lags(a, b, n, m, LAGS_PLUS) } else { first_lags(a, b, n, m, LAGS_3X3) };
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
            cache[k] = lags_dispatch(a, b, n, bw, [(ix, iy)])[0];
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
            if !(c0 > 0.0 && c0.is_finite()) {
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

/// Direct (spatial-domain) correlation for a pass whose windows are already
/// deformed or offset by a predictor, so the residual displacement is small:
/// R(l) = sum_{x in window} a(x) b(x + l), with `a` the n x n window of
/// frame A ([`Win`], mean subtracted) and `b` an (n + 2m) x (n + 2m) array
/// whose (m, m) element is the window's (0, 0) (the caller pads the window
/// of frame B periodically, which gives exactly the circular correlation of
/// the FFT path at these lags; an extended search area instead breaks the
/// l / -l symmetry of identical windows). Only the lags needed are
/// evaluated: a hill climb from lag 0 over 3 x 3 neighbourhoods to the
/// local maximum, then the same three-point Gaussian fit as [`find_peak`].
/// Returns None when the climb reaches |lag| = m - 1 (the caller falls back
/// to the FFT correlation) or the peak is not positive.
///
/// `fit.plus`: the climb looks at the four edge neighbours only (5 lags per
/// step instead of 9; the Gaussian fit uses only those); `fit.unbias` as in
/// [`find_peak`].
pub fn direct_peak(a: &Win, b: &[f32], n: usize, m: usize, fit: Fit) -> Option<Peak> {
    assert!(n > 0 && a.stride >= n && a.data.len() >= (n - 1) * a.stride + n && b.len() >= (n + 2 * m) * (n + 2 * m) && (2..=4).contains(&m));
    climb(a, b, n, m, fit)
}

/// Options of the direct correlation's peak search and fit.
#[derive(Debug, Clone, Copy)]
pub struct Fit {
    /// Climb over the four edge neighbours only (5 lags per step).
    pub plus: bool,
    /// Overlap-corrected fit ([`gauss3_overlap`]).
    pub unbias: bool,
}

/// `gauss3` of the values at lags l - 1, l, l + 1 (one axis) of an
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
