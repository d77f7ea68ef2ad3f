//! Aggregation multigrid V-cycle as the preconditioner of the pressure CG
//! ([`super::pressure::mgpcg`]).
//!
//! Levels: the fine grid's cells are grouped 2 x 2 x 2 (an axis with one
//! cell is not coarsened) into aggregates, repeatedly, until at most
//! [`COARSEST`] cells are left. Blocked cells belong to no aggregate.
//! Prolongation P is piecewise constant (an aggregate's correction goes to
//! each of its fluid cells) and restriction is P^T; the coarse matrices are
//! the Galerkin products A_c = P^T A P, computed every solve from the
//! current fine matrix. With the 7-point stencil A_c is again a 7-point
//! stencil on the coarse grid: an aggregate's coupling along a direction is
//! the sum of the fine couplings crossing that side, its diagonal the sum of
//! the fine diagonals minus the couplings inside it. Everything the fine
//! matrix carries (compressibility diagonal, Dirichlet outlet rows, zero
//! couplings across walls, inlets and blocked cells, periodic wrap) is
//! inherited through the Galerkin product; A_c is SPD because P has full
//! column rank.
//!
//! One V-cycle from a zero guess: forward Gauss-Seidel pre-smoothing
//! (or, with [`Multigrid::red_black`], multicolour Gauss-Seidel with the
//! colours in ascending order), the residual restricted, the
//! coarse problem solved recursively (densely by Cholesky on the coarsest
//! level), the correction prolonged (scaled by [`OVER_CORRECTION`], the
//! usual remedy for the too-small energy of a piecewise-constant coarse
//! correction) and backward Gauss-Seidel post-smoothing (colours in
//! reverse order). Pre- and post-smoother are each other's adjoints and the
//! scaling is a scalar, so the cycle is a symmetric operator, as CG needs;
//! with exact coarse solves and a convergent smoother it is also positive
//! definite (CG checks r.z > 0 and stops with a diagnosis otherwise).
//! Setup and cycles allocate nothing after the first solve.
//!
//! Red-black option (`gas.pressure_solver = "mgpcg_rb"`): the cells of a level are coloured greedily in
//! index order on the graph of the nonzero couplings, so no two coupled
//! cells share a colour; on the 7-point grid this is the red-black (i+j+k
//! parity) colouring, an odd periodic axis gets a third colour. Within a
//! colour the updates are independent, so a colour sweep runs in parallel
//! on the large levels with the same result for any thread count (each
//! cell's update reads only cells of other colours, in its fixed stencil
//! order). For both smoothers the residual and the restriction are fused
//! into one gather per aggregate (members in ascending order: the
//! summation order of a scatter over the members) and the prolongation is
//! per cell, both parallel on the large levels. Red-black needs more CG
//! iterations than the lexicographic smoother for a cheaper V-cycle; its
//! colour sweeps are the part that can use a second core (`spoutlab bench
//! CASE --gas-solvers` compares them).
use super::par::{Blocks, Shared};
use super::stencil::Stencil;

/// Stop coarsening at this many cells; the coarsest level is solved densely.
pub const COARSEST: usize = 64;
/// Scale of the prolonged coarse correction: plain Galerkin (1) needs the
/// fewest CG iterations on the pseudo-2D case (`spoutlab bench
/// cases/pseudo2d_single_spout.toml --gas-solvers` with other values).
pub const OVER_CORRECTION: f64 = 1.0;
/// Gauss-Seidel sweeps before (forward) and after (backward) the coarse
/// correction, on every level (more sweeps cut iterations but cost more).
pub const SWEEPS: usize = 1;

const NONE: u32 = u32::MAX;
/// Levels with at least this many cells run their colour sweeps, residual
/// and transfers in parallel.
const PAR_MIN: usize = 4096;
/// Cells per parallel task.
const PAR_CHUNK: usize = 1024;

/// Cells grouped by colour: colour k holds `cells[start[k]..start[k+1]]`,
/// ascending.
#[derive(Debug, Clone, Default)]
struct Colouring {
    start: Vec<u32>,
    cells: Vec<u32>,
    /// Per cell its colour (scratch of the greedy colouring).
    of: Vec<u8>,
}

impl Colouring {
    /// Greedy colouring in index order of the coupling graph of `a`.
    fn build(&mut self, a: &Stencil) {
        let n = a.len();
        self.of.clear();
        self.of.resize(n, u8::MAX);
        let mut ncol = 0usize;
        for c in 0..n {
            let mut used = 0u8;
            for k in 0..6 {
                let j = a.nbr[c][k] as usize;
                if j != c && a.off[c][k] != 0.0 && self.of[j] != u8::MAX {
                    used |= 1 << self.of[j];
                }
            }
            let col = used.trailing_ones() as u8; // at most 6 neighbours: < 7
            self.of[c] = col;
            ncol = ncol.max(col as usize + 1);
        }
        self.start.clear();
        self.start.resize(ncol + 1, 0);
        for &col in &self.of {
            self.start[col as usize + 1] += 1;
        }
        for k in 0..ncol {
            self.start[k + 1] += self.start[k];
        }
        self.cells.clear();
        self.cells.resize(n, 0);
        let mut fill: Vec<u32> = self.start[..ncol].to_vec();
        for (c, &col) in self.of.iter().enumerate() {
            self.cells[fill[col as usize] as usize] = c as u32;
            fill[col as usize] += 1;
        }
    }

    fn colours(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    fn colour(&self, k: usize) -> &[u32] {
        &self.cells[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

#[derive(Debug, Clone, Default)]
struct Level {
    /// Matrix of this level (level 0: a copy is not kept, the caller's is used).
    a: Stencil,
    /// Per cell of the finer level: its aggregate on this level, or NONE.
    agg: Vec<u32>,
    /// Per cell of this level: whether it has no fluid member (identity row).
    empty: Vec<bool>,
    x: Vec<f64>,
    b: Vec<f64>,
    /// 1 / diagonal of this level's matrix.
    inv_d: Vec<f64>,
    /// Per cell of this level: its fine member cells, ascending, are
    /// `members[mstart[c]..mstart[c+1]]`.
    mstart: Vec<u32>,
    members: Vec<u32>,
    /// Colours of this level's matrix.
    col: Colouring,
    /// Blocks of the lexicographic smoother on this level.
    blocks: Blocks,
}

impl Level {
    fn placeholder() -> Self {
        Level::default()
    }
}

/// The level hierarchy of one grid (structure fixed; values per solve).
#[derive(Debug, Clone, Default)]
pub struct Multigrid {
    /// Coarse levels 1.. (level 0 is the fine matrix passed to `setup`).
    levels: Vec<Level>,
    /// Dense Cholesky factor (row-major lower triangle) of the coarsest level.
    chol: Vec<f64>,
    /// 1 / diagonal of the fine matrix.
    inv_d0: Vec<f64>,
    /// Colours of the fine matrix.
    col0: Colouring,
    /// Blocks of the lexicographic smoother on the fine matrix.
    blocks0: Blocks,
    /// Residual scratch (lexicographic smoother; any level, sized on use).
    r: Vec<f64>,
    /// Smoother: multicolour (red-black) Gauss-Seidel instead of the
    /// lexicographic forward / backward sweeps.
    rb: bool,
}

impl Multigrid {
    /// Build the aggregation hierarchy of an `n[0] x n[1] x n[2]` grid
    /// (cell index `(k n1 + j) n0 + i`) with the given blocked cells.
    pub fn new(n: [usize; 3], blocked: &[bool]) -> Self {
        let mut levels = Vec::new();
        let mut dims = n;
        let mut fine_excluded: Vec<bool> = blocked.to_vec();
        while dims[0] * dims[1] * dims[2] > COARSEST && dims.iter().any(|&m| m > 1) {
            let cd = dims.map(|m| if m > 1 { m.div_ceil(2) } else { 1 });
            let ncf = dims[0] * dims[1] * dims[2];
            let ncc = cd[0] * cd[1] * cd[2];
            let mut agg = vec![NONE; ncf];
            let mut empty = vec![true; ncc];
            for (c, a) in agg.iter_mut().enumerate() {
                if fine_excluded[c] {
                    continue;
                }
                let i = c % dims[0];
                let j = (c / dims[0]) % dims[1];
                let k = c / (dims[0] * dims[1]);
                // Halve along coarsened axes, keep (0) otherwise.
                let ci = if dims[0] > 1 { i / 2 } else { 0 };
                let cj = if dims[1] > 1 { j / 2 } else { 0 };
                let ck = if dims[2] > 1 { k / 2 } else { 0 };
                let cc = (ck * cd[1] + cj) * cd[0] + ci;
                *a = cc as u32;
                empty[cc] = false;
            }
            let mut mstart = vec![0u32; ncc + 1];
            for &a in &agg {
                if a != NONE {
                    mstart[a as usize + 1] += 1;
                }
            }
            for k in 0..ncc {
                mstart[k + 1] += mstart[k];
            }
            let mut members = vec![0u32; mstart[ncc] as usize];
            let mut fill: Vec<u32> = mstart[..ncc].to_vec();
            for (c, &a) in agg.iter().enumerate() {
                if a != NONE {
                    members[fill[a as usize] as usize] = c as u32;
                    fill[a as usize] += 1;
                }
            }
            levels.push(Level {
                a: Stencil::new(ncc),
                agg,
                empty: empty.clone(),
                x: vec![0.0; ncc],
                b: vec![0.0; ncc],
                inv_d: vec![0.0; ncc],
                mstart,
                members,
                col: Colouring::default(),
                blocks: Blocks::default(),
            });
            fine_excluded = empty;
            dims = cd;
        }
        Multigrid {
            levels,
            chol: Vec::new(),
            inv_d0: vec![0.0; blocked.len()],
            col0: Colouring::default(),
            blocks0: Blocks::default(),
            r: Vec::new(),
            rb: false,
        }
    }

    /// Use the multicolour (red-black) smoother (`true`) or the
    /// lexicographic one (`false`, the default).
    pub fn red_black(mut self, on: bool) -> Self {
        self.rb = on;
        self
    }

    /// Number of levels including the fine one.
    pub fn depth(&self) -> usize {
        self.levels.len() + 1
    }

    /// Blocks of the lexicographic smoother's parallel sweeps on the fine
    /// level (1: sequential; 0 before the first setup or with red-black).
    pub fn fine_blocks(&self) -> usize {
        self.blocks0.count()
    }

    /// Galerkin coarse matrices of the fine matrix `a` and the coarsest
    /// factorisation. Returns false if a coarse matrix is not positive
    /// definite (cannot happen for an SPD `a`; checked anyway).
    pub fn setup(&mut self, a: &Stencil) -> bool {
        self.inv_d0.resize(a.len(), 0.0);
        for (v, d) in self.inv_d0.iter_mut().zip(&a.diag) {
            *v = 1.0 / d;
        }
        if self.rb {
            self.col0.build(a);
        } else {
            self.blocks0.build(&a.nbr, &a.off);
        }
        for l in 0..self.levels.len() {
            let (done, rest) = self.levels.split_at_mut(l);
            let fine: &Stencil = if l == 0 { a } else { &done[l - 1].a };
            let lev = &mut rest[0];
            let ac = &mut lev.a;
            for c in 0..ac.len() {
                ac.diag[c] = if lev.empty[c] { 1.0 } else { 0.0 };
                ac.nbr[c] = [c as u32; 6];
                ac.off[c] = [0.0; 6];
            }
            for c in 0..fine.len() {
                let ca = lev.agg[c];
                if ca == NONE {
                    continue;
                }
                let ca = ca as usize;
                ac.diag[ca] += fine.diag[c];
                for k in 0..6 {
                    let g = fine.off[c][k];
                    let j = fine.nbr[c][k] as usize;
                    if g == 0.0 || j == c {
                        continue;
                    }
                    let cb = lev.agg[j];
                    if cb == NONE {
                        continue;
                    }
                    if cb as usize == ca {
                        ac.diag[ca] -= g;
                    } else {
                        ac.nbr[ca][k] = cb;
                        ac.off[ca][k] += g;
                    }
                }
            }
            for (v, d) in lev.inv_d.iter_mut().zip(&lev.a.diag) {
                *v = 1.0 / d;
            }
            if self.rb {
                lev.col.build(&lev.a);
            } else {
                lev.blocks.build(&lev.a.nbr, &lev.a.off);
            }
        }
        // Dense Cholesky of the coarsest matrix.
        let last: &Stencil = self.levels.last().map(|l| &l.a).unwrap_or(a);
        let m = last.len();
        self.chol.clear();
        self.chol.resize(m * m, 0.0);
        for c in 0..m {
            self.chol[c * m + c] += last.diag[c];
            for k in 0..6 {
                let j = last.nbr[c][k] as usize;
                if j != c {
                    self.chol[c * m + j] -= last.off[c][k];
                }
            }
        }
        let l = &mut self.chol;
        for j in 0..m {
            let mut d = l[j * m + j];
            for k in 0..j {
                d -= l[j * m + k] * l[j * m + k];
            }
            if !(d > 0.0) {
                return false;
            }
            let d = d.sqrt();
            l[j * m + j] = d;
            for i in j + 1..m {
                let mut s = l[i * m + j];
                for k in 0..j {
                    s -= l[i * m + k] * l[j * m + k];
                }
                l[i * m + j] = s / d;
            }
        }
        true
    }

    /// z = M^-1 r: one V-cycle from a zero guess on the fine matrix `a`
    /// (the one given to [`Self::setup`]).
    pub fn apply(&mut self, a: &Stencil, r: &[f64], z: &mut [f64]) {
        z.iter_mut().for_each(|v| *v = 0.0);
        if self.levels.is_empty() {
            self.coarse_solve(r, z);
            return;
        }
        let inv_d0 = std::mem::take(&mut self.inv_d0);
        let col0 = std::mem::take(&mut self.col0);
        let blocks0 = std::mem::take(&mut self.blocks0);
        self.cycle_level(a, &inv_d0, (&col0, &blocks0), r, z, 0);
        self.inv_d0 = inv_d0;
        self.col0 = col0;
        self.blocks0 = blocks0;
    }

    /// V-cycle on level `l` (0 = fine, matrix `a`): solve a x ~= b, x zero on entry.
    #[allow(clippy::too_many_arguments)]
    fn cycle_level(&mut self, a: &Stencil, inv_d: &[f64], (col, blocks): (&Colouring, &Blocks), b: &[f64], x: &mut [f64], l: usize) {
        let (omega, sweeps) = (OVER_CORRECTION, SWEEPS);
        let par = a.len() >= PAR_MIN;
        for _ in 0..sweeps {
            if self.rb {
                for k in 0..col.colours() {
                    sweep_colour(a, inv_d, b, x, col.colour(k), par);
                }
            } else {
                gs_forward(a, inv_d, b, x, blocks);
            }
        }
        let mut lev = std::mem::replace(&mut self.levels[l], Level::placeholder());
        if self.rb || par {
            restrict_residual(a, b, x, &lev.mstart, &lev.members, &mut lev.b, par);
        } else {
            // Residual, then restriction by a scatter in cell order (the
            // cache-friendly sequential form; same sums as the gather).
            let mut r = std::mem::take(&mut self.r);
            r.resize(a.len(), 0.0);
            residual(a, b, x, &mut r);
            lev.b.iter_mut().for_each(|v| *v = 0.0);
            for (c, &ca) in lev.agg.iter().enumerate() {
                if ca != NONE {
                    lev.b[ca as usize] += r[c];
                }
            }
            self.r = r;
        }
        lev.x.iter_mut().for_each(|v| *v = 0.0);
        if l + 1 == self.levels.len() {
            self.coarse_solve(&lev.b, &mut lev.x);
        } else {
            let col_c = std::mem::take(&mut lev.col);
            let blocks_c = std::mem::take(&mut lev.blocks);
            self.cycle_level(&lev.a, &lev.inv_d, (&col_c, &blocks_c), &lev.b, &mut lev.x, l + 1);
            lev.col = col_c;
            lev.blocks = blocks_c;
        }
        {
            let (agg, xc) = (&lev.agg, &lev.x);
            let prolong = |(xf, &ca): (&mut f64, &u32)| {
                if ca != NONE {
                    *xf += omega * xc[ca as usize];
                }
            };
            if par {
                use rayon::prelude::*;
                x.par_iter_mut().zip(agg.par_iter()).with_min_len(PAR_CHUNK).for_each(prolong);
            } else {
                x.iter_mut().zip(agg.iter()).for_each(prolong);
            }
        }
        self.levels[l] = lev;
        for _ in 0..sweeps {
            if self.rb {
                for k in (0..col.colours()).rev() {
                    sweep_colour(a, inv_d, b, x, col.colour(k), par);
                }
            } else {
                gs_backward(a, inv_d, b, x, blocks);
            }
        }
    }

    fn coarse_solve(&self, b: &[f64], x: &mut [f64]) {
        let m = b.len();
        let l = &self.chol;
        for i in 0..m {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i * m + k] * x[k];
            }
            x[i] = s / l[i * m + i];
        }
        for i in (0..m).rev() {
            let mut s = x[i];
            for k in i + 1..m {
                s -= l[k * m + i] * x[k];
            }
            x[i] = s / l[i * m + i];
        }
    }
}

#[inline]
fn row_sum(a: &Stencil, x: &[f64], c: usize) -> f64 {
    let nb = &a.nbr[c];
    let g = &a.off[c];
    let mut s = 0.0;
    for k in 0..6 {
        s += g[k] * x[nb[k] as usize];
    }
    s
}

fn residual(a: &Stencil, b: &[f64], x: &[f64], r: &mut [f64]) {
    for c in 0..a.len() {
        r[c] = b[c] - (a.diag[c] * x[c] - row_sum(a, x, c));
    }
}

/// One Gauss-Seidel update x_c = (b_c + sum_k off_k x_nb(k)) / diag_c with
/// the coupling `last` (the neighbour updated just before, -x in a forward
/// and +x in a backward sweep) added last: the sweep is a chain of
/// dependent updates through that neighbour, and adding it last keeps only
/// one multiply, one add and the scaling on the chain (the other five
/// products and b_c are summed while the previous cell is computed).
/// Same equations as [`row_sum`]; only the rounding order differs.
#[inline(always)]
fn gs_update(a: &Stencil, inv_d: &[f64], b: &[f64], x: impl Fn(usize) -> f64, c: usize, last: usize) -> f64 {
    let nb = &a.nbr[c];
    let g = &a.off[c];
    let mut s = b[c];
    for k in 0..6 {
        if k != last {
            s += g[k] * x(nb[k] as usize);
        }
    }
    (s + g[last] * x(nb[last] as usize)) * inv_d[c]
}

/// One Gauss-Seidel update of cell c through a [`Shared`] pointer: the
/// parallel form of `x[c] = gs_update(..)`.
///
/// SAFETY (caller): c and every neighbour index are < x's length (stencil
/// indices); no other task writes cell c or any cell this row reads during
/// the pass.
#[inline(always)]
unsafe fn gs_update_shared(a: &Stencil, inv_d: &[f64], b: &[f64], x: Shared, c: usize, last: usize) {
    let p = x.ptr();
    let v = gs_update(a, inv_d, b, |j| unsafe { p.add(j).read() }, c, last);
    unsafe { p.add(c).write(v) };
}

/// Forward Gauss-Seidel sweep in the order of `blocks` (even blocks, then
/// odd blocks, each ascending; [`Blocks`]), the blocks of one parity in
/// parallel.
fn gs_forward(a: &Stencil, inv_d: &[f64], b: &[f64], x: &mut [f64], blocks: &Blocks) {
    if blocks.count() <= 1 {
        for c in 0..a.len() {
            x[c] = gs_update(a, inv_d, b, |j| x[j], c, 0);
        }
        return;
    }
    let shared = Shared::new(x);
    for parity in 0..2 {
        blocks.for_parity(parity, |r| {
            for c in r {
                // SAFETY: this task writes only the cells of its block; it
                // reads those and cells of blocks of the other parity, which
                // no task writes during this pass ([`Blocks::build`] checked
                // the couplings).
                unsafe { gs_update_shared(a, inv_d, b, shared, c, 0) };
            }
        });
    }
}

/// Backward Gauss-Seidel sweep: the exact reverse of [`gs_forward`]'s order
/// (odd blocks, then even blocks, each descending), so the two are adjoint.
fn gs_backward(a: &Stencil, inv_d: &[f64], b: &[f64], x: &mut [f64], blocks: &Blocks) {
    if blocks.count() <= 1 {
        for c in (0..a.len()).rev() {
            x[c] = gs_update(a, inv_d, b, |j| x[j], c, 1);
        }
        return;
    }
    let shared = Shared::new(x);
    for parity in [1, 0] {
        blocks.for_parity(parity, |r| {
            for c in r.rev() {
                // SAFETY: as in [`gs_forward`].
                unsafe { gs_update_shared(a, inv_d, b, shared, c, 1) };
            }
        });
    }
}

/// One Gauss-Seidel pass over the cells of one colour: x_c = (b_c + sum
/// off x_nb) / diag. The cells of a colour are not coupled to each other, so
/// the order within the colour (and the split over threads) does not change
/// the result.
fn sweep_colour(a: &Stencil, inv_d: &[f64], b: &[f64], x: &mut [f64], cells: &[u32], par: bool) {
    if !par {
        for &c in cells {
            let c = c as usize;
            x[c] = (b[c] + row_sum(a, x, c)) * inv_d[c];
        }
        return;
    }
    use rayon::prelude::*;
    let n = x.len();
    let shared = Shared::new(x);
    cells.par_chunks(PAR_CHUNK).for_each(|chunk| {
        let p = shared.ptr();
        for &c in chunk {
            let c = c as usize;
            let nb = &a.nbr[c];
            let g = &a.off[c];
            let mut s = 0.0;
            for k in 0..6 {
                let j = nb[k] as usize;
                debug_assert!(j < n);
                // SAFETY: j < n (a stencil index); x_j is of another colour
                // (or the cell itself with coefficient 0, which no other task
                // writes), so nobody writes it during this sweep.
                s += g[k] * unsafe { p.add(j).read() };
            }
            // SAFETY: c < n and only this task writes cell c.
            unsafe { p.add(c).write((b[c] + s) * inv_d[c]) };
        }
    });
}

/// Restriction of the residual: b_c(A) = sum over the fine members c of
/// aggregate A, ascending, of (b - a x)_c.
fn restrict_residual(a: &Stencil, b: &[f64], x: &[f64], mstart: &[u32], members: &[u32], bc: &mut [f64], par: bool) {
    let one = |ca: usize| -> f64 {
        let mut s = 0.0;
        for &c in &members[mstart[ca] as usize..mstart[ca + 1] as usize] {
            let c = c as usize;
            s += b[c] - (a.diag[c] * x[c] - row_sum(a, x, c));
        }
        s
    };
    if par {
        use rayon::prelude::*;
        bc.par_iter_mut().enumerate().with_min_len(PAR_CHUNK / 8).for_each(|(ca, v)| *v = one(ca));
    } else {
        for (ca, v) in bc.iter_mut().enumerate() {
            *v = one(ca);
        }
    }
}
