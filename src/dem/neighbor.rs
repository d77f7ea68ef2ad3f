//! Contact detection: a uniform cell list builds a half Verlet list (pairs
//! i < j closer than r_i + r_j + skin), rebuilt when any particle has moved
//! more than skin/2 since the last build. Pair data (contact history, the
//! last pair force) live in CSR rows owned by the lower index; a reverse
//! index lists, for each particle, the pairs where it is the partner.

use crate::dem::contact::{History, PairForce, V3};
use crate::dem::rows::par_rows1;
use rayon::prelude::*;

/// Rows per block of the list search (one partner buffer each).
const BUILD_ROWS: usize = 512;

/// Index distance from which a pair counts as scattered in memory (2048
/// particles of 32-byte position records: 64 KiB, the first-level cache).
pub const FAR_INDEX: u32 = 2048;

#[derive(Debug, Default)]
pub struct NeighborList {
    /// Row offsets, len n + 1: pairs of particle i are `start[i]..start[i+1]`.
    pub start: Vec<u32>,
    /// Partner j (> i) of each pair, ascending within a row.
    pub partner: Vec<u32>,
    /// Tangential contact history of each pair.
    pub hist: Vec<History>,
    /// Force of the last evaluation on the lower-index particle.
    pub out: Vec<PairForce>,
    /// Per pair: 1 when it was in contact in the last evaluation (its `out`
    /// is the force and its history is active), 0 when `out` is zero and the
    /// history cleared; lets the gather skip the zero records without
    /// reading them. Set from the carried histories at a build.
    pub active: Vec<u8>,
    /// Reverse index: pairs where particle j is the partner are
    /// `rev_pair[rev_start[j]..rev_start[j+1]]`, ascending.
    pub rev_start: Vec<u32>,
    pub rev_pair: Vec<u32>,
    /// Positions at the last build, m.
    pub pos_at_build: Vec<V3>,
    /// Skin distance, m.
    pub skin: f64,
    /// Number of builds so far.
    pub builds: u64,
    /// Whether, at the last build, the particles' storage order is far from
    /// their spatial order: more than a quarter of the pairs join particles
    /// [`FAR_INDEX`] or more places apart, so the partners' data lie outside
    /// the nearby cache lines and the force loops prefetch them (no effect
    /// on any result; on an ordered bed the prefetch only costs).
    pub scattered: bool,
    grid: CellGrid,
    // Scratch kept between builds.
    count: Vec<u32>,
    /// Partners found by each block of `BUILD_ROWS` rows (kept between builds).
    block_partners: Vec<Vec<u32>>,
    /// Pairs of each block at least [`FAR_INDEX`] apart in index.
    far: Vec<usize>,
    old_start: Vec<u32>,
    old_partner: Vec<u32>,
    old_hist: Vec<History>,
}

#[derive(Debug, Default)]
struct CellGrid {
    origin: V3,
    inv_size: f64,
    n: [usize; 3],
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    items: Vec<u32>,
    /// (x, y, z, r) of `items[k]` at the last binning, m.
    packed: Vec<[f64; 4]>,
    /// Scratch: the next free slot of each cell while binning.
    fill: Vec<u32>,
}

impl CellGrid {
    fn setup(&mut self, lo: V3, hi: V3, cell: f64) {
        self.origin = lo;
        self.inv_size = 1.0 / cell;
        for k in 0..3 {
            self.n[k] = (((hi[k] - lo[k]) / cell).floor() as usize).max(1);
        }
        // Cells at least `cell` wide: the stencil of 27 covers the cutoff.
        let ncell = self.n[0] * self.n[1] * self.n[2];
        self.cell_start.resize(ncell + 1, 0);
    }

    #[inline]
    fn coord(&self, x: &V3) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            let f = ((x[k] - self.origin[k]) * self.inv_size).floor();
            c[k] = if f <= 0.0 { 0 } else { (f as usize).min(self.n[k] - 1) };
        }
        c
    }

    #[inline]
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.n[1] + c[1]) * self.n[0] + c[0]
    }

    /// Bin the particles: `items` lists them cell by cell (ascending index
    /// within a cell), `packed` holds each listed particle's position and
    /// radius in the same order, so that a search reads contiguous memory.
    fn bin(&mut self, pos: &[V3], radius: &[f64]) {
        let n = pos.len();
        let mut cells = std::mem::take(&mut self.cell_of);
        cells.resize(n, 0);
        cells.par_iter_mut().zip(pos.par_iter()).for_each(|(c, x)| *c = self.index(self.coord(x)) as u32);
        self.cell_of = cells;
        let ncell = self.cell_start.len() - 1;
        self.cell_start.iter_mut().for_each(|c| *c = 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for k in 0..ncell {
            self.cell_start[k + 1] += self.cell_start[k];
        }
        self.items.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.cell_start[..ncell]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.fill[c as usize];
            self.items[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.packed.resize(n, [0.0; 4]);
        let items = &self.items;
        self.packed.par_iter_mut().zip(items.par_iter()).for_each(|(q, &j)| {
            let x = pos[j as usize];
            *q = [x.x, x.y, x.z, radius[j as usize]];
        });
    }

    /// Call `f(k)` for every slot `k` of `items` / `packed` in the 27 cells
    /// around `x` (cells by z, y, x; slots ascending within a cell).
    #[inline]
    fn for_near_slots(&self, x: &V3, mut f: impl FnMut(usize)) {
        let c = self.coord(x);
        let lo = |k: usize| c[k].saturating_sub(1);
        let hi = |k: usize| (c[k] + 1).min(self.n[k] - 1);
        for cz in lo(2)..=hi(2) {
            for cy in lo(1)..=hi(1) {
                let row = (cz * self.n[1] + cy) * self.n[0];
                let s = self.cell_start[row + lo(0)] as usize;
                let e = self.cell_start[row + hi(0) + 1] as usize;
                (s..e).for_each(&mut f);
            }
        }
    }

    /// Call `f(j)` for every particle in the 27 cells around `x`, in the
    /// order of [`Self::for_near_slots`].
    #[inline]
    fn for_near(&self, x: &V3, mut f: impl FnMut(u32)) {
        self.for_near_slots(x, |k| f(self.items[k]));
    }
}

impl NeighborList {
    /// Prepare for a domain bounding box `lo..hi` (m), largest diameter
    /// `d_max`, skin `skin` (m) and `n` particles. Cells are at least
    /// d_max + skin wide, and wide enough that there are no more than about
    /// two cells per particle (a few small particles in a tall vessel would
    /// otherwise need a huge, mostly empty grid).
    pub fn new(lo: V3, hi: V3, d_max: f64, skin: f64, n: usize) -> Self {
        let mut nl = NeighborList { skin, ..Default::default() };
        let volume = (0..3).map(|k| (hi[k] - lo[k]).max(d_max)).product::<f64>();
        let sparse = (volume / (2.0 * n.max(1) as f64)).cbrt();
        nl.grid.setup(lo, hi, (d_max + skin).max(sparse));
        nl
    }

    pub fn pairs(&self) -> usize {
        self.partner.len()
    }

    /// Call `f(j)` for every particle binned, at the last build, in the 27
    /// cells around `x` (point queries: droplet capture, `docs/wet.md`).
    /// Every particle within one [`Self::cell_size`] of `x` per axis, at its
    /// position at the build, is visited.
    pub fn for_near(&self, x: &V3, f: impl FnMut(u32)) {
        if self.builds > 0 {
            self.grid.for_near(x, f);
        }
    }

    /// Width of the binning cells (at least the largest diameter plus the skin), m.
    pub fn cell_size(&self) -> f64 {
        1.0 / self.grid.inv_size
    }

    /// Whether some particle moved more than skin/2 since the last build.
    pub fn needs_rebuild(&self, max_disp_sq: f64) -> bool {
        self.builds == 0 || max_disp_sq > 0.25 * self.skin * self.skin
    }

    /// One search over the binned particles: for every particle i, the
    /// partners j > i closer than r_i + r_j + skin, ascending, into
    /// `block_partners` (one buffer per block of [`BUILD_ROWS`] rows, so the
    /// rows come out in order whatever the thread count) and their number
    /// into `count`.
    fn find_partners(&mut self, pos: &[V3], radius: &[f64]) {
        let n = pos.len();
        let grid = &self.grid;
        let skin = self.skin;
        self.count.resize(n, 0);
        let blocks = n.div_ceil(BUILD_ROWS);
        self.block_partners.resize_with(blocks, Vec::new);
        self.block_partners.truncate(blocks);
        self.far.resize(blocks, 0);
        let bufs = self.block_partners.par_iter_mut().zip(self.far.par_iter_mut());
        self.count.par_chunks_mut(BUILD_ROWS).zip(bufs).enumerate().for_each(|(b, (counts, (row_buf, far)))| {
            row_buf.clear();
            *far = 0;
            for (k, c) in counts.iter_mut().enumerate() {
                let i = b * BUILD_ROWS + k;
                let (xi, ri) = (pos[i], radius[i]);
                let first = row_buf.len();
                grid.for_near_slots(&xi, |slot| {
                    let j = grid.items[slot];
                    if j as usize > i {
                        let q = &grid.packed[slot];
                        let (dx, dy, dz) = (q[0] - xi.x, q[1] - xi.y, q[2] - xi.z);
                        // The sum in the order (r_i + r_j) + skin.
                        let c = ri + q[3] + skin;
                        if dx * dx + dy * dy + dz * dz < c * c {
                            row_buf.push(j);
                        }
                    }
                });
                let row = &mut row_buf[first..];
                row.sort_unstable();
                *far += row.len() - row.partition_point(|&j| (j as usize) < i + FAR_INDEX as usize);
                *c = row.len() as u32;
            }
        });
    }

    /// Rebuild the list for `pos`/`radius`, carrying contact histories of
    /// pairs that stay listed.
    pub fn build(&mut self, pos: &[V3], radius: &[f64]) {
        let n = pos.len();
        self.grid.bin(pos, radius);
        self.find_partners(pos, radius);
        // Keep the old rows for the history merge.
        std::mem::swap(&mut self.start, &mut self.old_start);
        std::mem::swap(&mut self.partner, &mut self.old_partner);
        std::mem::swap(&mut self.hist, &mut self.old_hist);
        self.start.clear();
        self.start.reserve(n + 1);
        self.start.push(0);
        let mut acc = 0u32;
        for &c in &self.count {
            acc += c;
            self.start.push(acc);
        }
        let npairs = acc as usize;
        self.partner.clear();
        self.partner.reserve(npairs);
        for block in &self.block_partners {
            self.partner.extend_from_slice(block);
        }
        let far: usize = self.far.iter().sum();
        self.scattered = 4 * far > npairs;
        // Carry histories: merge old and new rows (both ascending).
        self.hist.clear();
        self.hist.resize(npairs, History::default());
        let have_old = self.old_start.len() == n + 1;
        let (os, op, oh) = (&self.old_start, &self.old_partner, &self.old_hist);
        let (ns, np) = (&self.start, &self.partner);
        if have_old {
            par_rows1(ns, 0, n, &mut self.hist, &|i, row: &mut [History]| {
                let new = &np[ns[i] as usize..ns[i + 1] as usize];
                let (o0, o1) = (os[i] as usize, os[i + 1] as usize);
                let old = &op[o0..o1];
                let (mut a, mut b) = (0, 0);
                while a < new.len() && b < old.len() {
                    match new[a].cmp(&old[b]) {
                        std::cmp::Ordering::Less => a += 1,
                        std::cmp::Ordering::Greater => b += 1,
                        std::cmp::Ordering::Equal => {
                            row[a] = oh[o0 + b];
                            a += 1;
                            b += 1;
                        }
                    }
                }
            });
        }
        self.out.clear();
        self.out.resize(npairs, PairForce::default());
        // `active` marks the pairs whose history is active (the pair loop
        // clears the history of a pair that leaves contact by this flag).
        self.active.clear();
        self.active.extend(self.hist.iter().map(|h| h.is_active() as u8));
        // Reverse index, in ascending pair order.
        self.rev_start.clear();
        self.rev_start.resize(n + 1, 0);
        for &j in &self.partner {
            self.rev_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            self.rev_start[k + 1] += self.rev_start[k];
        }
        self.rev_pair.resize(npairs, 0);
        let mut fill: Vec<u32> = self.rev_start[..n].to_vec();
        for (p, &j) in self.partner.iter().enumerate() {
            let slot = &mut fill[j as usize];
            self.rev_pair[*slot as usize] = p as u32;
            *slot += 1;
        }
        self.pos_at_build.clear();
        self.pos_at_build.extend_from_slice(pos);
        self.builds += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A seeded polydisperse cloud (radii 0.7-1.6 mm) in a 40 x 30 x 50 mm
    /// box, dense enough that each particle has a few partners; more
    /// particles than one search block, so several blocks fill the list.
    fn cloud(n: usize, seed: u64) -> (Vec<V3>, Vec<f64>) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let pos = (0..n).map(|_| V3::new(rng.random_range(0.0..0.04), rng.random_range(0.0..0.03), rng.random_range(0.0..0.05))).collect();
        let radius = (0..n).map(|_| rng.random_range(0.7e-3..1.6e-3)).collect();
        (pos, radius)
    }

    fn list(pos: &[V3], radius: &[f64], skin: f64, threads: usize) -> NeighborList {
        let d_max = 2.0 * radius.iter().cloned().fold(0.0, f64::max);
        let mut nl = NeighborList::new(V3::zeros(), V3::new(0.04, 0.03, 0.05), d_max, skin, pos.len());
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| nl.build(pos, radius));
        nl
    }

    #[test]
    fn the_list_holds_exactly_the_pairs_within_the_cutoff_for_any_thread_count() {
        let n = 3000;
        let (pos, radius) = cloud(n, 11);
        let skin = 0.37e-3;
        let nl = list(&pos, &radius, skin, 1);
        // Brute force over all pairs i < j.
        let mut want = vec![Vec::new(); n];
        for i in 0..n {
            for j in i + 1..n {
                let c = radius[i] + radius[j] + skin;
                if (pos[j] - pos[i]).norm_squared() < c * c {
                    want[i].push(j as u32);
                }
            }
        }
        assert!(nl.pairs() > n, "too sparse to test: {} pairs", nl.pairs());
        for (i, w) in want.iter().enumerate() {
            assert_eq!(&nl.partner[nl.start[i] as usize..nl.start[i + 1] as usize], &w[..], "row {i}");
        }
        // The reverse index lists every pair once, under its partner.
        let mut seen = vec![0u8; nl.pairs()];
        for j in 0..n {
            for &p in &nl.rev_pair[nl.rev_start[j] as usize..nl.rev_start[j + 1] as usize] {
                assert_eq!(nl.partner[p as usize] as usize, j);
                seen[p as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
        for threads in [2, 3] {
            let other = list(&pos, &radius, skin, threads);
            assert_eq!((&other.start, &other.partner, &other.rev_pair), (&nl.start, &nl.partner, &nl.rev_pair), "{threads} threads");
        }
    }

    #[test]
    fn a_rebuild_carries_the_histories_of_the_pairs_that_stay() {
        let n = 1300;
        let (mut pos, radius) = cloud(n, 12);
        let d_max = 2.0 * radius.iter().cloned().fold(0.0, f64::max);
        let mut nl = NeighborList::new(V3::zeros(), V3::new(0.04, 0.03, 0.05), d_max, 0.3e-3, n);
        nl.build(&pos, &radius);
        // Tag every pair's history with its (i, j).
        let tag = |i: usize, j: u32| History { spring: V3::new(i as f64, j as f64, 1.0), normal: V3::new(0.0, 0.0, 1.0) };
        for i in 0..n {
            for p in nl.start[i] as usize..nl.start[i + 1] as usize {
                nl.hist[p] = tag(i, nl.partner[p]);
            }
        }
        let old: std::collections::HashSet<(usize, u32)> =
            (0..n).flat_map(|i| nl.partner[nl.start[i] as usize..nl.start[i + 1] as usize].iter().map(move |&j| (i, j))).collect();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(13);
        for x in pos.iter_mut() {
            *x += V3::new(rng.random_range(-4e-4..4e-4), rng.random_range(-4e-4..4e-4), rng.random_range(-4e-4..4e-4));
        }
        nl.build(&pos, &radius);
        let (mut kept, mut new) = (0, 0);
        for i in 0..n {
            for p in nl.start[i] as usize..nl.start[i + 1] as usize {
                let j = nl.partner[p];
                if old.contains(&(i, j)) {
                    assert_eq!(nl.hist[p], tag(i, j), "pair ({i}, {j})");
                    assert_eq!(nl.active[p], 1);
                    kept += 1;
                } else {
                    assert_eq!(nl.hist[p], History::default(), "new pair ({i}, {j})");
                    assert_eq!(nl.active[p], 0);
                    new += 1;
                }
            }
        }
        assert!(kept > 100 && new > 100, "kept {kept}, new {new}");
    }

    #[test]
    fn a_list_is_scattered_when_the_storage_order_is_far_from_the_spatial_one() {
        let n = 20_000;
        let (pos, radius) = cloud(n, 14);
        assert!(list(&pos, &radius, 0.3e-3, 1).scattered, "random order");
        // The same particles stored along z: partners within a few layers.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| pos[a].z.total_cmp(&pos[b].z));
        let (p2, r2): (Vec<V3>, Vec<f64>) = order.iter().map(|&k| (pos[k], radius[k])).unzip();
        let sorted = list(&p2, &r2, 0.3e-3, 1);
        assert!(!sorted.scattered, "sorted along z");
    }
}
