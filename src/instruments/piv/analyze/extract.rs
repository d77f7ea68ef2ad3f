//! AVX2 kernels of the window extraction in `analyze` (copy, mean,
//! centring, sum of squares). Each kernel does exactly the operations of
//! the portable code in the same order: the sums go into four 8-lane
//! accumulators (chunk c of a row into accumulator c mod 4, element-wise
//! `a = a + x` / `a = a + x * x`, no fused multiply-add) combined as
//! `Acc::sum` does; centring is element-wise. So the values are
//! bit-identical to the portable path on any CPU and for any thread count.
//!
//! Leaf functions over raw slices only (no closures, no generic helpers
//! inlined across the target-feature boundary): session 3 saw a crash with a
//! `#[target_feature]` wrapper around generic inlined code (docs/piv.md).

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// `Acc::sum` of four accumulators (tail 0).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn combine(a: [__m256; 4]) -> f32 {
    let s = _mm256_add_ps(_mm256_add_ps(a[0], a[1]), _mm256_add_ps(a[2], a[3]));
    let mut l = [0f32; 8];
    _mm256_storeu_ps(l.as_mut_ptr(), s);
    (((l[0] + l[4]) + (l[2] + l[6])) + ((l[1] + l[5]) + (l[3] + l[7]))) + 0.0
}

/// Add the `ch` 8-element chunks at `p` into `acc` (chunk c -> acc[c % 4]),
/// squared first when `sq`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn add_chunks(acc: &mut [__m256; 4], p: *const f32, ch: usize, sq: bool) {
    let mut c = 0;
    while c < ch {
        for u in 0..4 {
            if c + u < ch {
                let x = _mm256_loadu_ps(p.add((c + u) * 8));
                let x = if sq { _mm256_mul_ps(x, x) } else { x };
                acc[u] = _mm256_add_ps(acc[u], x);
            }
        }
        c += 4;
    }
}

/// Window n x n (n % 8 == 0) of `data` (row stride `stride`) at top-left
/// (x0, y0), fully inside: copied into `out`, mean subtracted; returns the
/// variance (sum of squares / n^2). Same values as `analyze::extract`.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn extract_inside(data: &[f32], stride: usize, x0: usize, y0: usize, n: usize, out: &mut [f32]) -> f64 {
    assert!(n % 8 == 0 && n > 0 && out.len() >= n * n && x0 + n <= stride && (y0 + n - 1) * stride + x0 + n <= data.len());
    let ch = n / 8;
    let sp = data.as_ptr();
    let op = out.as_mut_ptr();
    let mut acc = [_mm256_setzero_ps(); 4];
    for r in 0..n {
        // SAFETY (all pointer offsets): row y0 + r, columns x0..x0 + n of
        // data, row r of out: inside the asserted lengths
        let s = sp.add((y0 + r) * stride + x0);
        let o = op.add(r * n);
        let mut c = 0;
        while c < ch {
            for u in 0..4 {
                if c + u < ch {
                    let x = _mm256_loadu_ps(s.add((c + u) * 8));
                    _mm256_storeu_ps(o.add((c + u) * 8), x);
                    acc[u] = _mm256_add_ps(acc[u], x);
                }
            }
            c += 4;
        }
    }
    let mean = combine(acc) / (n * n) as f32;
    let mv = _mm256_set1_ps(mean);
    let mut sq = [_mm256_setzero_ps(); 4];
    for r in 0..n {
        let o = op.add(r * n);
        for c in 0..ch {
            let x = _mm256_sub_ps(_mm256_loadu_ps(o.add(c * 8)), mv);
            _mm256_storeu_ps(o.add(c * 8), x);
        }
        add_chunks(&mut sq, o, ch, true);
    }
    combine(sq) as f64 / (n * n) as f64
}

/// `analyze::extract_periodic` (n % 8 == 0): the window periodically
/// padded by m into (n + 2m)^2, mean subtracted; returns the variance.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn extract_periodic(data: &[f32], stride: usize, x0: usize, y0: usize, n: usize, m: usize, out: &mut [f32]) -> f64 {
    let bw = n + 2 * m;
    assert!(n % 8 == 0 && n > 0 && m <= n && out.len() >= bw * bw && x0 + n <= stride && (y0 + n - 1) * stride + x0 + n <= data.len());
    let ch = n / 8;
    let sp = data.as_ptr();
    let op = out.as_mut_ptr();
    let mut acc = [_mm256_setzero_ps(); 4];
    for r in 0..bw {
        let sr = (r + n - m) % n;
        // SAFETY: source row y0 + sr (< y0 + n), columns x0..x0 + n;
        // destination row r < bw, columns 0..bw
        let s = sp.add((y0 + sr) * stride + x0);
        let d = op.add(r * bw);
        for i in 0..m {
            *d.add(i) = *s.add(n - m + i);
            *d.add(m + n + i) = *s.add(i);
        }
        // one load per chunk: stored, and summed in the window proper
        let inner = r >= m && r < m + n;
        let mut c = 0;
        while c < ch {
            for u in 0..4 {
                if c + u < ch {
                    let x = _mm256_loadu_ps(s.add((c + u) * 8));
                    _mm256_storeu_ps(d.add(m + (c + u) * 8), x);
                    if inner {
                        acc[u] = _mm256_add_ps(acc[u], x);
                    }
                }
            }
            c += 4;
        }
    }
    let mean = combine(acc) / (n * n) as f32;
    let mv = _mm256_set1_ps(mean);
    let tot = bw * bw;
    let mut i = 0;
    while i + 8 <= tot {
        let p = op.add(i);
        _mm256_storeu_ps(p, _mm256_sub_ps(_mm256_loadu_ps(p), mv));
        i += 8;
    }
    while i < tot {
        *op.add(i) -= mean;
        i += 1;
    }
    let mut sq = [_mm256_setzero_ps(); 4];
    for r in m..m + n {
        add_chunks(&mut sq, op.add(r * bw + m), ch, true);
    }
    combine(sq) as f64 / (n * n) as f64
}

/// Mean and variance of the window n x n (n % 8 == 0) at (x0, y0), fully
/// inside, without copying it: the same sums as [`extract_inside`] (the
/// centred values x - mean computed on the fly), so the same (mean, var).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn stats_inside(data: &[f32], stride: usize, x0: usize, y0: usize, n: usize) -> (f32, f64) {
    assert!(n % 8 == 0 && n > 0 && x0 + n <= stride && (y0 + n - 1) * stride + x0 + n <= data.len());
    let ch = n / 8;
    let sp = data.as_ptr();
    let mut acc = [_mm256_setzero_ps(); 4];
    for r in 0..n {
        // SAFETY: row y0 + r, columns x0..x0 + n: inside the asserted length
        add_chunks(&mut acc, sp.add((y0 + r) * stride + x0), ch, false);
    }
    let mean = combine(acc) / (n * n) as f32;
    let mv = _mm256_set1_ps(mean);
    let mut sq = [_mm256_setzero_ps(); 4];
    for r in 0..n {
        let s = sp.add((y0 + r) * stride + x0);
        let mut c = 0;
        while c < ch {
            for u in 0..4 {
                if c + u < ch {
                    let x = _mm256_sub_ps(_mm256_loadu_ps(s.add((c + u) * 8)), mv);
                    sq[u] = _mm256_add_ps(sq[u], _mm256_mul_ps(x, x));
                }
            }
            c += 4;
        }
    }
    (mean, combine(sq) as f64 / (n * n) as f64)
}
