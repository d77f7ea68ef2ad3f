//! Figures of the on-line analysis (`docs/scenes.md`, Analysis), in the
//! run's `plots/`: `analysis_pressure.png` (sampled pressure drops and
//! probes), `analysis_spectrum.png` (their power spectra),
//! `avg_solids_fraction.png` and `avg_velocity_z.png` (time-averaged maps,
//! y-averaged, with colour bars) and `profile_<name>.png` (averaged vertical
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
    let mut vz = vec![f64::NAN; nx * nz];
    for k in 0..nz {
        for i in 0..nx {
            let cells: Vec<usize> = (0..ny).map(|j| (k * ny + j) * nx + i).collect();
            eps[k * nx + i] = cells.iter().map(|&c| f.solids_fraction[c]).sum::<f64>() / ny as f64;
            let n: u64 = cells.iter().map(|&c| f.count[c]).sum();
            if n > 0 {
                vz[k * nx + i] = cells.iter().filter(|&&c| f.count[c] > 0).map(|&c| f.mean_v[c][2] * f.count[c] as f64).sum::<f64>() / n as f64;
            }
        }
    }
    let xr = (g.lo[0], g.lo[0] + nx as f64 * g.h[0]);
    let zr = (g.lo[2], g.lo[2] + nz as f64 * g.h[2]);
    let title = |what: &str| format!("{case_name}: time-averaged {what} (y-average, {} samples)", sums.samples);
    plot::heatmap(&dir.join("avg_solids_fraction.png"), &title("solids fraction"), "x [m]", "z [m]", &eps, nz, nx, xr, zr, 0.0, 0.64)?;
    let vmax = vz.iter().filter(|v| v.is_finite()).fold(0.0f64, |m, v| m.max(v.abs())).max(1e-6);
    plot::heatmap(&dir.join("avg_velocity_z.png"), &title("particle velocity v_z [m/s] [2.36]"), "x [m]", "z [m]", &vz, nz, nx, xr, zr, -vmax, vmax)?;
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
