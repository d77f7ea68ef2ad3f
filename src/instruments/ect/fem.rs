//! P1 finite elements for div(eps0 eps_r grad phi) = 0 on the sensor
//! cross-section (docs/ect.md, "Sensor and field model"): one electrode at 1 V,
//! the others and the screen (and grounded gaps) at 0 V. The free-free
//! stiffness matrix has one sparsity pattern for every permittivity map, so
//! the symbolic Cholesky (AMD ordering) is computed once; each permittivity
//! map costs one numeric LL^T factorisation and one solve with N right-hand
//! sides (faer, sequential, so results do not depend on the thread count).

use super::mesh::{Mesh, NodeKind, Region};
use super::sensor::Sensor;
use anyhow::{anyhow, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymbolicCholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, Mat, Par, Side};

/// Vacuum permittivity, F/m.
pub const EPS0: f64 = 8.8541878128e-12;

pub struct Fem {
    pub mesh: Mesh,
    /// Per element: gradient coefficients b, c and area A (grad N_a = (b_a, c_a) / (2A)).
    grad_b: Vec<[f64; 3]>,
    grad_c: Vec<[f64; 3]>,
    pub area: Vec<f64>,
    /// Node -> free index (usize::MAX if Dirichlet).
    free_of: Vec<usize>,
    n_free: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Per element and local (a, b): position in the lower-triangle value array or usize::MAX.
    pos: Vec<[usize; 9]>,
    symbolic: SymbolicCholesky<usize>,
    /// Relative permittivity of the wall / air elements (fixed).
    pub eps_wall: f64,
    /// Interior element indices (the only ones whose permittivity varies).
    pub interior: Vec<usize>,
}

/// Potentials of one solve: `phi[e][node]` for each excited electrode, and
/// the N x N capacitance matrix (F/m): `C[i][j]` (i != j) = -Q_j with electrode
/// i at 1 V (mutual, positive), `C[i][i]` = Q_i (self).
pub struct Solution {
    pub phi: Vec<Vec<f64>>,
    pub c: Vec<Vec<f64>>,
}

impl Fem {
    pub fn new(sensor: &Sensor, h: f64) -> Result<Fem> {
        let mesh = super::mesh::build(sensor, h);
        Fem::from_mesh(mesh, sensor.wall_permittivity)
    }

    /// With extra node rings (see [`super::mesh::build_with_rings`]).
    pub fn with_rings(sensor: &Sensor, h: f64, rings: &[f64]) -> Result<Fem> {
        Fem::from_mesh(super::mesh::build_with_rings(sensor, h, rings), sensor.wall_permittivity)
    }

    pub fn from_mesh(mesh: Mesh, eps_wall: f64) -> Result<Fem> {
        let ne = mesh.tris.len();
        let mut grad_b = Vec::with_capacity(ne);
        let mut grad_c = Vec::with_capacity(ne);
        let mut area = Vec::with_capacity(ne);
        for t in &mesh.tris {
            let p = [mesh.nodes[t[0]], mesh.nodes[t[1]], mesh.nodes[t[2]]];
            let b = [p[1][1] - p[2][1], p[2][1] - p[0][1], p[0][1] - p[1][1]];
            let c = [p[2][0] - p[1][0], p[0][0] - p[2][0], p[1][0] - p[0][0]];
            let a2 = p[0][0] * b[0] + p[1][0] * b[1] + p[2][0] * b[2];
            if a2.abs() < 1e-30 {
                return Err(anyhow!("degenerate mesh triangle {:?}", t));
            }
            // Make all triangles counter-clockwise so A > 0.
            let s = a2.signum();
            grad_b.push([b[0] * s, b[1] * s, b[2] * s]);
            grad_c.push([c[0] * s, c[1] * s, c[2] * s]);
            area.push(0.5 * a2.abs());
        }
        let mut free_of = vec![usize::MAX; mesh.nodes.len()];
        let mut n_free = 0;
        for (n, k) in mesh.kind.iter().enumerate() {
            if *k == NodeKind::Free {
                free_of[n] = n_free;
                n_free += 1;
            }
        }
        // Lower-triangle pattern (row >= col) of the free-free block.
        let mut entries: Vec<(usize, usize)> = Vec::with_capacity(ne * 6);
        for t in &mesh.tris {
            for a in 0..3 {
                for b in 0..3 {
                    let (fa, fb) = (free_of[t[a]], free_of[t[b]]);
                    if fa != usize::MAX && fb != usize::MAX && fa >= fb {
                        entries.push((fb, fa));
                    }
                }
            }
        }
        entries.sort_unstable();
        entries.dedup();
        let mut col_ptr = vec![0usize; n_free + 1];
        let mut row_idx = Vec::with_capacity(entries.len());
        for &(c, r) in &entries {
            col_ptr[c + 1] += 1;
            row_idx.push(r);
        }
        for c in 0..n_free {
            col_ptr[c + 1] += col_ptr[c];
        }
        let mut pos = Vec::with_capacity(ne);
        for t in &mesh.tris {
            let mut p9 = [usize::MAX; 9];
            for a in 0..3 {
                for b in 0..3 {
                    let (fa, fb) = (free_of[t[a]], free_of[t[b]]);
                    if fa != usize::MAX && fb != usize::MAX && fa >= fb {
                        let (c, r) = (fb, fa);
                        let slice = &row_idx[col_ptr[c]..col_ptr[c + 1]];
                        let k = slice.binary_search(&r).map_err(|_| anyhow!("pattern lookup failed"))?;
                        p9[a * 3 + b] = col_ptr[c] + k;
                    }
                }
            }
            pos.push(p9);
        }
        let sym = SymbolicSparseColMatRef::new_checked(n_free, n_free, &col_ptr, None, &row_idx);
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Lower, Default::default(), Default::default()).map_err(|e| anyhow!("symbolic Cholesky failed: {e:?}"))?;
        let interior = mesh.interior_elements();
        Ok(Fem { mesh, grad_b, grad_c, area, free_of, n_free, col_ptr, row_idx, pos, symbolic, eps_wall, interior })
    }

    pub fn n_free(&self) -> usize {
        self.n_free
    }
    pub fn n_nodes(&self) -> usize {
        self.mesh.nodes.len()
    }

    /// Local stiffness entry k_ab / eps of element e.
    #[inline]
    fn kloc(&self, e: usize, a: usize, b: usize) -> f64 {
        (self.grad_b[e][a] * self.grad_b[e][b] + self.grad_c[e][a] * self.grad_c[e][b]) / (4.0 * self.area[e])
    }

    /// Full per-element relative permittivity from the interior values
    /// (`eps_interior[k]` for element `self.interior[k]`).
    pub fn element_eps(&self, eps_interior: &[f64]) -> Vec<f64> {
        let mut eps: Vec<f64> = self.mesh.region.iter().map(|r| if *r == Region::Wall { self.eps_wall } else { 1.0 }).collect();
        for (k, &e) in self.interior.iter().enumerate() {
            eps[e] = eps_interior[k];
        }
        eps
    }

    /// Solve with every electrode excited in turn for per-element relative
    /// permittivity `eps`; capacitances in F/m.
    pub fn solve(&self, eps: &[f64]) -> Result<Solution> {
        if let Some(bad) = eps.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(anyhow!("element {bad} has permittivity {} (must be finite and > 0)", eps[bad]));
        }
        let ne = self.mesh.n_electrodes;
        let mut vals = vec![0.0; self.row_idx.len()];
        let mut rhs = Mat::<f64>::zeros(self.n_free, ne);
        for (e, t) in self.mesh.tris.iter().enumerate() {
            for a in 0..3 {
                let fa = self.free_of[t[a]];
                if fa == usize::MAX {
                    continue;
                }
                for (b, &node) in t.iter().enumerate() {
                    let k = eps[e] * self.kloc(e, a, b);
                    let p = self.pos[e][a * 3 + b];
                    if p != usize::MAX {
                        vals[p] += k;
                    } else if let NodeKind::Electrode(el) = self.mesh.kind[node] {
                        rhs[(fa, el)] -= k;
                    }
                }
            }
        }
        let a = SparseColMatRef::new(SymbolicSparseColMatRef::new_checked(self.n_free, self.n_free, &self.col_ptr, None, &self.row_idx), &vals);
        let mut lvals = vec![0.0; self.symbolic.len_val()];
        let mut buf = MemBuffer::new(self.symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        let llt = self
            .symbolic
            .factorize_numeric_llt(&mut lvals, a, Side::Lower, Default::default(), Par::Seq, MemStack::new(&mut buf), Default::default())
            .map_err(|e| anyhow!("stiffness matrix is not positive definite ({e:?}): check the mesh and permittivities"))?;
        let mut buf2 = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(ne, Par::Seq));
        llt.solve_in_place_with_conj(Conj::No, rhs.as_mut(), Par::Seq, MemStack::new(&mut buf2));
        // Full potentials.
        let mut phi = vec![vec![0.0; self.n_nodes()]; ne];
        for (i, ph) in phi.iter_mut().enumerate() {
            for n in 0..self.n_nodes() {
                ph[n] = match self.mesh.kind[n] {
                    NodeKind::Free => rhs[(self.free_of[n], i)],
                    NodeKind::Electrode(k) => {
                        if k == i {
                            1.0
                        } else {
                            0.0
                        }
                    }
                    NodeKind::Ground => 0.0,
                };
            }
        }
        if phi.iter().flatten().any(|v| !v.is_finite()) {
            return Err(anyhow!("field solve produced non-finite potentials"));
        }
        // Charges on electrodes: Q_j(phi_i) = sum over nodes of E_j of (K phi_i).
        let mut c = vec![vec![0.0; ne]; ne];
        for (e, t) in self.mesh.tris.iter().enumerate() {
            for a in 0..3 {
                if let NodeKind::Electrode(j) = self.mesh.kind[t[a]] {
                    for (i, ph) in phi.iter().enumerate() {
                        let mut q = 0.0;
                        for b in 0..3 {
                            q += eps[e] * self.kloc(e, a, b) * ph[t[b]];
                        }
                        c[i][j] += q;
                    }
                }
            }
        }
        for (i, row) in c.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v *= if i == j { EPS0 } else { -EPS0 };
            }
        }
        Ok(Solution { phi, c })
    }

    /// Element gradient of a nodal field.
    pub fn grad(&self, e: usize, phi: &[f64]) -> [f64; 2] {
        let t = self.mesh.tris[e];
        let s = 1.0 / (2.0 * self.area[e]);
        let mut g = [0.0, 0.0];
        for a in 0..3 {
            g[0] += self.grad_b[e][a] * phi[t[a]] * s;
            g[1] += self.grad_c[e][a] * phi[t[a]] * s;
        }
        g
    }
}

/// The pair vector (CAPS.csv order 1-2, 1-3, ..., 11-12) of a capacitance
/// matrix: C_ij for i < j.
pub fn pair_vector(c: &[Vec<f64>]) -> Vec<f64> {
    let n = c.len();
    let mut v = Vec::with_capacity(n * (n - 1) / 2);
    for (i, row) in c.iter().enumerate() {
        v.extend_from_slice(&row[i + 1..n]);
    }
    v
}

/// Largest |C_ij - C_ji| / |C_ij| over the pairs.
pub fn reciprocity_error(c: &[Vec<f64>]) -> f64 {
    let mut m = 0.0f64;
    for (i, row) in c.iter().enumerate() {
        for (j, &cij) in row.iter().enumerate().skip(i + 1) {
            m = m.max((cij - c[j][i]).abs() / cij.abs().max(1e-300));
        }
    }
    m
}
