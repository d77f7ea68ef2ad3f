//! Figures of the on-line analysis (`docs/scenes.md`, Analysis), in the
//! run's `plots/`: `analysis_pressure.png` (sampled pressure drops and
//! probes), `analysis_spectrum.png` (their power spectra),
//! `avg_solids_fraction.png`, `avg_velocity_z.png` and
//! `avg_velocity_vectors.png` (time-averaged maps, y-averaged, with colour
//! bars, up to a fifth above the bed top; the vectors drawn over the solids
//! fraction) and `profile_<name>.png` (averaged vertical
//! particle velocity and solids fraction along each line).

use super::analysis::Analysis;
use super::spectrum::power_spectrum;
use crate::plot::{self, Series};
use anyhow::Result;
use std::path::Path;

/// Every analysis figure into `dir`.
pub fn plots(a: &Analysis, dir: &Path, case_name: &str) -> Result<()> {
    let s = &a.series;
    let mut named: Vec<(String, &[f64])> =
        a.drops.iter().zip(&s.drops).map(|((n, h), x)| (format!("dp {n} ({:.3}-{:.3} m)", h[0], h[1]), x.as_slice())).collect();
    named.extend(a.probes.iter().zip(&s.probes).map(|((n, _), x)| (format!("p {n}"), x.as_slice())));
    if !named.is_empty() && s.t.len() >= 2 {
        let series: Vec<Series> = named.iter().map(|(n, x)| Series::line(n.clone(), s.t.iter().copied().zip(x.iter().copied()).collect())).collect();
        plot::chart(
            &dir.join("analysis_pressure.png"),
            &format!("{case_name}: pressures after {:.2} s", a.start_s),
            "t [s]",
            "p [Pa]",
            &series,
            plot::Axes::default(),
        )?;
        let spectra: Vec<Series> = named
            .iter()
            .map(|(n, x)| {
                let sp = power_spectrum(x, a.rate_hz());
                Series::line(n.clone(), sp.frequency_hz.iter().copied().zip(sp.psd.iter().copied()).skip(1).collect())
            })
            .collect();
        plot::chart(
            &dir.join("analysis_spectrum.png"),
            &format!("{case_name}: power spectra"),
            "f [Hz]",
            "PSD [Pa^2/Hz]",
            &spectra,
            plot::Axes { log_y: true, ..Default::default() },
        )?;
    }
    let (Some(sums), Some(f)) = (a.fields.as_ref(), a.cell_fields()) else { return Ok(()) };
    let g = &sums.grid;
    let [nx, ny, nz] = g.n;
    let mut eps = vec![f64::NAN; nx * nz];
    let mut vx = vec![f64::NAN; nx * nz];
    let mut vz = vec![f64::NAN; nx * nz];
    let mut visits = vec![0u64; nx * nz];
    for k in 0..nz {
        for i in 0..nx {
            let cells: Vec<usize> = (0..ny).map(|j| (k * ny + j) * nx + i).collect();
            eps[k * nx + i] = cells.iter().map(|&c| f.solids_fraction[c]).sum::<f64>() / ny as f64;
            let n: u64 = cells.iter().map(|&c| f.count[c]).sum();
            visits[k * nx + i] = n;
            if n > 0 {
                let avg = |d: usize| cells.iter().filter(|&&c| f.count[c] > 0).map(|&c| f.mean_v[c][d] * f.count[c] as f64).sum::<f64>() / n as f64;
                vx[k * nx + i] = avg(0);
                vz[k * nx + i] = avg(2);
            }
        }
    }
    // The maps stop a fifth above the highest row holding 2 % solids.
    let top_row = (0..nz).rposition(|k| (0..nx).map(|i| eps[k * nx + i]).sum::<f64>() / nx as f64 >= 0.02).map_or(nz, |k| k + 1);
    let rows = ((1.2 * top_row as f64).ceil() as usize).clamp(1, nz);
    let (eps, vx, vz, visits) = (&eps[..rows * nx], &vx[..rows * nx], &vz[..rows * nx], &visits[..rows * nx]);
    let xr = (g.lo[0], g.lo[0] + nx as f64 * g.h[0]);
    let zr = (g.lo[2], g.lo[2] + rows as f64 * g.h[2]);
    let title = |what: &str| format!("{case_name}: time-averaged {what} (y-average, {} samples)", sums.samples);
    plot::heatmap(&dir.join("avg_solids_fraction.png"), &title("solids fraction"), "x [m]", "z [m]", eps, rows, nx, xr, zr, 0.0, 0.64)?;
    let vmax = vz.iter().filter(|v| v.is_finite()).fold(0.0f64, |m, v| m.max(v.abs())).max(1e-6);
    plot::heatmap(&dir.join("avg_velocity_z.png"), &title("particle velocity v_z [m/s] [2.36]"), "x [m]", "z [m]", vz, rows, nx, xr, zr, -vmax, vmax)?;
    let arrows = velocity_arrows(vx, vz, visits, nx, rows, g.lo, g.h);
    plot::heatmap_with_arrows(
        &dir.join("avg_velocity_vectors.png"),
        &title("v_p (x, z) over eps_p"),
        "x [m]",
        "z [m]",
        eps,
        rows,
        nx,
        xr,
        zr,
        0.0,
        0.64,
        &arrows,
    )?;
    for l in &a.lines {
        let pts = a.line_cells(l);
        let len = |x: [f64; 3]| ((x[0] - l.from_m[0]).powi(2) + (x[1] - l.from_m[1]).powi(2) + (x[2] - l.from_m[2]).powi(2)).sqrt();
        let v: Vec<(f64, f64)> = pts.iter().filter(|p| f.count[p.1] > 0).map(|p| (len(p.0), f.mean_v[p.1][2])).collect();
        let e: Vec<(f64, f64)> = pts.iter().map(|p| (len(p.0), f.solids_fraction[p.1])).collect();
        plot::chart(
            &dir.join(format!("profile_{}.png", l.name)),
            &format!("{case_name}: profile {} from {:?} m", l.name, l.from_m),
            "distance along the line [m]",
            "v_z [m/s], eps_p [1]",
            &[Series::markers("mean v_z", v), Series::line("solids fraction", e)],
            plot::Axes::default(),
        )?;
    }
    Ok(())
}

/// Arrows of the y-averaged (x, z) particle velocity on blocks of about
/// nx / 20 cells a side (visit-weighted means), the fastest as long as 0.9
/// of a block.
fn velocity_arrows(vx: &[f64], vz: &[f64], visits: &[u64], nx: usize, nz: usize, lo: [f64; 3], h: [f64; 3]) -> Vec<plot::Arrow> {
    let sx = nx.div_ceil(20).max(1);
    let sz = ((sx as f64 * h[0] / h[2]).round() as usize).max(1);
    let mut blocks = Vec::new();
    for k0 in (0..nz).step_by(sz) {
        for i0 in (0..nx).step_by(sx) {
            let (mut n, mut u, mut w) = (0u64, 0.0, 0.0);
            for k in k0..(k0 + sz).min(nz) {
                for i in i0..(i0 + sx).min(nx) {
                    let c = k * nx + i;
                    if visits[c] > 0 {
                        n += visits[c];
                        u += vx[c] * visits[c] as f64;
                        w += vz[c] * visits[c] as f64;
                    }
                }
            }
            if n > 0 {
                let centre = (lo[0] + (i0 as f64 + 0.5 * sx as f64) * h[0], lo[2] + (k0 as f64 + 0.5 * sz as f64) * h[2]);
                blocks.push((centre, u / n as f64, w / n as f64));
            }
        }
    }
    let fastest = blocks.iter().fold(0.0f64, |m, b| m.max(b.1.hypot(b.2)));
    if !(fastest > 0.0) {
        return Vec::new();
    }
    let scale = 0.9 * sx as f64 * h[0] / fastest;
    blocks.into_iter().map(|(c, u, w)| plot::Arrow { from: (c.0 - 0.5 * scale * u, c.1 - 0.5 * scale * w), delta: (scale * u, scale * w) }).collect()
}
