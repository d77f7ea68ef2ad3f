//! Scoring of PIV vectors and of the DIA volume fraction and flux against
//! the simulated truth (docs/piv.md, "Metrics"), through the crate's one
//! metrics library (`crate::score`), and the typed metrics of a run
//! ([`PivMetrics`], serialised into report.json with
//! `crate::report::metrics_of`).

use super::image::TruthField;
use super::truth::IaTruth;
use super::vectors::VectorField;
use crate::score::{correlation, error_stats, valid_fraction};
use serde::Serialize;

/// Errors of measured against true displacements (px unless said).
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct PivScore {
    /// Vectors scored.
    pub n: usize,
    /// Mean error of u and v (measured - true), px.
    pub bias_u: f64,
    pub bias_v: f64,
    /// RMS error of u and v, px.
    pub rms_u: f64,
    pub rms_v: f64,
    /// sqrt(mean(e_u^2 + e_v^2)), px.
    pub rms_total: f64,
    /// Fraction of vectors with |e| <= 0.1 px, <= 0.5 px, > 0.5 px.
    pub frac_within_0p1: f64,
    pub frac_within_0p5: f64,
    pub frac_gt_0p5: f64,
    /// Fraction of vectors measured and accepted (not replaced).
    pub valid_fraction: f64,
}

impl PivScore {
    /// One line for the terminal.
    pub fn summary(&self, border: f64) -> String {
        format!(
            "  scored {} vectors (border {} px): bias u {:+.4} v {:+.4} px | RMS u {:.4} v {:.4} total {:.4} px | |err|>0.5px {:.2}%",
            self.n,
            border,
            self.bias_u,
            self.bias_v,
            self.rms_u,
            self.rms_v,
            self.rms_total,
            100.0 * self.frac_gt_0p5
        )
    }
}

/// (measured, true) displacement pairs collected for one score, px.
#[derive(Debug, Clone, Default)]
pub struct Samples {
    mu: Vec<f64>,
    mv: Vec<f64>,
    tu: Vec<f64>,
    tv: Vec<f64>,
    valid: Vec<bool>,
}

impl Samples {
    pub fn push(&mut self, measured: [f64; 2], truth: [f64; 2], valid: bool) {
        self.mu.push(measured[0]);
        self.mv.push(measured[1]);
        self.tu.push(truth[0]);
        self.tv.push(truth[1]);
        self.valid.push(valid);
    }

    pub fn len(&self) -> usize {
        self.mu.len()
    }

    pub fn is_empty(&self) -> bool {
        self.mu.is_empty()
    }

    /// Bias, RMS and error fractions of the samples.
    pub fn score(&self) -> PivScore {
        let (mu, mv, tu, tv) = (&self.mu, &self.mv, &self.tu, &self.tv);
        let su = error_stats(mu, tu);
        let sv = error_stats(mv, tv);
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
            valid_fraction: valid_fraction(&self.valid),
        }
    }
}

/// Score a vector field against a per-pixel truth, excluding vectors
/// closer than `border` px to an image edge.
pub fn score_against_field(vf: &VectorField, t: &TruthField, border: f64) -> PivScore {
    let (w, h) = (t.w as f64, t.h as f64);
    let mut s = Samples::default();
    for k in 0..vf.x.len() {
        let (x, y) = (vf.x[k], vf.y[k]);
        if x < border || y < border || x > w - border || y > h - border {
            continue;
        }
        s.push([vf.u[k], vf.v[k]], t.sample(x, y), vf.valid[k]);
    }
    s.score()
}

/// Peak locking: the mean error (px) of the u and v components in ten
/// bins of the fractional part of the true displacement.
#[derive(Debug, Clone)]
pub struct PeakLocking {
    /// Per bin [k/10, (k+1)/10): summed error (px) and count.
    pub bins: Vec<(f64, usize)>,
}

impl Default for PeakLocking {
    fn default() -> Self {
        PeakLocking { bins: vec![(0.0, 0); 10] }
    }
}

impl PeakLocking {
    /// Add one component: measured and true displacement, px.
    pub fn add(&mut self, measured: f64, truth: f64) {
        let f = truth - truth.floor();
        let b = ((f * 10.0) as usize).min(9);
        self.bins[b].0 += measured - truth;
        self.bins[b].1 += 1;
    }
}

/// Everything a run's pairs are scored on, collected pair by pair.
#[derive(Debug, Clone, Default)]
pub struct RunSamples {
    /// PIV vs the visible truth (IAs with a visible bead).
    pub piv: Samples,
    /// PIV vs the gradient-energy-weighted visible truth.
    pub piv_vs_gradient_weighted: Samples,
    /// The pixel-weighted visible truth vs the gradient-weighted one.
    pub truth_gap: Samples,
    /// The visible truth vs the bulk truth (wall bias).
    pub wall: Samples,
    pub locking: PeakLocking,
    /// Vectors of all pairs.
    pub vectors: usize,
    /// Analysis wall time of all pairs, s.
    pub analysis_s: f64,
}

impl RunSamples {
    /// Add the vectors of one pair, its truth and its analysis time (s).
    pub fn add_pair(&mut self, vf: &VectorField, t: &IaTruth, analysis_s: f64) {
        self.analysis_s += analysis_s;
        self.vectors += vf.x.len();
        for k in 0..vf.x.len() {
            let (m, vis) = ([vf.u[k], vf.v[k]], t.vis[k]);
            if !vis[0].is_finite() {
                continue;
            }
            self.piv.push(m, vis, vf.valid[k]);
            self.locking.add(m[0], vis[0]);
            self.locking.add(m[1], vis[1]);
            if t.vis_gw[k][0].is_finite() {
                self.piv_vs_gradient_weighted.push(m, t.vis_gw[k], true);
                self.truth_gap.push(vis, t.vis_gw[k], true);
            }
            if t.bulk[k][0].is_finite() {
                self.wall.push(vis, t.bulk[k], true);
            }
        }
    }
}

/// The metrics of a PIV report scored in-sample: the adjusted B is fitted
/// to minimise the bed-mass error on the same frames (so that error is zero
/// by construction), and a self-calibrated A, B [3.3] are fitted on the
/// run's own truth, which makes every eps_3D and flux score in-sample.
pub fn in_sample_keys(m: &crate::report::Metrics) -> Vec<String> {
    let mut keys = vec!["dia_b_adjusted", "dia_bed_mass_error"];
    if m.get("dia_self_calibrated").and_then(|v| v.as_bool()) == Some(true) {
        keys.extend(["dia_a", "dia_b", "dia_eps3d_rms", "dia_eps3d_bias", "dia_eps3d_correlation", "dia_bed_mass_error_calibrated_b"]);
        keys.extend(["flux_rms_m_s", "flux_bias_m_s", "flux_correlation"]);
        keys.extend(["wet_dia_error_x_w_correlation", "wet_dia_bias_wet_minus_dry"]);
    }
    keys.into_iter().filter(|k| m.contains_key(*k)).map(str::to_string).collect()
}

/// The metrics of a run's PIV/DIA instrument (report.json,
/// `instruments.piv.metrics`).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PivMetrics {
    /// Frame pairs recorded.
    pub pairs: usize,
    /// Absent when no pair was recorded.
    #[serde(flatten)]
    pub scores: Option<PairMetrics>,
}

/// The scores of the recorded pairs.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PairMetrics {
    #[serde(flatten)]
    pub vectors: VectorMetrics,
    #[serde(flatten)]
    pub wall: WallBiasMetrics,
    #[serde(flatten)]
    pub dia: DiaMetrics,
    #[serde(flatten)]
    pub flux: FluxMetrics,
    /// Wet beads seen (`wet_darkening` > 0 in a wet scene).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub wet: Option<WetDiaMetrics>,
}

/// What wet, darker beads do to DIA (docs/piv.md, "Wet beads"): over the
/// IAs of all pairs with a visible bead. The DIA error is eps_3D(DIA, A, B)
/// - eps_3D(true), as in `dia_eps3d_rms`.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct WetDiaMetrics {
    /// Mean over the IAs of the visible beads' moisture content X_w (kg/kg).
    pub wet_x_w_visible_mean: f64,
    /// Largest IA mean of the visible beads' X_w (kg/kg).
    pub wet_x_w_visible_max: f64,
    /// Correlation of the DIA error with the visible X_w (negative: the
    /// camera reads wet regions as more dilute).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wet_dia_error_x_w_correlation: Option<f64>,
    /// Mean DIA error in the wettest quarter of the IAs minus that in the
    /// driest quarter (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wet_dia_bias_wet_minus_dry: Option<f64>,
}

impl WetDiaMetrics {
    /// From each pair's visible X_w per IA (empty when dry), the IAs' eps_2D
    /// and true eps_3D of all pairs in the same order, and A, B.
    pub fn of(x_w: &[&[f64]], eps2d: &[f64], eps3d_true: &[f64], a: f64, b: f64) -> Option<WetDiaMetrics> {
        if x_w.iter().any(|x| x.is_empty()) {
            return None;
        }
        let all: Vec<f64> = x_w.iter().flat_map(|x| x.iter().copied()).collect();
        let (mut xs, mut errs) = (Vec::new(), Vec::new());
        for (i, &x) in all.iter().enumerate() {
            if x.is_finite() {
                xs.push(x);
                errs.push(crate::instruments::dia::analyse::eps3d(eps2d[i], a, b) - eps3d_true[i]);
            }
        }
        if xs.is_empty() {
            return None;
        }
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let max = xs.iter().cloned().fold(0.0, f64::max);
        let mut order: Vec<usize> = (0..xs.len()).collect();
        order.sort_by(|&i, &j| xs[i].total_cmp(&xs[j]));
        let q = xs.len() / 4;
        let quarter_mean = |idx: &[usize]| idx.iter().map(|&i| errs[i]).sum::<f64>() / idx.len() as f64;
        let bias = (q > 0).then(|| quarter_mean(&order[xs.len() - q..]) - quarter_mean(&order[..q])).filter(|v| v.is_finite());
        let corr = crate::score::correlation(&errs, &xs);
        Some(WetDiaMetrics {
            wet_x_w_visible_mean: mean,
            wet_x_w_visible_max: max,
            wet_dia_error_x_w_correlation: corr.is_finite().then_some(corr),
            wet_dia_bias_wet_minus_dry: bias,
        })
    }
}

/// PIV displacements against the visible truth (all pairs pooled).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct VectorMetrics {
    /// Mean frame separation dt of the pairs, s.
    pub frame_separation_s: f64,
    /// Vectors of all pairs.
    pub piv_vectors: usize,
    /// RMS of |PIV - visible truth| over the IAs with a visible bead, px.
    pub piv_rms_px: f64,
    /// RMS error of the u (x, right) component, px.
    pub piv_rms_u_px: f64,
    /// RMS error of the v (image y, down) component, px.
    pub piv_rms_v_px: f64,
    /// Mean error of u, px.
    pub piv_bias_u_px: f64,
    /// Mean error of v (image y, down), px.
    pub piv_bias_v_px: f64,
    /// `piv_rms_px` as a velocity [3.1] v = s / (M dt), m/s.
    pub piv_rms_m_s: f64,
    /// `piv_bias_u_px` as a velocity, m/s.
    pub piv_bias_u_m_s: f64,
    /// `piv_bias_v_px` as a velocity, m/s (image axes: positive down).
    pub piv_bias_v_m_s: f64,
    /// Fraction of the scored vectors within 0.1 px of the truth.
    pub piv_frac_within_0p1px: f64,
    /// Fraction of the scored vectors within 0.5 px of the truth.
    pub piv_frac_within_0p5px: f64,
    /// Fraction of the scored vectors measured and accepted.
    pub piv_valid_fraction: f64,
    /// Analysis wall time of all pairs, s.
    pub piv_analysis_s: f64,
    /// Vectors per second of analysis wall time.
    pub piv_vectors_per_s: f64,
    /// RMS of |PIV - gradient-energy-weighted visible truth|, px (diagnostic).
    pub piv_rms_vs_gradient_weighted_truth_px: f64,
    /// RMS difference of the pixel-weighted and the gradient-weighted
    /// visible truth, px (how much the choice of truth matters).
    pub truth_gap_pixel_vs_gradient_weighted_rms_px: f64,
}

impl VectorMetrics {
    /// From the run's samples, the mean frame separation `dt` (s) and the
    /// magnification `m` (px/m).
    pub fn new(s: &RunSamples, dt: f64, m: f64) -> Self {
        let px_to_ms = 1.0 / (m * dt); // [3.1] v = s / (M dt)
        let p = s.piv.score();
        VectorMetrics {
            frame_separation_s: dt,
            piv_vectors: s.vectors,
            piv_rms_px: p.rms_total,
            piv_rms_u_px: p.rms_u,
            piv_rms_v_px: p.rms_v,
            piv_bias_u_px: p.bias_u,
            piv_bias_v_px: p.bias_v,
            piv_rms_m_s: p.rms_total * px_to_ms,
            piv_bias_u_m_s: p.bias_u * px_to_ms,
            piv_bias_v_m_s: p.bias_v * px_to_ms,
            piv_frac_within_0p1px: p.frac_within_0p1,
            piv_frac_within_0p5px: p.frac_within_0p5,
            piv_valid_fraction: p.valid_fraction,
            piv_analysis_s: s.analysis_s,
            piv_vectors_per_s: s.vectors as f64 / s.analysis_s.max(1e-9),
            piv_rms_vs_gradient_weighted_truth_px: s.piv_vs_gradient_weighted.score().rms_total,
            truth_gap_pixel_vs_gradient_weighted_rms_px: s.truth_gap.score().rms_total,
        }
    }
}

/// Wall bias: what the camera sees at the front wall (the visible truth)
/// against the motion of all beads of the IA's column (the bulk truth).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct WallBiasMetrics {
    /// RMS of |visible - bulk|, m/s.
    pub wall_bias_rms_m_s: f64,
    /// RMS of |visible - bulk|, px.
    pub wall_bias_rms_px: f64,
    /// Mean visible - bulk of the horizontal (u) velocity, m/s.
    pub wall_bias_mean_u_m_s: f64,
    /// Mean visible - bulk of the vertical (w, up) velocity, m/s.
    pub wall_bias_mean_w_m_s: f64,
}

impl WallBiasMetrics {
    pub fn new(s: &RunSamples, dt: f64, m: f64) -> Self {
        let px_to_ms = 1.0 / (m * dt);
        let wb = s.wall.score();
        WallBiasMetrics {
            wall_bias_rms_m_s: wb.rms_total * px_to_ms,
            wall_bias_rms_px: wb.rms_total,
            wall_bias_mean_u_m_s: wb.bias_u * px_to_ms,
            wall_bias_mean_w_m_s: -wb.bias_v * px_to_ms,
        }
    }
}

/// DIA: the 2D-to-3D conversion [3.2]-[3.3] and the bed-mass B [3.4]-[3.5].
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct DiaMetrics {
    /// A of [3.3] used for eps_3D (calibration file, or fitted on the run:
    /// in-sample then).
    pub dia_a: f64,
    /// B of [3.3] used for eps_3D (calibration file, or fitted on the run:
    /// in-sample then).
    pub dia_b: f64,
    /// True when A, B were fitted on this run's own truth (every eps_3D and
    /// flux score is then in-sample), false when read from a file.
    pub dia_self_calibrated: bool,
    /// RMS of eps_3D(DIA, A, B) - eps_3D(true) over the IAs of all pairs
    /// (volume fraction, -).
    pub dia_eps3d_rms: f64,
    /// Mean of eps_3D(DIA, A, B) - eps_3D(true) over the IAs of all pairs (-).
    pub dia_eps3d_bias: f64,
    /// Correlation of eps_3D(DIA, A, B) with eps_3D(true) over the IAs (-).
    pub dia_eps3d_correlation: f64,
    /// Mass of the beads whose centres lie in the region the IAs cover
    /// (frame A, mean over the pairs), kg: the "weighed" bed mass of [3.5].
    pub dia_bed_mass_real_kg: f64,
    /// Bed-mass error E = |m_real - m_calc| / m_real [3.5] with B.
    pub dia_bed_mass_error_calibrated_b: f64,
    /// In-sample: B minimising E with A fixed [3.4]-[3.5] on the run's frames.
    pub dia_b_adjusted: f64,
    /// In-sample: E [3.5] at `dia_b_adjusted` (zero by construction when B
    /// can match the mass; a check of the fit, not a score).
    pub dia_bed_mass_error: f64,
}

/// The DIA conversion chosen for a run.
#[derive(Debug, Clone, Copy)]
pub struct DiaConversion {
    pub a: f64,
    pub b: f64,
    pub self_calibrated: bool,
    pub b_adjusted: f64,
}

impl DiaMetrics {
    /// From the conversion, the eps_2D and true eps_3D of all IAs, the real
    /// mass (kg) and the errors E(B) and E(B adjusted).
    pub fn new(c: &DiaConversion, e2: &[f64], e3_true: &[f64], m_real: f64, e_calibrated: f64, e_adjusted: f64) -> Self {
        let e3: Vec<f64> = e2.iter().map(|x| crate::instruments::dia::analyse::eps3d(*x, c.a, c.b)).collect();
        let es = error_stats(&e3, e3_true);
        DiaMetrics {
            dia_a: c.a,
            dia_b: c.b,
            dia_self_calibrated: c.self_calibrated,
            dia_eps3d_rms: es.rms,
            dia_eps3d_bias: es.bias,
            dia_eps3d_correlation: correlation(&e3, e3_true),
            dia_bed_mass_real_kg: m_real,
            dia_bed_mass_error_calibrated_b: e_calibrated,
            dia_b_adjusted: c.b_adjusted,
            dia_bed_mass_error: e_adjusted,
        }
    }
}

/// Time-averaged vertical solids flux [3.6] per IA, PIV + DIA against the
/// bulk truth times the true eps_3D.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct FluxMetrics {
    /// RMS of flux(measured) - flux(true) over the IAs, m/s.
    pub flux_rms_m_s: f64,
    /// Mean of flux(measured) - flux(true) over the IAs, m/s.
    pub flux_bias_m_s: f64,
    /// Correlation of the measured with the true flux over the IAs (-).
    pub flux_correlation: f64,
}

impl FluxMetrics {
    pub fn new(measured: &[f64], truth: &[f64]) -> Self {
        let fs = error_stats(measured, truth);
        FluxMetrics { flux_rms_m_s: fs.rms, flux_bias_m_s: fs.bias, flux_correlation: correlation(measured, truth) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scores_count_errors_against_the_truth() {
        let mut s = Samples::default();
        s.push([1.0, 2.0], [1.0, 2.0], true);
        s.push([1.3, 2.0], [1.0, 2.0], true);
        s.push([1.0, 1.0], [1.0, 2.0], false);
        s.push([1.0, 2.05], [1.0, 2.0], true);
        let p = s.score();
        assert_eq!(p.n, 4);
        assert!((p.bias_u - 0.075).abs() < 1e-12 && (p.bias_v - (-0.95 / 4.0)).abs() < 1e-12);
        assert!((p.rms_total - ((0.09 + 1.0 + 0.0025) / 4.0f64).sqrt()).abs() < 1e-12);
        assert_eq!((p.frac_within_0p1, p.frac_within_0p5, p.frac_gt_0p5, p.valid_fraction), (0.5, 0.75, 0.25, 0.75));
        let mut lock = PeakLocking::default();
        lock.add(2.3, 2.25);
        lock.add(-0.5, -0.75);
        assert_eq!(lock.bins[2].1, 2);
        assert!((lock.bins[2].0 - 0.3).abs() < 1e-12);
    }

    #[test]
    fn metrics_serialise_flat_with_typed_counts_and_flags() {
        let m = PivMetrics { pairs: 0, scores: None };
        let j = crate::report::metrics_of(&m);
        assert_eq!(j.len(), 1);
        assert_eq!(j["pairs"], serde_json::json!(0));
        let s = RunSamples::default();
        let scores = PairMetrics {
            vectors: VectorMetrics::new(&s, 1e-3, 1e4),
            wall: WallBiasMetrics::new(&s, 1e-3, 1e4),
            dia: DiaMetrics::new(&DiaConversion { a: 1.0, b: 1.0, self_calibrated: true, b_adjusted: 1.0 }, &[0.1], &[0.1], 1.0, 0.0, 0.0),
            flux: FluxMetrics::new(&[0.0], &[0.0]),
            wet: None,
        };
        let j = crate::report::metrics_of(&PivMetrics { pairs: 2, scores: Some(scores) });
        assert_eq!(j.len(), 35, "every metric is one flat key");
        assert_eq!(j["dia_self_calibrated"], serde_json::json!(true));
        assert_eq!(j["piv_vectors"], serde_json::json!(0));
        let ins = in_sample_keys(&j);
        assert_eq!(ins.len(), 11, "a self-calibrated run: A, B, eps_3D, mass and flux scores are in-sample");
        assert!(ins.iter().all(|k| j.contains_key(k)));
        let mut from_file = j.clone();
        from_file.insert("dia_self_calibrated".into(), serde_json::json!(false));
        assert_eq!(in_sample_keys(&from_file), ["dia_b_adjusted", "dia_bed_mass_error"]);
    }
}
