//! Scoring of the ECT measurement against the simulated truth (docs/ect.md,
//! "Ground truth and metrics"): per plane, the reconstructed eps_p images
//! against the slab-averaged true eps_p on the active pixels, as time-mean
//! and RMS maps and frame by frame; per run, the field model and the
//! throughput. Metrics go into report.json through
//! [`crate::report::metrics_of`]: the run's under their names, each plane's
//! as `plane<k>_<name>` (k = 1, 2, ... in the order of `planes_m`). A metric
//! that cannot be computed (no finite value) is left out.

use super::series::mean_rms;
use crate::report::metrics_of;
use crate::score::{correlation, error_stats, relative_error};
use serde::{Serialize, Serializer};

/// The value when finite.
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Mean of the finite values (NaN when there is none).
fn mean_finite(v: &[f64]) -> f64 {
    let g: Vec<f64> = v.iter().cloned().filter(|x| x.is_finite()).collect();
    if g.is_empty() {
        f64::NAN
    } else {
        g.iter().sum::<f64>() / g.len() as f64
    }
}

/// Scores of one sensor plane. eps_p is the solids volume fraction (-);
/// "relative error" is |m - t| / |t| over the active pixels (Euclidean
/// norms), "correlation" Pearson's coefficient over the active pixels.
#[derive(Debug, Clone, Default, Serialize, schemars::JsonSchema)]
pub struct PlaneMetrics {
    /// Relative error of the time-mean eps_p map.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_map_rel_error: Option<f64>,
    /// Correlation of the time-mean eps_p map with the true one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_map_correlation: Option<f64>,
    /// RMS over the pixels of (measured - true) time-mean eps_p (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_map_rms_error_eps_p: Option<f64>,
    /// Mean over the pixels of (measured - true) time-mean eps_p (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_map_bias_eps_p: Option<f64>,
    /// Relative error of the RMS-fluctuation (standard deviation) map of eps_p.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_map_rel_error: Option<f64>,
    /// Correlation of the RMS-fluctuation map with the true one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_map_correlation: Option<f64>,
    /// RMS over the pixels of (measured - true) RMS fluctuation of eps_p (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_map_rms_error_eps_p: Option<f64>,
    /// Pixel mean of the true time-mean eps_p (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_mean_eps_p: Option<f64>,
    /// Pixel mean of the measured time-mean eps_p (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measured_mean_eps_p: Option<f64>,
    /// Mean over the frames of the per-frame relative error of eps_p.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_rel_error: Option<f64>,
    /// Mean over the frames of the per-frame correlation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_correlation: Option<f64>,
    /// Mean over the frames of the per-frame RMS error of eps_p (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_rms_error_eps_p: Option<f64>,
    /// Mean over the frames of the capacitance residual [6.6], %.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residual_percent: Option<f64>,
    /// Frames of the plane.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<usize>,
    /// Wet particles seen (`moisture` not `ignore`): pixel mean of the
    /// true time-mean water volume fraction of the slab (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_mean_water_fraction: Option<f64>,
    /// Wet: pixel mean of the time-mean water signal (wet minus dry
    /// reading of the same frames and noise), apparent eps_p (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wet_signal_eps_p: Option<f64>,
    /// Wet: correlation of the time-mean water signal map with the true
    /// time-mean water map (does ECT show where the water is).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wet_signal_map_correlation: Option<f64>,
    /// Wet: correlation over the frames of the pixel-mean signal with the
    /// pixel-mean true water fraction (does ECT follow the wetting in time).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wet_signal_series_correlation: Option<f64>,
    /// Wet: least-squares slope of the signal on the water fraction over
    /// pixels and frames: apparent eps_p per unit water volume fraction (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wet_signal_per_water: Option<f64>,
}

impl PlaneMetrics {
    /// Fill the wet metrics from the wetting scores.
    pub fn set_wetting(&mut self, w: &super::wet::WettingScores) {
        self.true_mean_water_fraction = finite(w.true_mean_water_fraction);
        self.wet_signal_eps_p = finite(w.signal_mean_eps_p);
        self.wet_signal_map_correlation = finite(w.signal_map_correlation);
        self.wet_signal_series_correlation = finite(w.signal_series_correlation);
        self.wet_signal_per_water = finite(w.signal_per_water);
    }
}

/// Per-frame scores of one plane, for the run totals.
#[derive(Debug, Clone, Default)]
pub struct FrameScores {
    /// RMS error of eps_p per frame (-).
    pub rms_error: Vec<f64>,
    /// Residual [6.6] per frame, %.
    pub residual: Vec<f64>,
}

/// Score one plane: measured and true eps_p images (n x n each, one per
/// frame), the residual [6.6] per frame, and the active pixel indices.
pub fn score_plane(measured: &[Vec<f64>], truth: &[Vec<f64>], residual: &[f64], active: &[usize]) -> (PlaneMetrics, FrameScores) {
    let act = |v: &[f64]| active.iter().map(|&p| v[p]).collect::<Vec<f64>>();
    let (mm, mr) = mean_rms(measured);
    let (tm, tr) = mean_rms(truth);
    let (mm, mr, tm, tr) = (act(&mm), act(&mr), act(&tm), act(&tr));
    let mean_stats = error_stats(&mm, &tm);
    let mut fe = Vec::with_capacity(measured.len());
    let mut fc = Vec::with_capacity(measured.len());
    let mut fr = Vec::with_capacity(measured.len());
    for (m, t) in measured.iter().zip(truth) {
        let (a, b) = (act(m), act(t));
        fe.push(relative_error(&a, &b));
        fc.push(correlation(&a, &b));
        fr.push(error_stats(&a, &b).rms);
    }
    let metrics = PlaneMetrics {
        mean_map_rel_error: finite(relative_error(&mm, &tm)),
        mean_map_correlation: finite(correlation(&mm, &tm)),
        mean_map_rms_error_eps_p: finite(mean_stats.rms),
        mean_map_bias_eps_p: finite(mean_stats.bias),
        rms_map_rel_error: finite(relative_error(&mr, &tr)),
        rms_map_correlation: finite(correlation(&mr, &tr)),
        rms_map_rms_error_eps_p: finite(error_stats(&mr, &tr).rms),
        true_mean_eps_p: finite(tm.iter().sum::<f64>() / active.len() as f64),
        measured_mean_eps_p: finite(mm.iter().sum::<f64>() / active.len() as f64),
        frame_rel_error: finite(mean_finite(&fe)),
        frame_correlation: finite(mean_finite(&fc)),
        frame_rms_error_eps_p: finite(mean_finite(&fr)),
        residual_percent: finite(mean_finite(residual)),
        frames: Some(measured.len()),
        ..Default::default()
    };
    (metrics, FrameScores { rms_error: fr, residual: residual.to_vec() })
}

/// The planes' metrics, serialised as `plane<k>_<name>` entries.
#[derive(Debug, Clone, Default)]
pub struct Planes(pub Vec<(usize, PlaneMetrics)>);

/// The per-plane keys are listed from [`PlaneMetrics`] with their prefix
/// (`docs/metrics.md`); the flattened map itself adds no fixed key.
impl schemars::JsonSchema for Planes {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Planes".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({ "type": "object" })
    }
}

impl Serialize for Planes {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().flat_map(|(k, p)| metrics_of(p).into_iter().map(move |(name, v)| (format!("plane{k}_{name}"), v))))
    }
}

/// Metrics of the ECT instrument of a run.
#[derive(Debug, Clone, Default, Serialize, schemars::JsonSchema)]
pub struct EctMetrics {
    /// Nodes of the field-model mesh.
    pub mesh_nodes: usize,
    /// True when S came from the calibration cache, false when computed.
    pub s_from_cache: bool,
    /// Wall time of one nonlinear forward solve (all excitations) per
    /// emulated frame, ms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub forward_solve_ms_per_frame: Option<f64>,
    /// Frames reconstructed per second of wall time (normalisation and
    /// method, all planes), 1/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames_per_s: Option<f64>,
    /// Mean over the frames of all planes of the per-frame RMS error of eps_p (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_rms_error_eps_p: Option<f64>,
    /// Mean over the frames of all planes of the residual [6.6], %.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residual_percent: Option<f64>,
    /// Wall time of the instrument's analysis stage outside the forward
    /// solves and the reconstructions (field model, S, files, plots), s.
    pub setup_s: f64,
    /// Per plane, keys `plane<k>_<name>`.
    #[serde(flatten)]
    pub planes: Planes,
}

/// Run totals gathered over the planes.
#[derive(Debug, Clone, Default)]
pub struct Totals {
    /// Forward solves and their wall time, s.
    pub solves: usize,
    pub solve_s: f64,
    /// Reconstructed frames and their wall time, s.
    pub recon_frames: usize,
    pub recon_s: f64,
    pub frames: FrameScores,
}

impl Totals {
    pub fn add(&mut self, frames: usize, solve_s: f64, recon_s: f64, scores: FrameScores) {
        self.solves += frames;
        self.solve_s += solve_s;
        self.recon_frames += frames;
        self.recon_s += recon_s;
        self.frames.rms_error.extend(scores.rms_error);
        self.frames.residual.extend(scores.residual);
    }
}

impl EctMetrics {
    /// The run metrics from the totals, the planes' metrics and the wall time
    /// of the whole stage, s.
    pub fn new(mesh_nodes: usize, s_from_cache: bool, totals: &Totals, planes: Vec<(usize, PlaneMetrics)>, stage_s: f64) -> EctMetrics {
        let mean_of_finite = |v: &[f64]| {
            let g: Vec<f64> = v.iter().cloned().filter(|x| x.is_finite()).collect();
            (!g.is_empty()).then(|| g.iter().sum::<f64>() / g.len() as f64)
        };
        EctMetrics {
            mesh_nodes,
            s_from_cache,
            forward_solve_ms_per_frame: (totals.solves > 0).then(|| 1e3 * totals.solve_s / totals.solves as f64),
            frames_per_s: (totals.recon_frames > 0 && totals.recon_s > 0.0).then(|| totals.recon_frames as f64 / totals.recon_s),
            frame_rms_error_eps_p: mean_of_finite(&totals.frames.rms_error),
            residual_percent: mean_of_finite(&totals.frames.residual),
            setup_s: stage_s - totals.solve_s - totals.recon_s,
            planes: Planes(planes),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_metrics_are_prefixed_and_non_finite_ones_left_out() {
        // Two pixels, two frames: measured = truth + 0.1 everywhere.
        let truth = vec![vec![0.2, 0.4], vec![0.4, 0.2]];
        let measured: Vec<Vec<f64>> = truth.iter().map(|t| t.iter().map(|v| v + 0.1).collect()).collect();
        let (p, f) = score_plane(&measured, &truth, &[1.0, f64::NAN], &[0, 1]);
        assert!((p.mean_map_bias_eps_p.unwrap() - 0.1).abs() < 1e-12);
        assert!((p.frame_rms_error_eps_p.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(p.residual_percent, Some(1.0));
        // The time-mean maps are uniform: their correlation is undefined.
        assert_eq!(p.mean_map_correlation, None);
        let m = EctMetrics::new(10, true, &Totals { solves: 2, solve_s: 0.5, recon_frames: 2, recon_s: 0.1, frames: f }, vec![(2, p)], 1.0);
        let j = metrics_of(&m);
        assert_eq!(j["plane2_frames"], serde_json::json!(2));
        assert_eq!(j["s_from_cache"], serde_json::json!(true));
        assert_eq!(j["residual_percent"], serde_json::json!(1.0));
        assert!(!j.contains_key("plane2_mean_map_correlation") && !j.contains_key("frames"));
        assert!((j["forward_solve_ms_per_frame"].as_f64().unwrap() - 250.0).abs() < 1e-9);
    }
}
