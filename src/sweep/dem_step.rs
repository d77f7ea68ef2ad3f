//! `spoutlab sweep dem-step`: error against run time for the collision
//! step. For each integrator, e_n in {0.2, 0.5, 0.8, 0.97} (3 mm glass,
//! k_n = 1e4 N/m, e_t = 0.33, the case defaults otherwise) and a range of
//! steps per contact that are not whole numbers (from the seed's own ~13 at
//! dt = 1e-5 s to 100), it measures over contact phases (the contact's start
//! at `phases` fractions of a step) with the probes of [`crate::dem::probe`]:
//! - the normal restitution of head-on p-p and p-w impacts against [2.17];
//! - e_t of a sticking oblique wall impact (mu = 10, v_t = 0.1 v_n);
//! - the tangential impulse of a sliding wall impact (mu = 0.3, v_t = 5 v_n)
//!   against mu times the compressive normal impulse of the analytic
//!   contact, m v_0 (1 - delta'(t_a)/v_0) ([`compressive_impulse`]);
//! - the energy drift of an elastic frictionless gas (64 spheres);
//! - the cost: particle-steps per CPU-second of that gas run, so the CPU
//!   time per simulated second and particle is
//!   (steps per simulated second) / (particle-steps per CPU-second).
//!
//! Writes `dem_step.csv` (one row per integrator, e_n and steps per contact:
//! mean and largest |error| of each measure), `dem_step_kt.csv` (the e_t a
//! sticking contact returns with each `k_t` rule) and the plots
//! `dem_step_restitution.png`, `dem_step_tangential.png`,
//! `dem_step_error_vs_cost.png`, `dem_step_energy.png`.

use crate::config::case::{Integrator, PairLaw};
use crate::dem::contact::LawConst;
use crate::dem::probe::{self, mass, D};
use crate::io::table::fmt::{Fixed, Sci};
use crate::io::table::TableWriter;
use crate::plot::{chart, Axes, Series};
use crate::runtime::clock::process_cpu_s;
use anyhow::Result;
use serde::Serialize;
use std::f64::consts::PI;
use std::path::Path;

const E_N: [f64; 4] = [0.2, 0.5, 0.8, 0.97];
const INTEGRATORS: [(Integrator, &str); 2] = [(Integrator::SymplecticEuler, "symplectic_euler"), (Integrator::VelocityVerlet, "velocity_verlet")];

/// The sweep's settings.
struct Plan {
    steps_per_contact: Vec<f64>,
    phases: Vec<f64>,
    gas_collisions: u64,
}

impl Plan {
    fn new(quick: bool) -> Self {
        // The first value is replaced per law by the seed's own step (dt = 1e-5 s).
        let spc = if quick { vec![0.0, 20.37, 58.7] } else { vec![0.0, 16.7, 20.37, 23.4, 30.8, 41.3, 58.7, 100.3] };
        let n = if quick { 6 } else { 25 };
        Plan { steps_per_contact: spc, phases: (0..n).map(|j| (j as f64 + 0.5) / n as f64).collect(), gas_collisions: if quick { 20 } else { 100 } }
    }
}

/// Compressive normal impulse of the analytic head-on contact over m_ab v_0:
/// 1 - delta'(t_a)/v_0, t_a the end of the compressive phase
/// (`dem::contact::compressive_time`); 1 + e_n without a tensile phase.
pub fn compressive_impulse(e_n: f64) -> f64 {
    let b = -e_n.ln();
    let zeta = b / (PI * PI + b * b).sqrt();
    let w = (1.0 - zeta * zeta).sqrt();
    let t_a = (PI - (2.0 * zeta * w).atan2(w * w - zeta * zeta)) / w;
    1.0 - (-zeta * t_a).exp() * ((w * t_a).cos() - zeta / w * (w * t_a).sin())
}

/// Mean and largest of |errors|.
#[derive(Debug, Clone, Copy, Default)]
struct Spread {
    mean: f64,
    max: f64,
}

fn spread(errors: &[f64]) -> Spread {
    let n = errors.len().max(1) as f64;
    Spread { mean: errors.iter().map(|e| e.abs()).sum::<f64>() / n, max: errors.iter().fold(0.0f64, |m, e| m.max(e.abs())) }
}

/// One row of `dem_step.csv`.
#[derive(Debug, Clone, Serialize)]
struct Row {
    integrator: &'static str,
    e_n: Fixed<2>,
    steps_per_contact: Fixed<2>,
    dt_s: Sci<4>,
    e_n_error_mean: Sci<3>,
    e_n_error_max: Sci<3>,
    e_t_error_mean: Sci<3>,
    e_t_error_max: Sci<3>,
    sliding_error_mean: Sci<3>,
    sliding_error_max: Sci<3>,
    energy_drift: Sci<3>,
    particle_steps_per_cpu_s: Sci<4>,
    cpu_s_per_sim_s_per_particle: Sci<4>,
}

/// Errors of one law at one step over the phases.
fn measure(l: &PairLaw, spc: f64, phases: &[f64], integ: Integrator) -> Result<(Spread, Spread, Spread)> {
    let m = mass(D);
    let (mut en, mut et, mut sl) = (Vec::new(), Vec::new(), Vec::new());
    let stick = PairLaw { mu: 10.0, ..l.clone() };
    let slide = PairLaw { mu: 0.3, ..l.clone() };
    let jc = compressive_impulse(l.e_n);
    for &ph in phases {
        let (pp, _) = probe::pp_impact(l, spc, ph, 1.0, 0.0, integ)?;
        let (pw, _) = probe::pw_impact(l, spc, ph, 1.0, 0.0, integ)?;
        en.push((pp.e_n - l.e_n) / l.e_n);
        en.push((pw.e_n - l.e_n) / l.e_n);
        et.push((probe::pw_tangential_ratio(&stick, spc, ph, 1.0, 0.1, integ)? - l.e_t) / l.e_t);
        let (imp, _) = probe::pw_impact(&slide, spc, ph, 1.0, 5.0, integ)?;
        let jt = m * (5.0 - imp.v_after.x);
        sl.push(jt / (slide.mu * jc * m) - 1.0);
    }
    Ok((spread(&en), spread(&et), spread(&sl)))
}

pub fn dem_step(out: &Path, quick: bool) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let plan = Plan::new(quick);
    let m = mass(D);
    let mut rows: Vec<(Row, f64, f64, [f64; 4])> = Vec::new();
    for &(integ, iname) in &INTEGRATORS {
        for &e_n in &E_N {
            let l = PairLaw { e_n, e_t: 0.33, mu: 0.1, k_n: 1.0e4, k_t: None };
            let tc = LawConst::from_law(&l).contact_time(m / 2.0);
            for &spc in &plan.steps_per_contact {
                let spc = if spc == 0.0 { tc / 1.0e-5 } else { spc };
                let (en, et, sl) = measure(&l, spc, &plan.phases, integ)?;
                let gas_law = PairLaw { e_n: 1.0, mu: 0.0, ..l.clone() };
                let cpu0 = process_cpu_s();
                let gas = probe::elastic_gas(&gas_law, spc, plan.gas_collisions, integ)?;
                let ps_per_cpu = gas.particle_steps / (process_cpu_s() - cpu0).max(1e-9);
                let cost = spc / tc / ps_per_cpu;
                rows.push((
                    Row {
                        integrator: iname,
                        e_n: Fixed(e_n),
                        steps_per_contact: Fixed(spc),
                        dt_s: Sci(tc / spc),
                        e_n_error_mean: Sci(en.mean),
                        e_n_error_max: Sci(en.max),
                        e_t_error_mean: Sci(et.mean),
                        e_t_error_max: Sci(et.max),
                        sliding_error_mean: Sci(sl.mean),
                        sliding_error_max: Sci(sl.max),
                        energy_drift: Sci(gas.energy_drift),
                        particle_steps_per_cpu_s: Sci(ps_per_cpu),
                        cpu_s_per_sim_s_per_particle: Sci(cost),
                    },
                    e_n,
                    spc,
                    [en.max, et.max, sl.max, cost],
                ));
                eprintln!(
                    "sweep dem-step: {iname} e_n = {e_n}, {spc:.2} steps per contact: e_n error max {:.2e}, e_t {:.2e}, sliding {:.2e}",
                    en.max, et.max, sl.max
                );
            }
        }
    }
    let mut w = TableWriter::create(&out.join("dem_step.csv"))?;
    for (r, ..) in &rows {
        w.row(r)?;
    }
    w.finish()?;
    tangential_rules(out)?;
    plots(out, &rows)?;
    println!("wrote {}/dem_step.csv and dem_step_*.png ({} rows)", out.display(), rows.len());
    Ok(())
}

type Measured = (Row, f64, f64, [f64; 4]);

/// One row of `dem_step_kt.csv`: what a sticking contact returns with each
/// tangential-stiffness rule.
#[derive(Debug, Clone, Serialize)]
struct RuleRow {
    k_t: &'static str,
    e_n: Fixed<2>,
    e_t: Fixed<2>,
    k_t_n_per_m: Sci<5>,
    e_t_returned: Fixed<4>,
}

/// The e_t a sticking wall contact returns (mean over phases, 50.3 steps
/// per contact, mu = 10, v_t = 0.1 v_n) with each `k_t` rule, for e_t 0.33
/// and 0.7 at e_n 0.97, 0.8, 0.5 and 0.2: `dem_step_kt.csv`.
fn tangential_rules(out: &Path) -> Result<()> {
    use crate::config::case::{TangentialRule, TangentialStiffness};
    let rules = [("matched", TangentialRule::Matched), ("deen", TangentialRule::Deen), ("two_sevenths", TangentialRule::TwoSevenths)];
    let mut w = TableWriter::create(&out.join("dem_step_kt.csv"))?;
    for (name, rule) in rules {
        for e_n in [0.97, 0.8, 0.5, 0.2] {
            for e_t in [0.33, 0.7] {
                let l = PairLaw { e_n, e_t, mu: 10.0, k_n: 1.0e4, k_t: Some(TangentialStiffness::Named(rule)) };
                let phases: Vec<f64> = (0..8).map(|j| (j as f64 + 0.5) / 8.0).collect();
                let mut sum = 0.0;
                for &ph in &phases {
                    sum += probe::pw_tangential_ratio(&l, 50.3, ph, 1.0, 0.1, Integrator::SymplecticEuler)?;
                }
                let k_t = LawConst::from_law(&l).k_t;
                w.row(&RuleRow { k_t: name, e_n: Fixed(e_n), e_t: Fixed(e_t), k_t_n_per_m: Sci(k_t), e_t_returned: Fixed(sum / phases.len() as f64) })?;
            }
        }
    }
    w.finish()
}

fn plots(out: &Path, rows: &[Measured]) -> Result<()> {
    let series = |k: usize, x_cost: bool| -> Vec<Series> {
        let mut v = Vec::new();
        for &(_, iname) in &INTEGRATORS {
            for &e_n in &E_N {
                let pts: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|(r, e, ..)| r.integrator == iname && *e == e_n)
                    .map(|(_, _, spc, m)| (if x_cost { m[3] } else { *spc }, m[k].max(1e-7)))
                    .collect();
                let short = if iname == "symplectic_euler" { "SE" } else { "VV" };
                v.push(Series::line(format!("e_n = {e_n} {short}"), pts));
            }
        }
        v
    };
    let log = Axes { log_x: true, log_y: true };
    chart(
        &out.join("dem_step_restitution.png"),
        "Largest restitution error over contact phases (p-p and p-w)",
        "collision steps per contact",
        "|e - e_n| / e_n",
        &series(0, false),
        log,
    )?;
    let mut tang = series(1, false);
    for s in tang.iter_mut() {
        s.name = format!("e_t sticking, {}", s.name);
    }
    let mut slide = series(2, false);
    for s in slide.iter_mut() {
        s.name = format!("sliding impulse, {}", s.name);
    }
    tang.extend(slide);
    chart(
        &out.join("dem_step_tangential.png"),
        "Largest tangential error over contact phases (p-w)",
        "collision steps per contact",
        "relative error",
        &tang,
        log,
    )?;
    chart(
        &out.join("dem_step_error_vs_cost.png"),
        "Restitution error against run time",
        "CPU s per simulated s and particle",
        "largest |e - e_n| / e_n",
        &series(0, true),
        log,
    )?;
    let energy: Vec<Series> = INTEGRATORS
        .iter()
        .map(|&(_, iname)| {
            let pts =
                rows.iter().filter(|(r, e, ..)| r.integrator == iname && *e == E_N[0]).map(|(r, _, spc, _)| (*spc, r.energy_drift.0.abs().max(1e-9))).collect();
            Series::line(iname, pts)
        })
        .collect();
    chart(
        &out.join("dem_step_energy.png"),
        "Energy drift of an elastic frictionless gas (64 spheres)",
        "collision steps per contact",
        "|dE| / E",
        &energy,
        log,
    )?;
    Ok(())
}
