//! The gas stage of a case: the grid of `[gas]`, the gas parameters, and the
//! checks that need the grid (every inlet covers a bottom cell centre, the
//! inflow Courant number on the cells above the plate is within
//! `gas.max_cfl`, not every cell blocked), reported as `FILE: FIELD: PROBLEM`.

use crate::config::gas::GasCase;
use crate::config::{domain_bounds, Case};
use crate::error::InputError;
use crate::gas::grid::Grid;
use crate::gas::solver::{GasParams, GasSystem};
use std::path::Path;

/// Build the gas system of a validated case.
pub fn build(path: &Path, case: &Case, g: &GasCase) -> Result<GasSystem, InputError> {
    check_inlets(path, case, g)?;
    let grid = Grid::from_case(case, g);
    if grid.blocked.iter().all(|&b| b) {
        return Err(InputError::new(path, "gas.cells", "every cell is blocked by solids"));
    }
    Ok(GasSystem::new(grid, GasParams::from_case(g, case.gravity_m_s2)))
}

/// Cell sizes of the `[gas]` grid, m.
fn cell_sizes(case: &Case, g: &GasCase) -> [f64; 3] {
    let (lo, hi) = domain_bounds(&case.domain);
    [0, 1, 2].map(|k| (hi[k] - lo[k]) / g.cells[k] as f64)
}

/// Every inlet covers at least one bottom cell centre, and the fastest inflow
/// keeps the Courant number u dt / h_z within `gas.max_cfl`.
pub fn check_inlets(path: &Path, case: &Case, g: &GasCase) -> Result<(), InputError> {
    let (lo, _) = domain_bounds(&case.domain);
    let h = cell_sizes(case, g);
    let mut u_max = g.background_velocity_m_s;
    for (i, s) in g.inlet.iter().enumerate() {
        let covers_axis = |k: usize| {
            (0..g.cells[k]).any(|c| {
                let x = lo[k] + (c as f64 + 0.5) * h[k];
                x >= s.min_m[k] && x < s.max_m[k]
            })
        };
        if !(covers_axis(0) && covers_axis(1)) {
            return Err(InputError::new(
                path,
                format!("gas.inlet[{i}]"),
                format!(
                    "covers no bottom cell centre of the {}x{} grid (cell size {:.3e} x {:.3e} m); widen it or refine gas.cells",
                    g.cells[0], g.cells[1], h[0], h[1]
                ),
            ));
        }
        u_max = u_max.max(s.velocity_m_s);
    }
    let cfl = u_max * g.dt_flow_s / h[2];
    if cfl > g.max_cfl {
        return Err(InputError::new(
            path,
            "gas.dt_flow_s",
            format!(
                "inflow of {u_max} m/s gives a Courant number {cfl:.3} on the {:.3e} m cells above the plate, above gas.max_cfl = {}; use dt_flow_s <= {:.3e} s",
                h[2],
                g.max_cfl,
                g.max_cfl * h[2] / u_max
            ),
        ));
    }
    Ok(())
}
