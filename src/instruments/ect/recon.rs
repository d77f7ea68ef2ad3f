//! Image reconstruction from normalised capacitances (docs/ect.md,
//! "Reconstruction"), batched over frames: a block of frames is a matrix and
//! every step is a matrix product. With S the normalised sensitivity matrix
//! (lambda ~ S g, [6.1] and [6.4]) restricted to the active pixels:
//!
//! - linear back projection (LBP): g = S^T lambda / S^T 1;
//! - projected Landweber: g <- P(g + alpha S^T (lambda - S g)), P the clip to
//!   [0, 1], from the clipped LBP image; it converges for
//!   0 < alpha sigma_max(S)^2 < 2 (steps outside are refused, a growing
//!   residual is reported as divergence);
//! - Tikhonov: g = S^T (S S^T + mu I)^-1 lambda;
//! - the capacitance residual [6.6]: 100 |lambda - S g| / |lambda|, %.
//!
//! Blocks of [`BLOCK`] frames run in parallel (rayon), each block
//! sequentially, so results do not depend on the thread count. Landweber
//! runs in f32 and, when S has the sensor's mirror symmetries, in the
//! block-diagonal form of [`super::symmetry`].
//!
//! Relaxation: alpha is absolute in the scaling of our normalised S; the
//! default is [`DEFAULT_RELAXATION_FACTOR`] / sigma_max^2.

use super::symmetry::{Layout, SymModel};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use rayon::prelude::*;
use thiserror::Error;

/// Frames per block.
pub const BLOCK: usize = 512;
/// Default Landweber step in units of 1 / sigma_max^2 (< 2 converges).
pub const DEFAULT_RELAXATION_FACTOR: f64 = 1.8;
/// Default discrepancy factor tau of the discrepancy principle (residual
/// reaches tau x the noise norm). Theory asks tau > 1; on phantoms through
/// the nonlinear field model tau = 1 gave the smallest image error of 1,
/// 1.5, 2, 3 (the residual also holds the linear-model error, so larger tau
/// stops small objects too early; `spoutlab ect sweep`, docs/ect.md
/// "Validation").
pub const DEFAULT_TAU: f64 = 1.0;
/// Default Tikhonov regularisation in units of sigma_max^2.
pub const DEFAULT_TIKHONOV_REL: f64 = 1e-3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Linear back projection g = S^T lambda / S^T 1.
    Lbp,
    /// Projected Landweber `g <- clip_[0,1](g + alpha S^T (lambda - S g))`,
    /// starting from the clipped LBP image; `project = false` omits the clip.
    Landweber { iterations: usize, alpha: f64, project: bool },
    /// Tikhonov g = S^T (S S^T + mu I)^-1 lambda (mu absolute).
    Tikhonov { mu: f64 },
}

impl Method {
    pub fn describe(&self, sigma2: f64) -> String {
        match *self {
            Method::Lbp => "lbp".into(),
            Method::Landweber { iterations, alpha, project } => {
                format!("landweber{} {} it, alpha {:.4} (= {:.3}/sigma_max^2)", if project { "" } else { " (unprojected)" }, iterations, alpha, alpha * sigma2)
            }
            Method::Tikhonov { mu } => format!("tikhonov mu {:.3e} (= {:.1e} sigma_max^2)", mu, mu / sigma2),
        }
    }
}

/// A reconstruction that cannot run or did not converge.
#[derive(Debug, Clone, Error)]
pub enum ReconError {
    /// Step outside the convergence range 0 < alpha sigma^2 < 2.
    #[error("Landweber relaxation {alpha} is not in (0, {limit}) = (0, 2/sigma_max(S)^2): the iteration would diverge")]
    UnstableStep { alpha: f64, limit: f64 },
    /// The iteration was seen to diverge.
    #[error("Landweber diverged: residual grew by a factor {growth:.3e} by iteration {iteration}")]
    Diverged { iteration: usize, growth: f64 },
}

/// Images (n_act x F) and the stopping iteration of each frame.
type Stopped = (Mat<f64>, Vec<usize>);

/// The linear model restricted to the active pixels.
pub struct Recon {
    pub n_pairs: usize,
    pub npix: usize,
    pub active: Vec<usize>,
    /// S on active pixels, n_pairs x n_act.
    pub s: Mat<f64>,
    pub st: Mat<f64>,
    /// Single-precision copies for the Landweber iteration (the images are
    /// in [0, 1]; f32 round-off ~1e-7 is far below the noise, and it halves
    /// the memory traffic and doubles the SIMD width).
    s32: Mat<f32>,
    st32: Mat<f32>,
    /// 1 / (S^T 1) per active pixel (0 where the column sum is not positive).
    lbp_norm: Vec<f64>,
    /// sigma_max(S)^2.
    pub sigma2: f64,
    /// Block-diagonal form under the sensor's mirror symmetries, if S has them.
    sym: Option<SymModel>,
}

impl Recon {
    /// From a row-major n_pairs x npix S and the active pixel list, with the
    /// default Landweber layout.
    pub fn new(s_full: &[f64], n_pairs: usize, npix: usize, active: &[usize]) -> Recon {
        Recon::with_layout(s_full, n_pairs, npix, active, Layout::default())
    }

    /// As [`Recon::new`] with the given Landweber layout (the symmetry-adapted
    /// form is used when `layout.symmetry` and S has the symmetries).
    pub fn with_layout(s_full: &[f64], n_pairs: usize, npix: usize, active: &[usize], layout: Layout) -> Recon {
        let na = active.len();
        let s = Mat::<f64>::from_fn(n_pairs, na, |m, k| s_full[m * npix + active[k]]);
        let st = s.transpose().to_owned();
        let s32 = Mat::<f32>::from_fn(n_pairs, na, |m, k| s[(m, k)] as f32);
        let st32 = s32.transpose().to_owned();
        let lbp_norm = (0..na)
            .map(|k| {
                let cs: f64 = (0..n_pairs).map(|m| s[(m, k)]).sum();
                if cs > 0.0 {
                    1.0 / cs
                } else {
                    0.0
                }
            })
            .collect();
        // sigma_max^2 = largest eigenvalue of S S^T (small, symmetric).
        let sst = nalgebra::DMatrix::<f64>::from_fn(n_pairs, n_pairs, |i, j| (0..na).map(|k| s[(i, k)] * s[(j, k)]).sum());
        let eig = nalgebra::SymmetricEigen::new(sst);
        let sigma2 = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
        let electrodes = (1..=64usize).find(|e| e * (e - 1) / 2 == n_pairs);
        let n = (npix as f64).sqrt().round() as usize;
        let sym = match electrodes {
            Some(ne) if layout.symmetry && n * n == npix => SymModel::new(s.as_ref(), ne, n, active, &layout),
            _ => None,
        };
        Recon { n_pairs, npix, active: active.to_vec(), s, st, s32, st32, lbp_norm, sigma2, sym }
    }

    /// Use the plain (full S) Landweber path.
    pub fn disable_symmetry(&mut self) {
        self.sym = None;
    }

    /// Whether the symmetry path also splits the (+,+) and (-,-) blocks by
    /// the diagonal mirror (full D4).
    pub fn uses_d4(&self) -> bool {
        self.sym.as_ref().is_some_and(|s| s.uses_d4())
    }

    /// Whether the symmetry-adapted (4x cheaper) Landweber path is in use.
    pub fn uses_symmetry(&self) -> bool {
        self.sym.is_some()
    }

    /// A one-line description of the Landweber layout in use.
    pub fn describe_layout(&self) -> String {
        match &self.sym {
            Some(sym) => format!("symmetry-adapted blocks [{}], sub-blocks of {} frames", sym.block_shapes().join(", "), sym.sub_block()),
            None => format!("plain S ({} x {})", self.n_pairs, self.active.len()),
        }
    }

    pub fn default_alpha(&self) -> f64 {
        DEFAULT_RELAXATION_FACTOR / self.sigma2
    }

    /// Reconstruct the normalised permittivity K (n_act x F) from normalised
    /// capacitances `lam` (n_pairs x F). `check_step`: refuse Landweber steps
    /// outside (0, 2/sigma^2) (false only to exercise divergence detection).
    pub fn reconstruct(&self, lam: MatRef<'_, f64>, method: Method, check_step: bool) -> Result<Mat<f64>, ReconError> {
        if let Method::Landweber { alpha, .. } = method {
            let limit = 2.0 / self.sigma2;
            if check_step && !(alpha > 0.0 && alpha < limit) {
                return Err(ReconError::UnstableStep { alpha, limit });
            }
        }
        let tik = if let Method::Tikhonov { mu } = method { Some(self.tikhonov_matrix(mu)) } else { None };
        let f = lam.ncols();
        let nb = f.div_ceil(BLOCK);
        let blocks: Vec<Result<Mat<f64>, ReconError>> = (0..nb)
            .into_par_iter()
            .map(|b| {
                let c0 = b * BLOCK;
                let c1 = (c0 + BLOCK).min(f);
                let l = lam.subcols(c0, c1 - c0);
                match method {
                    Method::Lbp => Ok(self.lbp(l)),
                    Method::Landweber { iterations, alpha, project } => self.landweber(l, iterations, alpha, project, None).map(|x| x.0),
                    Method::Tikhonov { .. } => {
                        let t = tik.as_ref().unwrap();
                        let mut g = Mat::<f64>::zeros(t.nrows(), l.ncols());
                        matmul(g.as_mut(), Accum::Replace, t.as_ref(), l, 1.0, Par::Seq);
                        Ok(g)
                    }
                }
            })
            .collect();
        let mut out = Mat::<f64>::zeros(self.active.len(), f);
        for (b, r) in blocks.into_iter().enumerate() {
            let g = r?;
            let c0 = b * BLOCK;
            out.as_mut().subcols_mut(c0, g.ncols()).copy_from(g.as_ref());
        }
        Ok(out)
    }

    fn lbp(&self, lam: MatRef<'_, f64>) -> Mat<f64> {
        let mut g = Mat::<f64>::zeros(self.active.len(), lam.ncols());
        matmul(g.as_mut(), Accum::Replace, self.st.as_ref(), lam, 1.0, Par::Seq);
        for j in 0..g.ncols() {
            for k in 0..g.nrows() {
                g[(k, j)] *= self.lbp_norm[k];
            }
        }
        g
    }

    /// Projected Landweber with the discrepancy principle: frame j stops at
    /// the first iteration whose residual |lambda_j - S g| is at or below
    /// `thresholds[j]` (= tau x the noise norm), at most `max_iterations`.
    /// Returns the images and the stopping iteration per frame
    /// (`max_iterations` where the residual never got there).
    pub fn reconstruct_discrepancy(
        &self,
        lam: MatRef<'_, f64>,
        max_iterations: usize,
        alpha: f64,
        thresholds: &[f64],
    ) -> Result<(Mat<f64>, Vec<usize>), ReconError> {
        let limit = 2.0 / self.sigma2;
        if !(alpha > 0.0 && alpha < limit) {
            return Err(ReconError::UnstableStep { alpha, limit });
        }
        let f = lam.ncols();
        let nb = f.div_ceil(BLOCK);
        let blocks: Vec<Result<Stopped, ReconError>> = (0..nb)
            .into_par_iter()
            .map(|b| {
                let c0 = b * BLOCK;
                let c1 = (c0 + BLOCK).min(f);
                self.landweber(lam.subcols(c0, c1 - c0), max_iterations, alpha, true, Some(&thresholds[c0..c1]))
            })
            .collect();
        let mut out = Mat::<f64>::zeros(self.active.len(), f);
        let mut stops = Vec::with_capacity(f);
        for (b, r) in blocks.into_iter().enumerate() {
            let (g, s) = r?;
            out.as_mut().subcols_mut(b * BLOCK, g.ncols()).copy_from(g.as_ref());
            stops.extend(s);
        }
        Ok((out, stops))
    }

    fn landweber(
        &self,
        lam: MatRef<'_, f64>,
        iterations: usize,
        alpha: f64,
        project: bool,
        stop: Option<&[f64]>,
    ) -> Result<(Mat<f64>, Vec<usize>), ReconError> {
        let mut g64 = self.lbp(lam);
        if let Some(sym) = &self.sym {
            for j in 0..g64.ncols() {
                for v in g64.col_mut(j).iter_mut() {
                    *v = v.clamp(0.0, 1.0);
                }
            }
            return sym.landweber(lam, &g64, iterations, alpha, project, stop).map_err(|(iteration, growth)| ReconError::Diverged { iteration, growth });
        }
        let mut stops = vec![iterations; lam.ncols()];
        let mut done = vec![false; lam.ncols()];
        let mut frozen = Mat::<f64>::zeros(self.active.len(), lam.ncols());
        let (na, f) = (self.active.len(), lam.ncols());
        let mut g = Mat::<f32>::from_fn(na, f, |k, j| (g64[(k, j)] as f32).clamp(0.0, 1.0));
        let l32 = Mat::<f32>::from_fn(self.n_pairs, f, |m, j| lam[(m, j)] as f32);
        let mut r = Mat::<f32>::zeros(self.n_pairs, f);
        let a = alpha as f32;
        let mut r0 = f64::NAN;
        for it in 0..iterations {
            r.as_mut().copy_from(l32.as_ref());
            matmul(r.as_mut(), Accum::Add, self.s32.as_ref(), g.as_ref(), -1.0f32, Par::Seq);
            if it == 0 || it % 10 == 9 {
                let rn = r.norm_l2() as f64;
                if it == 0 {
                    r0 = rn.max(1e-30);
                } else if !rn.is_finite() || rn > 1e3 * r0.max(1e-12) {
                    return Err(ReconError::Diverged { iteration: it, growth: rn / r0 });
                }
            }
            if let Some(thr) = stop {
                for j in 0..f {
                    if !done[j] && (r.col(j).norm_l2() as f64) <= thr[j] {
                        done[j] = true;
                        stops[j] = it;
                        for k in 0..na {
                            frozen[(k, j)] = g[(k, j)] as f64;
                        }
                    }
                }
                if done.iter().all(|&d| d) {
                    break;
                }
            }
            matmul(g.as_mut(), Accum::Add, self.st32.as_ref(), r.as_ref(), a, Par::Seq);
            if project {
                for j in 0..f {
                    for v in g.col_mut(j).iter_mut() {
                        *v = v.clamp(0.0, 1.0);
                    }
                }
            }
        }
        let out = Mat::<f64>::from_fn(na, f, |k, j| if done[j] { frozen[(k, j)] } else { g[(k, j)] as f64 });
        if out.norm_l2().is_finite() {
            Ok((out, stops))
        } else {
            Err(ReconError::Diverged { iteration: iterations, growth: f64::INFINITY })
        }
    }

    /// T = S^T (S S^T + mu I)^-1, n_act x n_pairs.
    pub fn tikhonov_matrix(&self, mu: f64) -> Mat<f64> {
        let m = self.n_pairs;
        let na = self.active.len();
        let mut a = nalgebra::DMatrix::<f64>::from_fn(m, m, |i, j| (0..na).map(|k| self.s[(i, k)] * self.s[(j, k)]).sum());
        for i in 0..m {
            a[(i, i)] += mu;
        }
        let inv = match a.clone().cholesky() {
            Some(c) => c.inverse(),
            None => a.try_inverse().unwrap_or_else(|| nalgebra::DMatrix::zeros(m, m)),
        };
        Mat::<f64>::from_fn(na, m, |k, j| (0..m).map(|i| self.s[(i, k)] * inv[(i, j)]).sum())
    }

    /// Capacitance residual [6.6] per frame, %: 100 |lambda - S K| / |lambda|.
    pub fn residual(&self, lam: MatRef<'_, f64>, k: MatRef<'_, f64>) -> Vec<f64> {
        let mut r = lam.to_owned();
        matmul(r.as_mut(), Accum::Add, self.s.as_ref(), k, -1.0, Par::Seq);
        (0..lam.ncols())
            .map(|j| {
                let num: f64 = (0..self.n_pairs).map(|m| r[(m, j)].powi(2)).sum::<f64>().sqrt();
                let den: f64 = (0..self.n_pairs).map(|m| lam[(m, j)].powi(2)).sum::<f64>().sqrt();
                100.0 * num / den.max(1e-300)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-pair x 2-pixel model on the plain path (`Layout` without symmetry).
    fn tiny(s: &[f64], n_pairs: usize, npix: usize) -> Recon {
        let active: Vec<usize> = (0..npix).collect();
        Recon::with_layout(s, n_pairs, npix, &active, Layout { symmetry: false, ..Layout::default() })
    }

    fn column(v: &[f64]) -> Mat<f64> {
        Mat::<f64>::from_fn(v.len(), 1, |i, _| v[i])
    }

    #[test]
    fn lbp_and_tikhonov_on_tiny_problems() {
        // S = [[0.5, 0.25], [0.25, 0.5]], lambda = (0.5, -0.2):
        // S^T lambda = (0.2, 0.025), S^T 1 = (0.75, 0.75) -> g = (4/15, 1/30).
        let r = tiny(&[0.5, 0.25, 0.25, 0.5], 2, 2);
        let g = r.reconstruct(column(&[0.5, -0.2]).as_ref(), Method::Lbp, true).unwrap();
        assert!((g[(0, 0)] - 4.0 / 15.0).abs() < 1e-15 && (g[(1, 0)] - 1.0 / 30.0).abs() < 1e-15, "{g:?}");
        // sigma_max^2 = largest eigenvalue of S S^T = 0.75^2.
        assert!((r.sigma2 - 0.5625).abs() < 1e-14);
        // S = diag(2, 1), mu = 1: S S^T + mu I = diag(5, 2), so
        // g = (2 lambda_1 / 5, lambda_2 / 2).
        let d = tiny(&[2.0, 0.0, 0.0, 1.0], 2, 2);
        let g = d.reconstruct(column(&[1.0, 0.6]).as_ref(), Method::Tikhonov { mu: 1.0 }, true).unwrap();
        assert!((g[(0, 0)] - 0.4).abs() < 1e-14 && (g[(1, 0)] - 0.3).abs() < 1e-14, "{g:?}");
        // Residual [6.6]: 100 |lambda - S g| / |lambda|.
        let res = d.residual(column(&[1.0, 0.6]).as_ref(), g.as_ref());
        let expect = 100.0 * ((1.0f64 - 0.8).powi(2) + (0.6f64 - 0.3).powi(2)).sqrt() / (1.0f64 + 0.36).sqrt();
        assert!((res[0] - expect).abs() < 1e-12, "{} vs {expect}", res[0]);
    }

    #[test]
    fn one_projected_landweber_step_by_hand() {
        // From the LBP start g0 = (4/15, 1/30) (above): r = lambda - S g0 =
        // (43/120, -17/60), S^T r = (13/120, -5/96); alpha = 3 (< 2/0.5625):
        // g1 = g0 + 3 S^T r = (71/120, -59/480), projected (71/120, 0).
        let r = tiny(&[0.5, 0.25, 0.25, 0.5], 2, 2);
        let lam = column(&[0.5, -0.2]);
        let step = |project| r.reconstruct(lam.as_ref(), Method::Landweber { iterations: 1, alpha: 3.0, project }, true).unwrap();
        let (p, u) = (step(true), step(false));
        // f32 iteration: a few ulps of 1 (6e-8 each).
        let tol = 1e-6;
        assert!((p[(0, 0)] - 71.0 / 120.0).abs() < tol && p[(1, 0)] == 0.0, "{p:?}");
        assert!((u[(0, 0)] - 71.0 / 120.0).abs() < tol && (u[(1, 0)] + 59.0 / 480.0).abs() < tol, "{u:?}");
        // Zero iterations leave the clipped LBP image.
        let z = r.reconstruct(lam.as_ref(), Method::Landweber { iterations: 0, alpha: 3.0, project: true }, true).unwrap();
        assert!((z[(0, 0)] - 4.0 / 15.0).abs() < tol && (z[(1, 0)] - 1.0 / 30.0).abs() < tol);
    }

    #[test]
    fn landweber_converges_on_a_consistent_system() {
        // Well-conditioned symmetric 3 x 3 S (eigenvalues 0.9, 0.5, 0.3, so
        // those of S^T S are 0.81, 0.25, 0.09): lambda = S g_true with g_true
        // inside (0, 1), so the projection is inactive near the solution and
        // the error contracts by at most max |1 - alpha sigma_i^2| = 0.8 per
        // iteration: 1000 iterations reach the f32 floor (~1e-7).
        let s = [0.6, 0.2, 0.1, 0.2, 0.5, 0.2, 0.1, 0.2, 0.6];
        let r = tiny(&s, 3, 3);
        let g_true = [0.2, 0.7, 0.45];
        let lam: Vec<f64> = (0..3).map(|m| (0..3).map(|k| s[m * 3 + k] * g_true[k]).sum()).collect();
        let g = r.reconstruct(column(&lam).as_ref(), Method::Landweber { iterations: 1000, alpha: r.default_alpha(), project: true }, true).unwrap();
        for k in 0..3 {
            assert!((g[(k, 0)] - g_true[k]).abs() < 1e-5, "pixel {k}: {} vs {}", g[(k, 0)], g_true[k]);
        }
        assert!(r.residual(column(&lam).as_ref(), g.as_ref())[0] < 1e-3);
        // A step at or beyond 2 / sigma_max^2 is refused.
        assert!(matches!(
            r.reconstruct(column(&lam).as_ref(), Method::Landweber { iterations: 1, alpha: 2.0 / r.sigma2, project: true }, true),
            Err(ReconError::UnstableStep { .. })
        ));
    }
}
