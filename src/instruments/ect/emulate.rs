//! Forward emulation on simulation snapshots (docs/ect.md, "Forward
//! emulation"): ground truth -> raw capacitances, knowing nothing of the
//! analysis.
//!
//! At every frame and sensor plane the particles' solids volume fraction in
//! the sensor slab (plane +- length/2) is binned on a fine grid (sphere
//! slices spread over the cells they cover); each interior mesh element
//! takes the Maxwell-Garnett permittivity of particles in gas at the mean
//! fraction of its sub-points; the full nonlinear field solve gives the
//! capacitances (pF: 2D F/m x the electrode length), plus Gaussian noise of
//! std `noise` x (full - empty) per pair. The empty (gas) and full (packed
//! bed) calibration frames come from the same solver, with the noise of a
//! mean of `calibration_frames` frames. The ground truth is the slab-averaged
//! solids fraction eps_p on the image pixels.

use super::fem::{pair_vector, Fem};
use super::sensor::{maxwell_garnett, Sensor};
use crate::dem::particles::Particles;
use crate::runtime::clock::Stopwatch;
use anyhow::Result;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

/// Largest solids fraction of a fine cell (close random packing bound).
const MAX_CELL_FRACTION: f64 = 0.74;

/// One sample of one plane.
pub struct PlaneFrame {
    /// Simulated time, s.
    pub time_s: f64,
    /// Solids fraction per fine cell (ng x ng, row-major, row 0 at y = -R).
    pub frac: Vec<f64>,
    /// Wet particles only: per fine cell the particles' volume-weighted
    /// permittivity and the water volume fraction ([`FineGrid::slab_wet`]).
    pub wet: Option<WetCells>,
}

/// The wet part of a [`PlaneFrame`].
#[derive(Debug, Clone, PartialEq)]
pub struct WetCells {
    pub eps_s: Vec<f64>,
    pub water: Vec<f64>,
}

/// The fine grid the slab fraction is binned on: ng x ng cells over
/// [-R, R]^2 around the column axis.
#[derive(Debug, Clone, Copy)]
pub struct FineGrid {
    /// Cells per side.
    pub ng: usize,
    /// Inner radius R, m.
    pub r: f64,
    /// Column axis in simulation coordinates, m.
    pub axis: (f64, f64),
}

impl FineGrid {
    /// Cell width, m.
    fn w(&self) -> f64 {
        2.0 * self.r / self.ng as f64
    }

    /// Cell of a point (x, y) relative to the axis, clamped into the grid.
    fn clamped_cell(&self, x: f64, y: f64) -> usize {
        let (ng, w, r) = (self.ng, self.w(), self.r);
        let col = (((x + r) / w).floor() as i64).clamp(0, ng as i64 - 1) as usize;
        let row = (((y + r) / w).floor() as i64).clamp(0, ng as i64 - 1) as usize;
        row * ng + col
    }

    /// Solids fraction of the slab z +- length/2 (m) per fine cell: each
    /// particle's slice volume pi (a^2 u - u^3/3) between the slab faces,
    /// spread over the cells whose centres fall in its projected disc,
    /// weighted by the chord length sqrt(a^2 - rho^2); capped at
    /// `MAX_CELL_FRACTION`.
    pub fn slab_fraction(&self, p: &Particles, z: f64, length: f64) -> Vec<f64> {
        let mut vol = vec![0.0; self.ng * self.ng];
        self.spread_slices(p, z, length, |cell, _, v| vol[cell] += v);
        let cell_v = self.cell_volume(length);
        vol.iter().map(|v| (v / cell_v).min(MAX_CELL_FRACTION)).collect()
    }

    /// The slab's solids fraction as [`Self::slab_fraction`] and, per fine
    /// cell, the volume-weighted permittivity of the particles in it
    /// (`eps_wet[k]` of particle k; `eps_dry` in a cell without particles)
    /// and the water volume fraction of the cell (particle k holding the
    /// fraction `water[k]` of its volume; scaled down with the solids where
    /// the cap applies).
    pub fn slab_wet(&self, p: &Particles, z: f64, length: f64, eps_wet: &[f64], water: &[f64], eps_dry: f64) -> (Vec<f64>, WetCells) {
        let n = self.ng * self.ng;
        let (mut vol, mut veps, mut vw) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.spread_slices(p, z, length, |cell, k, v| {
            vol[cell] += v;
            veps[cell] += v * eps_wet[k];
            vw[cell] += v * water[k];
        });
        let cell_v = self.cell_volume(length);
        let frac: Vec<f64> = vol.iter().map(|v| (v / cell_v).min(MAX_CELL_FRACTION)).collect();
        let eps_s = vol.iter().zip(&veps).map(|(v, e)| if *v > 0.0 { e / v } else { eps_dry }).collect();
        let water = (0..n).map(|c| if vol[c] > 0.0 { vw[c] / vol[c] * frac[c] } else { 0.0 }).collect();
        (frac, WetCells { eps_s, water })
    }

    /// Volume of one fine cell of a slab `length` m thick, m^3.
    fn cell_volume(&self, length: f64) -> f64 {
        self.w() * self.w() * length
    }

    /// Call `add(cell, particle, volume)` for every particle's share (m^3)
    /// of its slice between the slab faces z +- length/2 in each fine cell
    /// (particle order, then cell order: deterministic sums).
    fn spread_slices(&self, p: &Particles, z: f64, length: f64, mut add: impl FnMut(usize, usize, f64)) {
        let (r, ng) = (self.r, self.ng);
        let w = self.w();
        let half = 0.5 * length;
        let (z0, z1) = (z - half, z + half);
        let mut cells: Vec<(usize, f64)> = Vec::new();
        for k in 0..p.len() {
            let a = p.radius[k];
            let c = p.pos[k];
            let lo = (z0 - c.z).max(-a);
            let hi = (z1 - c.z).min(a);
            if hi <= lo {
                continue;
            }
            let prim = |u: f64| a * a * u - u * u * u / 3.0;
            let v = std::f64::consts::PI * (prim(hi) - prim(lo));
            let (x, y) = (c.x - self.axis.0, c.y - self.axis.1);
            let (c0, c1) = (((x - a + r) / w).floor().max(0.0) as usize, (((x + a + r) / w).floor() as i64).clamp(0, ng as i64 - 1) as usize);
            let (r0, r1) = (((y - a + r) / w).floor().max(0.0) as usize, (((y + a + r) / w).floor() as i64).clamp(0, ng as i64 - 1) as usize);
            cells.clear();
            let mut wsum = 0.0;
            for row in r0..=r1 {
                for col in c0..=c1 {
                    let (cx, cy) = (-r + (col as f64 + 0.5) * w, -r + (row as f64 + 0.5) * w);
                    let rho2 = (cx - x).powi(2) + (cy - y).powi(2);
                    if rho2 < a * a {
                        let wt = (a * a - rho2).sqrt();
                        cells.push((row * ng + col, wt));
                        wsum += wt;
                    }
                }
            }
            if cells.is_empty() || wsum <= 0.0 {
                // A particle smaller than a cell: all of it in its centre's cell.
                let col = ((x + r) / w).floor();
                let row = ((y + r) / w).floor();
                if col >= 0.0 && row >= 0.0 && (col as usize) < ng && (row as usize) < ng {
                    add(row as usize * ng + col as usize, k, v);
                }
            } else {
                for &(i, wt) in &cells {
                    add(i, k, v * wt / wsum);
                }
            }
        }
    }
}

/// Truth: eps_p per image pixel (n x n) = mean fine-cell fraction over the
/// cells whose centres are inside the circle; 0 on inactive pixels.
pub fn truth_image(frac: &[f64], ng: usize, n: usize, r: f64, active: &[bool]) -> Vec<f64> {
    let gpp = ng / n;
    let w = 2.0 * r / ng as f64;
    let mut img = vec![0.0; n * n];
    for p in 0..n * n {
        if !active[p] {
            continue;
        }
        let (row, col) = (p / n, p % n);
        let (mut s, mut m) = (0.0, 0);
        for i in 0..gpp {
            for j in 0..gpp {
                let (fr, fc) = (row * gpp + i, col * gpp + j);
                let (x, y) = (-r + (fc as f64 + 0.5) * w, -r + (fr as f64 + 0.5) * w);
                if x * x + y * y < r * r {
                    s += frac[fr * ng + fc];
                    m += 1;
                }
            }
        }
        img[p] = if m > 0 { s / m as f64 } else { 0.0 };
    }
    img
}

/// The nonlinear forward model of a sensor on a fine grid.
pub struct Forward {
    pub fem: Fem,
    /// Per interior element: the fine cells of its 4 sub-points.
    elem_cells: Vec<Vec<usize>>,
    eps_gas: f64,
    eps_particle: f64,
    /// F/m -> pF: electrode length x 1e12.
    scale: f64,
    /// Noise-free calibration frames, pF: gas (eps_L) and packed bed (eps_H) everywhere.
    pub empty: Vec<f64>,
    pub full: Vec<f64>,
}

impl Forward {
    pub fn new(sensor: &Sensor, grid: &FineGrid) -> Result<Forward> {
        let fem = Fem::new(sensor, sensor.mesh_h())?;
        let elem_cells: Vec<Vec<usize>> =
            fem.interior.iter().map(|&e| fem.mesh.subpoints(e, 2).iter().map(|p| grid.clamped_cell(p[0], p[1])).collect()).collect();
        let scale = sensor.length_m * 1e12;
        let uniform = |eps: f64| -> Result<Vec<f64>> {
            Ok(pair_vector(&fem.solve(&fem.element_eps(&vec![eps; fem.interior.len()]))?.c).iter().map(|c| c * scale).collect())
        };
        let (empty, full) = (uniform(sensor.eps_low())?, uniform(sensor.eps_high())?);
        Ok(Forward { fem, elem_cells, eps_gas: sensor.gas_permittivity, eps_particle: sensor.particle_permittivity, scale, empty, full })
    }

    /// Capacitances (pF, pair order) of a fine-grid solids fraction map;
    /// `eps_s` gives the particles' permittivity per fine cell (wet
    /// particles), otherwise every particle has the sensor's. An element's
    /// particle permittivity is the solids-weighted mean over its sub-points.
    pub fn capacitances(&self, frac: &[f64], eps_s: Option<&[f64]>) -> Result<Vec<f64>> {
        let (eg, es) = (self.eps_gas, self.eps_particle);
        let eps_int: Vec<f64> = self
            .elem_cells
            .iter()
            .map(|cs| {
                let f = cs.iter().map(|&c| frac[c]).sum::<f64>();
                let e = match eps_s {
                    Some(e) if f > 0.0 => cs.iter().map(|&c| frac[c] * e[c]).sum::<f64>() / f,
                    _ => es,
                };
                maxwell_garnett(eg, e, f / cs.len() as f64)
            })
            .collect();
        let sol = self.fem.solve(&self.fem.element_eps(&eps_int))?;
        Ok(pair_vector(&sol.c).iter().map(|c| c * self.scale).collect())
    }
}

/// Measurement noise of the emulated sensor.
#[derive(Debug, Clone, Copy)]
pub struct Noise {
    /// Std of the additive noise as a fraction of each pair's full - empty range.
    pub level: f64,
    /// Calibration frames averaged for empty and full (noise / sqrt(n)).
    pub calibration_frames: usize,
}

/// Raw data of one plane as a sensor would record it: calibration rows and
/// labelled frames, pF.
pub struct PlaneCaps {
    pub empty: Vec<f64>,
    pub full: Vec<f64>,
    pub labels: Vec<String>,
    pub frames: Vec<Vec<f64>>,
    /// Wall time of the forward solves, s.
    pub solve_s: f64,
}

/// Frame labels `fNNNNN_tT.TTTT` (frame number, simulated time in s).
pub fn frame_labels(frames: &[PlaneFrame]) -> Vec<String> {
    frames.iter().enumerate().map(|(i, f)| format!("f{:05}_t{:.4}", i, f.time_s)).collect()
}

/// Emulate plane number `plane` (0-based; it seeds the noise with `seed`):
/// forward solves of every frame (in parallel, each sequential), then the
/// noise, drawn sequentially (calibration empty, full, then the frames) so
/// the result does not depend on the thread count.
pub fn emulate_plane(forward: &Forward, frames: &[PlaneFrame], noise: Noise, seed: u64, plane: usize) -> Result<PlaneCaps> {
    let clock = Stopwatch::start();
    let clean: Vec<Result<Vec<f64>>> = frames.par_iter().map(|f| forward.capacitances(&f.frac, f.wet.as_ref().map(|w| w.eps_s.as_slice()))).collect();
    let clean = clean.into_iter().collect::<Result<Vec<_>>>()?;
    let solve_s = clock.elapsed().wall_s;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed ^ (0xEC7_0000 + plane as u64));
    let range: Vec<f64> = forward.full.iter().zip(&forward.empty).map(|(h, l)| h - l).collect();
    let mut noisy = |v: &[f64], sig_scale: f64| -> Vec<f64> {
        v.iter()
            .zip(&range)
            .map(|(c, rg)| {
                let s = noise.level * rg.abs() * sig_scale;
                if s > 0.0 {
                    c + Normal::new(0.0, s).unwrap().sample(&mut rng)
                } else {
                    *c
                }
            })
            .collect()
    };
    let cal = 1.0 / (noise.calibration_frames as f64).sqrt();
    let empty = noisy(&forward.empty, cal);
    let full = noisy(&forward.full, cal);
    let frames_noisy: Vec<Vec<f64>> = clean.iter().map(|c| noisy(c, 1.0)).collect();
    Ok(PlaneCaps { empty, full, labels: frame_labels(frames), frames: frames_noisy, solve_s })
}
