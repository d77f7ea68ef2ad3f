//! ECT as an [`InstrumentKind`]: outside analyses reconstruct each plane's
//! capacitance frames into images, scored against the true solids fraction
//! like the built-in reconstruction ([`super::score::score_plane`]; the
//! residual is the analysis's own business and is not scored).

use super::recon::Recon;
use super::score::score_plane;
use super::sensor::Sensor;
use crate::instruments::plugin::{run_each, Analyses, AnalysisMetrics, InstrumentKind};
use crate::report::metrics_of;
use anyhow::Result;

/// The ECT instrument's kind.
pub struct Ect;

/// The raw data of one ECT plane.
pub struct EctPlane<'a> {
    /// Plane number (1-based, as in the file names).
    pub plane: usize,
    pub sensor: &'a Sensor,
    /// The sensitivity model: S on the active pixels (`recon.s`, electrode
    /// pairs x active pixels) and the active pixel indices (`recon.active`,
    /// row-major in the `pixels x pixels` image).
    pub recon: &'a Recon,
    /// Calibration frames, empty and full sensor, pF per electrode pair.
    pub empty: &'a [f64],
    pub full: &'a [f64],
    /// Measured frames, pF per electrode pair (the pair order of `caps_planeK.csv`).
    pub frames: &'a [Vec<f64>],
    /// Frame times, s.
    pub times_s: &'a [f64],
}

impl InstrumentKind for Ect {
    const NAME: &'static str = "ect";
    type Raw<'a> = EctPlane<'a>;
    /// One solids-fraction image per frame: `pixels x pixels` values,
    /// row-major, 0 outside the circle.
    type Measurement = Vec<Vec<f64>>;
}

/// Run every outside ECT analysis on one plane and score its images
/// against `truth` (one image per frame, same layout) into `out` under the
/// keys `plane<k>_<metric>` of the built-in analysis.
pub fn score_outside(analyses: &mut Analyses, raw: &EctPlane<'_>, truth: &[Vec<f64>], out: &mut AnalysisMetrics) -> Result<()> {
    let names: Vec<String> = analyses.of::<Ect>().iter().map(|a| a.name().to_string()).collect();
    let npix = raw.sensor.pixels * raw.sensor.pixels;
    run_each::<Ect>(analyses.of::<Ect>(), raw, |i, images| {
        anyhow::ensure!(
            images.len() == truth.len() && images.iter().all(|m| m.len() == npix),
            "ECT analysis `{}`: plane {} needs {} images of {npix} pixels, got {} images",
            names[i],
            raw.plane,
            truth.len(),
            images.len()
        );
        let (metrics, _) = score_plane(&images, truth, &[], &raw.recon.active);
        let entry = out.entry(names[i].clone()).or_default();
        for (k, v) in metrics_of(&metrics) {
            entry.insert(format!("plane{}_{k}", raw.plane), v);
        }
        Ok(())
    })
}
