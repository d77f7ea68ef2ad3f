//! The pressure-correction system of one flow step and its solvers.
//!
//! For every fluid cell c (`docs/model.md`, Gas phase: [2.1] linearised in p'):
//!
//! ```text
//! (V eps_c psi / dt) p'_c + sum_f G_f (p'_c - p'_nb) = b_c
//! ```
//!
//! with psi = M/(R T) (ideal-gas compressibility), G_f = A_f eps_f / (a_f h)
//! from the momentum predictor's diagonal a_f, and b_c minus the cell's
//! mass imbalance after the predictor (kg/s). The matrix is symmetric and
//! positive definite (the outlet is a Dirichlet boundary, the compressibility
//! adds to the diagonal), so preconditioned conjugate gradients apply.
//!
//! Three solvers (`gas.pressure_solver`): CG preconditioned by an
//! aggregation-multigrid V-cycle ("mgpcg", default, [`mgpcg`] and
//! [`super::multigrid`]), matrix-free Jacobi-preconditioned CG on the
//! 7-point stencil ("pcg", [`pcg`]) and faer's sparse Cholesky (LLT) with
//! the symbolic analysis done once per grid and the numeric factorisation
//! every step ("cholesky", [`CholeskyCache`]);
//! `spoutlab bench CASE --gas-solvers` times all three.

use crate::error::NumericalError;
use crate::gas::multigrid::Multigrid;
use crate::gas::par::{dot, for_chunks, for_chunks2_sum};
pub use crate::gas::stencil::Stencil;

/// Statistics of one pressure solve.
#[derive(Debug, Clone, Copy, Default)]
pub struct SolveStats {
    pub iterations: usize,
    /// Final ||r|| / ||b|| (0 when b = 0).
    pub rel_residual: f64,
}

/// Scratch vectors of the CG solver (reused between steps).
#[derive(Debug, Clone, Default)]
pub struct CgScratch {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    inv_d: Vec<f64>,
}

/// A CG preconditioner z = M^-1 r: `prepare` once per solve (after the
/// matrix values changed), `apply` once per iteration.
trait Preconditioner {
    fn prepare(&mut self, a: &Stencil) -> Result<(), NumericalError>;
    fn apply(&mut self, a: &Stencil, r: &[f64], z: &mut [f64]);
}

/// Jacobi: z = r / diag(A).
struct Jacobi<'s>(&'s mut Vec<f64>);

impl Preconditioner for Jacobi<'_> {
    fn prepare(&mut self, a: &Stencil) -> Result<(), NumericalError> {
        self.0.clear();
        self.0.extend(a.diag.iter().map(|d| 1.0 / d));
        Ok(())
    }
    fn apply(&mut self, _a: &Stencil, r: &[f64], z: &mut [f64]) {
        for ((z, r), inv) in z.iter_mut().zip(r).zip(self.0.iter()) {
            *z = r * inv;
        }
    }
}

/// One aggregation-multigrid V-cycle ([`super::multigrid`]); its coarse
/// matrices are recomputed from `a` in `prepare`.
struct VCycle<'m>(&'m mut Multigrid);

impl Preconditioner for VCycle<'_> {
    fn prepare(&mut self, a: &Stencil) -> Result<(), NumericalError> {
        if self.0.setup(a) {
            Ok(())
        } else {
            Err(NumericalError { diagnosis: "pressure solve: a multigrid coarse matrix is not positive definite; check eps_f and the time step".into() })
        }
    }
    fn apply(&mut self, a: &Stencil, r: &[f64], z: &mut [f64]) {
        self.0.apply(a, r, z);
    }
}

/// Jacobi-preconditioned conjugate gradients from the initial guess in `x`.
/// Stopping rule of the conjugate-gradient solvers: converged when
/// ||r||_2 <= rel_tol ||b||_2 or ||r||_2 <= abs_tol; failing after max_iter.
#[derive(Debug, Clone, Copy)]
pub struct CgParams {
    pub rel_tol: f64,
    pub abs_tol: f64,
    pub max_iter: usize,
}

/// Jacobi-preconditioned CG on the stencil.
pub fn pcg(a: &Stencil, b: &[f64], x: &mut [f64], par: CgParams, s: &mut CgScratch) -> Result<SolveStats, NumericalError> {
    let mut inv_d = std::mem::take(&mut s.inv_d);
    let res = cg(a, b, x, par, &mut Jacobi(&mut inv_d), s);
    s.inv_d = inv_d;
    res
}

/// CG preconditioned by one aggregation-multigrid V-cycle per iteration
/// ([`super::multigrid`]), from the initial guess in `x`; same convergence
/// test as [`pcg`]. The hierarchy `mg` is built once per grid; its coarse
/// matrices are recomputed from `a` here.
pub fn mgpcg(a: &Stencil, b: &[f64], x: &mut [f64], par: CgParams, mg: &mut Multigrid, s: &mut CgScratch) -> Result<SolveStats, NumericalError> {
    cg(a, b, x, par, &mut VCycle(mg), s)
}

/// Preconditioned conjugate gradients (fixed summation order, so
/// deterministic); the preconditioner is prepared only when the initial
/// residual is not already below the target.
#[allow(clippy::too_many_arguments)]
fn cg(a: &Stencil, b: &[f64], x: &mut [f64], par: CgParams, m: &mut impl Preconditioner, s: &mut CgScratch) -> Result<SolveStats, NumericalError> {
    let CgParams { rel_tol: tol, abs_tol, max_iter } = par;
    let n = a.len();
    s.r.resize(n, 0.0);
    s.z.resize(n, 0.0);
    s.p.resize(n, 0.0);
    s.q.resize(n, 0.0);
    a.apply(x, &mut s.q);
    // Start from the best multiple of the given guess: alpha
    // minimises ||b - alpha A x||_2, so the initial residual is never above
    // that of the guess itself (alpha = 1) or of a zero start (alpha = 0).
    let qq = dot(&s.q, &s.q);
    let alpha = if qq > 0.0 { dot(b, &s.q) / qq } else { 0.0 };
    let alpha = if alpha.is_finite() { alpha } else { 0.0 };
    let q = &s.q;
    for_chunks2_sum(&mut x[..n], &mut s.r, |off, xc, rc| {
        for i in 0..xc.len() {
            xc[i] *= alpha;
            rc[i] = b[off + i] - q[off + i] * alpha;
        }
        0.0
    });
    let bnorm = dot(b, b).sqrt();
    let target = (tol * bnorm).max(abs_tol);
    let mut rnorm = dot(&s.r, &s.r).sqrt();
    if !rnorm.is_finite() {
        return Err(NumericalError { diagnosis: format!("pressure solve: non-finite right-hand side (||b|| = {bnorm:e})") });
    }
    let rel = |r: f64| if bnorm > 0.0 { r / bnorm } else { 0.0 };
    if rnorm <= target {
        return Ok(SolveStats { iterations: 0, rel_residual: rel(rnorm) });
    }
    m.prepare(a)?;
    m.apply(a, &s.r, &mut s.z);
    s.p.copy_from_slice(&s.z);
    let mut rz = dot(&s.r, &s.z);
    for it in 1..=max_iter {
        let pq = a.apply_dot(&s.p, &mut s.q);
        if !(pq > 0.0) || !(rz > 0.0) {
            return Err(NumericalError {
                diagnosis: format!(
                    "pressure solve: the matrix is not positive definite (p.Ap = {pq:e}, r.z = {rz:e} at iteration {it}); check eps_f and the time step"
                ),
            });
        }
        let alpha = rz / pq;
        // Fused update of x, r and ||r||^2 (four partial sums, fixed order).
        let (p, q) = (&s.p, &s.q);
        rnorm = for_chunks2_sum(&mut x[..n], &mut s.r, |off, xc, rc| {
            let n4 = xc.len() / 4 * 4;
            let mut rr = [0.0f64; 4];
            let mut tail = 0.0;
            for i in 0..xc.len() {
                xc[i] += alpha * p[off + i];
                let r = rc[i] - alpha * q[off + i];
                rc[i] = r;
                if i < n4 {
                    rr[i & 3] += r * r;
                } else {
                    tail += r * r;
                }
            }
            ((rr[0] + rr[1]) + (rr[2] + rr[3])) + tail
        })
        .sqrt();
        if rnorm <= target {
            return Ok(SolveStats { iterations: it, rel_residual: rel(rnorm) });
        }
        m.apply(a, &s.r, &mut s.z);
        let rz_new = dot(&s.r, &s.z);
        let beta = rz_new / rz;
        rz = rz_new;
        let z = &s.z;
        for_chunks(&mut s.p, |off, pc| {
            for (i, v) in pc.iter_mut().enumerate() {
                *v = z[off + i] + beta * *v;
            }
        });
    }
    Err(NumericalError {
        diagnosis: format!(
            "pressure solve did not converge: relative residual {:.3e} after {max_iter} iterations (tolerance {tol:e}); raise gas.pressure_max_iter, loosen gas.pressure_tol or reduce gas.dt_flow_s",
            rel(rnorm)
        ),
    })
}

/// Sparse Cholesky with the symbolic analysis (fill-reducing ordering,
/// elimination tree, supernodes) done once for the grid's sparsity pattern
/// and only the numeric factorisation redone every step; matrix storage,
/// factor values and workspace are allocated once.
pub struct CholeskyCache {
    n: usize,
    symbolic_a: faer::sparse::SymbolicSparseColMat<usize>,
    val: Vec<f64>,
    /// Position in `val` of each cell's diagonal and of its couplings to
    /// higher-numbered neighbours (usize::MAX: none / upper triangle).
    pos_diag: Vec<usize>,
    pos_off: Vec<[usize; 6]>,
    symbolic: faer::sparse::linalg::cholesky::SymbolicCholesky<usize>,
    l: Vec<f64>,
    mem: faer::dyn_stack::MemBuffer,
}

impl CholeskyCache {
    /// Symbolic analysis of the stencil's pattern (its neighbour table).
    pub fn new(a: &Stencil) -> Result<Self, NumericalError> {
        use faer::sparse::linalg::cholesky::factorize_symbolic_cholesky;
        let n = a.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(4 * n);
        let mut pos_diag = vec![0; n];
        let mut pos_off = vec![[usize::MAX; 6]; n];
        col_ptr.push(0);
        for c in 0..n {
            pos_diag[c] = row_idx.len();
            row_idx.push(c);
            let mut rows: Vec<usize> = a.nbr[c].iter().map(|&j| j as usize).filter(|&j| j > c).collect();
            rows.sort_unstable();
            rows.dedup();
            let start = row_idx.len();
            row_idx.extend_from_slice(&rows);
            for k in 0..6 {
                let j = a.nbr[c][k] as usize;
                if j > c {
                    pos_off[c][k] = start + rows.iter().position(|&r| r == j).unwrap_or(0);
                }
            }
            col_ptr.push(row_idx.len());
        }
        let nnz = row_idx.len();
        let symbolic_a = faer::sparse::SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let symbolic = factorize_symbolic_cholesky(symbolic_a.as_ref(), faer::Side::Lower, Default::default(), Default::default())
            .map_err(|e| NumericalError { diagnosis: format!("pressure matrix symbolic analysis failed: {e:?}") })?;
        let req = faer::dyn_stack::StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(faer::Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, faer::Par::Seq),
        ]);
        let l = vec![0.0; symbolic.len_val()];
        Ok(CholeskyCache { n, symbolic_a, val: vec![0.0; nnz], pos_diag, pos_off, symbolic, l, mem: faer::dyn_stack::MemBuffer::new(req) })
    }

    /// Whether the cache was built for this stencil's pattern.
    pub fn matches(&self, a: &Stencil) -> bool {
        self.n == a.len()
    }

    /// Factorise the current values of `a` and solve A x = b.
    pub fn solve(&mut self, a: &Stencil, b: &[f64], x: &mut [f64]) -> Result<SolveStats, NumericalError> {
        use faer::linalg::cholesky::llt::factor::LltRegularization;
        use faer::sparse::linalg::cholesky::LltRef;
        use faer::sparse::SparseColMatRef;
        let n = self.n;
        self.val.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..n {
            self.val[self.pos_diag[c]] = a.diag[c];
            for k in 0..6 {
                let p = self.pos_off[c][k];
                if p != usize::MAX {
                    self.val[p] -= a.off[c][k];
                }
            }
        }
        let stack = faer::dyn_stack::MemStack::new(&mut self.mem);
        let mat = SparseColMatRef::new(self.symbolic_a.as_ref(), &self.val);
        self.symbolic
            .factorize_numeric_llt::<f64>(&mut self.l, mat, faer::Side::Lower, LltRegularization::default(), faer::Par::Seq, stack, Default::default())
            .map_err(|e| NumericalError { diagnosis: format!("pressure matrix is not positive definite (Cholesky failed: {e:?})") })?;
        x[..n].copy_from_slice(&b[..n]);
        let rhs = faer::MatMut::from_column_major_slice_mut(&mut x[..n], n, 1);
        let stack = faer::dyn_stack::MemStack::new(&mut self.mem);
        LltRef::<'_, usize, f64>::new(&self.symbolic, &self.l).solve_in_place_with_conj(faer::Conj::No, rhs, faer::Par::Seq, stack);
        // Residual check without allocating: ||b - A x|| accumulated per row.
        let mut rn = 0.0;
        for c in 0..n {
            let nb = &a.nbr[c];
            let g = &a.off[c];
            let mut s = a.diag[c] * x[c];
            for k in 0..6 {
                s -= g[k] * x[nb[k] as usize];
            }
            rn += (s - b[c]) * (s - b[c]);
        }
        let bn = dot(b, b).sqrt();
        Ok(SolveStats { iterations: 1, rel_residual: if bn > 0.0 { rn.sqrt() / bn } else { 0.0 } })
    }
}

/// Sparse Cholesky (faer) of the same system: assemble the lower triangle,
/// factorise, solve. Returns the statistics of one direct solve (1 "iteration").
pub fn cholesky(a: &Stencil, b: &[f64], x: &mut [f64]) -> Result<SolveStats, NumericalError> {
    use faer::prelude::Solve;
    use faer::sparse::{SparseColMat, Triplet};
    let n = a.len();
    let mut trip = Vec::with_capacity(n * 4);
    for c in 0..n {
        trip.push(Triplet::new(c, c, a.diag[c]));
        for k in 0..6 {
            let j = a.nbr[c][k] as usize;
            if j != c && a.off[c][k] != 0.0 {
                trip.push(Triplet::new(j, c, -a.off[c][k]));
            }
        }
    }
    let m = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip)
        .map_err(|e| NumericalError { diagnosis: format!("pressure matrix assembly failed: {e:?}") })?;
    let llt = m
        .sp_cholesky(faer::Side::Lower)
        .map_err(|e| NumericalError { diagnosis: format!("pressure matrix is not positive definite (Cholesky failed: {e:?})") })?;
    let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
    let sol = llt.solve(&rhs);
    for i in 0..n {
        x[i] = sol[(i, 0)];
    }
    let mut y = vec![0.0; n];
    a.apply(x, &mut y);
    let rn: f64 = y.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum::<f64>().sqrt();
    let bn = dot(b, b).sqrt();
    Ok(SolveStats { iterations: 1, rel_residual: if bn > 0.0 { rn / bn } else { 0.0 } })
}
