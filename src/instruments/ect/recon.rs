//! Image reconstruction from normalised capacitances (instruments.md, ECT
//! analysis), batched over frames: a block of frames is a matrix and every
//! step is a faer matrix product. Blocks of [`BLOCK`] frames run in parallel
//! (rayon), each block sequentially, so results do not depend on the thread
//! count. Landweber runs in f32 and, when S has the sensor's mirror
//! symmetries, in the block-diagonal form of [`super::symmetry`].
//!
//! Relaxation: our S is the normalised S of [`super::sensitivity`]
//! (lambda ~ S g, dimensionless). Landweber converges for
//! 0 < alpha sigma_max(S)^2 < 2. The seed's alpha = 0.01 refers to its
//! vendor's scaling; with ours it gives alpha sigma_max^2 ~ 0.002 (the
//! image barely leaves the LBP start in 110 iterations). Our default is
//! alpha = [`DEFAULT_RELAXATION_FACTOR`] / sigma_max^2.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use rayon::prelude::*;

/// Frames per block.
pub const BLOCK: usize = 512;
/// Default Landweber step in units of 1 / sigma_max^2 (< 2 converges).
pub const DEFAULT_RELAXATION_FACTOR: f64 = 1.8;
/// Default discrepancy factor tau of the discrepancy principle (residual
/// reaches tau x the noise norm). Theory asks tau > 1; on phantoms through
/// the nonlinear FEM tau = 1 gave the smallest image error of 1, 1.5, 2, 3
/// (the residual also holds the linear-model error, so larger tau stops
/// small objects too early; `ect sweep`, docs/ect.md).
pub const DEFAULT_TAU: f64 = 1.0;
/// Default Tikhonov regularisation in units of sigma_max^2.
pub const DEFAULT_TIKHONOV_REL: f64 = 1e-3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Linear back projection g = S^T lambda / S^T 1.
    Lbp,
    /// Projected Landweber g <- clip_[0,1](g + alpha S^T (lambda - S g)),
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

#[derive(Debug)]
pub enum ReconError {
    /// Step outside the convergence range 0 < alpha sigma^2 < 2.
    UnstableStep { alpha: f64, limit: f64 },
    /// The iteration was seen to diverge.
    Diverged { iteration: usize, growth: f64 },
}

impl std::fmt::Display for ReconError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReconError::UnstableStep { alpha, limit } => {
                write!(f, "Landweber relaxation {alpha} is not in (0, {limit}) = (0, 2/sigma_max(S)^2): the iteration would diverge")
            }
            ReconError::Diverged { iteration, growth } => write!(f, "Landweber diverged: residual grew by a factor {growth:.3e} by iteration {iteration}"),
        }
    }
}
impl std::error::Error for ReconError {}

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
    sym: Option<super::symmetry::SymModel>,
}

impl Recon {
    /// From a row-major n_pairs x npix S and the active pixel list.
    pub fn new(s_full: &[f64], n_pairs: usize, npix: usize, active: &[usize]) -> Recon {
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
        let ne = (1..=64usize).find(|e| e * (e - 1) / 2 == n_pairs).unwrap_or(0);
        let n = (npix as f64).sqrt().round() as usize;
        let sym = if std::env::var_os("SPOUTLAB_ECT_NO_SYMMETRY").is_some() { None } else { super::symmetry::SymModel::new(s.as_ref(), ne, n, active) };
        Recon { n_pairs, npix, active: active.to_vec(), s, st, s32, st32, lbp_norm, sigma2, sym }
    }

    /// Use the plain (full S) Landweber path.
    pub fn disable_symmetry(&mut self) {
        self.sym = None;
    }

    /// Run the symmetry path with the portable scalar kernel (to check the
    /// AVX2 kernel against it).
    pub fn force_scalar_kernel(&mut self) {
        if let Some(s) = self.sym.as_mut() {
            s.set_kernel(super::kernel::Kernel::Scalar);
        }
    }

    /// The kernel of the symmetry path (None when the plain path runs).
    pub fn kernel(&self) -> Option<super::kernel::Kernel> {
        self.sym.as_ref().map(|s| s.kernel())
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
        let blocks: Vec<Result<(Mat<f64>, Vec<usize>), ReconError>> = (0..nb)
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

    /// Scatter active-pixel values (column j of `k`) into a full npix image.
    pub fn to_image(&self, k: MatRef<'_, f64>, j: usize) -> Vec<f64> {
        let mut img = vec![0.0; self.npix];
        for (a, &p) in self.active.iter().enumerate() {
            img[p] = k[(a, j)];
        }
        img
    }
}

/// Normalised capacitances lambda = (C - C_L)/(C_H - C_L) [6.4] (parallel).
pub fn normalise(c: &[f64], c_empty: &[f64], c_full: &[f64]) -> Vec<f64> {
    c.iter().zip(c_empty.iter().zip(c_full)).map(|(c, (l, h))| (c - l) / (h - l)).collect()
}

/// Inverted Maxwell model [6.3]: relative concentration
/// c = (2 K K_perm + K) / (3 K_perm + K - K K_perm), K_perm = eps_H / eps_L,
/// for the normalised permittivity K (clipped to [0, 1]); eps_p = alpha c.
/// Maps 0 -> 0, 1 -> alpha, monotonic increasing.
pub fn maxwell_eps_p(k: f64, k_perm: f64, alpha: f64) -> f64 {
    let k = k.clamp(0.0, 1.0);
    alpha * (2.0 * k * k_perm + k) / (3.0 * k_perm + k - k * k_perm)
}

/// Exact inverse of the Maxwell-Garnett mixture used by the emulator
/// (particles eps_s in gas eps_g): the solids fraction of a pixel whose
/// normalised permittivity is K (parallel normalisation on eps_L, eps_H).
pub fn mg_inverse_eps_p(k: f64, eps_l: f64, eps_h: f64, eps_s: f64) -> f64 {
    let k = k.clamp(0.0, 1.0);
    let em = eps_l + k * (eps_h - eps_l);
    ((em - eps_l) * (eps_s + 2.0 * eps_l) / ((em + 2.0 * eps_l) * (eps_s - eps_l))).max(0.0)
}

/// Concentration model from K to eps_p.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Concentration {
    /// The seed's inverted Maxwell model [6.3].
    Maxwell,
    /// Exact inversion of the Maxwell-Garnett law (consistent with our emulator).
    MaxwellGarnett,
    /// eps_p = alpha K.
    Parallel,
}

impl Concentration {
    pub fn eps_p(&self, k: f64, sensor: &super::sensor::Sensor) -> f64 {
        let (el, eh) = (sensor.eps_low(), sensor.eps_high());
        match self {
            Concentration::Maxwell => maxwell_eps_p(k, eh / el, sensor.packed_fraction),
            Concentration::MaxwellGarnett => mg_inverse_eps_p(k, el, eh, sensor.particle_permittivity),
            Concentration::Parallel => sensor.packed_fraction * k.clamp(0.0, 1.0),
        }
    }
}

/// Pick the candidate with the smallest mean residual [6.6] among those
/// whose images stay within 0 <= eps_p <= alpha (K in [0, 1] up to `tol`).
/// Returns (index, mean residual %) or None if no candidate is admissible.
pub fn select(recon: &Recon, lam: MatRef<'_, f64>, candidates: &[Method], tol: f64) -> Vec<(Method, f64, bool)> {
    candidates
        .iter()
        .filter_map(|&m| {
            let k = recon.reconstruct(lam, m, true).ok()?;
            let res = recon.residual(lam, k.as_ref());
            let mean = res.iter().sum::<f64>() / res.len().max(1) as f64;
            let mut ok = true;
            for j in 0..k.ncols() {
                for v in k.col(j).iter() {
                    if *v < -tol || *v > 1.0 + tol {
                        ok = false;
                    }
                }
            }
            Some((m, mean, ok))
        })
        .collect()
}

/// The default candidate set for selection by residual.
pub fn default_candidates(sigma2: f64) -> Vec<Method> {
    let mut v = vec![Method::Lbp];
    for &it in &[10usize, 20, 50, 110, 200, 500] {
        for &f in &[0.5, 1.0, 1.8] {
            v.push(Method::Landweber { iterations: it, alpha: f / sigma2, project: true });
        }
    }
    for &mu in &[1e-4, 1e-3, 1e-2] {
        v.push(Method::Tikhonov { mu: mu * sigma2 });
    }
    v
}
