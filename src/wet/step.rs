//! What the wet stage does to the particles each flow step (`docs/wet.md`):
//! captured droplets' mass, momentum and heat [4.12]-[4.15], evaporation
//! and heat balance [4.4]-[4.11], the moisture's restitution [4.17] handed
//! to the contacts, and the time series.

use super::capture::{absorb, mix_temperature};
use super::evaporation::{advance, Drop, Surroundings};
use super::Wet;
use crate::config::wet::RestitutionModel;
use crate::coupling::Coupling;
use crate::dem::DemSystem;
use crate::gas::GasSystem;
use crate::V3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Set particle i's mass (dry plus water, with mass change) and radius
/// (dry volume plus the water's, with volume growth) in the DEM.
pub fn set_particle_mass(wet: &Wet, dem: &mut DemSystem, i: usize) {
    let (m0, w) = (wet.moisture.dry_mass[i], wet.moisture.water[i]);
    let p = &mut dem.p;
    if wet.par.mass_change {
        p.mass[i] = m0 + w;
        p.inv_mass[i] = 1.0 / p.mass[i];
    }
    if wet.par.volume_growth {
        let v = wet.moisture.dry_volume[i] + w / wet.drops.rho.max(1.0);
        p.radius[i] = (3.0 * v / (4.0 * PI)).cbrt();
    }
    p.inv_inertia[i] = 1.0 / (0.4 * p.mass[i] * p.radius[i] * p.radius[i]);
}

impl Wet {
    /// Particle j absorbs one droplet arriving with velocity `v_d`.
    pub fn capture_on(&mut self, dem: &mut DemSystem, j: usize, v_d: V3) {
        let m_d = self.drops.mass();
        let c = self.moisture.heat_capacity(j, self.par.cp_dry);
        self.moisture.temperature[j] = mix_temperature(c, self.moisture.temperature[j], m_d, self.drops.t);
        if self.par.mass_change {
            let (_, v) = absorb(dem.p.mass[j], dem.p.vel[j], m_d, v_d);
            dem.p.vel[j] = v;
        }
        self.moisture.water[j] += m_d;
        self.stats.captured += 1;
        self.stats.water_captured_kg += m_d;
        if self.par.mass_change || self.par.volume_growth {
            set_particle_mass(self, dem, j);
        }
        if let Some(r) = dem.restitution.as_mut() {
            r.e_n[j] = self.par.law.e_n(self.moisture.x_w(j));
        }
    }

    /// Evaporation and heat balance of every particle over the flow step,
    /// then the new e_n and masses to the DEM, then the series sample.
    pub(super) fn particles_step(&mut self, gas: &GasSystem, coupling: &Coupling, dem: &mut DemSystem) {
        let n = dem.p.len();
        let exchange = self.par.evaporation || self.moisture.temperature.iter().any(|&t| t != self.par.t_gas);
        if exchange && n > 0 && coupling.eps_at_particle.len() == n && dem.drag_gas_vel.len() == n {
            let (par, g, p) = (&self.par, &gas.grid, &dem.p);
            let m = &mut self.moisture;
            let (dry, water, temp) = (&m.dry_mass, &mut m.water, &mut m.temperature);
            let lost: f64 = water
                .par_iter_mut()
                .zip(temp.par_iter_mut())
                .enumerate()
                .with_min_len(1024)
                .map(|(i, (w, t))| {
                    let x = p.pos[i];
                    let env = Surroundings {
                        eps: coupling.eps_at_particle[i],
                        slip: (dem.drag_gas_vel[i] - p.vel[i]).norm(),
                        rho: gas.rho[g.locate(&[x.x, x.y, x.z])],
                        mu: par.mu,
                        t_gas: par.t_gas,
                    };
                    let mut s = Drop { d: 2.0 * p.radius[i], m_dry: dry[i], water: *w, t: *t };
                    let lost = advance(&mut s, &env, par.cp_dry, par.evaporation, par.dt_flow);
                    *w = s.water;
                    *t = s.t;
                    lost
                })
                .collect::<Vec<f64>>()
                .iter()
                .sum();
            self.stats.water_evaporated_kg += lost;
            if lost > 0.0 {
                if self.par.mass_change || self.par.volume_growth {
                    for i in 0..n {
                        set_particle_mass(self, dem, i);
                    }
                    dem.particles_changed(self.par.volume_growth);
                }
                self.sync_restitution(dem);
            }
        }
        self.sample(dem, gas.time);
    }

    /// Every particle's e_n from its moisture [4.17] into the contacts.
    pub fn sync_restitution(&self, dem: &mut DemSystem) {
        if self.par.model != RestitutionModel::Variable {
            return;
        }
        if let Some(r) = dem.restitution.as_mut() {
            let (law, m) = (self.par.law, &self.moisture);
            r.e_n.par_iter_mut().enumerate().with_min_len(4096).for_each(|(i, e)| *e = law.e_n(m.x_w(i)));
        }
    }
}
