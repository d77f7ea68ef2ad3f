//! Range and consistency checks on a parsed [`Case`] (the schema's own
//! rules); every failure is one [`InputError`] naming the field.

use super::case::{domain_bounds, Case, Domain, PlacementMethod, TangentialStiffness};
use super::gas::GasCase;
use crate::error::InputError;
use std::path::Path;

type R = Result<(), InputError>;

fn positive(path: &Path, field: &str, v: f64) -> R {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(InputError::new(path, field, format!("must be a positive finite number, got {v}")))
    }
}

fn finite3(path: &Path, field: &str, v: &[f64; 3]) -> R {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(InputError::new(path, field, format!("must be finite, got {v:?}")))
    }
}

fn unit_interval(path: &Path, field: &str, v: f64) -> R {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(InputError::new(path, field, format!("must lie in [0, 1], got {v}")))
    }
}

pub fn validate(path: &Path, case: &Case) -> R {
    if case.name.trim().is_empty() {
        return Err(InputError::new(path, "name", "must not be empty"));
    }
    if case.name.contains(['/', '\\']) {
        return Err(InputError::new(path, "name", "must not contain path separators"));
    }
    if case.name == "." || case.name == ".." || case.name.chars().any(char::is_control) {
        return Err(InputError::new(path, "name", format!("{:?} is not a folder name under runs/ (it names the default output folder)", case.name)));
    }
    let solids = match &case.domain {
        Domain::Box { size_m, walls, solids } => {
            for (i, v) in size_m.iter().enumerate() {
                positive(path, &format!("domain.size_m[{i}]"), *v)?;
            }
            for (i, w) in walls.iter().enumerate() {
                if !["x-", "x+", "y-", "y+", "z-", "z+"].contains(&w.as_str()) {
                    return Err(InputError::new(path, format!("domain.walls[{i}]"), format!("unknown face `{w}`, expected one of x-, x+, y-, y+, z-, z+")));
                }
            }
            solids
        }
        Domain::Cylinder { diameter_m, height_m, solids, .. } => {
            positive(path, "domain.diameter_m", *diameter_m)?;
            positive(path, "domain.height_m", *height_m)?;
            solids
        }
    };
    if solids.len() > 50 {
        return Err(InputError::new(path, "domain.solids", format!("at most 50 internal solids are supported, got {}", solids.len())));
    }
    let (lo, hi) = domain_bounds(&case.domain);
    for (i, s) in solids.iter().enumerate() {
        let f = format!("domain.solids[{i}]");
        finite3(path, &format!("{f}.min_m"), &s.min_m)?;
        finite3(path, &format!("{f}.max_m"), &s.max_m)?;
        for k in 0..3 {
            if s.min_m[k] >= s.max_m[k] {
                return Err(InputError::new(path, &f, format!("min_m[{k}] = {} must be below max_m[{k}] = {}", s.min_m[k], s.max_m[k])));
            }
            if s.max_m[k] <= lo[k] || s.min_m[k] >= hi[k] {
                return Err(InputError::new(path, &f, format!("lies outside the domain along axis {k}")));
            }
        }
    }
    finite3(path, "gravity_m_s2", &case.gravity_m_s2)?;

    if case.species.is_empty() {
        return Err(InputError::new(path, "species", "at least one species is required"));
    }
    for (i, s) in case.species.iter().enumerate() {
        let f = format!("species[{i}]");
        if case.species[..i].iter().any(|o| o.name == s.name) {
            return Err(InputError::new(path, format!("{f}.name"), format!("duplicate species name `{}`", s.name)));
        }
        match (s.diameter_m, s.diameter_range_m) {
            (Some(d), None) => positive(path, &format!("{f}.diameter_m"), d)?,
            (None, Some([a, b])) => {
                positive(path, &format!("{f}.diameter_range_m[0]"), a)?;
                positive(path, &format!("{f}.diameter_range_m[1]"), b)?;
                if a > b {
                    return Err(InputError::new(path, format!("{f}.diameter_range_m"), format!("minimum {a} exceeds maximum {b}")));
                }
            }
            (Some(_), Some(_)) => return Err(InputError::new(path, &f, "give either diameter_m or diameter_range_m, not both")),
            (None, None) => return Err(InputError::new(path, &f, "missing field `diameter_m` (or `diameter_range_m`)")),
        }
        positive(path, &format!("{f}.density_kg_m3"), s.density_kg_m3)?;
    }

    for (tag, law) in [("pp", &case.contact.pp), ("pw", &case.contact.pw)] {
        let f = format!("contact.{tag}");
        unit_interval(path, &format!("{f}.e_n"), law.e_n)?;
        unit_interval(path, &format!("{f}.e_t"), law.e_t)?;
        if !(law.mu.is_finite() && law.mu >= 0.0) {
            return Err(InputError::new(path, format!("{f}.mu"), format!("must be >= 0, got {}", law.mu)));
        }
        positive(path, &format!("{f}.k_n"), law.k_n)?;
        if let Some(TangentialStiffness::Value(k)) = law.k_t {
            positive(path, &format!("{f}.k_t"), k)?;
        }
    }

    if case.placement.is_empty() {
        return Err(InputError::new(path, "placement", "at least one placement is required"));
    }
    for (i, p) in case.placement.iter().enumerate() {
        let f = format!("placement[{i}]");
        if !case.species.iter().any(|s| s.name == p.species) {
            return Err(InputError::new(path, format!("{f}.species"), format!("no species named `{}`", p.species)));
        }
        if p.count == 0 {
            return Err(InputError::new(path, format!("{f}.count"), "must be at least 1"));
        }
        let rmin = p.region_min_m.unwrap_or(lo);
        let rmax = p.region_max_m.unwrap_or(hi);
        finite3(path, &format!("{f}.region_min_m"), &rmin)?;
        finite3(path, &format!("{f}.region_max_m"), &rmax)?;
        for k in 0..3 {
            if rmin[k] >= rmax[k] {
                return Err(InputError::new(path, format!("{f}.region_min_m"), format!("component {k} must be below region_max_m's")));
            }
            if rmin[k] < lo[k] - 1e-12 || rmax[k] > hi[k] + 1e-12 {
                return Err(InputError::new(path, format!("{f}.region_max_m"), format!("region leaves the domain along axis {k}")));
            }
        }
        if p.method == PlacementMethod::Lattice {
            if !(p.spacing_over_d.is_finite() && p.spacing_over_d >= 1.0) {
                return Err(InputError::new(path, format!("{f}.spacing_over_d"), format!("must be >= 1, got {}", p.spacing_over_d)));
            }
            if !(0.0..1.0).contains(&p.jitter) {
                return Err(InputError::new(path, format!("{f}.jitter"), format!("must lie in [0, 1), got {}", p.jitter)));
            }
        }
        finite3(path, &format!("{f}.velocity_m_s"), &p.velocity_m_s)?;
    }

    positive(path, "time.dt_coll_s", case.time.dt_coll_s)?;
    positive(path, "time.end_s", case.time.end_s)?;
    if !(case.time.snapshot_every_s.is_finite() && case.time.snapshot_every_s >= 0.0) {
        return Err(InputError::new(path, "time.snapshot_every_s", "must be >= 0"));
    }
    let g = case.guard.max_overlap_over_d;
    if !(g.is_finite() && g > 0.0 && g <= 1.0) {
        return Err(InputError::new(path, "guard.max_overlap_over_d", format!("must lie in (0, 1], got {g}")));
    }
    let s = case.neighbor.skin_over_d;
    if !(s.is_finite() && s > 0.0 && s <= 2.0) {
        return Err(InputError::new(path, "neighbor.skin_over_d", format!("must lie in (0, 2], got {s}")));
    }

    if let Some(g) = &case.gas {
        validate_gas(path, case, g)?;
    }
    Ok(())
}

/// Range and consistency checks of `[gas]`.
fn validate_gas(path: &Path, case: &Case, g: &GasCase) -> Result<(), InputError> {
    for (k, &n) in g.cells.iter().enumerate() {
        if n == 0 || n > 4096 {
            return Err(InputError::new(path, format!("gas.cells[{k}]"), format!("must lie in 1..=4096, got {n}")));
        }
    }
    positive(path, "gas.dt_flow_s", g.dt_flow_s)?;
    positive(path, "gas.outlet_pressure_pa", g.outlet_pressure_pa)?;
    positive(path, "gas.temperature_k", g.temperature_k)?;
    positive(path, "gas.molar_mass_kg_mol", g.molar_mass_kg_mol)?;
    positive(path, "gas.viscosity_pa_s", g.viscosity_pa_s)?;
    positive(path, "gas.max_cfl", g.max_cfl)?;
    positive(path, "gas.pressure_every_s", g.pressure_every_s)?;
    if !(g.kernel_radii.is_finite() && g.kernel_radii >= 1.0 && g.kernel_radii <= 20.0) {
        return Err(InputError::new(path, "gas.kernel_radii", format!("must lie in [1, 20], got {}", g.kernel_radii)));
    }
    if !(g.eps_min > 0.0 && g.eps_min < 1.0) {
        return Err(InputError::new(path, "gas.eps_min", format!("must lie in (0, 1), got {}", g.eps_min)));
    }
    if !(g.pressure_tol > 0.0 && g.pressure_tol < 1.0) {
        return Err(InputError::new(path, "gas.pressure_tol", format!("must lie in (0, 1), got {}", g.pressure_tol)));
    }
    if g.pressure_max_iter == 0 {
        return Err(InputError::new(path, "gas.pressure_max_iter", "must be at least 1"));
    }
    if !(g.background_velocity_m_s.is_finite() && g.background_velocity_m_s >= 0.0) {
        return Err(InputError::new(path, "gas.background_velocity_m_s", format!("must be >= 0, got {}", g.background_velocity_m_s)));
    }
    let dt_coll = case.time.dt_coll_s;
    if super::gas::substeps(g.dt_flow_s, dt_coll).is_none() {
        return Err(InputError::new(
            path,
            "gas.dt_flow_s",
            format!(
                "{:e} s is not a whole multiple of time.dt_coll_s = {:e} s (ratio {:.6}); the particles are sub-cycled dt_flow/dt_coll times per flow step",
                g.dt_flow_s,
                dt_coll,
                g.dt_flow_s / dt_coll
            ),
        ));
    }
    let (lo, hi) = domain_bounds(&case.domain);
    if let Domain::Box { walls, .. } = &case.domain {
        for (a, b) in [("x-", "x+"), ("y-", "y+")] {
            let ha = walls.iter().any(|w| w == a);
            let hb = walls.iter().any(|w| w == b);
            if ha != hb {
                return Err(InputError::new(path, "domain.walls", format!("with [gas], faces {a} and {b} must both be walls or both be open (periodic gas)")));
            }
        }
    }
    for (i, s) in g.inlet.iter().enumerate() {
        let f = format!("gas.inlet[{i}]");
        for k in 0..2 {
            if !(s.min_m[k].is_finite() && s.max_m[k].is_finite() && s.min_m[k] < s.max_m[k]) {
                return Err(InputError::new(path, format!("{f}.min_m"), format!("component {k} must be finite and below max_m's")));
            }
            if s.max_m[k] <= lo[k] || s.min_m[k] >= hi[k] {
                return Err(InputError::new(path, &f, format!("lies outside the bottom plate along axis {k}")));
            }
        }
        if !(s.velocity_m_s.is_finite() && s.velocity_m_s >= 0.0) {
            return Err(InputError::new(path, format!("{f}.velocity_m_s"), format!("must be >= 0, got {}", s.velocity_m_s)));
        }
    }
    if let Some([a, b]) = g.pressure_drop_heights_m {
        if !(a.is_finite() && b.is_finite() && a < b && a >= lo[2] && b <= hi[2]) {
            return Err(InputError::new(path, "gas.pressure_drop_heights_m", format!("must be two increasing heights inside [0, {}] m", hi[2])));
        }
    }
    Ok(())
}
