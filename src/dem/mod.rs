//! Discrete element method: soft-sphere particles, walls, contact detection
//! and integration (`docs/model.md`, sections Particle motion and Contacts).

pub mod contact;
#[cfg(target_arch = "x86_64")]
pub(crate) mod contact_lanes;
pub mod damping;
pub mod forces;
pub mod neighbor;
pub(crate) mod packed;
pub mod particles;
pub mod placement;
pub mod probe;
pub mod rows;
pub mod split;
pub mod system;
pub mod timestep;
pub mod walls;

pub use system::{DemParams, DemSystem};

use crate::config::{domain_bounds, Case};
use crate::error::InputError;
use crate::V3;
use contact::LawConst;
use std::path::Path;

/// The DEM settings of a validated case.
pub fn params(case: &Case) -> DemParams {
    let (lo, hi) = domain_bounds(&case.domain);
    DemParams {
        pp: LawConst::from_law(&case.contact.pp),
        pw: LawConst::from_law(&case.contact.pw),
        gravity: V3::from(case.gravity_m_s2),
        dt: case.time.dt_coll_s,
        integrator: case.time.integrator,
        max_overlap_over_d: case.guard.max_overlap_over_d,
        bbox: (V3::from(lo), V3::from(hi)),
        skin_over_d: case.neighbor.skin_over_d,
    }
}

/// Build the DEM system of a validated case: the collision step checked
/// against the contact time, walls, placement, laws.
pub fn build(path: &Path, case: &Case) -> Result<DemSystem, InputError> {
    timestep::check(path, case)?;
    let walls = walls::walls_of(&case.domain);
    let particles = placement::place_all(path, case, &walls)?;
    Ok(DemSystem::new(particles, walls, params(case)))
}
