//! Scoring of PIV vectors against a truth (instruments.md, PIV metrics),
//! through the crate's one metrics library (`crate::score`).

use super::analyze::VectorField;
use super::image::TruthField;
use serde::Serialize;

#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct PivScore {
    pub n: usize,
    pub bias_u: f64,
    pub bias_v: f64,
    pub rms_u: f64,
    pub rms_v: f64,
    /// sqrt(mean(e_u^2 + e_v^2)), px.
    pub rms_total: f64,
    pub frac_within_0p1: f64,
    pub frac_within_0p5: f64,
    pub frac_gt_0p5: f64,
    pub valid_fraction: f64,
}

/// Score measured (u, v) against true (u, v), all px.
pub fn score_vectors(mu: &[f64], mv: &[f64], tu: &[f64], tv: &[f64], valid: &[bool]) -> PivScore {
    let su = crate::score::error_stats(mu, tu);
    let sv = crate::score::error_stats(mv, tv);
    let n = mu.len().max(1) as f64;
    let e: Vec<f64> = (0..mu.len()).map(|k| ((mu[k] - tu[k]).powi(2) + (mv[k] - tv[k]).powi(2)).sqrt()).collect();
    PivScore {
        n: mu.len(),
        bias_u: su.bias,
        bias_v: sv.bias,
        rms_u: su.rms,
        rms_v: sv.rms,
        rms_total: (su.rms * su.rms + sv.rms * sv.rms).sqrt(),
        frac_within_0p1: e.iter().filter(|x| **x <= 0.1).count() as f64 / n,
        frac_within_0p5: e.iter().filter(|x| **x <= 0.5).count() as f64 / n,
        frac_gt_0p5: e.iter().filter(|x| **x > 0.5).count() as f64 / n,
        valid_fraction: crate::score::valid_fraction(valid),
    }
}

/// Score a vector field against a per-pixel truth, excluding vectors
/// closer than `border` px to an image edge (as the peer does).
pub fn score_against_field(vf: &VectorField, t: &TruthField, border: f64) -> PivScore {
    let (w, h) = (t.w as f64, t.h as f64);
    let (mut mu, mut mv, mut tu, mut tv, mut va) = (vec![], vec![], vec![], vec![], vec![]);
    for k in 0..vf.x.len() {
        let (x, y) = (vf.x[k], vf.y[k]);
        if x < border || y < border || x > w - border || y > h - border {
            continue;
        }
        let tr = t.sample(x, y);
        mu.push(vf.u[k]);
        mv.push(vf.v[k]);
        tu.push(tr[0]);
        tv.push(tr[1]);
        va.push(vf.valid[k]);
    }
    score_vectors(&mu, &mv, &tu, &tv, &va)
}
