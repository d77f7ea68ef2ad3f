//! Gas output of a run: eps_f, u_f and p fields in truth.h5 at the particle
//! snapshot rate, the pressure-drop series, and the plots
//! (plots/pressure_drop.png, plots/eps_f.png, plots/gas_speed.png).

use super::CfdDem;
use crate::config::case::Case;
use crate::io::truth::TruthWriter;
use crate::plot::{self, Series};
use anyhow::Result;
use std::path::Path;

/// One gas snapshot (when the case writes fields).
pub fn write_snapshot(c: &mut CfdDem, t: &mut TruthWriter, time: f64) -> Result<()> {
    if !c.write_fields {
        return Ok(());
    }
    let (eps, u, p) = c.fields();
    t.write_gas(time, c.gas.grid.n, c.gas.grid.h, &eps, &u, &p)
}

/// The final gas snapshot and the pressure-drop series.
pub fn write_truth(c: &mut CfdDem, t: &mut TruthWriter, time: f64, _case: &Case) -> Result<()> {
    write_snapshot(c, t, time)?;
    t.write_series("pressure_time_s", &c.dp_t, "s")?;
    t.write_series("pressure_drop_pa", &c.dp, "Pa")?;
    Ok(())
}

/// Average a cell field over y: an (nz x nx) map, row 0 at the bottom.
pub fn y_average(c: &CfdDem, field: &[f64]) -> Vec<f64> {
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

pub fn plots(c: &mut CfdDem, dir: &Path, case: &Case) -> Result<()> {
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
            if (0..g.n[0] * g.n[1]).any(|q| c.solid_vol[k * g.n[0] * g.n[1] + q] > 0.0) {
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
