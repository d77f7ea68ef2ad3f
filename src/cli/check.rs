//! `spoutlab check`: validate a case and print its derived quantities.

use crate::config::validate::{contact_times, diameter_bounds, domain_bounds, lightest_mass, warnings};
use crate::config::load_case;
use crate::dem::contact::LawConst;
use std::path::Path;

pub fn check(path: &Path, set: &[String]) -> anyhow::Result<()> {
    let case = load_case(path, set)?;
    // Placement is part of validation: a region that cannot hold the
    // particles is bad input.
    let sys = crate::dem::build(path, &case)?;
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
    // Per particle: ~19 f64 of state + ids; pairs: ~8 per particle with skin,
    // 13 f64 each (history 6, force 6, partner + reverse index).
    let per_particle = 19 * 8 + 8 + 8 * 13 * 8 + 6 * 6 * 8;
    let snaps = if case.time.snapshot_every_s > 0.0 { (case.time.end_s / case.time.snapshot_every_s).floor() as usize + 2 } else { 1 };
    println!(
        "  memory estimate: {:.1} MB in RAM, truth.h5 about {:.1} MB ({} particle snapshots)",
        (n * per_particle) as f64 / 1e6,
        (n * snaps * 14 * 8) as f64 / 1e6,
        snaps
    );
    for w in warnings(&case) {
        println!("  warning: {w}");
    }
    Ok(())
}
