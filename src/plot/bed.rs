//! Bed snapshot: front view (x right, z up) of every particle as a disc of
//! its true size, drawn back to front (largest y first) so nearer particles
//! cover farther ones, coloured by speed.

use super::{ensure_fonts, ramp, save_rgb};
use crate::dem::particles::Particles;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

/// Draw the particles inside the bounding box `lo..hi` (m). The view is
/// cropped at `z_top` (m) so that a tall freeboard does not shrink the bed.
pub fn bed_snapshot(path: &Path, p: &Particles, lo: [f64; 3], hi: [f64; 3], z_top: f64, title: &str) -> Result<()> {
    ensure_fonts();
    let width_m = hi[0] - lo[0];
    let height_m = (z_top - lo[2]).max(1e-6);
    let plot_w = 420.0f64;
    let scale = plot_w / width_m; // px per m
    let plot_h = (height_m * scale).clamp(150.0, 1400.0);
    let scale = scale.min(plot_h / height_m);
    let (w, h) = ((plot_w + 190.0) as u32, (plot_h + 90.0) as u32);
    let vmax = p.vel.iter().map(|v| v.norm()).fold(0.0, f64::max).max(1e-6);
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p.pos[b].y.total_cmp(&p.pos[a].y));
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let mut c = ChartBuilder::on(&root)
            .caption(format!("{title} (colour: |v| / {vmax:.3} m/s)"), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(lo[0]..hi[0], lo[2]..z_top)
            .map_err(|e| anyhow!("{e}"))?;
        c.configure_mesh().disable_mesh().x_desc("x [m]").y_desc("z [m]").label_style(("sans-serif", 12)).draw().map_err(|e| anyhow!("{e}"))?;
        // Pixels per metre of the actual plotting area.
        let (px0, _) = c.backend_coord(&(lo[0], lo[2]));
        let (px1, _) = c.backend_coord(&(hi[0], lo[2]));
        let ppm = (px1 - px0) as f64 / width_m;
        let _ = scale;
        let visible: Vec<usize> = order.iter().cloned().filter(|&i| p.pos[i].z <= z_top + p.radius[i]).collect();
        c.draw_series(visible.iter().map(|&i| {
            let x = p.pos[i];
            let rpx = ((p.radius[i] * ppm).round() as i32).max(1);
            let col = ramp(0.15 + 0.85 * p.vel[i].norm() / vmax);
            EmptyElement::at((x.x, x.z))
                + Circle::new((0, 0), rpx, ShapeStyle::from(col).filled())
                + Circle::new((0, 0), rpx, ShapeStyle::from(BLACK.mix(0.4)).stroke_width(1))
        }))
        .map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    save_rgb(path, w, h, buf)
}
