//! Range and consistency checks on a parsed [`Case`]; every failure is one
//! [`InputError`] naming the field. Also the derived quantities `check` prints.

use super::case::{Case, Domain, PlacementMethod, TangentialStiffness};
use crate::dem::contact::LawConst;
use crate::error::InputError;
use std::f64::consts::PI;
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

/// Smallest and largest diameter of a species, m.
pub fn diameter_bounds(s: &super::case::Species) -> (f64, f64) {
    match (s.diameter_m, s.diameter_range_m) {
        (Some(d), _) => (d, d),
        (None, Some([a, b])) => (a, b),
        _ => (f64::NAN, f64::NAN),
    }
}

/// Lower corner and upper corner of the domain's bounding box, m.
pub fn domain_bounds(d: &Domain) -> ([f64; 3], [f64; 3]) {
    match d {
        Domain::Box { size_m, .. } => ([0.0; 3], *size_m),
        Domain::Cylinder { diameter_m, height_m, .. } => ([0.0; 3], [*diameter_m, *diameter_m, *height_m]),
    }
}

pub fn validate(path: &Path, case: &Case) -> R {
    if case.name.trim().is_empty() {
        return Err(InputError::new(path, "name", "must not be empty"));
    }
    if case.name.contains(['/', '\\']) {
        return Err(InputError::new(path, "name", "must not contain path separators"));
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

    // Collision step against the shortest contact time [physics.md 4].
    let ct = contact_times(case);
    let t_c = ct.pp.min(ct.pw);
    if case.time.dt_coll_s > t_c / 10.0 {
        return Err(InputError::new(
            path,
            "time.dt_coll_s",
            format!(
                "{:.4e} s exceeds t_c/10 = {:.4e} s (shortest contact time t_c = {:.4e} s); the contact would be resolved by only {:.1} steps",
                case.time.dt_coll_s,
                t_c / 10.0,
                t_c,
                t_c / case.time.dt_coll_s
            ),
        ));
    }
    if let Some(g) = &case.gas {
        crate::gas::config::validate(path, case, g)?;
    }
    Ok(())
}

/// Shortest contact times for particle-particle and particle-wall contacts
/// (lightest particles), s.
#[derive(Debug, Clone, Copy)]
pub struct ContactTimes {
    pub pp: f64,
    pub pw: f64,
}

/// Mass of the lightest particle in the case, kg.
pub fn lightest_mass(case: &Case) -> f64 {
    case.species
        .iter()
        .filter(|s| case.placement.iter().any(|p| p.species == s.name))
        .map(|s| {
            let (dmin, _) = diameter_bounds(s);
            s.density_kg_m3 * PI * dmin.powi(3) / 6.0
        })
        .fold(f64::INFINITY, f64::min)
}

pub fn contact_times(case: &Case) -> ContactTimes {
    let m = lightest_mass(case);
    let pp = LawConst::from_law(&case.contact.pp);
    let pw = LawConst::from_law(&case.contact.pw);
    ContactTimes { pp: pp.contact_time(m / 2.0), pw: pw.contact_time(m) }
}

/// Warnings that do not stop a run.
pub fn warnings(case: &Case) -> Vec<String> {
    let mut w = Vec::new();
    let ct = contact_times(case);
    let steps = ct.pp.min(ct.pw) / case.time.dt_coll_s;
    if steps < 20.0 {
        w.push(format!(
            "time.dt_coll_s: only {steps:.1} collision steps per contact (fewer than 20); restitution and energy errors grow, see `spoutlab sweep dem-step`"
        ));
    }
    w
}
