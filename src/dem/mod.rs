//! Discrete element method: soft-sphere particles, walls, contact detection
//! and integration (physics.md sections 3-4).

pub mod contact;
pub mod forces;
pub mod neighbor;
pub mod particles;
pub mod placement;
pub mod probe;
pub mod rows;
pub mod split;
pub mod system;
pub mod walls;

pub use system::DemSystem;

use crate::config::validate::domain_bounds;
use crate::config::Case;
use crate::error::InputError;
use contact::{LawConst, V3};
use std::path::Path;

/// Build the DEM system of a validated case: walls, placement, laws.
pub fn build(path: &Path, case: &Case) -> Result<DemSystem, InputError> {
    let walls = walls::walls_of(&case.domain);
    let particles = placement::place_all(path, case, &walls)?;
    let (lo, hi) = domain_bounds(&case.domain);
    Ok(DemSystem::new(
        particles,
        walls,
        LawConst::from_law(&case.contact.pp),
        LawConst::from_law(&case.contact.pw),
        V3::from(case.gravity_m_s2),
        case.time.dt_coll_s,
        case.time.integrator,
        case.guard.max_overlap_over_d,
        (V3::from(lo), V3::from(hi)),
        case.neighbor.skin_over_d,
    ))
}
