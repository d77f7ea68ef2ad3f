//! Resource estimates of a case, checked before any stage allocates
//! (`docs/interface.md`, Limits): the particle arrays and contact lists,
//! the cell grid of random placement, the gas grid with its solver
//! workspace, and the number of truth snapshots. A case over the budget is
//! refused with the estimate (exit 2).

use super::case::{diameter_bounds, domain_bounds, Case, PlacementMethod};
use crate::error::InputError;
use crate::runtime::limits::check_memory;
use std::path::Path;

/// Bytes per particle: ~19 f64 of state and ids, ~8 listed pairs with
/// skin at 13 f64 each (history, force, partner, reverse index), wall
/// histories (6 walls x 6 f64).
pub const BYTES_PER_PARTICLE: f64 = (19 * 8 + 8 + 8 * 13 * 8 + 6 * 6 * 8) as f64;
/// Bytes per gas cell: the fields, coefficients, solver and multigrid
/// workspace and the mapped particle sources (about 460 B measured when the
/// stage is built, doubled for the solver vectors of a step).
pub const BYTES_PER_GAS_CELL: f64 = 1000.0;
/// Bytes per cell of the random-placement grid (an empty `Vec`).
const BYTES_PER_PLACEMENT_CELL: f64 = 24.0;
/// Most truth snapshots one run writes.
pub const MAX_SNAPSHOTS: f64 = 1e6;

/// What a case will use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub particles: f64,
    /// Bytes of the particle arrays and contact lists.
    pub particle_bytes: f64,
    /// Bytes of the largest random-placement grid.
    pub placement_bytes: f64,
    /// Cells of the gas grid (0 without `[gas]`).
    pub gas_cells: f64,
    pub gas_bytes: f64,
    /// Particle snapshots written to truth.h5.
    pub snapshots: f64,
    /// Bytes of truth.h5 (14 f64 per particle and snapshot).
    pub truth_bytes: f64,
}

impl Estimate {
    /// Memory of the run, bytes.
    pub fn ram_bytes(&self) -> f64 {
        self.particle_bytes + self.placement_bytes + self.gas_bytes
    }
}

/// Estimate what `case` needs (every input already finite and in range).
pub fn estimate(case: &Case) -> Estimate {
    let particles = case.placement.iter().map(|p| p.count as f64).sum::<f64>();
    let (lo, hi) = domain_bounds(&case.domain);
    let mut placement_bytes = 0.0f64;
    for p in case.placement.iter().filter(|p| p.method == PlacementMethod::Random) {
        let dmax = case.species.iter().find(|s| s.name == p.species).map_or(f64::NAN, |s| diameter_bounds(s).1);
        let (rmin, rmax) = (p.region_min_m.unwrap_or(lo), p.region_max_m.unwrap_or(hi));
        let cells: f64 = (0..3).map(|k| ((rmax[k] - rmin[k]) / dmax).ceil().max(1.0)).product();
        placement_bytes = placement_bytes.max(cells * BYTES_PER_PLACEMENT_CELL);
    }
    let gas_cells = case.gas.as_ref().map_or(0.0, |g| g.cells.iter().map(|&n| n as f64).product());
    let t = &case.time;
    let snapshots = if t.snapshot_every_s > 0.0 { (t.end_s / t.snapshot_every_s).floor() + 2.0 } else { 1.0 };
    Estimate {
        particles,
        particle_bytes: particles * BYTES_PER_PARTICLE,
        placement_bytes,
        gas_cells,
        gas_bytes: gas_cells * BYTES_PER_GAS_CELL,
        snapshots,
        truth_bytes: if case.output.truth { particles * snapshots * 14.0 * 8.0 } else { 0.0 },
    }
}

/// Refuse a case whose estimate exceeds the memory budget or the snapshot limit.
pub fn check(path: &Path, case: &Case) -> Result<(), InputError> {
    let e = estimate(case);
    check_memory(path, "placement", &format!("{:.3e} particles", e.particles), e.particle_bytes)?;
    check_memory(path, "placement", "the random-placement grid (cells of one diameter over the region)", e.placement_bytes)?;
    if case.gas.is_some() {
        check_memory(path, "gas.cells", &format!("{:.3e} gas cells", e.gas_cells), e.gas_bytes)?;
    }
    check_memory(path, "domain", "the particles, placement and gas grid together", e.ram_bytes())?;
    if e.snapshots > MAX_SNAPSHOTS {
        return Err(InputError::new(path, "time.snapshot_every_s", format!("gives {:.3e} truth snapshots, more than {MAX_SNAPSHOTS:e}", e.snapshots)));
    }
    Ok(())
}
