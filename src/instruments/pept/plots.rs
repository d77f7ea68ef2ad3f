//! PEPT plots (PNG through [`crate::plot`]): located vs true positions,
//! velocity and occupancy maps, the mirrored (r, z) map.

use super::birmingham::Location;
use super::maps::{mirror, Plane, VelocityMap};
use super::post::Track;
use super::track::Trajectory;
use crate::plot::{chart, heatmap, Axes, Series};
use anyhow::Result;
use std::path::Path;

/// Located positions (markers) and the truth (lines) against time, one PNG per axis.
#[allow(clippy::needless_range_loop)]
pub fn positions(dir: &Path, stem: &str, locs: &[Location], track: Option<&Track>, truth: Option<&Trajectory>, t_max: Option<f64>) -> Result<()> {
    let ax = ["x", "y", "z"];
    let tmax = t_max.unwrap_or(f64::INFINITY);
    for a in 0..3 {
        let mut series =
            vec![Series::markers(format!("located {}", ax[a]), locs.iter().filter(|l| l.valid && l.t <= tmax).map(|l| (l.t, l.pos[a] * 1e3)).collect())];
        if let Some(tr) = track {
            series.push(Series::line("spline", tr.points.iter().filter(|p| p.t <= tmax).map(|p| (p.t, p.pos[a] * 1e3)).collect()));
        }
        if let Some(tr) = truth {
            let pts: Vec<(f64, f64)> = (0..tr.len()).filter(|&k| tr.t[k] <= tmax).map(|k| (tr.t[k], tr.pos[k][a] * 1e3)).collect();
            let step = (pts.len() / 4000).max(1);
            series.push(Series::line("truth", pts.into_iter().step_by(step).collect()));
        }
        chart(
            &dir.join(format!("{stem}_{}.png", ax[a])),
            &format!("PEPT tracer {} against time", ax[a]),
            "t [s]",
            &format!("{} [mm]", ax[a]),
            &series,
            Axes::default(),
        )?;
    }
    Ok(())
}

fn range(v: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.iter().filter(|x| x.is_finite()) {
        lo = lo.min(*x);
        hi = hi.max(*x);
    }
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi <= lo {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo, hi)
    }
}

/// Heat maps of a velocity map (vertical component, in-plane speed) and an
/// occupancy field; (r, z) maps are drawn mirrored about the axis.
pub fn maps(dir: &Path, stem: &str, who: &str, m: &VelocityMap, occ: Option<&[f64]>, min_count: u64) -> Result<()> {
    let g = m.grid;
    let (nx, nz) = (g.n[0], g.n[1]);
    let x_mm = (g.lo[0] * 1e3, (g.lo[0] + nx as f64 * g.cell[0]) * 1e3);
    let z_mm = (g.lo[1] * 1e3, (g.lo[1] + nz as f64 * g.cell[1]) * 1e3);
    let (xl, tag) = match g.plane {
        Plane::Xz => ("x [mm]", "(x, z), averaged over y"),
        Plane::Rz { .. } => ("r [mm] (mirrored)", "axisymmetric (r, z), mirrored"),
    };
    let prep = |v: Vec<f64>| -> (Vec<f64>, usize, (f64, f64)) {
        match g.plane {
            Plane::Xz => (v, nx, x_mm),
            Plane::Rz { .. } => (mirror(&v, nx, nz), 2 * nx, (-x_mm.1, x_mm.1)),
        }
    };
    let vz: Vec<f64> = m.component(2, min_count).iter().map(|v| v * 1e3).collect();
    let (vals, cols, xr) = prep(vz);
    let (lo, hi) = range(&vals);
    let lim = lo.abs().max(hi.abs());
    heatmap(&dir.join(format!("{stem}_vz.png")), &format!("{who} vertical velocity [mm/s], {tag}"), xl, "z [mm]", &vals, nz, cols, xr, z_mm, -lim, lim)?;
    let sp: Vec<f64> = m.in_plane_speed(min_count).iter().map(|v| v * 1e3).collect();
    let (vals, cols, xr) = prep(sp);
    let (_, hi) = range(&vals);
    heatmap(&dir.join(format!("{stem}_speed.png")), &format!("{who} in-plane speed [mm/s], {tag}"), xl, "z [mm]", &vals, nz, cols, xr, z_mm, 0.0, hi)?;
    if let Some(o) = occ {
        let (vals, cols, xr) = prep(o.to_vec());
        let (_, hi) = range(&vals);
        heatmap(&dir.join(format!("{stem}_occupancy.png")), &format!("{who} occupancy [6.7], {tag}"), xl, "z [mm]", &vals, nz, cols, xr, z_mm, 0.0, hi)?;
    }
    Ok(())
}
