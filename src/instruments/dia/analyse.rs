//! The DIA analysis (docs/piv.md, "DIA"): the 2D-to-3D volume fraction of
//! a pseudo-2D bed from camera frames.
//!
//! - flat field and normalisation [3.2]: n = clamp((I - dark) / (flat -
//!   dark), 0, 1); eps_2D = mean n over an interrogation area;
//! - conversion [3.3]: eps_3D = A eps_2D / (B - eps_2D), capped at 0.6
//!   when eps_2D >= 0.6 B / (A + 0.6);
//! - calibration: least-squares A, B against the true eps_3D ([`fit_ab`]);
//! - per experiment: B alone from the bed mass [3.4]-[3.5] ([`search_b`]);
//! - particle flux [3.6] ([`flux`]).

use thiserror::Error;

/// Why A, B could not be fitted.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FitError {
    #[error("only {0} usable (eps_2D, eps_3D) samples with 0 < eps_3D < 0.6; need 3")]
    TooFewSamples(usize),
    #[error("degenerate samples (all eps_2D equal)")]
    Degenerate,
    #[error("fit diverged")]
    Diverged,
}

/// Upper bound of the converted volume fraction (random close packing) [3.3].
pub const EPS_CAP: f64 = 0.6;

/// Normalised intensity of one pixel after flat-field correction [3.2]:
/// n = clamp((I - dark) / (flat - dark), 0, 1) (grey levels in, 1 = a bead
/// at the front wall, 0 = gas).
#[inline]
pub fn normalise(i: f32, flat: f32, dark: f32) -> f32 {
    let span = flat - dark;
    if span <= 0.0 {
        return 0.0;
    }
    ((i - dark) / span).clamp(0.0, 1.0)
}

/// A frame normalised pixel by pixel ([`normalise`]).
pub fn normalised(frame: &[f32], flat: &[f32], dark: &[f32]) -> Vec<f32> {
    frame.iter().zip(flat).zip(dark).map(|((i, f), d)| normalise(*i, *f, *d)).collect()
}

/// eps_3D from eps_2D by [3.3] with its cap.
pub fn eps3d(e2: f64, a: f64, b: f64) -> f64 {
    if e2.is_nan() || e2 <= 0.0 {
        return 0.0;
    }
    if e2 >= EPS_CAP * b / (a + EPS_CAP) {
        return EPS_CAP;
    }
    (a * e2 / (b - e2)).clamp(0.0, EPS_CAP)
}

/// Least-squares fit of A and B to (eps_2D, eps_3D) samples: the linear
/// form eps_3D B - A eps_2D = eps_3D eps_2D gives a start, then
/// Gauss-Newton on the residual of [3.3] (uncapped samples with
/// 0 < eps_3D < cap). Returns (A, B, rms residual over all samples).
pub fn fit_ab(e2: &[f64], e3: &[f64]) -> Result<(f64, f64, f64), FitError> {
    let use_: Vec<usize> =
        (0..e2.len()).filter(|&k| e2[k] > 1e-4 && e3[k] > 1e-4 && e3[k] < EPS_CAP - 1e-3 && e2[k].is_finite() && e3[k].is_finite()).collect();
    if use_.len() < 3 {
        return Err(FitError::TooFewSamples(use_.len()));
    }
    // linear start: minimise sum (e3 B - e2 A - e3 e2)^2
    let (mut s11, mut s12, mut s22, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &k in &use_ {
        let (x1, x2, y) = (-e2[k], e3[k], e3[k] * e2[k]);
        s11 += x1 * x1;
        s12 += x1 * x2;
        s22 += x2 * x2;
        r1 += x1 * y;
        r2 += x2 * y;
    }
    let det = s11 * s22 - s12 * s12;
    if det.abs() < 1e-300 {
        return Err(FitError::Degenerate);
    }
    let mut a = (r1 * s22 - r2 * s12) / det;
    let mut b = (s11 * r2 - s12 * r1) / det;
    let emax = use_.iter().map(|&k| e2[k]).fold(0.0, f64::max);
    if !(a > 0.0 && b > emax) {
        a = a.abs().max(0.1);
        b = b.max(emax * 1.2);
    }
    // Gauss-Newton with step halving on f = A e2 / (B - e2)
    let sse = |a: f64, b: f64| -> f64 { use_.iter().map(|&k| (a * e2[k] / (b - e2[k]) - e3[k]).powi(2)).sum() };
    let mut cur = sse(a, b);
    for _ in 0..100 {
        let (mut j11, mut j12, mut j22, mut g1, mut g2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &k in &use_ {
            let d = b - e2[k];
            let f = a * e2[k] / d;
            let (da, db) = (e2[k] / d, -a * e2[k] / (d * d));
            let r = f - e3[k];
            j11 += da * da;
            j12 += da * db;
            j22 += db * db;
            g1 += da * r;
            g2 += db * r;
        }
        let det = j11 * j22 - j12 * j12;
        if det.abs() < 1e-300 {
            break;
        }
        let sa = -(g1 * j22 - g2 * j12) / det;
        let sb = -(j11 * g2 - j12 * g1) / det;
        let mut t = 1.0;
        let mut improved = false;
        for _ in 0..30 {
            let (na, nb) = (a + t * sa, b + t * sb);
            if na > 0.0 && nb > emax {
                let s = sse(na, nb);
                if s <= cur {
                    a = na;
                    b = nb;
                    improved = (cur - s) > 1e-15 * cur.max(1e-300);
                    cur = s;
                    break;
                }
            }
            t *= 0.5;
        }
        if !improved {
            break;
        }
    }
    let rms = (e2.iter().zip(e3).map(|(x, y)| (eps3d(*x, a, b) - y).powi(2)).sum::<f64>() / e2.len() as f64).sqrt();
    if !(a.is_finite() && b.is_finite()) {
        return Err(FitError::Diverged);
    }
    Ok((a, b, rms))
}

/// Bed-mass error E(B) = |m_real - m_calc| / m_real [3.5] with
/// m_calc = rho_p V_bed <eps_3D> [3.4]; `e2` are eps_2D of IAs that tile
/// V_bed (their mean is the volume average).
pub fn bed_mass_error(e2: &[f64], a: f64, b: f64, rho_p: f64, v_bed: f64, m_real: f64) -> f64 {
    let mean = e2.iter().map(|x| eps3d(*x, a, b)).sum::<f64>() / e2.len().max(1) as f64;
    (m_real - rho_p * v_bed * mean).abs() / m_real
}

/// B minimising the bed-mass error with A fixed: m_calc decreases
/// monotonically with B, so the minimum is the root of m_calc(B) = m_real
/// (bisection), or the nearer end of [b_lo, b_hi] when there is none.
pub fn search_b(e2: &[f64], a: f64, rho_p: f64, v_bed: f64, m_real: f64, b_lo: f64, b_hi: f64) -> f64 {
    let signed = |b: f64| {
        let mean = e2.iter().map(|x| eps3d(*x, a, b)).sum::<f64>() / e2.len().max(1) as f64;
        rho_p * v_bed * mean - m_real
    };
    let (mut lo, mut hi) = (b_lo, b_hi);
    let (flo, fhi) = (signed(lo), signed(hi));
    if flo <= 0.0 {
        return lo;
    }
    if fhi >= 0.0 {
        return hi;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if signed(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Time-averaged particle flux [3.6]: `<Phi> = (1/N_t) sum_t v(t) eps(t)`,
/// per IA; `v` and `eps` are `[time][ia]`.
pub fn flux(v: &[Vec<f64>], eps: &[Vec<f64>]) -> Vec<f64> {
    let nt = v.len().max(1) as f64;
    let n = v.first().map(|x| x.len()).unwrap_or(0);
    (0..n).map(|k| v.iter().zip(eps).map(|(vt, et)| vt[k] * et[k]).sum::<f64>() / nt).collect()
}
