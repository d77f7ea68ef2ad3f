//! The droplets' exchange with the gas within a flow step (`docs/wet.md`,
//! Droplets): injection with the inlet gas, their volume in the porosity
//! [4.1] and their drag in the gas momentum sink (two-way coupling), both
//! mapped with a cube of half-width one grid cell, and their motion [4.3].

use super::Wet;
use crate::config::wet::Injection;
use crate::coupling::exchange::add_sink_to_faces;
use crate::coupling::kernel::ParticleKernel;
use crate::coupling::{drag, Coupling, FlowHook};
use crate::dem::DemSystem;
use crate::error::NumericalError;
use crate::gas::grid::Grid;
use crate::gas::GasSystem;
use crate::V3;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Half-width of a droplet's mapping cube: one cell (the widest cell side), m.
fn cube_half(g: &Grid) -> f64 {
    g.h[0].max(g.h[1]).max(g.h[2])
}

/// The random stream of flow step `step` (independent of any other
/// step's, so a continued run draws the same droplets).
fn stream(seed: u64, step: u64) -> Xoshiro256PlusPlus {
    let mut z = seed ^ 0x57E7_D809_0000_0000 ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    Xoshiro256PlusPlus::seed_from_u64(z ^ (z >> 31))
}

impl Wet {
    /// Inject this step's droplets: uniform over the inlet rectangle, at
    /// heights spread over the first step's flight above the plate, with
    /// the inlet's superficial velocity or the gas's interstitial one
    /// ([`crate::config::wet::Injection`]).
    pub fn inject(&mut self, gas: &GasSystem, time: f64) {
        let Some(s) = self.par.spray else { return };
        let dt = self.par.dt_flow;
        // Part of this step [t, t + dt] inside the spraying interval.
        let on = if time >= s.start_s && time + dt <= s.end_s { dt } else { ((time + dt).min(s.end_s) - time.max(s.start_s)).max(0.0) };
        let want = s.rate_per_s * on + self.carry;
        let count = want.floor();
        self.carry = want - count;
        let mut rng = stream(self.par.seed, self.steps);
        let r = 0.5 * self.drops.d;
        let g = &gas.grid;
        for _ in 0..count as u64 {
            let x = rng.random_range(s.min[0] + r..=s.max[0] - r);
            let y = rng.random_range(s.min[1] + r..=s.max[1] - r);
            let z = g.lo[2] + r + rng.random::<f64>() * s.u_sup * dt;
            let w = match s.injection {
                Injection::Superficial => s.u_sup,
                Injection::Interstitial => s.u_sup / gas.eps[g.locate(&[x, y, z])],
            };
            self.drops.pos.push(V3::new(x, y, z));
            self.drops.vel.push(V3::new(0.0, 0.0, w));
            self.drops.coef.push(0.0);
        }
        self.stats.injected += count as u64;
    }

    /// Kernels of the droplets at their positions now, and their volume per cell.
    fn map_volume(&mut self, g: &Grid, coupling: &mut Coupling) {
        let half = cube_half(g);
        self.kern.resize(self.drops.len(), ParticleKernel::EMPTY);
        coupling.extra_volume.clear();
        coupling.extra_volume.resize(g.ncell(), 0.0);
        let v = self.drops.volume();
        for (k, x) in self.kern.iter_mut().zip(&self.drops.pos) {
            k.fill(g, 1.0, &[x.x, x.y, x.z], half);
            k.for_each(g, |c, w| coupling.extra_volume[c] += v * w);
        }
    }
}

impl FlowHook for Wet {
    fn before_map(&mut self, gas: &mut GasSystem, coupling: &mut Coupling) {
        self.inject(gas, gas.time);
        self.map_volume(&gas.grid, coupling);
    }

    fn add_sink(&mut self, gas: &mut GasSystem) {
        let g = &gas.grid;
        let nc = g.ncell();
        let vcell = g.cell_volume();
        let uc = gas.centre_vel();
        self.cell_b.clear();
        self.cell_b.resize(nc, 0.0);
        for b in self.cell_bv.iter_mut() {
            b.clear();
            b.resize(nc, 0.0);
        }
        let (d, vd) = (self.drops.d, self.drops.volume());
        for i in 0..self.drops.len() {
            let k = &self.kern[i];
            let mut at = [0.0; 5];
            k.for_each(g, |c, w| {
                let f = [gas.eps[c], uc[0][c], uc[1][c], uc[2][c], gas.rho[c]];
                for q in 0..5 {
                    at[q] += w * f[q];
                }
            });
            let v = self.drops.vel[i];
            let slip = (V3::new(at[1], at[2], at[3]) - v).norm();
            let coef = vd * drag::beta_over_eps_s(self.par.drag, at[0], slip, d, at[4], self.par.mu);
            self.drops.coef[i] = coef;
            let cv = coef / vcell;
            let (cell_b, cell_bv) = (&mut self.cell_b, &mut self.cell_bv);
            k.for_each(g, |c, w| {
                cell_b[c] += cv * w;
                for q in 0..3 {
                    cell_bv[q][c] += cv * v[q] * w;
                }
            });
        }
        if !self.drops.is_empty() {
            add_sink_to_faces(gas, &self.cell_b, &self.cell_bv);
        }
    }

    fn after_step(&mut self, gas: &mut GasSystem, coupling: &Coupling, dem: &mut DemSystem) -> Result<(), NumericalError> {
        self.move_droplets(gas, dem)?;
        self.particles_step(gas, coupling, dem);
        if self.par.volume_growth {
            self.fit_skin(dem, gas.time)?;
        }
        self.steps += 1;
        Ok(())
    }
}

impl Wet {
    /// Move every droplet through the new gas over the flow step (drag
    /// coefficient of the step's start, exact for it), then settle the moves.
    fn move_droplets(&mut self, gas: &mut GasSystem, dem: &mut DemSystem) -> Result<(), NumericalError> {
        if self.drops.is_empty() {
            return Ok(());
        }
        gas.centre_velocities();
        let gp = gas.pressure_gradient();
        let g = &gas.grid;
        let uc = gas.centre_vel();
        let (dt, m_d, rho_d) = (self.par.dt_flow, self.drops.mass(), self.drops.rho);
        let grav = dem.gravity;
        let mut next = Vec::with_capacity(self.drops.len());
        for i in 0..self.drops.len() {
            let mut at = [0.0; 6];
            self.kern[i].for_each(g, |c, w| {
                let f = [uc[0][c], uc[1][c], uc[2][c], gp[0][c], gp[1][c], gp[2][c]];
                for q in 0..6 {
                    at[q] += w * f[q];
                }
            });
            let u = V3::new(at[0], at[1], at[2]);
            let a = grav - V3::new(at[3], at[4], at[5]) / rho_d;
            let (x0, v0) = (self.drops.pos[i], self.drops.vel[i]);
            let (x1, v1) = super::droplets::move_exact(x0, v0, u, a, self.drops.coef[i], m_d, dt);
            if !(x1.iter().chain(v1.iter()).all(|c| c.is_finite())) {
                return Err(NumericalError::new(format!(
                    "t = {:.6e} s: droplet {i} at ({:.4e}, {:.4e}, {:.4e}) m has a non-finite state after its move",
                    gas.time, x0.x, x0.y, x0.z
                )));
            }
            next.push((x1, v1));
        }
        self.settle_moves(dem, &next);
        Ok(())
    }

    /// Each droplet k moves from its position to `next[k]` = (x, v) over
    /// the step: it is captured by the first particle its path touches
    /// (the particles at their positions now), removed at the top of the
    /// vessel or on a wall, else moved. Returns the number captured.
    pub fn settle_moves(&mut self, dem: &mut DemSystem, next: &[(V3, V3)]) -> u64 {
        let r_d = 0.5 * self.drops.d;
        let r_max = 0.5 * dem.p.max_diameter();
        let (lo, hi) = dem.bbox;
        let mut keep = vec![true; self.drops.len()];
        let mut captured = 0;
        let mut near = std::mem::take(&mut self.near);
        for (i, &(x1, v1)) in next.iter().enumerate().take(self.drops.len()) {
            let (x0, v0) = (self.drops.pos[i], self.drops.vel[i]);
            if let Some((j, s)) = super::capture::first_hit(dem, x0, x1, r_d, r_max, &mut near) {
                self.capture_on(dem, j, v0 + (v1 - v0) * s);
                keep[i] = false;
                captured += 1;
            } else if x1.z >= hi.z - r_d {
                self.stats.left_top += 1;
                keep[i] = false;
            } else if (0..3).any(|k| x1[k] < lo[k] + r_d || (k < 2 && x1[k] > hi[k] - r_d)) {
                self.stats.on_walls += 1;
                keep[i] = false;
            } else {
                self.drops.pos[i] = x1;
                self.drops.vel[i] = v1;
            }
        }
        self.near = near;
        self.drops.remove_where(&keep);
        if captured > 0 && (self.par.mass_change || self.par.volume_growth) {
            dem.particles_changed(self.par.volume_growth);
        }
        captured
    }
}
