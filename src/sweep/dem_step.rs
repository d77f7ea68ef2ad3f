//! `spoutlab sweep dem-step`: error against run time for the collision step.
//! For each contact case (the seed's glass, a stiff k_n = 1e6 N/m law, the
//! extremes e_n = 0 and 1, mu = 0 and 1, and a 10 m/s impact), each
//! integrator and 10 to 200 steps per contact, it measures with the probes
//! of [`crate::dem::probe`]:
//! - the worst relative restitution error of head-on p-p and p-w impacts over
//!   contact phases (e_n = 0: the rebound speed ratio itself),
//! - the worst relative error of e_t in a sticking oblique impact (mu >= 1
//!   cases) or of the Coulomb impulse in a sliding one (0 < mu < 1),
//! - the energy drift of an elastic frictionless gas (64 spheres, fixed number
//!   of collisions per particle) with the case's k_n,
//! - the cost: collision steps per simulated second, and particle-steps per
//!   CPU-second of that gas run, so wall time per simulated second of a bed
//!   of N particles is about N x steps_per_s / particle_steps_per_s.
//!
//! Writes `dem_step.csv` and plots `dem_step_restitution.png`,
//! `dem_step_energy.png`, `dem_step_cost.png`.

use crate::config::case::{Integrator, PairLaw, TangentialRule, TangentialStiffness};
use crate::dem::contact::LawConst;
use crate::dem::probe::{self, mass, D};
use crate::io::atomic::write_atomic;
use crate::plot::{chart, Axes, Series};
use crate::runtime::clock::process_cpu_s as cpu_time_s;
use anyhow::Result;
use std::fmt::Write;
use std::path::Path;

struct CaseDef {
    name: &'static str,
    law: PairLaw,
    /// Impact speed, m/s.
    v: f64,
}

fn law(e_n: f64, e_t: f64, mu: f64, k_n: f64) -> PairLaw {
    PairLaw { e_n, e_t, mu, k_n, k_t: Some(TangentialStiffness::Named(TangentialRule::Matched)) }
}

fn cases() -> Vec<CaseDef> {
    vec![
        CaseDef { name: "glass", law: law(0.97, 0.33, 0.1, 1.0e4), v: 1.0 },
        CaseDef { name: "stiff_kn1e6", law: law(0.97, 0.33, 0.1, 1.0e6), v: 1.0 },
        CaseDef { name: "en0", law: law(0.0, 0.33, 0.1, 1.0e4), v: 1.0 },
        CaseDef { name: "en1", law: law(1.0, 0.33, 0.1, 1.0e4), v: 1.0 },
        CaseDef { name: "mu0", law: law(0.97, 0.33, 0.0, 1.0e4), v: 1.0 },
        CaseDef { name: "mu1", law: law(0.97, 0.33, 1.0, 1.0e4), v: 1.0 },
        CaseDef { name: "impact10ms", law: law(0.97, 0.33, 0.1, 1.0e4), v: 10.0 },
    ]
}

#[derive(Debug, Clone)]
struct Row {
    case: &'static str,
    integrator: &'static str,
    steps_per_contact: f64,
    dt_s: f64,
    e_n_error: f64,
    tangential_error: f64,
    energy_drift: f64,
    max_overlap_over_d: f64,
    steps_per_sim_s: f64,
    particle_steps_per_cpu_s: f64,
}

pub fn dem_step(out: &Path, quick: bool) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let spcs: &[f64] = if quick { &[10.0, 50.0, 200.0] } else { &[10.0, 20.0, 50.0, 100.0, 200.0] };
    let phases: &[f64] = if quick { &[0.25, 0.75] } else { &[0.1, 0.3, 0.5, 0.7, 0.9] };
    // Collisions per particle of the gas run; the stiff law's contacts are
    // 10x shorter, so it gets fewer to keep the sweep to minutes.
    let collisions = |k_n: f64| -> u64 {
        let base = if quick { 20 } else { 100 };
        if k_n > 1e5 {
            base / 5
        } else {
            base
        }
    };
    let integs = [(Integrator::SymplecticEuler, "symplectic_euler"), (Integrator::VelocityVerlet, "velocity_verlet")];
    let m = mass(D);
    let mut rows = Vec::new();
    for c in cases() {
        for &(integ, iname) in &integs {
            for &spc in spcs {
                let tc = LawConst::from_law(&c.law).contact_time(m / 2.0);
                let mut e_err = 0.0f64;
                let mut max_ov = 0.0f64;
                for &ph in phases {
                    let (pp, _) = probe::pp_impact(&c.law, spc, ph, c.v, 0.0, integ)?;
                    let (pw, _) = probe::pw_impact(&c.law, spc, ph, c.v, 0.0, integ)?;
                    for imp in [pp, pw] {
                        let err = if c.law.e_n > 0.0 { (imp.e_n - c.law.e_n).abs() / c.law.e_n } else { imp.e_n.abs() };
                        e_err = e_err.max(err);
                        max_ov = max_ov.max(imp.max_overlap_over_d);
                    }
                }
                let mut t_err = 0.0f64;
                for &ph in phases {
                    let err = if c.law.mu >= 1.0 {
                        // Sticking at v_t = 0.1 v_n: the contact returns e_t.
                        let r = probe::pw_tangential_ratio(&c.law, spc, ph, c.v, 0.1 * c.v, integ)?;
                        (r - c.law.e_t).abs() / c.law.e_t
                    } else if c.law.mu > 0.0 {
                        // Sliding at v_t = 5 v_n: the Coulomb impulse mu (1 + e_n) m v_n.
                        let (imp, _) = probe::pw_impact(&c.law, spc, ph, c.v, 5.0 * c.v, integ)?;
                        let jt = m * (5.0 * c.v - imp.v_after.x);
                        let expect = c.law.mu * (1.0 + c.law.e_n) * m * c.v;
                        (jt - expect).abs() / expect
                    } else {
                        // Frictionless: the tangential velocity is untouched.
                        let (imp, _) = probe::pw_impact(&c.law, spc, ph, c.v, 5.0 * c.v, integ)?;
                        (imp.v_after.x - 5.0 * c.v).abs() / (5.0 * c.v)
                    };
                    t_err = t_err.max(err);
                }
                let gas_law = PairLaw { e_n: 1.0, mu: 0.0, ..c.law.clone() };
                let cpu0 = cpu_time_s();
                let gas = probe::elastic_gas(&gas_law, spc, collisions(c.law.k_n), integ)?;
                let cpu = cpu_time_s() - cpu0;
                rows.push(Row {
                    case: c.name,
                    integrator: iname,
                    steps_per_contact: spc,
                    dt_s: tc / spc,
                    e_n_error: e_err,
                    tangential_error: t_err,
                    energy_drift: gas.energy_drift,
                    max_overlap_over_d: max_ov,
                    steps_per_sim_s: spc / tc,
                    particle_steps_per_cpu_s: gas.particle_steps / cpu.max(1e-9),
                });
                eprintln!("sweep dem-step: {} {} {} steps/contact done", c.name, iname, spc);
            }
        }
    }
    let mut csv = String::from(
        "case,integrator,steps_per_contact,dt_s,e_n_rel_error_max,tangential_rel_error_max,energy_drift,max_overlap_over_d,collision_steps_per_sim_s,particle_steps_per_cpu_s\n",
    );
    for r in &rows {
        writeln!(
            csv,
            "{},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            r.case,
            r.integrator,
            r.steps_per_contact,
            r.dt_s,
            r.e_n_error,
            r.tangential_error,
            r.energy_drift,
            r.max_overlap_over_d,
            r.steps_per_sim_s,
            r.particle_steps_per_cpu_s
        )?;
    }
    write_atomic(&out.join("dem_step.csv"), csv.as_bytes())?;
    let series = |f: &dyn Fn(&Row) -> f64, only_se: bool| -> Vec<Series> {
        let mut v = Vec::new();
        for c in cases() {
            for &(_, iname) in &integs {
                if only_se && iname != "symplectic_euler" {
                    continue;
                }
                let pts: Vec<(f64, f64)> =
                    rows.iter().filter(|r| r.case == c.name && r.integrator == iname).map(|r| (r.steps_per_contact, f(r).max(1e-9))).collect();
                v.push(Series::line(format!("{} {}", c.name, if iname == "symplectic_euler" { "SE" } else { "VV" }), pts));
            }
        }
        v
    };
    let log = Axes { log_x: true, log_y: true };
    chart(
        &out.join("dem_step_restitution.png"),
        "Worst restitution error over contact phases",
        "collision steps per contact",
        "|e_meas - e_n| / e_n",
        &series(&|r| r.e_n_error, true),
        log,
    )?;
    chart(
        &out.join("dem_step_tangential.png"),
        "Worst tangential error (e_t sticking / Coulomb impulse sliding)",
        "collision steps per contact",
        "relative error",
        &series(&|r| r.tangential_error, true),
        log,
    )?;
    chart(
        &out.join("dem_step_energy.png"),
        "Energy drift of an elastic gas (64 spheres)",
        "collision steps per contact",
        "|dE| / E",
        &series(&|r| r.energy_drift.abs(), true),
        log,
    )?;
    // Cost: wall seconds per simulated second for 12,000 particles.
    let cost: Vec<Series> = integs
        .iter()
        .map(|&(_, iname)| {
            Series::line(
                format!("glass {iname}: CPU s per simulated s, 12,000 particles"),
                rows.iter()
                    .filter(|r| r.case == "glass" && r.integrator == iname)
                    .map(|r| (r.steps_per_contact, 12000.0 * r.steps_per_sim_s / r.particle_steps_per_cpu_s))
                    .collect(),
            )
        })
        .collect();
    chart(
        &out.join("dem_step_cost.png"),
        "Run time per simulated second (from the gas run's particle-steps per CPU-s)",
        "collision steps per contact",
        "CPU s / simulated s",
        &cost,
        log,
    )?;
    println!("wrote {}/dem_step.csv and dem_step_*.png ({} rows)", out.display(), rows.len());
    Ok(())
}
