//! PNG plots shared by every stage: line/scatter charts, colour maps and the
//! bed snapshot. Rendering happens in memory (plotters' bitmap backend with
//! an embedded DejaVu font, nothing from the system), then the PNG is written
//! atomically.

pub mod bed;
pub mod bed_vz;

use crate::io::atomic::write_atomic;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONTS: Once = Once::new();

/// Register the embedded font under the family name "sans-serif".
pub fn ensure_fonts() {
    FONTS.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// Encode an RGB buffer of `w` x `h` pixels as PNG at `path` (atomically).
pub fn save_rgb(path: &Path, w: u32, h: u32, buf: Vec<u8>) -> Result<()> {
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| anyhow!("plot buffer size mismatch"))?;
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)?;
    write_atomic(path, &bytes)
}

/// One data series of a chart.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
}

impl Series {
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, markers: false }
    }
    pub fn markers(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, markers: true }
    }
}

/// Axis options for [`chart`].
#[derive(Clone, Copy, Default)]
pub struct Axes {
    pub log_x: bool,
    pub log_y: bool,
}

fn bounds(vals: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return if log { (1e-3, 1.0) } else { (0.0, 1.0) };
    }
    if log {
        (lo / 1.5, hi * 1.5)
    } else {
        let pad = if hi > lo { 0.05 * (hi - lo) } else { lo.abs().max(1e-12) * 0.1 };
        (lo - pad, hi + pad)
    }
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Compact tick label: plain for 1e-3 <= |v| < 1e5, else one-digit exponent form.
fn tick(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.0e}")
    }
}

/// A chart of several series with a legend, saved as PNG.
pub fn chart(path: &Path, title: &str, xlabel: &str, ylabel: &str, series: &[Series], axes: Axes) -> Result<()> {
    ensure_fonts();
    let (w, h) = (900u32, 600u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let (x0, x1) = bounds(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)), axes.log_x);
        let (y0, y1) = bounds(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)), axes.log_y);
        let mut b = ChartBuilder::on(&root);
        b.caption(title, ("sans-serif", 22)).margin(12).x_label_area_size(45).y_label_area_size(70);
        macro_rules! draw {
            ($c:expr) => {{
                let mut c = $c;
                c.configure_mesh()
                    .x_desc(xlabel)
                    .y_desc(ylabel)
                    .x_labels(8)
                    .y_labels(8)
                    .x_label_formatter(&|v| tick(*v))
                    .y_label_formatter(&|v| tick(*v))
                    .label_style(("sans-serif", 14))
                    .draw()
                    .map_err(|e| anyhow!("{e}"))?;
                for (k, s) in series.iter().enumerate() {
                    let col = PALETTE[k % PALETTE.len()];
                    let pts: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .cloned()
                        .filter(|p| p.0.is_finite() && p.1.is_finite() && (!axes.log_x || p.0 > 0.0) && (!axes.log_y || p.1 > 0.0))
                        .collect();
                    if s.markers {
                        c.draw_series(pts.iter().map(|p| Circle::new(*p, 3, col.filled())))
                            .map_err(|e| anyhow!("{e}"))?
                            .label(s.name.clone())
                            .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
                    } else {
                        c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                            .map_err(|e| anyhow!("{e}"))?
                            .label(s.name.clone())
                            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
                        c.draw_series(pts.iter().map(|p| Circle::new(*p, 2, col.filled()))).map_err(|e| anyhow!("{e}"))?;
                    }
                }
                c.configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 13))
                    .draw()
                    .map_err(|e| anyhow!("{e}"))?;
            }};
        }
        match (axes.log_x, axes.log_y) {
            (false, false) => draw!(b.build_cartesian_2d(x0..x1, y0..y1).map_err(|e| anyhow!("{e}"))?),
            (true, false) => draw!(b.build_cartesian_2d((x0..x1).log_scale(), y0..y1).map_err(|e| anyhow!("{e}"))?),
            (false, true) => draw!(b.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(|e| anyhow!("{e}"))?),
            (true, true) => draw!(b.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()).map_err(|e| anyhow!("{e}"))?),
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    save_rgb(path, w, h, buf)
}

/// Perceptual-ish colour ramp (blue -> cyan -> yellow -> red) for t in [0, 1].
pub fn ramp(t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let stops = [(0.0, (48, 18, 59)), (0.25, (40, 120, 230)), (0.5, (40, 220, 160)), (0.75, (250, 200, 40)), (1.0, (200, 30, 20))];
    for w in stops.windows(2) {
        let (a, ca) = w[0];
        let (b, cb) = w[1];
        if t <= b {
            let f = (t - a) / (b - a);
            let mix = |x: u8, y: u8| (x as f64 + f * (y as f64 - x as f64)).round() as u8;
            return RGBColor(mix(ca.0, cb.0), mix(ca.1, cb.1), mix(ca.2, cb.2));
        }
    }
    RGBColor(200, 30, 20)
}

/// A colour map of `values` (row-major, `nrows` x `ncols`, row 0 at the
/// bottom: y increases upwards) over the physical extent `x_range` x
/// `y_range`, with a colour bar from `vmin` to `vmax`. NaN cells are grey.
#[allow(clippy::too_many_arguments)]
pub fn heatmap(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    values: &[f64],
    nrows: usize,
    ncols: usize,
    x_range: (f64, f64),
    y_range: (f64, f64),
    vmin: f64,
    vmax: f64,
) -> Result<()> {
    heatmap_with_arrows(path, title, xlabel, ylabel, values, nrows, ncols, x_range, y_range, vmin, vmax, &[])
}

/// An arrow from `from` by `delta`, both in plot coordinates.
#[derive(Debug, Clone, Copy)]
pub struct Arrow {
    pub from: (f64, f64),
    pub delta: (f64, f64),
}

/// [`heatmap`] with `arrows` drawn over it (black shafts, open heads of a
/// quarter of the arrow's length).
#[allow(clippy::too_many_arguments)]
pub fn heatmap_with_arrows(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    values: &[f64],
    nrows: usize,
    ncols: usize,
    x_range: (f64, f64),
    y_range: (f64, f64),
    vmin: f64,
    vmax: f64,
    arrows: &[Arrow],
) -> Result<()> {
    ensure_fonts();
    let aspect = (y_range.1 - y_range.0) / (x_range.1 - x_range.0);
    let plot_w = 600.0f64;
    let plot_h = (plot_w * aspect).clamp(200.0, 1200.0);
    let (w, h) = ((plot_w + 230.0) as u32, (plot_h + 110.0) as u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let (main, bar) = root.split_horizontally(w - 120);
        let mut c = ChartBuilder::on(&main)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
            .map_err(|e| anyhow!("{e}"))?;
        c.configure_mesh().disable_mesh().x_desc(xlabel).y_desc(ylabel).label_style(("sans-serif", 13)).draw().map_err(|e| anyhow!("{e}"))?;
        let dx = (x_range.1 - x_range.0) / ncols as f64;
        let dy = (y_range.1 - y_range.0) / nrows as f64;
        let span = if vmax > vmin { vmax - vmin } else { 1.0 };
        c.draw_series((0..nrows).flat_map(|r| (0..ncols).map(move |k| (r, k))).map(|(r, k)| {
            let v = values[r * ncols + k];
            let col = if v.is_finite() { ramp((v - vmin) / span) } else { RGBColor(200, 200, 200) };
            let x = x_range.0 + k as f64 * dx;
            let y = y_range.0 + r as f64 * dy;
            Rectangle::new([(x, y), (x + dx, y + dy)], col.filled())
        }))
        .map_err(|e| anyhow!("{e}"))?;
        c.draw_series(arrows.iter().flat_map(|a| {
            let (x0, y0) = a.from;
            let (x1, y1) = (x0 + a.delta.0, y0 + a.delta.1);
            let head = |angle: f64| {
                let (c, s) = (angle.cos(), angle.sin());
                let (hx, hy) = (-0.25 * a.delta.0, -0.25 * a.delta.1);
                (x1 + c * hx - s * hy, y1 + s * hx + c * hy)
            };
            [
                PathElement::new(vec![(x0, y0), (x1, y1)], BLACK.stroke_width(1)),
                PathElement::new(vec![head(0.45), (x1, y1), head(-0.45)], BLACK.stroke_width(1)),
            ]
        }))
        .map_err(|e| anyhow!("{e}"))?;
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(50)
            .margin_right(10)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, vmin..vmin + span)
            .map_err(|e| anyhow!("{e}"))?;
        cb.configure_mesh().disable_mesh().disable_x_axis().label_style(("sans-serif", 12)).draw().map_err(|e| anyhow!("{e}"))?;
        let steps = 100;
        cb.draw_series((0..steps).map(|s| {
            let a = vmin + span * s as f64 / steps as f64;
            let b = vmin + span * (s + 1) as f64 / steps as f64;
            Rectangle::new([(0.0, a), (1.0, b)], ramp(s as f64 / steps as f64).filled())
        }))
        .map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    save_rgb(path, w, h, buf)
}
