//! Contact detection: a uniform cell list builds a half Verlet list (pairs
//! i < j closer than r_i + r_j + skin), rebuilt when any particle has moved
//! more than skin/2 since the last build. Pair data (contact history, the
//! last pair force) live in CSR rows owned by the lower index; a reverse
//! index lists, for each particle, the pairs where it is the partner.

use crate::dem::contact::{History, PairForce, V3};
use crate::dem::rows::par_rows1;
use rayon::prelude::*;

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
    grid: CellGrid,
    // Scratch kept between builds.
    count: Vec<u32>,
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

    fn bin(&mut self, pos: &[V3]) {
        let n = pos.len();
        self.cell_of.resize(n, 0);
        let this = &*self;
        let cells: Vec<u32> = pos.par_iter().map(|x| this.index(this.coord(x)) as u32).collect();
        self.cell_of.copy_from_slice(&cells);
        let ncell = self.cell_start.len() - 1;
        self.cell_start.iter_mut().for_each(|c| *c = 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for k in 0..ncell {
            self.cell_start[k + 1] += self.cell_start[k];
        }
        self.items.resize(n, 0);
        let mut fill = self.cell_start[..ncell].to_vec();
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut fill[c as usize];
            self.items[*slot as usize] = i as u32;
            *slot += 1;
        }
    }

    /// Call `f(j)` for every particle in the 27 cells around `x`.
    #[inline]
    fn for_near(&self, x: &V3, mut f: impl FnMut(u32)) {
        let c = self.coord(x);
        let lo = |k: usize| c[k].saturating_sub(1);
        let hi = |k: usize| (c[k] + 1).min(self.n[k] - 1);
        for cz in lo(2)..=hi(2) {
            for cy in lo(1)..=hi(1) {
                let row = (cz * self.n[1] + cy) * self.n[0];
                let s = self.cell_start[row + lo(0)] as usize;
                let e = self.cell_start[row + hi(0) + 1] as usize;
                for &j in &self.items[s..e] {
                    f(j);
                }
            }
        }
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

    /// Rebuild the list for `pos`/`radius`, carrying contact histories of
    /// pairs that stay listed.
    pub fn build(&mut self, pos: &[V3], radius: &[f64]) {
        let n = pos.len();
        self.grid.bin(pos);
        let grid = &self.grid;
        let skin = self.skin;
        let within = |i: usize, j: usize| {
            let c = radius[i] + radius[j] + skin;
            (pos[j] - pos[i]).norm_squared() < c * c
        };
        // Pass 1: count partners j > i.
        self.count.resize(n, 0);
        self.count.par_iter_mut().enumerate().for_each(|(i, c)| {
            let mut k = 0u32;
            grid.for_near(&pos[i], |j| {
                if j as usize > i && within(i, j as usize) {
                    k += 1;
                }
            });
            *c = k;
        });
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
        // Pass 2: fill and sort each row.
        self.partner.clear();
        self.partner.resize(npairs, 0);
        par_rows1(&self.start, 0, n, &mut self.partner, &|i, row: &mut [u32]| {
            let mut k = 0;
            grid.for_near(&pos[i], |j| {
                if j as usize > i && within(i, j as usize) {
                    row[k] = j;
                    k += 1;
                }
            });
            row.sort_unstable();
        });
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
