//! The collision step against the contact time (the physics checks of a
//! case's `[time]`): t_c of the linear spring-dash-pot for the lightest
//! particles, the refusal of dt_coll > t_c/10 and the warning below 20 steps
//! per contact (`docs/model.md`, section Contacts).

use crate::config::{diameter_bounds, Case};
use crate::dem::contact::LawConst;
use crate::error::InputError;
use std::f64::consts::PI;
use std::path::Path;

/// Shortest contact times for particle-particle and particle-wall contacts
/// (lightest particles), s.
#[derive(Debug, Clone, Copy)]
pub struct ContactTimes {
    pub pp: f64,
    pub pw: f64,
}

impl ContactTimes {
    /// The shorter of the two, s.
    pub fn min(&self) -> f64 {
        self.pp.min(self.pw)
    }
}

/// Mass of the lightest placed particle of the case, kg.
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

/// Contact times of the lightest particles: p-p with m_ab = m/2, p-w with m_ab = m.
pub fn contact_times(case: &Case) -> ContactTimes {
    let m = lightest_mass(case);
    let pp = LawConst::from_law(&case.contact.pp);
    let pw = LawConst::from_law(&case.contact.pw);
    ContactTimes { pp: pp.contact_time(m / 2.0), pw: pw.contact_time(m) }
}

/// Refuse a collision step above t_c/10.
pub fn check(path: &Path, case: &Case) -> Result<(), InputError> {
    let t_c = contact_times(case).min();
    let dt = case.time.dt_coll_s;
    if dt > t_c / 10.0 {
        return Err(InputError::new(
            path,
            "time.dt_coll_s",
            format!(
                "{dt:.4e} s exceeds t_c/10 = {:.4e} s (shortest contact time t_c = {t_c:.4e} s); the contact would be resolved by only {:.1} steps",
                t_c / 10.0,
                t_c / dt
            ),
        ));
    }
    Ok(())
}

/// Warnings that do not stop a run.
pub fn warnings(case: &Case) -> Vec<String> {
    let mut w = Vec::new();
    let steps = contact_times(case).min() / case.time.dt_coll_s;
    if steps < 20.0 {
        w.push(format!(
            "time.dt_coll_s: only {steps:.1} collision steps per contact (fewer than 20); restitution and energy errors grow, see `spoutlab sweep dem-step`"
        ));
    }
    w
}
