//! Interrogation windows cut out of a frame for the correlation (docs/piv.md,
//! "Analysis"): copy, mean, centring (x - mean) and variance
//! sigma^2 = sum (x - mean)^2 / n^2 (grey levels^2).
//!
//! Summation order (the same on every SIMD path, so values are
//! bit-identical with SIMD on or off and for any thread count): each row
//! of a window is split into chunks of 8 values; chunk c of a row goes to
//! accumulator c mod 4 (four independent chains), element by element
//! (`a = a + x` or `a = a + x * x`, never fused); the four accumulators are
//! added lane-wise as (a0 + a1) + (a2 + a3), then the 8 lanes as
//! ((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7)), then the scalar tail
//! of the rows (n mod 8 values per row, in order).
//!
//! The kernels are written once, generic over [`Lanes`] (one f32 or eight
//! AVX2 lanes per vector: a chunk of 8 values is `8 / L::N` vectors) and
//! run through `crate::simd::dispatch`.

use super::image::Img;
use crate::simd::{dispatch, Kernel, Lanes, LanesMem};

/// Four accumulators of 8 lanes (`8 / L::N` vectors each; the unused
/// entries of the arrays are never read) and the scalar tail.
#[derive(Clone, Copy)]
struct Acc<L: Lanes> {
    a: [[L::F32; 8]; 4],
    tail: f32,
}

impl<L: LanesMem> Acc<L> {
    #[inline(always)]
    fn new(l: L) -> Self {
        Acc { a: [[l.splat(0.0); 8]; 4], tail: 0.0 }
    }

    /// Add the 8 values of `x` to accumulator `u`, squared first when `sq`.
    #[inline(always)]
    fn add8(&mut self, l: L, u: usize, x: &[f32; 8], sq: bool) {
        for q in 0..8 / L::N {
            let v = l.load(&x[q * L::N..]);
            let v = if sq { l.mul(v, v) } else { v };
            self.a[u][q] = l.add(self.a[u][q], v);
        }
    }

    /// Add the values of `row` (squared when `sq`).
    #[inline(always)]
    fn add_row(&mut self, l: L, row: &[f32], sq: bool) {
        let (chunks, tail) = row.as_chunks::<8>();
        let ch = chunks.len();
        for c4 in (0..ch).step_by(4) {
            for u in 0..4 {
                if c4 + u < ch {
                    self.add8(l, u, &chunks[c4 + u], sq);
                }
            }
        }
        for x in tail {
            self.tail += if sq { x * x } else { *x };
        }
    }

    /// [`Acc::add_row`] of `src` while copying it into `dst` (one load per chunk).
    #[inline(always)]
    fn add_row_copy(&mut self, l: L, src: &[f32], dst: &mut [f32]) {
        assert_eq!(src.len(), dst.len());
        let (chunks, tail) = src.as_chunks::<8>();
        let (out, out_tail) = dst.as_chunks_mut::<8>();
        let ch = chunks.len();
        assert_eq!(out.len(), ch);
        for c4 in (0..ch).step_by(4) {
            for u in 0..4 {
                if c4 + u < ch {
                    let (x, o) = (&chunks[c4 + u], &mut out[c4 + u]);
                    for q in 0..8 / L::N {
                        let v = l.load(&x[q * L::N..]);
                        l.store(v, &mut o[q * L::N..]);
                        self.a[u][q] = l.add(self.a[u][q], v);
                    }
                }
            }
        }
        for (o, x) in out_tail.iter_mut().zip(tail) {
            *o = *x;
            self.tail += *x;
        }
    }

    /// Add the centred values `row - mean`, squared (without storing them).
    #[inline(always)]
    fn add_row_centred_sq(&mut self, l: L, row: &[f32], mean: f32) {
        let (chunks, tail) = row.as_chunks::<8>();
        let ch = chunks.len();
        let mv = l.splat(mean);
        for c4 in (0..ch).step_by(4) {
            for u in 0..4 {
                if c4 + u < ch {
                    let x = &chunks[c4 + u];
                    for q in 0..8 / L::N {
                        let v = l.sub(l.load(&x[q * L::N..]), mv);
                        self.a[u][q] = l.add(self.a[u][q], l.mul(v, v));
                    }
                }
            }
        }
        for x in tail {
            let d = x - mean;
            self.tail += d * d;
        }
    }

    /// The fixed-order total (module doc).
    #[inline(always)]
    fn sum(&self, l: L) -> f32 {
        let mut s = [0f32; 8];
        for q in 0..8 / L::N {
            let a = &self.a;
            l.store(l.add(l.add(a[0][q], a[1][q]), l.add(a[2][q], a[3][q])), &mut s[q * L::N..]);
        }
        (((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]))) + self.tail
    }
}

/// Subtract `mean` from the first n^2 values of `v`; their variance (rows of n).
#[inline(always)]
fn centre_variance<L: LanesMem>(l: L, v: &mut [f32], n: usize, mean: f32) -> f64 {
    for x in v[..n * n].iter_mut() {
        *x -= mean;
    }
    let mut sq = Acc::new(l);
    for r in 0..n {
        sq.add_row(l, &v[r * n..(r + 1) * n], true);
    }
    sq.sum(l) as f64 / (n * n) as f64
}

#[inline(always)]
fn extract_with<L: LanesMem>(l: L, img: &Img, x0: isize, y0: isize, n: usize, out: &mut [f32]) -> f64 {
    let (w, h) = (img.w as isize, img.h as isize);
    let inside = x0 >= 0 && y0 >= 0 && x0 + n as isize <= w && y0 + n as isize <= h;
    let out = &mut out[..n * n];
    let mut acc = Acc::new(l);
    if inside {
        for r in 0..n {
            let base = (y0 as usize + r) * img.w + x0 as usize;
            acc.add_row_copy(l, &img.data[base..base + n], &mut out[r * n..(r + 1) * n]);
        }
    } else {
        for r in 0..n {
            let yy = (y0 + r as isize).clamp(0, h - 1) as usize;
            for c in 0..n {
                let xx = (x0 + c as isize).clamp(0, w - 1) as usize;
                out[r * n + c] = img.data[yy * img.w + xx];
            }
        }
        for r in 0..n {
            acc.add_row(l, &out[r * n..(r + 1) * n], false);
        }
    }
    let mean = acc.sum(l) / (n * n) as f32;
    centre_variance(l, out, n, mean)
}

/// Copy the n x n window of `img` at top-left (x0, y0) into `out` (parts
/// outside the image are clamped to the border), subtract its mean;
/// returns its variance, grey levels^2.
pub fn extract(img: &Img, x0: isize, y0: isize, n: usize, out: &mut [f32]) -> f64 {
    struct K<'a>(&'a Img, isize, isize, usize, &'a mut [f32]);
    impl Kernel for K<'_> {
        type Output = f64;
        #[inline(always)]
        fn run<L: LanesMem>(self, l: L) -> f64 {
            extract_with(l, self.0, self.1, self.2, self.3, self.4)
        }
    }
    dispatch(K(img, x0, y0, n, out))
}

#[inline(always)]
fn extract_periodic_with<L: LanesMem>(l: L, img: &Img, x0: usize, y0: usize, n: usize, m: usize, out: &mut [f32]) -> f64 {
    let bw = n + 2 * m;
    let out = &mut out[..bw * bw];
    let mut acc = Acc::new(l);
    for r in 0..bw {
        let sr = (r + n - m) % n;
        let src = &img.data[(y0 + sr) * img.w + x0..(y0 + sr) * img.w + x0 + n];
        let dst = &mut out[r * bw..(r + 1) * bw];
        let (left, rest) = dst.split_at_mut(m);
        for (d, v) in left.iter_mut().zip(&src[n - m..]) {
            *d = *v;
        }
        for (d, v) in rest[n..].iter_mut().zip(&src[..m]) {
            *d = *v;
        }
        // the window proper (rows m..m+n) enters the mean once
        if (m..m + n).contains(&r) {
            acc.add_row_copy(l, src, &mut rest[..n]);
        } else {
            rest[..n].copy_from_slice(src);
        }
    }
    let mean = acc.sum(l) / (n * n) as f32;
    for v in out.iter_mut() {
        *v -= mean;
    }
    let mut sq = Acc::new(l);
    for r in m..m + n {
        sq.add_row(l, &out[r * bw + m..r * bw + m + n], true);
    }
    sq.sum(l) as f64 / (n * n) as f64
}

/// The n x n window of `img` at top-left (x0, y0) (inside the image), mean
/// subtracted, periodically padded by m on every side into an
/// (n + 2m)^2 array: `out[r][c]` = window((r - m) mod n, (c - m) mod n).
/// Returns the window's variance (same mean and variance as [`extract`]).
pub fn extract_periodic(img: &Img, x0: usize, y0: usize, n: usize, m: usize, out: &mut [f32]) -> f64 {
    assert!(m <= n, "padding {m} exceeds the window {n}");
    struct K<'a>(&'a Img, usize, usize, usize, usize, &'a mut [f32]);
    impl Kernel for K<'_> {
        type Output = f64;
        #[inline(always)]
        fn run<L: LanesMem>(self, l: L) -> f64 {
            extract_periodic_with(l, self.0, self.1, self.2, self.3, self.4, self.5)
        }
    }
    dispatch(K(img, x0, y0, n, m, out))
}

#[inline(always)]
fn stats_with<L: LanesMem>(l: L, img: &Img, x0: usize, y0: usize, n: usize) -> (f32, f64) {
    let window = &img.data[y0 * img.w + x0..(y0 + n - 1) * img.w + x0 + n];
    let mut acc = Acc::new(l);
    for r in 0..n {
        acc.add_row(l, &window[r * img.w..r * img.w + n], false);
    }
    let mean = acc.sum(l) / (n * n) as f32;
    let mut sq = Acc::new(l);
    for r in 0..n {
        sq.add_row_centred_sq(l, &window[r * img.w..r * img.w + n], mean);
    }
    (mean, sq.sum(l) as f64 / (n * n) as f64)
}

/// Mean and variance of the n x n window at (x0, y0), inside the image,
/// without copying it: the values [`extract`] gives (its centred copy holds
/// exactly `x - mean`).
pub fn stats_inside(img: &Img, x0: usize, y0: usize, n: usize) -> (f32, f64) {
    struct K<'a>(&'a Img, usize, usize, usize);
    impl Kernel for K<'_> {
        type Output = (f32, f64);
        #[inline(always)]
        fn run<L: LanesMem>(self, l: L) -> (f32, f64) {
            stats_with(l, self.0, self.1, self.2, self.3)
        }
    }
    dispatch(K(img, x0, y0, n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::with_enabled;

    fn noise_image(w: usize, h: usize, seed: u64) -> Img {
        let mut img = Img::new(w, h);
        let mut s = seed;
        for v in img.data.iter_mut() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            *v = ((s >> 44) as f32) / 16.0;
        }
        img
    }

    #[test]
    fn extraction_centres_the_window_and_agrees_on_every_path() {
        let img = noise_image(53, 41, 3);
        for n in [8usize, 12, 32] {
            let run = || {
                let mut a = vec![0f32; n * n];
                let va = extract(&img, 5, 3, n, &mut a);
                let mut c = vec![0f32; n * n];
                let vc = extract(&img, -3, 30, n, &mut c);
                let (mean, vs) = stats_inside(&img, 5, 3, n);
                let m = 4.min(n);
                let mut p = vec![0f32; (n + 2 * m) * (n + 2 * m)];
                let vp = extract_periodic(&img, 5, 3, n, m, &mut p);
                (a, va, c, vc, mean, vs, p, vp)
            };
            let simd = with_enabled(true, run);
            let scalar = with_enabled(false, run);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&simd.0), bits(&scalar.0));
            assert_eq!(bits(&simd.2), bits(&scalar.2));
            assert_eq!(bits(&simd.6), bits(&scalar.6));
            assert_eq!(
                (simd.1.to_bits(), simd.3.to_bits(), simd.5.to_bits(), simd.7.to_bits()),
                (scalar.1.to_bits(), scalar.3.to_bits(), scalar.5.to_bits(), scalar.7.to_bits())
            );
            let (a, va, _, _, mean, vs, p, vp) = simd;
            // centred: the mean of the copy is ~0; the variance against f64
            let mut s1 = 0f64;
            let mut s2 = 0f64;
            for r in 0..n {
                for c in 0..n {
                    let x = img.at(5 + c, 3 + r) as f64;
                    s1 += x;
                    s2 += x * x;
                }
            }
            let nn = (n * n) as f64;
            let var = s2 / nn - (s1 / nn).powi(2);
            assert!((va - var).abs() < 1e-4 * var, "n {n}: {va} vs {var}");
            assert!(((mean as f64) - s1 / nn).abs() < 1e-4 * (s1 / nn));
            assert_eq!(va.to_bits(), vs.to_bits(), "in-place statistics must equal the copy's");
            assert_eq!(va.to_bits(), vp.to_bits());
            assert!(a.iter().map(|x| *x as f64).sum::<f64>().abs() < 1e-2 * nn);
            // periodic padding: element (r, c) is window ((r - m) mod n, (c - m) mod n)
            let m = 4.min(n);
            let bw = n + 2 * m;
            for r in 0..bw {
                for c in 0..bw {
                    let (wr, wc) = ((r + n - m) % n, (c + n - m) % n);
                    assert_eq!(p[r * bw + c].to_bits(), a[wr * n + wc].to_bits());
                }
            }
        }
    }
}
