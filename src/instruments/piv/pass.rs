//! One pass of the analysis over a grid of interrogation windows (docs/piv.md,
//! "Analysis"): every window of frame A correlated with the window of frame
//! B, with an optional integer offset per window, by FFT or by the direct
//! correlation around lag 0 with the FFT as fallback. Parallel over
//! windows (or window pairs for the FFT); every window's value is computed
//! on its own, so results do not depend on the thread count.

use super::correlate::{direct_peak, find_peak, Correlator, Fit, Peak, Win};
use super::grid::Grid;
use super::image::Img;
use super::window::{extract, extract_periodic, stats_inside};
use rayon::prelude::*;

/// Integer window offsets of one window, px: frame A's window is read at
/// (x + ax, y + ay), frame B's at (x + bx, y + by).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Offset {
    pub ax: isize,
    pub ay: isize,
    pub bx: isize,
    pub by: isize,
}

impl Offset {
    /// The offset of a displacement rounded to (ou, ov) px, split
    /// symmetrically between the frames (A by -floor(o / 2), B by the rest).
    pub fn split(ou: isize, ov: isize) -> Self {
        let (hu, hv) = (ou.div_euclid(2), ov.div_euclid(2));
        Offset { ax: -hu, ay: -hv, bx: ou - hu, by: ov - hv }
    }
}

/// Windows whose variance (grey levels^2) is below this hold no image.
const TINY_VARIANCE: f64 = 1e-8;

/// Lag radius of the direct correlation: the climb may reach
/// |lag| = DIRECT_MARGIN - 2 before the FFT takes over (the periodic
/// padding needs DIRECT_MARGIN <= window; windows are >= 4 px).
const DIRECT_MARGIN: usize = 4;

/// One pass's correlation peaks: the direct correlation where `direct`
/// (the FFT for the windows it cannot settle, counted in `fft_fallback`),
/// else the FFT for every window.
pub fn correlate_pass(a: &Img, b: &Img, grid: &Grid, offsets: Option<&[Offset]>, direct: bool, fit: Fit, fft_fallback: &mut usize) -> Vec<Peak> {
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

/// FFT correlation of every window of `grid`.
pub fn correlate_grid(a: &Img, b: &Img, grid: &Grid, offsets: Option<&[Offset]>, unbias: bool) -> Vec<Peak> {
    let all: Vec<usize> = (0..grid.len()).collect();
    correlate_subset(a, b, grid, offsets, &all, unbias)
}

/// FFT correlation of the windows `ks` of `grid` (results in the order of
/// `ks`), two window pairs per complex FFT.
fn correlate_subset(a: &Img, b: &Img, grid: &Grid, offsets: Option<&[Offset]>, ks: &[usize], unbias: bool) -> Vec<Peak> {
    let n = grid.win;
    let corr = Correlator::new(n);
    let nwin = ks.len();
    let max_lag = n / 2 - 1;
    let pairs: Vec<(Peak, Peak)> = (0..nwin.div_ceil(2))
        .into_par_iter()
        .map_init(
            || (corr.scratch(), vec![0f32; n * n], vec![0f32; n * n], vec![0f32; n * n], vec![0f32; n * n]),
            |(s, wa1, wb1, wa2, wb2), p| {
                let load = |q: usize, wa: &mut [f32], wb: &mut [f32]| -> bool {
                    let k = ks[q];
                    let (x0, y0) = grid.origin(k);
                    let o = offsets.map(|o| o[k]).unwrap_or_default();
                    let va = extract(a, x0 as isize + o.ax, y0 as isize + o.ay, n, wa);
                    let vb = extract(b, x0 as isize + o.bx, y0 as isize + o.by, n, wb);
                    va > TINY_VARIANCE && vb > TINY_VARIANCE
                };
                let (k1, k2) = (2 * p, 2 * p + 1);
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

/// Per-thread buffers of the direct correlation: frame A's window copy
/// (windows reaching outside the image), frame B's window, its periodic
/// padding.
struct DirectBuffers {
    a: Vec<f32>,
    b: Vec<f32>,
    padded: Vec<f32>,
}

/// Direct correlation of every window (see [`direct_peak`]), circular like
/// the FFT path (frame B's window periodically padded); None for the
/// windows that need the FFT.
fn direct_grid(a: &Img, b: &Img, grid: &Grid, offsets: Option<&[Offset]>, fit: Fit) -> Vec<Option<Peak>> {
    let n = grid.win;
    let bw = n + 2 * DIRECT_MARGIN;
    (0..grid.len())
        .into_par_iter()
        .map_init(
            || DirectBuffers { a: vec![0f32; n * n], b: vec![0f32; n * n], padded: vec![0f32; bw * bw] },
            |bufs, k| direct_window(a, b, grid, k, offsets.map(|o| o[k]).unwrap_or_default(), fit, bufs),
        )
        .collect()
}

/// One window of [`direct_grid`].
fn direct_window(a: &Img, b: &Img, grid: &Grid, k: usize, o: Offset, fit: Fit, bufs: &mut DirectBuffers) -> Option<Peak> {
    let n = grid.win;
    let m = DIRECT_MARGIN;
    let bw = n + 2 * m;
    let (x0, y0) = grid.origin(k);
    let (x0, y0) = (x0 as isize, y0 as isize);
    // frame A's window is read in place where it lies inside the image (its
    // mean subtracted on the fly: the values of the centred copy)
    let (xa, ya) = (x0 + o.ax, y0 + o.ay);
    let a_in = xa >= 0 && ya >= 0 && xa as usize + n <= a.w && ya as usize + n <= a.h;
    let (va, win) = if a_in {
        let (mean, var) = stats_inside(a, xa as usize, ya as usize, n);
        (var, Win { data: &a.data[ya as usize * a.w + xa as usize..], stride: a.w, mean })
    } else {
        let va = extract(a, xa, ya, n, &mut bufs.a);
        (va, Win { data: &bufs.a[..], stride: n, mean: 0.0 })
    };
    let (xb, yb) = (x0 + o.bx, y0 + o.by);
    let b_in = xb >= 0 && yb >= 0 && xb as usize + n <= b.w && yb as usize + n <= b.h;
    // periodic padding: lag l reads b((x + l) mod n), the circular
    // correlation of the FFT path (symmetric in l for identical windows, so
    // a perfect predictor gives exactly 0)
    let wb = &mut bufs.padded;
    let vb = if b_in {
        extract_periodic(b, xb as usize, yb as usize, n, m, wb)
    } else {
        let wn = &mut bufs.b;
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
    if !(va > TINY_VARIANCE && vb > TINY_VARIANCE) {
        return Some(Peak::NONE);
    }
    direct_peak(&win, wb, n, m, fit)
}

/// Sum of q x q pixel blocks starting at pixel (ox, oy): binned pixel
/// (X, Y) covers columns ox + qX .. ox + qX + q - 1 (the same rows).
pub fn bin(img: &Img, q: usize, ox: usize, oy: usize) -> Img {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_split_the_rounded_displacement_between_the_frames() {
        assert_eq!(Offset::split(3, -3), Offset { ax: -1, ay: 2, bx: 2, by: -1 });
        let o = Offset::split(-4, 5);
        assert_eq!((o.bx - o.ax, o.by - o.ay), (-4, 5));
    }

    #[test]
    fn binning_sums_blocks() {
        let mut img = Img::new(7, 5);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = i as f32;
        }
        let b = bin(&img, 2, 1, 0);
        assert_eq!((b.w, b.h), (3, 2));
        // block (0, 0): columns 1, 2 of rows 0, 1
        assert_eq!(b.at(0, 0), 1.0 + 2.0 + 8.0 + 9.0);
        assert_eq!(b.at(2, 1), (19 + 20 + 26 + 27) as f32);
    }
}
