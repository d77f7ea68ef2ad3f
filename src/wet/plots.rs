//! Figures of the wet stage (`docs/wet.md`, Outputs): the bed's mean
//! restitution over time (the thesis's Figure 4.2), the mean moisture with
//! its spread, the final moisture distribution, the bed height.

use super::report::histogram;
use super::Wet;
use crate::plot::{self, Axes, Series};
use anyhow::Result;
use std::path::Path;

/// Write `wet_e_n.png`, `wet_moisture.png`, `wet_moisture_histogram.png`
/// `wet_e_n_map.png`, `wet_bed_height.png` and `wet_stages.png` into
/// `dir`; `dp` the pressure-drop series (times s, Pa) when there is gas.
pub fn plots(wet: &Wet, dp: Option<(&[f64], &[f64])>, dir: &Path, name: &str) -> Result<()> {
    let s = &wet.series;
    let pts = |v: &[f64]| s.t_s.iter().cloned().zip(v.iter().cloned()).collect::<Vec<_>>();
    plot::chart(
        &dir.join("wet_e_n.png"),
        &format!("{name}: mean normal restitution"),
        "t [s]",
        "<e_n> [-]",
        &[Series::line("mean over particles", pts(&s.mean_e_n))],
        Axes::default(),
    )?;
    let hi: Vec<f64> = s.mean_x_w.iter().zip(&s.sd_x_w).map(|(m, d)| m + d).collect();
    let lo: Vec<f64> = s.mean_x_w.iter().zip(&s.sd_x_w).map(|(m, d)| (m - d).max(0.0)).collect();
    plot::chart(
        &dir.join("wet_moisture.png"),
        &format!("{name}: moisture content X_w [4.16]"),
        "t [s]",
        "X_w [kg/kg]",
        &[
            Series::line("mean", pts(&s.mean_x_w)),
            Series::line("mean + sd", pts(&hi)),
            Series::line("mean - sd", pts(&lo)),
            Series::line("max", pts(&s.max_x_w)),
        ],
        Axes::default(),
    )?;
    let xs: Vec<f64> = (0..wet.moisture.len()).map(|i| wet.moisture.x_w(i)).collect();
    let h = histogram(&xs, 20);
    let bars: Vec<(f64, f64)> = h.counts.iter().enumerate().map(|(k, &c)| (0.5 * (h.edges[k] + h.edges[k + 1]), c as f64)).collect();
    plot::chart(
        &dir.join("wet_moisture_histogram.png"),
        &format!("{name}: final moisture distribution"),
        "X_w [kg/kg]",
        "particles",
        &[Series::markers("per bin", bars)],
        Axes::default(),
    )?;
    let m = wet.par.map;
    let (e_lo, e_hi) = (wet.par.law.e_sat, wet.par.law.e_dry);
    plot::heatmap(
        &dir.join("wet_e_n_map.png"),
        &format!("{name}: time-averaged e_n (y-average)"),
        "x [m]",
        "z [m]",
        &wet.e_n_map(),
        m.n[1],
        m.n[0],
        (m.lo[0], m.lo[0] + m.n[0] as f64 * m.h[0]),
        (m.lo[1], m.lo[1] + m.n[1] as f64 * m.h[1]),
        e_lo,
        e_hi,
    )?;
    plot::chart(
        &dir.join("wet_bed_height.png"),
        &format!("{name}: mean particle height"),
        "t [s]",
        "<z> [m]",
        &[Series::line("bed height", pts(&s.bed_height_m))],
        Axes::default(),
    )?;
    stage_plot(wet, dp, dir, name)
}

/// `wet_stages.png`: per stage of wetting (at the window's mid time) the
/// bed height's mean and mean +- RMS, and the same of the pressure drop
/// scaled by the stages' largest mean (so both share one axis).
fn stage_plot(wet: &Wet, dp: Option<(&[f64], &[f64])>, dir: &Path, name: &str) -> Result<()> {
    let st = wet.stages(dp);
    let mid = |k: usize| 0.5 * (st[k].from_s + st[k].to_s);
    let h_top = st.iter().map(|s| s.bed_height_mean_m).fold(0.0, f64::max).max(1e-300);
    let p_top = st.iter().map(|s| s.pressure_drop_mean_pa.abs()).fold(0.0, f64::max).max(1e-300);
    let pick = |f: &dyn Fn(&super::stages::WetStage) -> f64| (0..st.len()).map(|k| (mid(k), f(&st[k]))).collect::<Vec<_>>();
    let mut series = vec![
        Series::markers("bed height mean / max", pick(&|s| s.bed_height_mean_m / h_top)),
        Series::markers("bed height mean + RMS", pick(&|s| (s.bed_height_mean_m + s.bed_height_rms_m) / h_top)),
        Series::markers("bed height mean - RMS", pick(&|s| (s.bed_height_mean_m - s.bed_height_rms_m) / h_top)),
    ];
    if dp.is_some() {
        series.push(Series::markers(format!("pressure drop mean / {:.0} Pa", p_top), pick(&|s| s.pressure_drop_mean_pa / p_top)));
        series.push(Series::markers("pressure drop mean + RMS", pick(&|s| (s.pressure_drop_mean_pa + s.pressure_drop_rms_pa) / p_top)));
        series.push(Series::markers("pressure drop mean - RMS", pick(&|s| (s.pressure_drop_mean_pa - s.pressure_drop_rms_pa) / p_top)));
    }
    plot::chart(
        &dir.join("wet_stages.png"),
        &format!("{name}: stages of wetting (bed height max {:.4} m)", h_top),
        "stage mid time [s]",
        "value / largest stage mean [-]",
        &series,
        Axes::default(),
    )?;
    Ok(())
}
