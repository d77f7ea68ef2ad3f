//! Parallel loops over the rows of a compressed-row (CSR) layout: particle i
//! owns entries `start[i]..start[i+1]` of the per-pair arrays. The work is
//! split recursively by particle ranges (rayon::join), so every row is
//! handled by exactly one task, nothing is allocated, and the result is the
//! same for any thread count (reductions are order-independent: max with a
//! fixed tie-break).

/// Rows per sequential leaf task.
pub const GRAIN: usize = 512;

/// A worst case found by a loop: a value and the index pair it belongs to.
/// Combining keeps the larger value, ties broken by the smaller indices, so
/// the outcome does not depend on how the work was split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Worst {
    pub value: f64,
    pub a: u32,
    pub b: u32,
}

impl Worst {
    pub const NONE: Worst = Worst { value: f64::NEG_INFINITY, a: u32::MAX, b: u32::MAX };

    #[inline]
    pub fn max(self, o: Worst) -> Worst {
        if o.value > self.value {
            o
        } else if o.value < self.value || o.value == f64::NEG_INFINITY {
            self
        } else if (o.a, o.b) < (self.a, self.b) {
            o
        } else {
            self
        }
    }
}

/// Run `f(i, row_a, row_b)` for every row `i` in `lo..hi`, where `a` and `b`
/// are the slices of two per-pair arrays holding exactly rows `lo..hi`; row
/// results are combined with `combine` in a fixed tree.
#[allow(clippy::too_many_arguments)] // the slices must be separate borrows
pub fn par_rows2<A: Send, B: Send, R: Send + Sync + Copy, F, G>(
    start: &[u32],
    lo: usize,
    hi: usize,
    a: &mut [A],
    b: &mut [B],
    identity: R,
    f: &F,
    combine: &G,
) -> R
where
    F: Fn(usize, &mut [A], &mut [B]) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
{
    if hi - lo <= GRAIN {
        let base = start[lo] as usize;
        let mut acc = identity;
        for i in lo..hi {
            let s = start[i] as usize - base;
            let e = start[i + 1] as usize - base;
            acc = combine(acc, f(i, &mut a[s..e], &mut b[s..e]));
        }
        return acc;
    }
    let mid = (lo + hi) / 2;
    let split = (start[mid] - start[lo]) as usize;
    let (a0, a1) = a.split_at_mut(split);
    let (b0, b1) = b.split_at_mut(split);
    let (w0, w1) = rayon::join(|| par_rows2(start, lo, mid, a0, b0, identity, f, combine), || par_rows2(start, mid, hi, a1, b1, identity, f, combine));
    combine(w0, w1)
}

/// Same as [`par_rows2`] for three per-pair arrays.
#[allow(clippy::too_many_arguments)]
pub fn par_rows3<A: Send, B: Send, C: Send, R: Send + Sync + Copy, F, G>(
    start: &[u32],
    lo: usize,
    hi: usize,
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    identity: R,
    f: &F,
    combine: &G,
) -> R
where
    F: Fn(usize, &mut [A], &mut [B], &mut [C]) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
{
    if hi - lo <= GRAIN {
        let base = start[lo] as usize;
        let mut acc = identity;
        for i in lo..hi {
            let s = start[i] as usize - base;
            let e = start[i + 1] as usize - base;
            acc = combine(acc, f(i, &mut a[s..e], &mut b[s..e], &mut c[s..e]));
        }
        return acc;
    }
    let mid = (lo + hi) / 2;
    let split = (start[mid] - start[lo]) as usize;
    let (a0, a1) = a.split_at_mut(split);
    let (b0, b1) = b.split_at_mut(split);
    let (c0, c1) = c.split_at_mut(split);
    let (w0, w1) = rayon::join(|| par_rows3(start, lo, mid, a0, b0, c0, identity, f, combine), || par_rows3(start, mid, hi, a1, b1, c1, identity, f, combine));
    combine(w0, w1)
}

/// Same as [`par_rows2`] for one per-row array.
pub fn par_rows1<A: Send, F>(start: &[u32], lo: usize, hi: usize, a: &mut [A], f: &F)
where
    F: Fn(usize, &mut [A]) + Sync,
{
    if hi - lo <= GRAIN {
        let base = start[lo] as usize;
        for i in lo..hi {
            let s = start[i] as usize - base;
            let e = start[i + 1] as usize - base;
            f(i, &mut a[s..e]);
        }
        return;
    }
    let mid = (lo + hi) / 2;
    let split = (start[mid] - start[lo]) as usize;
    let (a0, a1) = a.split_at_mut(split);
    rayon::join(|| par_rows1(start, lo, mid, a0, f), || par_rows1(start, mid, hi, a1, f));
}

/// Run `f(lo, hi, a, b, c)` on consecutive blocks of particles `lo..hi`,
/// where `a` and `b` hold one entry per particle and `c` holds `cs` entries
/// per particle, and combine the block results with `combine` in a fixed
/// tree (left, right) that depends only on the particle count.
#[allow(clippy::too_many_arguments)] // the slices must be separate borrows
pub fn par_blocks3<A, B, C, R, F, G>(lo: usize, hi: usize, a: &mut [A], b: &mut [B], c: &mut [C], cs: usize, f: &F, combine: &G) -> R
where
    A: Send,
    B: Send,
    C: Send,
    R: Send,
    F: Fn(usize, usize, &mut [A], &mut [B], &mut [C]) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
{
    if hi - lo <= GRAIN {
        return f(lo, hi, a, b, c);
    }
    let mid = (lo + hi) / 2;
    let (a0, a1) = a.split_at_mut(mid - lo);
    let (b0, b1) = b.split_at_mut(mid - lo);
    let (c0, c1) = c.split_at_mut((mid - lo) * cs);
    let (r0, r1) = rayon::join(|| par_blocks3(lo, mid, a0, b0, c0, cs, f, combine), || par_blocks3(mid, hi, a1, b1, c1, cs, f, combine));
    combine(r0, r1)
}
