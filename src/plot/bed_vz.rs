//! Bed snapshot coloured by the vertical particle velocity, with a colour
//! bar (the thesis's snapshot figures): front view (x right, z up), every
//! particle a disc of its true size, drawn back to front; the colour scale
//! is symmetric, -v_max .. v_max with v_max the largest |v_z| (or a given
//! v_max, so the frames of a series share one scale).

use super::{ensure_fonts, ramp, save_rgb};
use crate::dem::particles::Particles;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

/// The particles of one frame: positions (m), radii (m), vertical
/// velocities (m/s), in the same order.
pub struct BedView<'a> {
    pub pos: &'a [[f64; 3]],
    pub radius: &'a [f64],
    pub vz: &'a [f64],
}

/// Draw the particles inside `lo..hi` (m), cropped at `z_top` (m).
pub fn bed_snapshot_vz(path: &Path, p: &Particles, lo: [f64; 3], hi: [f64; 3], z_top: f64, title: &str) -> Result<()> {
    let pos: Vec<[f64; 3]> = p.pos.iter().map(|x| [x.x, x.y, x.z]).collect();
    let vz: Vec<f64> = p.vel.iter().map(|v| v.z).collect();
    bed_view_vz(path, &BedView { pos: &pos, radius: &p.radius, vz: &vz }, lo, hi, z_top, title, None)
}

/// As [`bed_snapshot_vz`] for any frame; `vmax` (m/s) fixes the colour
/// scale, otherwise it is the frame's largest |v_z|.
pub fn bed_view_vz(path: &Path, p: &BedView, lo: [f64; 3], hi: [f64; 3], z_top: f64, title: &str, vmax: Option<f64>) -> Result<()> {
    ensure_fonts();
    let width_m = hi[0] - lo[0];
    let height_m = (z_top - lo[2]).max(1e-6);
    let plot_w = 420.0f64;
    let plot_h = (height_m * plot_w / width_m).clamp(150.0, 1400.0);
    let (w, h) = ((plot_w + 260.0) as u32, (plot_h + 90.0) as u32);
    let vmax = vmax.unwrap_or_else(|| p.vz.iter().map(|v| v.abs()).fold(0.0, f64::max)).max(1e-6);
    let mut order: Vec<usize> = (0..p.pos.len()).filter(|&i| p.pos[i][2] <= z_top + p.radius[i]).collect();
    order.sort_by(|&a, &b| p.pos[b][1].total_cmp(&p.pos[a][1]));
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let (main, bar) = root.split_horizontally(w - 110);
        let mut c = ChartBuilder::on(&main)
            .caption(format!("{title} (colour: v_z [m/s])"), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(lo[0]..hi[0], lo[2]..z_top)
            .map_err(|e| anyhow!("{e}"))?;
        c.configure_mesh().disable_mesh().x_desc("x [m]").y_desc("z [m]").label_style(("sans-serif", 12)).draw().map_err(|e| anyhow!("{e}"))?;
        let (px0, _) = c.backend_coord(&(lo[0], lo[2]));
        let (px1, _) = c.backend_coord(&(hi[0], lo[2]));
        let ppm = (px1 - px0) as f64 / width_m;
        c.draw_series(order.iter().map(|&i| {
            let x = p.pos[i];
            let rpx = ((p.radius[i] * ppm).round() as i32).max(1);
            let col = ramp((0.5 + 0.5 * p.vz[i] / vmax).clamp(0.0, 1.0));
            EmptyElement::at((x[0], x[2]))
                + Circle::new((0, 0), rpx, ShapeStyle::from(col).filled())
                + Circle::new((0, 0), rpx, ShapeStyle::from(BLACK.mix(0.4)).stroke_width(1))
        }))
        .map_err(|e| anyhow!("{e}"))?;
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(45)
            .margin_right(10)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, -vmax..vmax)
            .map_err(|e| anyhow!("{e}"))?;
        cb.configure_mesh().disable_mesh().disable_x_axis().label_style(("sans-serif", 12)).draw().map_err(|e| anyhow!("{e}"))?;
        let steps = 100;
        cb.draw_series((0..steps).map(|s| {
            let a = -vmax + 2.0 * vmax * s as f64 / steps as f64;
            let b = -vmax + 2.0 * vmax * (s + 1) as f64 / steps as f64;
            Rectangle::new([(0.0, a), (1.0, b)], ramp(s as f64 / steps as f64).filled())
        }))
        .map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    save_rgb(path, w, h, buf)
}
