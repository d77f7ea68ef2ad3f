//! Deterministic data parallelism of the gas step: vector kernels split in
//! fixed chunks of [`CHUNK`] cells whose partial results are combined in
//! chunk order, and the block partition of a Gauss-Seidel sweep
//! ([`Blocks`]). The split depends only on the vector length, never on the
//! number of threads, so every result is bit-identical for any thread count
//! (`docs/gas.md`, Speed).

use rayon::prelude::*;

/// Cells per chunk of a parallel vector kernel (and of its partial sums).
pub const CHUNK: usize = 2048;
/// Vectors shorter than this run sequentially (same chunks, same sums).
pub const PAR_MIN: usize = 4096;
/// Number of blocks of a block-coloured Gauss-Seidel sweep on a level of at
/// least [`PAR_MIN`] cells: four of each parity, so two or four threads
/// share each parity's blocks evenly.
pub const GS_BLOCKS: usize = 8;

/// Sum of `a[i] b[i]` in four interleaved partial sums ((s0 + s1) + (s2 +
/// s3)), the tail added last: one chunk of [`dot`].
#[inline]
pub fn dot_chunk(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0f64; 4];
    let n4 = a.len() / 4 * 4;
    for i in (0..n4).step_by(4) {
        s[0] += a[i] * b[i];
        s[1] += a[i + 1] * b[i + 1];
        s[2] += a[i + 2] * b[i + 2];
        s[3] += a[i + 3] * b[i + 3];
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for i in n4..a.len() {
        t += a[i] * b[i];
    }
    t
}

/// a . b: [`dot_chunk`] per chunk of [`CHUNK`], chunks summed in order.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    sum_chunks(a.len(), |r| dot_chunk(&a[r.clone()], &b[r]))
}

/// Sum over the chunks of 0..n of `f(chunk range)`, in chunk order; the
/// chunks run in parallel when n >= [`PAR_MIN`].
pub fn sum_chunks(n: usize, f: impl Fn(std::ops::Range<usize>) -> f64 + Sync) -> f64 {
    let nch = n.div_ceil(CHUNK);
    let range = |k: usize| k * CHUNK..((k + 1) * CHUNK).min(n);
    if n < PAR_MIN {
        return (0..nch).map(range).map(&f).fold(0.0, |s, v| s + v);
    }
    let parts: Vec<f64> = (0..nch).into_par_iter().map(|k| f(range(k))).collect();
    parts.into_iter().fold(0.0, |s, v| s + v)
}

/// Run `f(offset, chunk)` over the chunks of [`CHUNK`] of `x`, in parallel
/// when it has at least [`PAR_MIN`] elements.
pub fn for_chunks<T: Send>(x: &mut [T], f: impl Fn(usize, &mut [T]) + Sync) {
    if x.len() < PAR_MIN {
        for (k, ch) in x.chunks_mut(CHUNK).enumerate() {
            f(k * CHUNK, ch);
        }
    } else {
        x.par_chunks_mut(CHUNK).enumerate().for_each(|(k, ch)| f(k * CHUNK, ch));
    }
}

/// [`for_chunks`] with a partial sum per chunk, summed in chunk order.
pub fn for_chunks_sum<T: Send>(x: &mut [T], f: impl Fn(usize, &mut [T]) -> f64 + Sync) -> f64 {
    if x.len() < PAR_MIN {
        return x.chunks_mut(CHUNK).enumerate().map(|(k, ch)| f(k * CHUNK, ch)).fold(0.0, |s, v| s + v);
    }
    let parts: Vec<f64> = x.par_chunks_mut(CHUNK).enumerate().map(|(k, ch)| f(k * CHUNK, ch)).collect();
    parts.into_iter().fold(0.0, |s, v| s + v)
}

/// [`for_chunks_sum`] over two vectors of the same length, chunk by chunk.
pub fn for_chunks2_sum<T: Send>(x: &mut [T], y: &mut [T], f: impl Fn(usize, &mut [T], &mut [T]) -> f64 + Sync) -> f64 {
    debug_assert_eq!(x.len(), y.len());
    if x.len() < PAR_MIN {
        return x.chunks_mut(CHUNK).zip(y.chunks_mut(CHUNK)).enumerate().map(|(k, (a, b))| f(k * CHUNK, a, b)).fold(0.0, |s, v| s + v);
    }
    let parts: Vec<f64> = x.par_chunks_mut(CHUNK).zip(y.par_chunks_mut(CHUNK)).enumerate().map(|(k, (a, b))| f(k * CHUNK, a, b)).collect();
    parts.into_iter().fold(0.0, |s, v| s + v)
}

/// A raw pointer into a vector shared by the tasks of one parallel sweep
/// whose writes go to disjoint elements and whose reads never touch an
/// element another task writes in the same sweep (the caller's contract).
#[derive(Clone, Copy)]
pub struct Shared(*mut f64);
// SAFETY: see the type's comment.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

impl Shared {
    pub fn new(x: &mut [f64]) -> Self {
        Shared(x.as_mut_ptr())
    }
    /// The pointer (a method, so closures capture the `Sync` wrapper).
    #[inline]
    pub fn ptr(self) -> *mut f64 {
        self.0
    }
}

/// Contiguous cell ranges of one level for a block-coloured Gauss-Seidel
/// sweep: the blocks of even index are swept (in parallel) before those of
/// odd index, each block in cell order. That is one Gauss-Seidel sweep in
/// the fixed cell order "even blocks, then odd blocks" (and its reverse for
/// the backward sweep, its adjoint), valid only when no two blocks of the
/// same parity are coupled: [`Blocks::build`] checks that on the matrix and
/// otherwise keeps one block (the sequential lexicographic sweep).
#[derive(Debug, Clone, Default)]
pub struct Blocks {
    /// Block b is `bounds[b]..bounds[b + 1]`.
    pub bounds: Vec<usize>,
}

impl Blocks {
    /// Partition of the matrix with neighbour table `nbr` and couplings
    /// `off` (a coupling is a nonzero `off` to another cell).
    pub fn build(&mut self, nbr: &[[u32; 6]], off: &[[f64; 6]]) {
        self.partition(nbr.len(), |bl| {
            (0..bl.count()).all(|b| {
                let r = bl.range(b);
                r.clone().all(|c| (0..6).all(|k| off[c][k] == 0.0 || bl.allowed(b, &r, nbr[c][k] as usize)))
            })
        });
    }

    /// [`GS_BLOCKS`] equal blocks of 0..n when n >= [`PAR_MIN`] and
    /// `valid` accepts them (no two blocks of the same parity coupled),
    /// else one block.
    pub fn partition(&mut self, n: usize, valid: impl FnOnce(&Self) -> bool) {
        let nb = if n >= PAR_MIN { GS_BLOCKS } else { 1 };
        self.bounds.clear();
        self.bounds.extend((0..=nb).map(|b| b * n / nb));
        if nb > 1 && !valid(self) {
            self.bounds.clear();
            self.bounds.extend([0, n]);
        }
    }

    /// Whether a row of block b (range `r`) may read position j during a
    /// parallel pass: j is in the block itself or in a block of the other
    /// parity.
    #[inline]
    pub fn allowed(&self, b: usize, r: &std::ops::Range<usize>, j: usize) -> bool {
        r.contains(&j) || (self.block_of(j) + b) % 2 == 1
    }

    /// The block holding position j (the last block for j past the end).
    pub fn block_of(&self, j: usize) -> usize {
        (self.bounds.partition_point(|&s| s <= j) - 1).min(self.count() - 1)
    }

    pub fn count(&self) -> usize {
        self.bounds.len().saturating_sub(1)
    }

    pub fn range(&self, b: usize) -> std::ops::Range<usize> {
        self.bounds[b]..self.bounds[b + 1]
    }

    /// Run `f(block range)` for the blocks of one parity, in parallel.
    pub fn for_parity(&self, parity: usize, f: impl Fn(std::ops::Range<usize>) + Sync) {
        (parity..self.count()).into_par_iter().step_by(2).for_each(|b| f(self.range(b)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunked_dot_is_the_sum_of_products_for_any_length() {
        for n in [0usize, 3, 2047, 2048, 5000, 9001] {
            let a: Vec<f64> = (0..n).map(|i| 1.0 + (i % 7) as f64).collect();
            let b: Vec<f64> = (0..n).map(|i| 2.0 - (i % 3) as f64).collect();
            // Small integers: every partial sum is exact.
            let exact: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert_eq!(dot(&a, &b), exact, "n = {n}");
        }
    }

    #[test]
    fn blocks_fall_back_to_one_when_same_parity_blocks_couple() {
        let n = 8192;
        // 1-D chain: only neighbouring blocks couple.
        let mut nbr: Vec<[u32; 6]> = (0..n).map(|c| [c as u32; 6]).collect();
        let mut off = vec![[0.0; 6]; n];
        for c in 1..n {
            nbr[c][0] = c as u32 - 1;
            off[c][0] = 1.0;
        }
        let mut b = Blocks::default();
        b.build(&nbr, &off);
        assert_eq!(b.count(), GS_BLOCKS);
        // A periodic wrap from the last cell to the first couples blocks
        // 7 and 0 (odd, even): still allowed; a link from block 0 to block 2 is not.
        nbr[n - 1][1] = 0;
        off[n - 1][1] = 1.0;
        b.build(&nbr, &off);
        assert_eq!(b.count(), GS_BLOCKS);
        nbr[0][1] = (2 * n / GS_BLOCKS) as u32;
        off[0][1] = 1.0;
        b.build(&nbr, &off);
        assert_eq!(b.count(), 1);
    }
}
