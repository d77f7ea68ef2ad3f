//! Deterministic parallel particle-to-grid scatter (`docs/model.md`, Coupling: the sums
//! of [2.32] and [2.4]): the particles are split into [`CHUNKS`] fixed
//! chunks, each chunk scatters into its own grid, and the grids are summed
//! per cell in chunk order, so the result is the same for any thread count.
//!
//! The per-chunk pass is a closure that may do per-particle work
//! before scattering (build the kernel, interpolate the gas and evaluate the
//! drag law), so each flow step reads the particle kernels once per stage
//! instead of once for the per-particle work and again for the scatter. The
//! chunk grids are kept between steps and kept all-zero outside the cell
//! range written last (that range is re-zeroed at the start of the next
//! pass), so no pass clears or allocates a whole grid (cells outside a
//! chunk's range would only add +0.0 to a sum that starts at +0.0).

use rayon::prelude::*;

/// Particles are split into this many fixed chunks for the parallel
/// scatter; partial grids are summed in chunk order, so the result does not
/// depend on the thread count.
pub const CHUNKS: usize = 8;

/// Chunk grids kept between passes.
#[derive(Debug, Default)]
pub struct ChunkScatter {
    bufs: Vec<Vec<f64>>,
    /// Per chunk the buffer range (in f64 entries) that may be non-zero.
    dirty: [(usize, usize); CHUNKS],
}

impl ChunkScatter {
    /// Scatter F fields of the particles onto `nc` cells into `outs`.
    ///
    /// `items` holds one entry per particle (per-particle outputs of the
    /// pass); it is cut into the fixed chunks, and `body(first, items,
    /// grid)` is called once per chunk with the index of its first
    /// particle, its items and an all-zero grid of `nc * F` entries (cell c,
    /// field k at `c * F + k`). The body adds its particles' contributions
    /// in particle order and returns the half-open cell range `[lo, hi)` it
    /// wrote (`lo >= hi`: nothing). `outs[k][c]` is then the sum over the
    /// chunks, in chunk order, of field k at cell c.
    pub fn run<const F: usize, T: Send>(
        &mut self,
        nc: usize,
        items: &mut [T],
        body: impl Fn(usize, &mut [T], &mut [f64]) -> (usize, usize) + Sync,
        outs: &mut [Vec<f64>; F],
    ) {
        let n = items.len();
        let chunk = n.div_ceil(CHUNKS).max(1);
        self.bufs.resize_with(CHUNKS, Vec::new);
        let mut ranges = [(0usize, 0usize); CHUNKS];
        self.bufs.par_iter_mut().zip(self.dirty.par_iter_mut()).zip(ranges.par_iter_mut()).zip(items.par_chunks_mut(chunk)).enumerate().for_each(
            |(ch, (((buf, dirty), range), its))| {
                if buf.len() < nc * F {
                    buf.resize(nc * F, 0.0);
                }
                let (a, b) = *dirty;
                if a < b {
                    buf[a..b].iter_mut().for_each(|x| *x = 0.0);
                }
                let (lo, hi) = body(ch * chunk, its, &mut buf[..nc * F]);
                if lo < hi {
                    *dirty = (lo * F, hi * F);
                    *range = (lo, hi);
                } else {
                    *dirty = (0, 0);
                }
            },
        );
        let (bufs, ranges) = (&self.bufs, &ranges);
        // Per field, per cell: chunks added in chunk order.
        outs.par_iter_mut().enumerate().for_each(|(k, o)| {
            o.resize(nc, 0.0);
            o.par_chunks_mut(1024).enumerate().for_each(|(blk, oc)| {
                let c0 = blk * 1024;
                let c1 = c0 + oc.len();
                oc.iter_mut().for_each(|x| *x = 0.0);
                for (buf, &(lo, hi)) in bufs.iter().zip(ranges.iter()) {
                    let (a, b) = (lo.max(c0), hi.min(c1));
                    for c in a..b {
                        oc[c - c0] += buf[c * F + k];
                    }
                }
            });
        });
    }
}
