//! PIV/DIA plots of a run (docs/piv.md, "Files"): vector field, error
//! map, peak locking, eps_3D scatter with the [3.3] fit curve, bed-mass
//! error vs B [3.4]-[3.5], flux profile [3.6].

use super::analyse::VectorField;
use super::camera::CameraDef;
use super::grid::Grid;
use super::score::PeakLocking;
use crate::instruments::dia::analyse::eps3d;
use crate::plot::{chart, heatmap, Axes, Series};
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

/// Arrow plot of a vector field (image axes, y down), arrows scaled by `scale`.
pub fn quiver(path: &Path, title: &str, vf: &VectorField, w: usize, h: usize, scale: f64) -> Result<()> {
    crate::plot::ensure_fonts();
    let pw = 700u32;
    let ph = ((pw as f64) * h as f64 / w as f64).clamp(250.0, 1400.0) as u32;
    let (cw, chh) = (pw + 90, ph + 90);
    let mut buf = vec![255u8; (cw * chh * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (cw, chh)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..w as f64, h as f64..0.0)
            .map_err(|e| anyhow!("{e}"))?;
        c.configure_mesh().disable_mesh().x_desc("x (px)").y_desc("y (px)").label_style(("sans-serif", 12)).draw().map_err(|e| anyhow!("{e}"))?;
        for k in 0..vf.x.len() {
            let (x, y) = (vf.x[k], vf.y[k]);
            let (x2, y2) = (x + vf.u[k] * scale, y + vf.v[k] * scale);
            let col = if vf.valid[k] { BLUE } else { RED };
            c.draw_series(std::iter::once(PathElement::new(vec![(x, y), (x2, y2)], col.stroke_width(1)))).map_err(|e| anyhow!("{e}"))?;
            c.draw_series(std::iter::once(Circle::new((x2, y2), 1, col.filled()))).map_err(|e| anyhow!("{e}"))?;
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    crate::plot::save_rgb(path, cw, chh, buf)
}

/// Heat map of a per-IA quantity on the grid (row 0 = top of the image).
pub fn grid_map(path: &Path, title: &str, g: &Grid, vals: &[f64], w: usize, h: usize, (vmin, vmax): (f64, f64)) -> Result<()> {
    // heatmap() draws row 0 at the bottom; flip
    let mut flipped = vec![f64::NAN; vals.len()];
    for j in 0..g.ny {
        for i in 0..g.nx {
            flipped[(g.ny - 1 - j) * g.nx + i] = vals[j * g.nx + i];
        }
    }
    heatmap(path, title, "x (px)", "height above frame bottom (px)", &flipped, g.ny, g.nx, (0.0, w as f64), (0.0, h as f64), vmin, vmax)
}

/// The data of a run's figures.
pub struct RunFigures<'a> {
    /// Vectors of pair 0 and their visible truth, px.
    pub vf: &'a VectorField,
    pub vis: &'a [[f64; 2]],
    pub cam: &'a CameraDef,
    /// eps_2D and true eps_3D of every IA of every pair.
    pub eps2d: &'a [f64],
    pub eps3d_true: &'a [f64],
    /// A, B of [3.3] and the B adjusted to the bed mass.
    pub a: f64,
    pub b: f64,
    pub b_adjusted: f64,
    /// Bed-mass error E(B) [3.5] (fraction).
    pub mass_error: &'a dyn Fn(f64) -> f64,
    /// Lower end of the B axis.
    pub b_lo: f64,
    /// Flux [3.6] per IA, measured and true, m/s.
    pub flux_meas: &'a [f64],
    pub flux_true: &'a [f64],
    pub locking: &'a PeakLocking,
}

/// Write the run's figures into `plots`.
pub fn emulator_plots(plots: &Path, f: &RunFigures) -> Result<()> {
    let RunFigures { vf, vis, cam, eps2d: e2, eps3d_true: e3, a, b, b_adjusted: b_adj, mass_error, b_lo, flux_meas: phi_m, flux_true: phi_t, locking } = *f;
    let g = &vf.grid;
    std::fs::create_dir_all(plots)?;
    let (w, h) = (cam.width_px, cam.height_px);
    let vmax = vf.u.iter().chain(vf.v.iter()).map(|x| x.abs()).fold(0.0, f64::max).max(1e-6);
    quiver(&plots.join("piv_vectors.png"), "PIV vectors, pair 0 (red: replaced)", vf, w, h, 16.0 / vmax)?;
    let err: Vec<f64> = (0..vf.x.len())
        .map(|k| if vis[k][0].is_finite() { ((vf.u[k] - vis[k][0]).powi(2) + (vf.v[k] - vis[k][1]).powi(2)).sqrt() } else { f64::NAN })
        .collect();
    grid_map(&plots.join("piv_error_map.png"), "|PIV - visible truth| (px), pair 0", g, &err, w, h, (0.0, 1.0))?;
    // eps3D scatter + fit
    let pts: Vec<(f64, f64)> = e2.iter().zip(e3).map(|(x, y)| (*x, *y)).collect();
    let emax = e2.iter().cloned().fold(0.0, f64::max).max(0.05);
    let curve = |bb: f64| -> Vec<(f64, f64)> { (0..=200).map(|i| emax * i as f64 / 200.0).map(|x| (x, eps3d(x, a, bb))).collect() };
    chart(
        &plots.join("dia_eps3d_fit.png"),
        &format!("DIA: true eps_3D vs eps_2D, fit A = {a:.3}, B = {b:.3} [3.3]"),
        "eps_2D (normalised intensity, IA mean)",
        "eps_3D (true, depth-averaged)",
        &[Series::markers("IAs", pts), Series::line(format!("fit B = {b:.3}"), curve(b)), Series::line(format!("B adjusted = {b_adj:.3}"), curve(b_adj))],
        Axes::default(),
    )?;
    let bs: Vec<(f64, f64)> = (0..=200).map(|i| b_lo + (3.0 * b.max(b_lo) - b_lo) * i as f64 / 200.0).map(|bb| (bb, 100.0 * mass_error(bb))).collect();
    chart(
        &plots.join("dia_bed_mass_error_vs_b.png"),
        "DIA: bed-mass error E vs B [3.4-3.5]",
        "B",
        "E (%)",
        &[Series::line("E(B)", bs)],
        Axes { log_y: false, log_x: false },
    )?;
    // flux profile: mean over the IA rows of the lower half of the frame vs x
    let mut pm = Vec::new();
    let mut pt = Vec::new();
    for i in 0..g.nx {
        let (mut sm, mut st, mut n) = (0.0, 0.0, 0.0);
        for j in g.ny / 2..g.ny {
            sm += phi_m[j * g.nx + i];
            st += phi_t[j * g.nx + i];
            n += 1.0;
        }
        let x_mm = (g.xc(i) + 0.5) / cam.magnification_px_per_m * 1e3 + cam.fov_origin_m[0] * 1e3;
        pm.push((x_mm, sm / n));
        pt.push((x_mm, st / n));
    }
    chart(
        &plots.join("flux_profile.png"),
        "Vertical solids flux [3.6], lower half of the frame",
        "x (mm)",
        "<v_z eps> (m/s)",
        &[Series::line("PIV + DIA", pm), Series::line("true (bulk)", pt)],
        Axes::default(),
    )?;
    let lk: Vec<(f64, f64)> = locking.bins.iter().enumerate().filter(|(_, l)| l.1 > 0).map(|(i, l)| ((i as f64 + 0.5) / 10.0, l.0 / l.1 as f64)).collect();
    chart(
        &plots.join("piv_peak_locking.png"),
        "PIV error vs fractional true displacement",
        "frac(true displacement) (px)",
        "mean error (px)",
        &[Series::markers("mean error", lk)],
        Axes::default(),
    )?;
    Ok(())
}
