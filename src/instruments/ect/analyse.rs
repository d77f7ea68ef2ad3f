//! The ECT analysis (docs/ect.md, "Reconstruction" and "Normalisation and
//! concentration models"), on capacitances from any source: our emulator or
//! a real sensor's CAPS.csv.
//!
//! normalise [6.4] -> reconstruct the normalised permittivity K (LBP,
//! projected Landweber, Tikhonov: [`super::recon`]) -> eps_p by a
//! concentration model ([6.3] and others: [`super::concentration`]) ->
//! capacitance residual [6.6] per frame. Two ways to choose how far to
//! iterate: the method with the smallest mean residual among those whose
//! images stay in 0 <= eps_p <= alpha ([`select`]), or Landweber stopped per
//! frame by the discrepancy principle ([`analyse_discrepancy`]).

use super::concentration::{normalise, Concentration};
use super::recon::{Method, Recon, ReconError, DEFAULT_RELAXATION_FACTOR, DEFAULT_TIKHONOV_REL};
use super::sensor::Sensor;
use crate::runtime::clock::Stopwatch;
use faer::{Mat, MatRef};

/// The result of the analysis of a batch of frames.
pub struct Analysis {
    /// Normalised capacitances, n_pairs x F.
    pub lam: Mat<f64>,
    /// Reconstructed K on the active pixels, n_act x F.
    pub k: Mat<f64>,
    /// eps_p images (npix each, 0 outside the circle), one per frame.
    pub eps: Vec<Vec<f64>>,
    /// Residual [6.6] per frame, %.
    pub residual: Vec<f64>,
    /// Wall time of the reconstruction (normalise + method), s.
    pub recon_s: f64,
}

/// Which reconstruction, before the model's sigma_max is known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MethodSpec {
    Lbp,
    /// `relaxation`: absolute step; default [`DEFAULT_RELAXATION_FACTOR`] / sigma_max^2.
    Landweber {
        iterations: usize,
        relaxation: Option<f64>,
    },
    /// `mu_rel`: mu in units of sigma_max^2; default [`DEFAULT_TIKHONOV_REL`].
    Tikhonov {
        mu_rel: Option<f64>,
    },
}

impl MethodSpec {
    /// `lbp`, `landweber` or `tikhonov` with their settings; None for another name.
    pub fn parse(name: &str, iterations: usize, relaxation: Option<f64>, mu_rel: Option<f64>) -> Option<MethodSpec> {
        match name {
            "lbp" => Some(MethodSpec::Lbp),
            "landweber" => Some(MethodSpec::Landweber { iterations, relaxation }),
            "tikhonov" => Some(MethodSpec::Tikhonov { mu_rel }),
            _ => None,
        }
    }

    /// The method for a model with sigma_max(S)^2 = `sigma2` (projected
    /// Landweber; absolute Tikhonov mu).
    pub fn method(&self, sigma2: f64) -> Method {
        match *self {
            MethodSpec::Lbp => Method::Lbp,
            MethodSpec::Landweber { iterations, relaxation } => {
                Method::Landweber { iterations, alpha: relaxation.unwrap_or(DEFAULT_RELAXATION_FACTOR / sigma2), project: true }
            }
            MethodSpec::Tikhonov { mu_rel } => Method::Tikhonov { mu: mu_rel.unwrap_or(DEFAULT_TIKHONOV_REL) * sigma2 },
        }
    }
}

/// normalise -> reconstruct -> eps_p -> residual for raw capacitances of
/// `frames` and the calibration frames `empty`, `full` (same unit).
pub fn analyse(
    recon: &Recon,
    sensor: &Sensor,
    frames: &[Vec<f64>],
    empty: &[f64],
    full: &[f64],
    method: Method,
    conc: Concentration,
) -> Result<Analysis, ReconError> {
    let clock = Stopwatch::start();
    let lam = normalise_frames(recon, frames, empty, full);
    let k = recon.reconstruct(lam.as_ref(), method, true)?;
    let recon_s = clock.elapsed().wall_s;
    Ok(analysis_from(recon, sensor, lam, k, conc, recon_s))
}

/// As [`analyse`] with projected Landweber (step `alpha`, at most
/// `max_iterations`) stopped per frame by the discrepancy principle at
/// residual |lambda - S K| <= `threshold` (tau x the noise norm). Returns the
/// analysis and the stopping iteration of each frame.
#[allow(clippy::too_many_arguments)]
pub fn analyse_discrepancy(
    recon: &Recon,
    sensor: &Sensor,
    frames: &[Vec<f64>],
    empty: &[f64],
    full: &[f64],
    max_iterations: usize,
    alpha: f64,
    threshold: f64,
    conc: Concentration,
) -> Result<(Analysis, Vec<usize>), ReconError> {
    let clock = Stopwatch::start();
    let lam = normalise_frames(recon, frames, empty, full);
    let thr = vec![threshold; lam.ncols()];
    let (k, stops) = recon.reconstruct_discrepancy(lam.as_ref(), max_iterations, alpha, &thr)?;
    let recon_s = clock.elapsed().wall_s;
    Ok((analysis_from(recon, sensor, lam, k, conc, recon_s), stops))
}

/// Normalised capacitances [6.4] of the frames, n_pairs x F.
pub fn normalise_frames(recon: &Recon, frames: &[Vec<f64>], empty: &[f64], full: &[f64]) -> Mat<f64> {
    let np = recon.n_pairs;
    let mut lam = Mat::<f64>::zeros(np, frames.len());
    for (j, c) in frames.iter().enumerate() {
        let l = normalise(c, empty, full);
        for m in 0..np {
            lam[(m, j)] = l[m];
        }
    }
    lam
}

/// eps_p images and residuals [6.6] of reconstructed K.
pub fn analysis_from(recon: &Recon, sensor: &Sensor, lam: Mat<f64>, k: Mat<f64>, conc: Concentration, recon_s: f64) -> Analysis {
    let f = lam.ncols();
    let residual = recon.residual(lam.as_ref(), k.as_ref());
    let eps = (0..f)
        .map(|j| {
            let mut img = vec![0.0; recon.npix];
            for (a, &p) in recon.active.iter().enumerate() {
                img[p] = conc.eps_p(k[(a, j)], sensor);
            }
            img
        })
        .collect();
    Analysis { lam, k, eps, residual, recon_s }
}

/// One candidate of the selection by residual.
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    pub method: Method,
    /// Mean residual [6.6] over the frames, %.
    pub residual_percent: f64,
    /// Whether every image keeps K in [0, 1] up to the tolerance (0 <= eps_p <= alpha).
    pub admissible: bool,
}

/// The mean residual [6.6] and admissibility of every candidate that runs
/// (a refused step is left out). `tol`: slack on K in [0, 1].
pub fn select(recon: &Recon, lam: MatRef<'_, f64>, candidates: &[Method], tol: f64) -> Vec<Candidate> {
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
            Some(Candidate { method: m, residual_percent: mean, admissible: ok })
        })
        .collect()
}

/// The admissible candidate with the smallest mean residual.
pub fn best(candidates: &[Candidate]) -> Option<Method> {
    candidates.iter().filter(|c| c.admissible).min_by(|a, b| a.residual_percent.partial_cmp(&b.residual_percent).unwrap()).map(|c| c.method)
}

/// The default candidate set for selection by residual: LBP, projected
/// Landweber 10 to 500 iterations at 0.5, 1 and 1.8 / sigma_max^2, Tikhonov
/// mu = 1e-4, 1e-3, 1e-2 sigma_max^2.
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
