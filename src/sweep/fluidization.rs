//! `spoutlab sweep fluidization`: the fluidization curve (pressure drop over
//! the bed vs superficial velocity) of the slice bed the fluidization tests
//! use: 1800 x 3 mm glass beads in a pseudo-2D box 0.06 x 0.012 m (20 x 4
//! diameters; 10 x 2 cells of 6 mm, 0.702 m tall), free-slip gas walls,
//! frictionless particle-wall contacts, Koch-Hill drag.
//!
//! 1. The beads, placed at random in the lower 0.15 m, settle in a weak
//!    upflow (0.3 m/s, 0.6 s): a bed 62 mm = 10 cells tall.
//! 2. Packed-bed branch: the settled bed is frozen and the pressure drop at
//!    each velocity averaged over 0.1 s (after a 0.05 s ramp and 0.05 s at
//!    U); u_mf is where it meets the bed weight over the area (linear
//!    interpolation), compared with Wen & Yu.
//! 3. Live branch: from the settled bed, a coupled run per velocity (in
//!    parallel, each deterministic): the inflow ramps from 0.3 m/s over
//!    0.3 s (a step lifts the packed bed as one start-up slug), 0.5 s more
//!    are discarded, the pressure drop is averaged over the next 2 s
//!    (0.5 s with `--quick`).
//!
//! The pressure drop is the plate pressure
//! ([`crate::gas::solver::GasSystem::plate_pressure`]) minus the gas head.
//! Writes `fluidization.csv` (u_m_s, dp_packed_pa, dp_live_pa,
//! dp_live_rms_pa, weight_pa), `fluidization.json` (u_mf, Wen-Yu, settings)
//! and `fluidization_curve.png` into the output directory.

use crate::config::parse_case;
use crate::coupling::drag::wen_yu_umf;
use crate::dem::{self, DemSystem};
use crate::gas::R_GAS;
use crate::plot::{self, Series};
use crate::sim::Flow;
use anyhow::Result;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::path::Path;

/// Bed width and depth, m.
const LX: f64 = 0.06;
const LY: f64 = 0.012;

fn bed_text(n: usize, u: f64) -> String {
    format!(
        r#"
name = "fluidization"
seed = 7
[domain]
shape = "box"
size_m = [{LX}, {LY}, 0.702]
[[species]]
name = "glass"
diameter_m = 3.0e-3
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 2.5e3
[contact.pw]
e_n = 0.9
e_t = 0.33
mu = 0.0
k_n = 2.5e3
[[placement]]
species = "glass"
count = {n}
method = "random"
region_max_m = [{LX}, {LY}, 0.15]
[time]
dt_coll_s = 2.0e-5
end_s = 10.0
[gas]
cells = [10, 2, 117]
dt_flow_s = 1.0e-4
wall = "free_slip"
background_velocity_m_s = {u:e}
"#
    )
}

fn build(n: usize, u: f64) -> Result<(DemSystem, Flow)> {
    let path = Path::new("<fluidization sweep>");
    let case = parse_case(path, &bed_text(n, u), &[])?;
    let sim = dem::build(path, &case)?;
    let cfd = Flow::build(path, &case, case.gas.as_ref().expect("gas"), &sim)?;
    Ok((sim, cfd))
}

/// Gauge pressure at the plate ([`crate::gas::solver::GasSystem::plate_pressure`])
/// minus the gas column's own weight, Pa.
pub fn bed_pressure_drop(cfd: &Flow) -> f64 {
    let g = &cfd.gas.grid;
    let rho = cfd.gas.par.p_out * cfd.gas.par.psi;
    cfd.gas.plate_pressure() - rho * (-cfd.gas.par.gravity[2]) * g.n[2] as f64 * g.h[2]
}

pub fn fluidization(out: &Path, quick: bool) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let n = 1800;
    let (t_ramp, t_warm) = (0.3, 0.5);
    let t_avg = if quick { 0.5 } else { 2.0 };
    let us: Vec<f64> = if quick { vec![1.0, 2.0, 3.0, 5.0] } else { vec![0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0] };
    let rho_f = 101_325.0 * 0.02896 / (R_GAS * 293.15);
    let m = 2505.0 * PI / 6.0 * 27e-9;
    let w = n as f64 * m * (1.0 - rho_f / 2505.0) * 9.81 / (LX * LY);
    eprintln!("fluidization sweep: {n} beads, W/A = {w:.1} Pa; settling ...");
    let (mut sim, mut cfd) = build(n, 0.3)?;
    // 0.6 s: the beads fall from up to 0.15 m (0.17 s), land as one
    // compressed heap on the soft contacts and need ~0.3 s more to relax
    // (the packed branch freezes this state).
    for _ in 0..6000 {
        cfd.flow_step(&mut sim)?;
    }
    let v_max = sim.p.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let z_mean = sim.p.pos.iter().map(|x| x.z).sum::<f64>() / n as f64;
    eprintln!("settled: bed height 2<z> = {:.1} mm, fastest bead {v_max:.3} m/s", 2e3 * z_mean);
    let settled = (sim.p.pos.clone(), sim.p.vel.clone());
    let steps = |t: f64| (t / 1e-4).round() as usize;
    let rows: Vec<(f64, f64, f64, f64)> = us
        .par_iter()
        .map(|&u| -> Result<(f64, f64, f64, f64)> {
            // Packed branch: the frozen settled bed, the inflow ramped from
            // 0.3 m/s over 0.05 s (a step excites the column's quarter-wave
            // acoustic mode, 4 L / c = 8 ms here, which decays slowly in the
            // empty freeboard: +-70 Pa on 100 Pa after 400 steps), then the
            // plate pressure averaged over 0.1 s after 0.05 s at U.
            let (mut s2, mut c2) = build(n, 0.3)?;
            s2.p.pos.clone_from(&settled.0);
            c2.frozen = true;
            c2.map_porosity(&s2);
            let e = c2.gas.eps.clone();
            c2.gas.eps_old.copy_from_slice(&e);
            for k in 0..steps(0.1) {
                let t = k as f64 * 1e-4;
                c2.set_bottom_inflow(if t < 0.05 { 0.3 + (u - 0.3) * t / 0.05 } else { u });
                c2.flow_step(&mut s2)?;
            }
            let mut packed = 0.0;
            for _ in 0..steps(0.1) {
                c2.flow_step(&mut s2)?;
                packed += bed_pressure_drop(&c2) / steps(0.1) as f64;
            }
            // Live run from the settled bed.
            let (mut s3, mut c3) = build(n, 0.3)?;
            s3.p.pos.clone_from(&settled.0);
            s3.p.vel.clone_from(&settled.1);
            c3.map_porosity(&s3);
            let e = c3.gas.eps.clone();
            c3.gas.eps_old.copy_from_slice(&e);
            for k in 0..steps(t_ramp + t_warm) {
                let t = k as f64 * 1e-4;
                c3.set_bottom_inflow(if t < t_ramp { 0.3 + (u - 0.3) * t / t_ramp } else { u });
                c3.flow_step(&mut s3)?;
            }
            c3.set_bottom_inflow(u);
            let mut vals = Vec::with_capacity(steps(t_avg));
            for _ in 0..steps(t_avg) {
                c3.flow_step(&mut s3)?;
                vals.push(bed_pressure_drop(&c3));
            }
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let rms = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
            eprintln!("  U = {u:.2} m/s: packed {packed:.1} Pa, live {mean:.1} +- {rms:.1} Pa ({:.3} W/A)", mean / w);
            Ok((u, packed, mean, rms))
        })
        .collect::<Result<Vec<_>>>()?;
    let umf = rows.windows(2).find(|p| p[0].1 <= w && p[1].1 > w).map(|p| p[0].0 + (w - p[0].1) * (p[1].0 - p[0].0) / (p[1].1 - p[0].1));
    let wy = wen_yu_umf(3e-3, 2505.0, rho_f, 1.8e-5, 9.81);
    let mut csv = String::from("u_m_s,dp_packed_pa,dp_live_pa,dp_live_rms_pa,weight_pa\n");
    for (u, a, b, c) in &rows {
        csv.push_str(&format!("{u},{a:.4},{b:.4},{c:.4},{w:.4}\n"));
    }
    crate::io::atomic::write_atomic(&out.join("fluidization.csv"), csv.as_bytes())?;
    let summary = serde_json::json!({
        "particles": n, "diameter_m": 3e-3, "density_kg_m3": 2505.0, "bed_area_m2": LX * LY,
        "weight_over_area_pa": w, "u_mf_measured_m_s": umf, "u_mf_wen_yu_m_s": wy,
        "drag": "koch_hill", "ramp_s": t_ramp, "warm_s": t_warm, "average_s": t_avg,
    });
    crate::io::atomic::write_atomic(&out.join("fluidization.json"), serde_json::to_string_pretty(&summary)?.as_bytes())?;
    let umax = us.last().copied().unwrap_or(1.0);
    let mut series = vec![
        Series::line("packed (frozen) bed", rows.iter().map(|r| (r.0, r.1)).collect()),
        Series::markers("coupled CFD-DEM, time average", rows.iter().map(|r| (r.0, r.2)).collect()),
        Series::line("bed weight / area", vec![(0.0, w), (umax, w)]),
    ];
    if let Some(u) = umf {
        series.push(Series::line(format!("u_mf measured {u:.2} m/s"), vec![(u, 0.0), (u, w)]));
    }
    series.push(Series::line(format!("u_mf Wen-Yu {wy:.2} m/s"), vec![(wy, 0.0), (wy, 0.5 * w)]));
    plot::chart(
        &out.join("fluidization_curve.png"),
        &format!("Fluidization curve: {n} x 3 mm glass, {LX} x {LY} m slice bed"),
        "superficial gas velocity U [m/s]",
        "pressure drop over the bed [Pa]",
        &series,
        plot::Axes::default(),
    )?;
    println!("u_mf measured {:?} m/s, Wen-Yu {wy:.3} m/s; wrote {}", umf, out.display());
    Ok(())
}
