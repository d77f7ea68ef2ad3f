//! Initial particle placement: jittered simple-cubic lattice filled from the
//! bottom of the region, or random sequential addition without overlap.
//! Seeded (Xoshiro256++), so the same case and seed place the same bed.

use crate::config::case::{Case, Placement, PlacementMethod};
use crate::config::{diameter_bounds, domain_bounds};
use crate::dem::contact::V3;
use crate::dem::particles::Particles;
use crate::dem::walls::{inside_vessel, Wall};
use crate::error::InputError;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::path::Path;

/// Place every `[[placement]]` of the case, in order.
pub fn place_all(path: &Path, case: &Case, walls: &[Wall]) -> Result<Particles, InputError> {
    let mut parts = Particles::default();
    for (k, pl) in case.placement.iter().enumerate() {
        place_one(path, case, k, pl, walls, &mut parts)?;
    }
    Ok(parts)
}

fn fits(case: &Case, walls: &[Wall], x: &V3, r: f64) -> bool {
    walls.iter().all(|w| w.admits(x, r)) && inside_vessel(&case.domain, x)
}

fn place_one(path: &Path, case: &Case, k: usize, pl: &Placement, walls: &[Wall], parts: &mut Particles) -> Result<(), InputError> {
    let field = format!("placement[{k}]");
    let sp_idx = case.species.iter().position(|s| s.name == pl.species).expect("validated");
    let sp = &case.species[sp_idx];
    let (dmin, dmax) = diameter_bounds(sp);
    let (lo, hi) = domain_bounds(&case.domain);
    let rmin = V3::from(pl.region_min_m.unwrap_or(lo));
    let rmax = V3::from(pl.region_max_m.unwrap_or(hi));
    let seed = pl.seed.unwrap_or(case.seed).wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(k as u64 + 1));
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let draw_r = |rng: &mut Xoshiro256PlusPlus| if dmax > dmin { 0.5 * rng.random_range(dmin..=dmax) } else { 0.5 * dmin };
    let vel = V3::from(pl.velocity_m_s);
    let first_new = parts.len();
    match pl.method {
        PlacementMethod::Lattice => {
            let a = pl.spacing_over_d * dmax;
            let jit = pl.jitter * (a - dmax) / 2.0;
            let r_max = 0.5 * dmax;
            let axis = |k: usize| -> Vec<f64> {
                let span = rmax[k] - rmin[k] - dmax - 2.0 * jit;
                if span < 0.0 {
                    return Vec::new();
                }
                let n = (span / a + 1e-9).floor() as usize + 1;
                let off = rmin[k] + r_max + jit + (span - (n - 1) as f64 * a) / 2.0;
                (0..n).map(|i| off + a * i as f64).collect()
            };
            let (xs, ys) = (axis(0), axis(1));
            let zspan = rmax[2] - rmin[2] - dmax - 2.0 * jit;
            let nz = if zspan < 0.0 { 0 } else { (zspan / a + 1e-9).floor() as usize + 1 };
            let mut placed = 0usize;
            'outer: for iz in 0..nz {
                let z = rmin[2] + r_max + jit + a * iz as f64;
                for &y in &ys {
                    for &x in &xs {
                        if placed == pl.count {
                            break 'outer;
                        }
                        let site = V3::new(x, y, z);
                        let j = V3::new(rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)) * jit;
                        let pos = site + j;
                        // Sites too close to a wall or solid are skipped.
                        if !fits(case, walls, &site, r_max + jit) {
                            continue;
                        }
                        let r = draw_r(&mut rng);
                        parts.push(sp_idx as u16, r, sp.density_kg_m3, pos, vel);
                        placed += 1;
                    }
                }
            }
            if placed < pl.count {
                return Err(InputError::new(
                    path,
                    format!("{field}.count"),
                    format!(
                        "cannot place {} particles in the region: a lattice of spacing {:.4e} m holds only {placed}; enlarge the region or lower spacing_over_d",
                        pl.count, a
                    ),
                ));
            }
        }
        PlacementMethod::Random => {
            // Random sequential addition with a cell grid for overlap checks.
            let cell = dmax;
            let n: Vec<usize> = (0..3).map(|k| (((rmax[k] - rmin[k]) / cell).ceil() as usize).max(1)).collect();
            let mut grid: Vec<Vec<u32>> = vec![Vec::new(); n[0] * n[1] * n[2]];
            let cidx = |x: &V3| -> [usize; 3] {
                let mut c = [0; 3];
                for k in 0..3 {
                    c[k] = (((x[k] - rmin[k]) / cell).floor().max(0.0) as usize).min(n[k] - 1);
                }
                c
            };
            // Existing particles from earlier placements count as obstacles.
            let mut others: Vec<(V3, f64)> = Vec::new();
            for i in 0..first_new {
                others.push((parts.pos[i], parts.radius[i]));
            }
            let max_attempts = 200 * pl.count + 10_000;
            let mut attempts = 0;
            let mut placed = 0;
            let mut local: Vec<(V3, f64)> = Vec::with_capacity(pl.count);
            while placed < pl.count {
                attempts += 1;
                if attempts > max_attempts {
                    return Err(InputError::new(
                        path,
                        format!("{field}.count"),
                        format!(
                            "cannot place {} particles in the region without overlap: {placed} placed after {max_attempts} random attempts; enlarge the region, lower the count or use method = \"lattice\"",
                            pl.count
                        ),
                    ));
                }
                let r = draw_r(&mut rng);
                let x = V3::new(
                    rng.random_range(rmin.x + r..=(rmax.x - r).max(rmin.x + r)),
                    rng.random_range(rmin.y + r..=(rmax.y - r).max(rmin.y + r)),
                    rng.random_range(rmin.z + r..=(rmax.z - r).max(rmin.z + r)),
                );
                if !fits(case, walls, &x, r) {
                    continue;
                }
                if others.iter().any(|(y, ry)| (x - y).norm() < r + ry) {
                    continue;
                }
                let c = cidx(&x);
                let mut ok = true;
                'scan: for cz in c[2].saturating_sub(1)..=(c[2] + 1).min(n[2] - 1) {
                    for cy in c[1].saturating_sub(1)..=(c[1] + 1).min(n[1] - 1) {
                        for cx in c[0].saturating_sub(1)..=(c[0] + 1).min(n[0] - 1) {
                            for &j in &grid[(cz * n[1] + cy) * n[0] + cx] {
                                let (y, ry) = local[j as usize];
                                if (x - y).norm_squared() < (r + ry) * (r + ry) {
                                    ok = false;
                                    break 'scan;
                                }
                            }
                        }
                    }
                }
                if !ok {
                    continue;
                }
                grid[(c[2] * n[1] + c[1]) * n[0] + c[0]].push(local.len() as u32);
                local.push((x, r));
                placed += 1;
            }
            for (x, r) in local {
                parts.push(sp_idx as u16, r, sp.density_kg_m3, x, vel);
            }
        }
    }
    Ok(())
}
