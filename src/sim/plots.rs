//! The run's own figures: `plots/bed.png` (the final particle snapshot),
//! `kinetic_energy.png`, `bed_height.png` and, with gas,
//! `pressure_drop.png`, `eps_f.png` and `gas_speed.png`; with `[analysis]`
//! `bed_vz.png` (the final snapshot coloured by v_z, with a colour bar),
//! `bed_vz/bed_vz_NNNN.png` (every snapshot of truth.h5 on one colour
//! scale) and the analysis figures of [`super::analysis_plots`].

use super::recorder::TimeSeries;
use super::{Flow, Simulation};
use crate::config::{domain_bounds, Case};
use crate::plot::{self, Series};
use anyhow::Result;
use std::path::Path;

/// Every plot of a finished run into `dir`.
/// `truth` is the run's truth.h5 when it wrote one.
pub fn run_plots(dir: &Path, case: &Case, sim: &mut Simulation, series: &TimeSeries, truth: Option<&Path>) -> Result<()> {
    let (lo, hi) = domain_bounds(&case.domain);
    let p = &sim.dem.p;
    let z_top = p.pos.iter().zip(&p.radius).map(|(x, r)| x.z + r).fold(0.0, f64::max);
    let z_top = (z_top * 1.15).min(hi[2]).max(hi[2].min(0.05));
    plot::bed::bed_snapshot(&dir.join("bed.png"), p, lo, hi, z_top, &format!("{} at t = {:.3} s", case.name, sim.dem.time))?;
    plot::chart(
        &dir.join("kinetic_energy.png"),
        "Kinetic energy",
        "t [s]",
        "E_kin [J]",
        &[Series::line("translational + rotational", series.t.iter().cloned().zip(series.ke.iter().cloned()).collect())],
        plot::Axes { log_y: true, ..Default::default() },
    )?;
    plot::chart(
        &dir.join("bed_height.png"),
        "Mean particle height [4.19]",
        "t [s]",
        "<z> [m]",
        &[Series::line("bed height", series.t.iter().cloned().zip(series.h.iter().cloned()).collect())],
        plot::Axes::default(),
    )?;
    if let Some(f) = sim.flow.as_mut() {
        gas_plots(f, dir, case)?;
    }
    if let Some(a) = &sim.analysis {
        let title = format!("{} at t = {:.3} s", case.name, sim.dem.time);
        plot::bed_vz::bed_snapshot_vz(&dir.join("bed_vz.png"), &sim.dem.p, lo, hi, z_top, &title)?;
        if let Some(t) = truth {
            snapshot_vz_series(&dir.join("bed_vz"), t, &case.name, (lo, hi, z_top))?;
        }
        super::analysis_plots::plots(a, dir, &case.name)?;
    }
    if let Some(w) = &sim.wet {
        crate::wet::plots::plots(w, sim.flow.as_ref().map(|f| (&f.dp_t[..], &f.dp[..])), dir, &case.name)?;
    }
    Ok(())
}

/// Every particle snapshot of the truth file `truth` coloured by v_z, on
/// one colour scale (the largest |v_z| over all of them) and one height
/// (the highest particle top of any, + 15 %, at least `z_top` m), into
/// `dir/bed_vz_NNNN.png` (NNNN the snapshot index); one snapshot in memory
/// at a time.
pub fn snapshot_vz_series(dir: &Path, truth: &Path, name: &str, (lo, hi, z_top): ([f64; 3], [f64; 3], f64)) -> Result<()> {
    let (mut vmax, mut top) = (0.0f64, 0.0f64);
    crate::io::truth::for_each_snapshot(truth, |_, s| {
        vmax = s.velocity.iter().map(|v| v[2].abs()).fold(vmax, f64::max);
        top = s.position.iter().zip(&s.radius).map(|(x, r)| x[2] + r).fold(top, f64::max);
        Ok(())
    })?;
    let z_top = (top * 1.15).min(hi[2]).max(z_top);
    std::fs::create_dir_all(dir)?;
    crate::io::truth::for_each_snapshot(truth, |k, s| {
        let vz: Vec<f64> = s.velocity.iter().map(|v| v[2]).collect();
        let view = plot::bed_vz::BedView { pos: &s.position, radius: &s.radius, vz: &vz };
        let title = format!("{name} at t = {:.3} s", s.time_s);
        plot::bed_vz::bed_view_vz(&dir.join(format!("bed_vz_{k:04}.png")), &view, lo, hi, z_top, &title, Some(vmax))
    })
}

/// Average a cell field over y: an (nz x nx) map, row 0 at the bottom.
pub fn y_average(c: &Flow, field: &[f64]) -> Vec<f64> {
    let g = &c.gas.grid;
    let [nx, ny, nz] = g.n;
    let mut out = vec![f64::NAN; nx * nz];
    for k in 0..nz {
        for i in 0..nx {
            let mut s = 0.0;
            let mut n = 0;
            for j in 0..ny {
                let cell = g.cell(i, j, k);
                if !g.blocked[cell] {
                    s += field[cell];
                    n += 1;
                }
            }
            if n > 0 {
                out[k * nx + i] = s / n as f64;
            }
        }
    }
    out
}

/// Pressure-drop series, gas fraction and gas speed maps (y-averaged).
pub fn gas_plots(c: &mut Flow, dir: &Path, case: &Case) -> Result<()> {
    let [a, b] = c.report.pressure_drop_heights_m;
    let [a, b] = if a == 0.0 && b == 0.0 { c.dp_heights } else { [a, b] };
    plot::chart(
        &dir.join("pressure_drop.png"),
        &format!("{}: pressure drop between z = {:.3} and {:.3} m", case.name, a, b),
        "t [s]",
        "dp [Pa]",
        &[Series::line("pressure drop", c.dp_t.iter().cloned().zip(c.dp.iter().cloned()).collect())],
        plot::Axes::default(),
    )?;
    let g = c.gas.grid.clone();
    let (eps, u, _p) = c.fields();
    // Crop the map at the highest layer with particles (plus margin).
    let nz_show = {
        let mut top = 0;
        for k in 0..g.n[2] {
            if (0..g.n[0] * g.n[1]).any(|q| c.coupling.solid_vol[k * g.n[0] * g.n[1] + q] > 0.0) {
                top = k;
            }
        }
        ((top as f64 * 1.6) as usize + 4).min(g.n[2])
    };
    let nx = g.n[0];
    let em = y_average(c, &eps);
    plot::heatmap(
        &dir.join("eps_f.png"),
        &format!("gas fraction eps_f (y-average), t = {:.3} s", c.gas.time),
        "x [m]",
        "z [m]",
        &em[..nz_show * nx],
        nz_show,
        nx,
        (g.lo[0], g.lo[0] + nx as f64 * g.h[0]),
        (g.lo[2], g.lo[2] + nz_show as f64 * g.h[2]),
        0.3,
        1.0,
    )?;
    let speed: Vec<f64> = u.chunks_exact(3).map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).collect();
    let sm = y_average(c, &speed);
    let vmax = sm[..nz_show * nx].iter().cloned().filter(|v| v.is_finite()).fold(0.0, f64::max).max(1e-6);
    plot::heatmap(
        &dir.join("gas_speed.png"),
        &format!("gas speed |u_f| (y-average), t = {:.3} s", c.gas.time),
        "x [m]",
        "z [m]",
        &sm[..nz_show * nx],
        nz_show,
        nx,
        (g.lo[0], g.lo[0] + nx as f64 * g.h[0]),
        (g.lo[2], g.lo[2] + nz_show as f64 * g.h[2]),
        0.0,
        vmax,
    )?;
    Ok(())
}
