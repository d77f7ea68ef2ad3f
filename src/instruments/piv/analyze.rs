//! Multi-pass PIV analysis (instruments.md, PIV analysis): FFT
//! cross-correlation of interrogation areas, window offset and symmetric
//! window deformation from the previous pass's validated field, three-point
//! Gaussian sub-pixel fit, normalised median test with median replacement.
//!
//! Pass schedule for `passes` = P and final window w: pass 1 uses a 2w
//! window (when it fits in the image), passes 2..P use w. Pass 1 is a
//! plain correlation; each later pass deforms both frames by -/+ half the
//! predicted displacement (so the estimate belongs to the window centre at
//! mid-time), measures the residual and adds it to the predictor.

use super::correlate::{direct_peak, find_peak, Correlator, Fit, Peak, Win};
use super::deform::deform_pair;
use super::image::Img;
use super::interp::{prefilter_into, GridField, Interp};
use super::validate::{median_test, replace_flagged};
use rayon::prelude::*;

mod extract;

#[derive(Debug, Clone)]
pub struct Settings {
    /// Final interrogation window, px (square).
    pub window: usize,
    /// Window overlap fraction in [0, 1).
    pub overlap: f64,
    /// Number of passes (>= 1).
    pub passes: usize,
    /// First-pass window, px (default 2 x window, capped by the image).
    pub first_window: Option<usize>,
    /// Deformation: true = symmetric image deformation, false = integer
    /// window offset only.
    pub deform: bool,
    pub interp: Interp,
    /// Normalised median test threshold and noise level eps (px).
    pub median_threshold: f64,
    pub median_eps: f64,
    /// Add the residual to the predictor averaged over the window (true)
    /// instead of the predictor at the window centre (false).
    pub window_mean_predictor: bool,
    /// Smooth the predictor with a separable [1 2 1]/4 filter before
    /// deforming (suppresses the grid-scale noise feedback of iterative
    /// deformation, Scarano 2002).
    pub smooth_predictor: bool,
    /// Interpolation for the deformation of the intermediate passes (all
    /// but the last); None = `interp`. Their error only enters the
    /// predictor, whose residual the last pass measures with `interp`.
    pub interp_intermediate: Option<Interp>,
    /// Intermediate passes (all but the last) with an integer window offset
    /// instead of image deformation (only the last pass deforms).
    pub offset_intermediate: bool,
    /// Deformed passes: direct spatial correlation around lag 0 with an
    /// FFT fallback (see `correlate::direct_peak`); false = FFT in every
    /// deformed or offset pass (the refinement of a binned first pass,
    /// `first_refine`, is a direct correlation either way).
    pub direct: bool,
    /// First pass on frames binned `first_bin` x `first_bin` (1 = off):
    /// the same windows (px) at 1/first_bin the resolution, so its FFTs
    /// are first_bin^2 smaller; with `first_refine` (default) the binned
    /// FFT only locates the peak and the first pass's value comes from a
    /// full-resolution direct correlation around it. Ignored when the
    /// first window or step is not a multiple of it. Default 2 (session 4;
    /// without the refinement the coarser predictor leaves ~0.001 px more
    /// error at integer shifts, docs/piv.md session 3).
    pub first_bin: usize,
    /// Windows whose grey-level standard deviation in either frame is
    /// below this (grey levels) hold no particle image and are flagged
    /// like empty ones (signal.rs); 0 = off (default).
    pub min_window_std: f64,
    /// With `first_bin` > 1: refine the binned first pass at full
    /// resolution (window offset by its rounded field, direct correlation;
    /// see `refine_first`). false = the binned estimate is the first pass.
    pub first_refine: bool,
    /// Sub-pixel fit of the overlap-corrected correlation (each value
    /// divided by the overlap fraction of its lag, see
    /// `correlate::gauss3_overlap`): removes the ~8% bias toward zero of
    /// 32 px windows that iterative deformation otherwise carries over
    /// from pass to pass.
    pub unbias: bool,
    /// With `first_refine`: the binned first pass runs on every
    /// `first_locate_stride`-th window of the first-pass grid in x and y
    /// (1 = all); its field, interpolated, only sets the integer offsets
    /// of the full-resolution refinement, which runs at every window.
    pub first_locate_stride: usize,
    /// Deformed passes: the direct correlation's climb compares each lag
    /// with its four edge neighbours only (5 lags per step; the Gaussian
    /// fit uses those four anyway). false = the 3 x 3 neighbourhood.
    pub direct_plus: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            window: 32,
            overlap: 0.5,
            passes: 3,
            first_window: None,
            deform: true,
            interp: Interp::Quintic,
            median_threshold: 2.0,
            median_eps: 0.1,
            window_mean_predictor: false,
            smooth_predictor: true,
            interp_intermediate: Some(Interp::Cubic),
            direct: true,
            offset_intermediate: false,
            min_window_std: 0.0,
            first_bin: 2,
            first_refine: true,
            unbias: false,
            first_locate_stride: 2,
            direct_plus: true,
        }
    }
}

impl Settings {
    /// Window size of each pass.
    pub fn schedule(&self, w: usize, h: usize) -> Vec<usize> {
        let fw = self.first_window.unwrap_or(2 * self.window).min(w.min(h)).max(self.window);
        (0..self.passes.max(1)).map(|p| if p == 0 && self.passes > 1 { fw } else { self.window }).collect()
    }

    pub fn check(&self, w: usize, h: usize) -> Result<(), String> {
        if self.window < 4 {
            return Err(format!("window {} px is below 4", self.window));
        }
        if self.window > w || self.window > h {
            return Err(format!("window {} px does not fit in the {w} x {h} px image", self.window));
        }
        if !(0.0..0.95).contains(&self.overlap) {
            return Err(format!("overlap {} must be in [0, 0.95)", self.overlap));
        }
        if self.passes == 0 || self.passes > 10 {
            return Err(format!("passes {} must be 1..10", self.passes));
        }
        Ok(())
    }
}

/// The grid of interrogation areas of one pass, centred in the image.
#[derive(Debug, Clone)]
pub struct Grid {
    pub win: usize,
    pub step: usize,
    pub nx: usize,
    pub ny: usize,
    /// Top-left pixel of window (0, 0).
    pub x0: usize,
    pub y0: usize,
}

impl Grid {
    pub fn new(w: usize, h: usize, win: usize, overlap: f64) -> Self {
        let step = ((win as f64 * (1.0 - overlap)).round() as usize).max(1);
        let nx = (w - win) / step + 1;
        let ny = (h - win) / step + 1;
        let x0 = (w - win - (nx - 1) * step) / 2;
        let y0 = (h - win - (ny - 1) * step) / 2;
        Grid { win, step, nx, ny, x0, y0 }
    }
    /// Window centre in the pixel-centre convention: columns c0..c0+w-1 -> c0 + (w-1)/2.
    pub fn xc(&self, i: usize) -> f64 {
        (self.x0 + i * self.step) as f64 + (self.win as f64 - 1.0) / 2.0
    }
    pub fn yc(&self, j: usize) -> f64 {
        (self.y0 + j * self.step) as f64 + (self.win as f64 - 1.0) / 2.0
    }
    pub fn xs(&self) -> Vec<f64> {
        (0..self.nx).map(|i| self.xc(i)).collect()
    }
    pub fn ys(&self) -> Vec<f64> {
        (0..self.ny).map(|j| self.yc(j)).collect()
    }
}

/// Result of an analysis: vectors on the final grid.
#[derive(Debug, Clone)]
pub struct VectorField {
    pub grid: Grid,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    /// 1 = measured and accepted; 0 = replaced (median test or empty window).
    pub valid: Vec<bool>,
    /// Per pass: (window, vectors, replaced fraction).
    pub passes: Vec<(usize, usize, f64)>,
    /// Windows of the direct-correlation passes that fell back to the FFT.
    pub fft_fallback: usize,
}

impl VectorField {
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.x.len() * 48);
        s.push_str("x_px,y_px,dx_px,dy_px,valid\n");
        for k in 0..self.x.len() {
            use std::fmt::Write;
            let _ = writeln!(s, "{:.2},{:.2},{:.5},{:.5},{}", self.x[k], self.y[k], self.u[k], self.v[k], self.valid[k] as u8);
        }
        s
    }
}

/// Four 8-lane accumulators (independent dependency chains): chunk c of
/// a row goes to accumulator c mod 4 (static indices, so they stay in
/// registers); combined in a fixed order.
#[derive(Default)]
struct Acc {
    a: [[f32; 8]; 4],
    tail: f32,
}

impl Acc {
    /// Add the 8-element chunks of `row` (and its tail) with `f` applied
    /// to each element.
    #[inline(always)]
    fn add_row(&mut self, row: &[f32], f: impl Fn(f32) -> f32) {
        let ch = row.len() / 8;
        for c4 in (0..ch).step_by(4) {
            for u in 0..4 {
                if c4 + u < ch {
                    let x: &[f32; 8] = row[(c4 + u) * 8..(c4 + u) * 8 + 8].try_into().unwrap();
                    for l in 0..8 {
                        self.a[u][l] += f(x[l]);
                    }
                }
            }
        }
        for x in &row[ch * 8..] {
            self.tail += f(*x);
        }
    }
    /// [`Acc::add_row`] of `src` (identity) while copying it into `dst`
    /// (the copy fused with the sum: no library call per short row).
    #[inline(always)]
    fn add_row_copy(&mut self, src: &[f32], dst: &mut [f32]) {
        let ch = src.len() / 8;
        for c4 in (0..ch).step_by(4) {
            for u in 0..4 {
                if c4 + u < ch {
                    let k = (c4 + u) * 8;
                    let x: &[f32; 8] = src[k..k + 8].try_into().unwrap();
                    let o: &mut [f32; 8] = (&mut dst[k..k + 8]).try_into().unwrap();
                    for l in 0..8 {
                        o[l] = x[l];
                        self.a[u][l] += x[l];
                    }
                }
            }
        }
        for (o, x) in dst[ch * 8..src.len()].iter_mut().zip(&src[ch * 8..]) {
            *o = *x;
            self.tail += *x;
        }
    }
    #[inline(always)]
    fn sum(&self) -> f32 {
        let mut s = [0f32; 8];
        for l in 0..8 {
            s[l] = (self.a[0][l] + self.a[1][l]) + (self.a[2][l] + self.a[3][l]);
        }
        (((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]))) + self.tail
    }
}

/// Sum of the rows of an n x n window.
#[inline(always)]
fn window_sum(v: &[f32], n: usize) -> f32 {
    let mut acc = Acc::default();
    for r in 0..n {
        acc.add_row(&v[r * n..(r + 1) * n], |x| x);
    }
    acc.sum()
}

/// Subtract `mean` from an n x n window in place and return its sum of
/// squares (rows as in [`window_sum`]).
#[inline(always)]
fn center_sumsq(v: &mut [f32], n: usize, mean: f32) -> f32 {
    for x in v[..n * n].iter_mut() {
        *x -= mean;
    }
    let mut acc = Acc::default();
    for r in 0..n {
        acc.add_row(&v[r * n..(r + 1) * n], |x| x * x);
    }
    acc.sum()
}

/// Copy a window out of `img` at top-left (x0, y0) (may lie partly outside:
/// clamped to the border), subtract its mean; returns the variance.
#[inline(always)]
fn extract(img: &Img, x0: isize, y0: isize, n: usize, out: &mut [f32]) -> f64 {
    let (w, h) = (img.w as isize, img.h as isize);
    let inside = x0 >= 0 && y0 >= 0 && x0 + n as isize <= w && y0 + n as isize <= h;
    #[cfg(target_arch = "x86_64")]
    {
        if inside && n % 8 == 0 && super::interp::use_avx2() {
            // SAFETY: AVX2 checked; the kernel asserts its bounds
            return unsafe { extract::extract_inside(&img.data, img.w, x0 as usize, y0 as usize, n, out) };
        }
    }
    let out = &mut out[..n * n];
    let mean = if inside {
        let mut acc = Acc::default();
        for r in 0..n {
            let base = (y0 as usize + r) * img.w + x0 as usize;
            acc.add_row_copy(&img.data[base..base + n], &mut out[r * n..(r + 1) * n]);
        }
        acc.sum() / (n * n) as f32
    } else {
        for r in 0..n {
            let yy = (y0 + r as isize).clamp(0, h - 1) as usize;
            for c in 0..n {
                let xx = (x0 + c as isize).clamp(0, w - 1) as usize;
                out[r * n + c] = img.data[yy * img.w + xx];
            }
        }
        window_sum(out, n) / (n * n) as f32
    };
    center_sumsq(out, n, mean) as f64 / (n * n) as f64
}

/// The window of `img` at top-left (x0, y0) (inside the image), mean
/// subtracted, periodically padded by m on every side into an
/// (n + 2m)^2 array: out[r][c] = window((r - m) mod n, (c - m) mod n).
/// Returns the window's variance. Same mean and centring arithmetic as
/// [`extract`] (for n a multiple of 8).
#[inline(always)]
fn extract_periodic(img: &Img, x0: usize, y0: usize, n: usize, m: usize, out: &mut [f32]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if n % 8 == 0 && super::interp::use_avx2() {
            // SAFETY: AVX2 checked; the kernel asserts its bounds
            return unsafe { extract::extract_periodic(&img.data, img.w, x0, y0, n, m, out) };
        }
    }
    let bw = n + 2 * m;
    let out = &mut out[..bw * bw];
    let mut acc = Acc::default();
    for r in 0..bw {
        let sr = (r + n - m) % n;
        let src = &img.data[(y0 + sr) * img.w + x0..(y0 + sr) * img.w + x0 + n];
        let dst = &mut out[r * bw..(r + 1) * bw];
        for i in 0..m {
            dst[i] = src[n - m + i];
            dst[m + n + i] = src[i];
        }
        // the window proper once (rows m..m+n) into the mean
        if (m..m + n).contains(&r) {
            acc.add_row_copy(src, &mut dst[m..m + n]);
        } else {
            dst[m..m + n].copy_from_slice(src);
        }
    }
    let mean = acc.sum() / (n * n) as f32;
    for v in out.iter_mut() {
        *v -= mean;
    }
    let mut sq = Acc::default();
    for r in m..m + n {
        sq.add_row(&out[r * bw + m..r * bw + m + n], |x| x * x);
    }
    sq.sum() as f64 / (n * n) as f64
}

/// Lag radius of the direct correlation (passes with a predictor): the
/// climb may reach |lag| = DIRECT_MARGIN - 2 before the FFT takes over.
const DIRECT_MARGIN: usize = 4;
// (the periodic padding below needs DIRECT_MARGIN <= window; windows are >= 4 px)

/// Direct correlation of every window of a deformed pass (see
/// [`direct_peak`]), circular like the FFT path (b periodically padded),
/// evaluated only at the lags the peak search needs; None for the windows
/// that need the FFT.
fn direct_grid(a: &Img, b: &Img, grid: &Grid, offsets: Option<&[(isize, isize, isize, isize)]>, fit: Fit) -> Vec<Option<Peak>> {
    let n = grid.win;
    let m = DIRECT_MARGIN;
    let bw = n + 2 * m;
    let nwin = grid.nx * grid.ny;
    (0..nwin)
        .into_par_iter()
        .map_init(
            || (vec![0f32; n * n], vec![0f32; n * n], vec![0f32; bw * bw]),
            |bufs, k| {
                let o = offsets.map(|o| o[k]).unwrap_or((0, 0, 0, 0));
                direct_window(a, b, grid, k, &o, fit, bufs)
            },
        )
        .collect()
}

/// One window of [`direct_grid`].
fn direct_window(
    a: &Img,
    b: &Img,
    grid: &Grid,
    k: usize,
    o: &(isize, isize, isize, isize),
    fit: Fit,
    bufs: &mut (Vec<f32>, Vec<f32>, Vec<f32>),
) -> Option<Peak> {
    let (wa, wn, wb) = (&mut bufs.0[..], &mut bufs.1[..], &mut bufs.2[..]);
    let n = grid.win;
    let m = DIRECT_MARGIN;
    let bw = n + 2 * m;
    let tiny = 1e-8f64;
    let (i, j) = (k % grid.nx, k / grid.nx);
    let (x0, y0) = ((grid.x0 + i * grid.step) as isize, (grid.y0 + j * grid.step) as isize);
    let (ax, ay, bx, by) = *o;
    // frame A's window is read in place where it lies inside the image
    // (AVX2: its mean and variance without a copy, the lags centre it on
    // the fly: the same values as the centred copy)
    let (xa, ya) = (x0 + ax, y0 + ay);
    let a_in = xa >= 0 && ya >= 0 && xa as usize + n <= a.w && ya as usize + n <= a.h;
    #[allow(unused_mut)]
    let mut stats = None;
    #[cfg(target_arch = "x86_64")]
    {
        if a_in && n % 8 == 0 && super::interp::use_avx2() {
            // SAFETY: AVX2 checked; the kernel asserts its bounds
            stats = Some(unsafe { extract::stats_inside(&a.data, a.w, xa as usize, ya as usize, n) });
        }
    }
    let (va, win) = match stats {
        Some((mean, var)) => (var, Win { data: &a.data[ya as usize * a.w + xa as usize..], stride: a.w, mean }),
        None => {
            let va = extract(a, xa, ya, n, wa);
            (va, Win { data: &wa[..], stride: n, mean: 0.0 })
        }
    };
    let (xb, yb) = (x0 + bx, y0 + by);
    let inside = xb >= 0 && yb >= 0 && xb as usize + n <= b.w && yb as usize + n <= b.h;
    // periodic padding: lag l reads b((x + l) mod n), the circular
    // correlation of the FFT path (symmetric in l for identical windows, so
    // a perfect predictor gives exactly 0)
    let vb = if inside {
        extract_periodic(b, xb as usize, yb as usize, n, m, wb)
    } else {
        let vb = extract(b, xb, yb, n, wn);
        for r in 0..bw {
            let sr = (r + n - m) % n;
            let src = &wn[sr * n..sr * n + n];
            let dst = &mut wb[r * bw..(r + 1) * bw];
            dst[..m].copy_from_slice(&src[n - m..]);
            dst[m..m + n].copy_from_slice(src);
            dst[m + n..].copy_from_slice(&src[..m]);
        }
        vb
    };
    if !(va > tiny && vb > tiny) {
        return Some(Peak::NONE);
    }
    direct_peak(&win, wb, n, m, fit)
}

/// Correlate every window of `grid` between `a` and `b`, with integer
/// offsets (oa for frame A, ob for frame B) per window. Parallel over
/// window pairs, bit-identical for any thread count.
/// One pass's correlation peaks: the direct correlation at the needed lags
/// where `direct` (FFT for the windows it cannot settle, counted in
/// `fft_fallback`), else FFT for every window.
fn correlate_pass(
    a: &Img,
    b: &Img,
    grid: &Grid,
    offsets: Option<&[(isize, isize, isize, isize)]>,
    direct: bool,
    fit: Fit,
    fft_fallback: &mut usize,
) -> Vec<Peak> {
    if !direct {
        return correlate_grid(a, b, grid, offsets, fit.unbias);
    }
    let d = direct_grid(a, b, grid, offsets, fit);
    let need: Vec<usize> = (0..d.len()).filter(|&k| d[k].is_none()).collect();
    let fb = if need.is_empty() { Vec::new() } else { correlate_subset(a, b, grid, offsets, &need, fit.unbias) };
    let mut out: Vec<Peak> = d.iter().map(|p| p.unwrap_or(Peak::NONE)).collect();
    for (q, &k) in need.iter().enumerate() {
        out[k] = fb[q];
    }
    *fft_fallback += need.len();
    out
}

fn correlate_grid(a: &Img, b: &Img, grid: &Grid, offsets: Option<&[(isize, isize, isize, isize)]>, unbias: bool) -> Vec<Peak> {
    let all: Vec<usize> = (0..grid.nx * grid.ny).collect();
    correlate_subset(a, b, grid, offsets, &all, unbias)
}

/// FFT correlation of the windows `ks` of `grid` (results in the order of `ks`).
fn correlate_subset(a: &Img, b: &Img, grid: &Grid, offsets: Option<&[(isize, isize, isize, isize)]>, ks: &[usize], unbias: bool) -> Vec<Peak> {
    let n = grid.win;
    let corr = Correlator::new(n);
    let nwin = ks.len();
    let max_lag = n / 2 - 1;
    // variance below this (grey levels^2) means the window holds no image
    let tiny = 1e-8f64;
    let pairs: Vec<(Peak, Peak)> = (0..nwin.div_ceil(2))
        .into_par_iter()
        .map_init(
            || (corr.scratch(), vec![0f32; n * n], vec![0f32; n * n], vec![0f32; n * n], vec![0f32; n * n]),
            |(s, wa1, wb1, wa2, wb2), p| {
                let k1 = 2 * p;
                let k2 = 2 * p + 1;
                let load = |q: usize, wa: &mut [f32], wb: &mut [f32]| -> bool {
                    let k = ks[q];
                    let (i, j) = (k % grid.nx, k / grid.nx);
                    let (x0, y0) = ((grid.x0 + i * grid.step) as isize, (grid.y0 + j * grid.step) as isize);
                    let (ax, ay, bx, by) = offsets.map(|o| o[k]).unwrap_or((0, 0, 0, 0));
                    let va = extract(a, x0 + ax, y0 + ay, n, wa);
                    let vb = extract(b, x0 + bx, y0 + by, n, wb);
                    va > tiny && vb > tiny
                };
                let ok1 = load(k1, wa1, wb1);
                let ok2 = k2 < nwin && load(k2, wa2, wb2);
                match (ok1, ok2) {
                    (false, false) => (Peak::NONE, Peak::NONE),
                    (true, false) => {
                        corr.correlate(s, wa1, wb1, None);
                        (find_peak(&s.plane1, n, max_lag, unbias), Peak::NONE)
                    }
                    (false, true) => {
                        corr.correlate(s, wa2, wb2, None);
                        (Peak::NONE, find_peak(&s.plane1, n, max_lag, unbias))
                    }
                    (true, true) => {
                        corr.correlate(s, wa1, wb1, Some((wa2, wb2)));
                        (find_peak(&s.plane1, n, max_lag, unbias), find_peak(&s.plane2, n, max_lag, unbias))
                    }
                }
            },
        )
        .collect();
    let mut out = Vec::with_capacity(nwin);
    for (p1, p2) in pairs {
        out.push(p1);
        if out.len() < nwin {
            out.push(p2);
        }
    }
    out
}

/// Sum of q x q pixel blocks starting at pixel (ox, oy): binned pixel
/// (X, Y) covers columns ox + qX .. ox + qX + q - 1 (the same rows).
fn bin(img: &Img, q: usize, ox: usize, oy: usize) -> Img {
    let (wb, hb) = ((img.w - ox) / q, (img.h - oy) / q);
    let mut out = Img::new(wb, hb);
    out.data.par_chunks_mut(wb).enumerate().for_each(|(yb, row)| {
        for dy in 0..q {
            let src = &img.data[(oy + yb * q + dy) * img.w + ox..];
            for (xb, o) in row.iter_mut().enumerate() {
                let s = &src[xb * q..xb * q + q];
                // q = 2: the same two-term sum (0 + s0 + s1 = s0 + s1 for
                // the non-negative pixels), without the iterator's loop
                *o += if q == 2 { s[0] + s[1] } else { s.iter().sum::<f32>() };
            }
        }
    });
    out
}

/// Full-resolution refinement of the binned first pass: the binned field
/// (median-tested, outliers replaced) rounded to whole pixels gives each
/// window an integer offset (split symmetrically between the frames, as in
/// the `deform = false` passes); the windows of the first-pass size are then
/// correlated at full resolution around that offset by the direct
/// correlation (FFT where the climb leaves its +-2 px range). So the first
/// pass's sub-pixel part comes from full-resolution windows, with less loss
/// of pairs than the unshifted windows of a plain first pass (window
/// offset, Westerweel et al. 1997); the binned FFT only locates the peak.
///
/// `coarse` holds the binned peaks on the locator grid `lg` (the first
/// pass's grid or a sparser one); their median-tested field is interpolated
/// bilinearly to the first pass's window centres before rounding.
fn refine_first(a: &Img, b: &Img, grid: &Grid, lg: &Grid, coarse: &[Peak], set: &Settings, fft_fallback: &mut usize) -> Vec<Peak> {
    let nwin = grid.nx * grid.ny;
    let mut u: Vec<f64> = coarse.iter().map(|p| if p.ok { p.dx } else { 0.0 }).collect();
    let mut v: Vec<f64> = coarse.iter().map(|p| if p.ok { p.dy } else { 0.0 }).collect();
    let bad: Vec<bool> = coarse.iter().map(|p| !p.ok).collect();
    let flags = median_test(&u, &v, lg.nx, lg.ny, &bad, set.median_eps, set.median_threshold);
    replace_flagged(&mut u, &mut v, lg.nx, lg.ny, &flags);
    let loc = GridField { xs: lg.xs(), ys: lg.ys(), u, v };
    let mut offs = Vec::with_capacity(nwin);
    let mut int = Vec::with_capacity(nwin);
    for k in 0..nwin {
        let (pu, pv) = loc.at(grid.xc(k % grid.nx), grid.yc(k / grid.nx));
        let (ou, ov) = (pu.round() as isize, pv.round() as isize);
        let (hu, hv) = (ou.div_euclid(2), ov.div_euclid(2));
        offs.push((-hu, -hv, ou - hu, ov - hv));
        int.push((ou as f64, ov as f64));
    }
    // always the direct correlation (a local climb around the located peak;
    // `direct` = false concerns the deformed passes)
    let mut p = correlate_pass(a, b, grid, Some(&offs), true, Fit { plus: true, unbias: set.unbias }, fft_fallback);
    for (pk, (ou, ov)) in p.iter_mut().zip(int) {
        if pk.ok {
            pk.dx += ou;
            pk.dy += ov;
        }
    }
    p
}

/// Separable [1 2 1]/4 smoothing of a grid field (edges replicated).
fn smooth121(a: &[f64], nx: usize, ny: usize) -> Vec<f64> {
    let mut t = vec![0f64; a.len()];
    for j in 0..ny {
        for i in 0..nx {
            let l = a[j * nx + i.saturating_sub(1)];
            let r = a[j * nx + (i + 1).min(nx - 1)];
            t[j * nx + i] = 0.25 * l + 0.5 * a[j * nx + i] + 0.25 * r;
        }
    }
    let mut o = vec![0f64; a.len()];
    for j in 0..ny {
        for i in 0..nx {
            let u = t[j.saturating_sub(1) * nx + i];
            let d = t[(j + 1).min(ny - 1) * nx + i];
            o[j * nx + i] = 0.25 * u + 0.5 * t[j * nx + i] + 0.25 * d;
        }
    }
    o
}

/// Image buffers of an analysis (B-spline coefficients per kind, deformed
/// frames), kept between pairs so a sequence of pairs allocates (and
/// page-faults) them once: pass the same workspace to [`analyze_with`].
#[derive(Default)]
pub struct Workspace {
    coefs: Vec<(Interp, Img, Img)>,
    da: Img,
    db: Img,
}

/// Run the multi-pass analysis on a frame pair.
pub fn analyze(a: &Img, b: &Img, set: &Settings) -> Result<VectorField, String> {
    analyze_with(&mut Workspace::default(), a, b, set)
}

/// [`analyze`] with reusable buffers (identical results).
pub fn analyze_with(ws: &mut Workspace, a: &Img, b: &Img, set: &Settings) -> Result<VectorField, String> {
    if a.w != b.w || a.h != b.h {
        return Err(format!("frames differ in size: {} x {} vs {} x {}", a.w, a.h, b.w, b.h));
    }
    set.check(a.w, a.h)?;
    let (w, h) = (a.w, a.h);
    let sched = set.schedule(w, h);
    // prefiltered coefficients per interpolation kind actually used
    let last_pass = sched.len() - 1;
    let interp_of = |p: usize| if p == last_pass { set.interp } else { set.interp_intermediate.unwrap_or(set.interp) };
    let mut kinds: Vec<Interp> = Vec::new();
    if set.deform {
        for p in 1..sched.len() {
            if set.offset_intermediate && p != last_pass {
                continue;
            }
            if !kinds.contains(&interp_of(p)) {
                kinds.push(interp_of(p));
            }
        }
    }
    // B-spline coefficients per kind that needs them (the others sample
    // the frames themselves), in the workspace's buffers
    let Workspace { coefs, da, db } = ws;
    let need: Vec<Interp> = kinds.iter().copied().filter(|k| k.needs_prefilter()).collect();
    coefs.retain(|c| need.contains(&c.0));
    for &it in &need {
        if !coefs.iter().any(|c| c.0 == it) {
            coefs.push((it, Img::default(), Img::default()));
        }
    }
    for (it, ca, cb) in coefs.iter_mut() {
        rayon::join(|| prefilter_into(*it, a, ca), || prefilter_into(*it, b, cb));
    }
    let mut fft_fallback = 0usize;
    let mut pred: Option<GridField> = None;
    let mut passes = Vec::new();
    let mut last = None;
    for (pass, &win) in sched.iter().enumerate() {
        let grid = Grid::new(w, h, win, set.overlap);
        let nwin = grid.nx * grid.ny;
        let (xs, ys) = (grid.xs(), grid.ys());
        let mut u = vec![0f64; nwin];
        let mut v = vec![0f64; nwin];
        let peaks = match &pred {
            None if set.first_bin > 1 && win % set.first_bin == 0 && grid.step % set.first_bin == 0 => {
                let q = set.first_bin;
                // the binned grid: the first pass's, or with `first_refine`
                // every `first_locate_stride`-th window (it only locates
                // the peaks that the refinement measures at every window)
                let st = if set.first_refine { set.first_locate_stride.max(1) } else { 1 };
                let lg = if st == 1 {
                    grid.clone()
                } else {
                    let step = grid.step * st;
                    let (nx, ny) = ((w - win) / step + 1, (h - win) / step + 1);
                    Grid { win, step, nx, ny, x0: (w - win - (nx - 1) * step) / 2, y0: (h - win - (ny - 1) * step) / 2 }
                };
                let (ox, oy) = (lg.x0 % q, lg.y0 % q);
                let (ba, bb) = rayon::join(|| bin(a, q, ox, oy), || bin(b, q, ox, oy));
                let g = Grid { win: win / q, step: lg.step / q, nx: lg.nx, ny: lg.ny, x0: lg.x0 / q, y0: lg.y0 / q };
                let mut p = correlate_grid(&ba, &bb, &g, None, set.unbias);
                for pk in p.iter_mut() {
                    pk.dx *= q as f64;
                    pk.dy *= q as f64;
                }
                if set.first_refine {
                    refine_first(a, b, &grid, &lg, &p, set, &mut fft_fallback)
                } else {
                    p
                }
            }
            None => correlate_grid(a, b, &grid, None, set.unbias),
            Some(f) if set.deform && !(set.offset_intermediate && pass != last_pass) => {
                let it = interp_of(pass);
                let (ca, cb) = match coefs.iter().find(|c| c.0 == it) {
                    Some((_, ca, cb)) => (ca, cb),
                    None if !it.needs_prefilter() => (a, b),
                    None => return Err("internal: no coefficients".into()),
                };
                deform_pair(ca, cb, it, f, da, db);
                for j in 0..grid.ny {
                    for i in 0..grid.nx {
                        let (pu, pv) = if set.window_mean_predictor {
                            // mean of the applied pixel field over the window
                            let (x0, y0) = ((grid.x0 + i * grid.step) as f64, (grid.y0 + j * grid.step) as f64);
                            let m = 8usize;
                            let st = grid.win as f64 / m as f64;
                            let (mut su, mut sv) = (0.0, 0.0);
                            for a in 0..m {
                                for b in 0..m {
                                    let (q, r) = f.at(x0 + (a as f64 + 0.5) * st - 0.5, y0 + (b as f64 + 0.5) * st - 0.5);
                                    su += q;
                                    sv += r;
                                }
                            }
                            (su / (m * m) as f64, sv / (m * m) as f64)
                        } else {
                            f.at(xs[i], ys[j])
                        };
                        u[j * grid.nx + i] = pu;
                        v[j * grid.nx + i] = pv;
                    }
                }
                correlate_pass(da, db, &grid, None, set.direct, Fit { plus: set.direct_plus, unbias: set.unbias }, &mut fft_fallback)
            }
            Some(f) => {
                let mut offs = Vec::with_capacity(nwin);
                for j in 0..grid.ny {
                    for i in 0..grid.nx {
                        let (pu, pv) = f.at(xs[i], ys[j]);
                        let (ou, ov) = (pu.round() as isize, pv.round() as isize);
                        let (hu, hv) = (ou.div_euclid(2), ov.div_euclid(2));
                        offs.push((-hu, -hv, ou - hu, ov - hv));
                        u[j * grid.nx + i] = ou as f64;
                        v[j * grid.nx + i] = ov as f64;
                    }
                }
                correlate_pass(a, b, &grid, Some(&offs), set.direct, Fit { plus: false, unbias: set.unbias }, &mut fft_fallback)
            }
        };
        let low = super::signal::low_signal(a, b, &grid, set.min_window_std);
        let bad: Vec<bool> = peaks.iter().zip(&low).map(|(p, l)| !p.ok || *l).collect();
        for (k, p) in peaks.iter().enumerate() {
            if p.ok {
                u[k] += p.dx;
                v[k] += p.dy;
            }
        }
        let flags = median_test(&u, &v, grid.nx, grid.ny, &bad, set.median_eps, set.median_threshold);
        replace_flagged(&mut u, &mut v, grid.nx, grid.ny, &flags);
        let nbad = flags.iter().filter(|f| **f).count();
        passes.push((win, nwin, nbad as f64 / nwin as f64));
        let (pu, pv) = if set.smooth_predictor { (smooth121(&u, grid.nx, grid.ny), smooth121(&v, grid.nx, grid.ny)) } else { (u.clone(), v.clone()) };
        pred = Some(GridField { xs: xs.clone(), ys: ys.clone(), u: pu, v: pv });
        last = Some((grid, xs, ys, u, v, flags));
    }
    let (grid, xs, ys, u, v, flags) = last.ok_or("no pass ran")?;
    let mut x = Vec::with_capacity(u.len());
    let mut y = Vec::with_capacity(u.len());
    for &yy in &ys {
        for &xx in &xs {
            x.push(xx);
            y.push(yy);
        }
    }
    if u.iter().chain(v.iter()).any(|q| !q.is_finite()) {
        return Err("non-finite displacement after validation (internal error)".into());
    }
    Ok(VectorField { grid, x, y, u, v, valid: flags.iter().map(|f| !f).collect(), passes, fft_fallback })
}
