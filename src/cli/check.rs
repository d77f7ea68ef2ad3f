//! `spoutlab check`: validate a case through the same code `run` uses
//! (schema, then building every stage and instrument of the scene, placement
//! included) and print its derived quantities.

use crate::config::{diameter_bounds, domain_bounds, load_case};
use crate::dem::contact::LawConst;
use crate::dem::timestep::{contact_times, lightest_mass, warnings};
use crate::sim::Simulation;
use std::path::Path;

pub fn check(path: &Path, set: &[String]) -> anyhow::Result<()> {
    let case = load_case(path, set)?;
    let sim = Simulation::build(path, &case)?;
    let instruments = crate::instruments::build_all(path, &case)?;
    let sys = &sim.dem;
    let (lo, hi) = domain_bounds(&case.domain);
    println!("{}: valid case `{}`", path.display(), case.name);
    println!("  domain: bounding box {:?} .. {:?} m", lo, hi);
    let n: usize = case.placement.iter().map(|p| p.count).sum();
    println!("  particles: {n} placed, {} walls/solids", sys.walls.len());
    for s in &case.species {
        let (a, b) = diameter_bounds(s);
        println!("  species {}: d = {:.4e} .. {:.4e} m, rho = {} kg/m3", s.name, a, b, s.density_kg_m3);
    }
    let m = lightest_mass(&case);
    let ct = contact_times(&case);
    for (tag, law, mab, tc) in [("p-p", &case.contact.pp, m / 2.0, ct.pp), ("p-w", &case.contact.pw, m, ct.pw)] {
        let c = LawConst::from_law(law);
        println!(
            "  contact {tag}: k_n = {:.4e} N/m, k_t = {:.4e} N/m, eta_n = {:.4e} kg/s, eta_t = {:.4e} kg/s, t_c = {:.4e} s, {:.1} steps per contact",
            c.k_n,
            c.k_t,
            c.eta_n(mab),
            c.eta_t(mab),
            tc,
            tc / case.time.dt_coll_s
        );
    }
    let steps = (case.time.end_s / case.time.dt_coll_s).round() as u64;
    println!("  time: dt_coll = {:.4e} s, {} collision steps to t = {} s, integrator {:?}", case.time.dt_coll_s, steps, case.time.end_s, case.time.integrator);
    let est = crate::config::resources::estimate(&case);
    println!(
        "  memory estimate: {:.1} MB in RAM, truth.h5 about {:.1} MB ({} particle snapshots)",
        est.ram_bytes() / 1e6,
        est.truth_bytes / 1e6,
        est.snapshots
    );
    if let Some(g) = &case.gas {
        print_gas(&case, g);
    }
    for inst in &instruments {
        println!("  instrument {}: sampled every {:.4e} s", inst.name(), inst.sample_interval_s());
    }
    for w in warnings(&case) {
        println!("  warning: {w}");
    }
    Ok(())
}

/// Gas-derived quantities of a case with `[gas]` (`docs/model.md`, Gas phase, Flow step): grid,
/// flow steps, inlet Courant numbers and the Wen-Yu u_mf of the first species.
fn print_gas(case: &crate::config::case::Case, g: &crate::config::gas::GasCase) {
    let (lo, hi) = domain_bounds(&case.domain);
    let h: Vec<f64> = (0..3).map(|d| (hi[d] - lo[d]) / g.cells[d] as f64).collect();
    println!(
        "  gas: {} x {} x {} = {} cells of {:.4e} x {:.4e} x {:.4e} m, drag {:?}, walls {:?}",
        g.cells[0],
        g.cells[1],
        g.cells[2],
        g.cells.iter().product::<usize>(),
        h[0],
        h[1],
        h[2],
        g.drag,
        g.wall
    );
    let sub = crate::config::gas::substeps(g.dt_flow_s, case.time.dt_coll_s).unwrap_or(0);
    println!(
        "  gas time: dt_flow = {:.4e} s, {} collision steps per flow step, {} flow steps to t = {} s",
        g.dt_flow_s,
        sub,
        (case.time.end_s / g.dt_flow_s).round() as u64,
        case.time.end_s
    );
    // Courant number of the superficial inflow u dt/h_z (the interstitial
    // velocity above a packed plate is u/eps, up to ~2.5x this).
    let courant = |u: f64| u.abs() * g.dt_flow_s / h[2];
    if g.background_velocity_m_s != 0.0 || g.inlet.is_empty() {
        println!("  inlet background: u = {} m/s, Courant u dt/h = {:.4}", g.background_velocity_m_s, courant(g.background_velocity_m_s));
    }
    for (k, i) in g.inlet.iter().enumerate() {
        let name = if i.name.is_empty() { format!("inlet[{k}]") } else { i.name.clone() };
        println!("  inlet {name}: u = {} m/s, Courant u dt/h = {:.4} (gas.max_cfl = {})", i.velocity_m_s, courant(i.velocity_m_s), g.max_cfl);
    }
    if let Some(s) = case.species.first() {
        let (a, b) = diameter_bounds(s);
        let d = 0.5 * (a + b);
        let rho_f = g.outlet_pressure_pa * g.molar_mass_kg_mol / (crate::gas::R_GAS * g.temperature_k);
        let g_abs = (case.gravity_m_s2.iter().map(|x| x * x).sum::<f64>()).sqrt();
        let umf = crate::coupling::drag::wen_yu_umf(d, s.density_kg_m3, rho_f, g.viscosity_pa_s, g_abs);
        println!("  u_mf (Wen-Yu) for species {} (d = {:.4e} m): {:.3} m/s; gas density {:.4} kg/m3", s.name, d, umf, rho_f);
    }
}
