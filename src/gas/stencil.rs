//! The 7-point stencil of the pressure-correction matrix (`docs/model.md`,
//! section Gas phase): per cell a diagonal and six couplings, applied with a
//! fixed summation order so every product is bit-reproducible.

use crate::gas::par::{for_chunks, for_chunks_sum};

/// 7-point stencil in compact form: per cell a diagonal and six
/// (neighbour, coefficient) pairs; an absent neighbour points to the cell
/// itself with coefficient 0.
#[derive(Debug, Clone, Default)]
pub struct Stencil {
    pub diag: Vec<f64>,
    pub nbr: Vec<[u32; 6]>,
    pub off: Vec<[f64; 6]>,
}

impl Stencil {
    pub fn new(n: usize) -> Self {
        Stencil { diag: vec![0.0; n], nbr: vec![[0; 6]; n], off: vec![[0.0; 6]; n] }
    }
    pub fn len(&self) -> usize {
        self.diag.len()
    }
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }
    /// y = A x, A = diag - sum off (off are the positive couplings G), in
    /// parallel chunks ([`crate::gas::par`]).
    #[inline]
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        for_chunks(&mut y[..self.diag.len()], |off, yc| {
            for (i, v) in yc.iter_mut().enumerate() {
                *v = self.row(off + i, x);
            }
        });
    }

    /// (A x)_c: diag_c x_c minus the six couplings, in a fixed order.
    #[inline(always)]
    pub(crate) fn row(&self, c: usize, x: &[f64]) -> f64 {
        let nb = &self.nbr[c];
        let g = &self.off[c];
        let mut s = self.diag[c] * x[c];
        for k in 0..6 {
            s -= g[k] * x[nb[k] as usize];
        }
        s
    }

    /// y = A x and the dot product x.y with the partial sums of
    /// [`crate::gas::par::dot`] in its order (so bit-identical to `apply`
    /// then `dot`), in one pass over the vectors, in parallel chunks.
    #[inline]
    pub fn apply_dot(&self, x: &[f64], y: &mut [f64]) -> f64 {
        for_chunks_sum(&mut y[..self.diag.len()], |off, yc| {
            let n4 = yc.len() / 4 * 4;
            let mut p = [0.0f64; 4];
            for (i, v) in yc.iter_mut().enumerate() {
                let c = off + i;
                let s = self.row(c, x);
                *v = s;
                if i < n4 {
                    p[i & 3] += x[c] * s;
                }
            }
            let mut t = (p[0] + p[1]) + (p[2] + p[3]);
            for (i, v) in yc.iter().enumerate().skip(n4) {
                t += x[off + i] * v;
            }
            t
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1-D Dirichlet Laplacian on 5 cells, each cell coupled to its
    /// neighbours with G = 1 (an absent neighbour points to itself with 0).
    fn laplacian_1d(n: usize) -> Stencil {
        let mut a = Stencil::new(n);
        for c in 0..n {
            a.diag[c] = 2.0;
            a.nbr[c] = [c as u32; 6];
            if c > 0 {
                a.nbr[c][0] = c as u32 - 1;
                a.off[c][0] = 1.0;
            }
            if c + 1 < n {
                a.nbr[c][1] = c as u32 + 1;
                a.off[c][1] = 1.0;
            }
        }
        a
    }

    #[test]
    fn apply_is_the_discrete_laplacian_and_apply_dot_matches() {
        let a = laplacian_1d(7);
        // x = c^2: interior rows give -(x[c-1] - 2x[c] + x[c+1]) = -2.
        let x: Vec<f64> = (0..7).map(|c| (c * c) as f64 + 0.3).collect();
        let mut y = vec![0.0; 7];
        a.apply(&x, &mut y);
        for c in 1..6 {
            assert!((y[c] + 2.0).abs() < 1e-12, "row {c}: {}", y[c]);
        }
        assert!((y[0] - (2.0 * x[0] - x[1])).abs() < 1e-12);
        let mut y2 = vec![0.0; 7];
        let xy = a.apply_dot(&x, &mut y2);
        assert_eq!(y, y2);
        assert_eq!(xy.to_bits(), crate::gas::par::dot(&x, &y).to_bits());
        let direct: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        assert!((xy - direct).abs() < 1e-9 * direct.abs());
    }
}
