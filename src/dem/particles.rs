//! Particle state, structure of arrays (one vector per quantity), SI units.

use crate::dem::contact::V3;
use std::f64::consts::PI;

#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Stable particle id (index at placement).
    pub id: Vec<u32>,
    /// Species index into the case's species list.
    pub species: Vec<u16>,
    /// Radius, m.
    pub radius: Vec<f64>,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// 1 / mass, 1/kg.
    pub inv_mass: Vec<f64>,
    /// 1 / I with I = 2/5 m r^2 [2.11], 1/(kg m^2).
    pub inv_inertia: Vec<f64>,
    /// Position, m.
    pub pos: Vec<V3>,
    /// Velocity, m/s.
    pub vel: Vec<V3>,
    /// Angular velocity, rad/s.
    pub omega: Vec<V3>,
    /// Net force of the last evaluation, N.
    pub force: Vec<V3>,
    /// Net torque of the last evaluation, N m.
    pub torque: Vec<V3>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Append a particle of radius `r` (m) and density `rho` (kg/m^3).
    pub fn push(&mut self, species: u16, r: f64, rho: f64, pos: V3, vel: V3) {
        let m = rho * 4.0 / 3.0 * PI * r * r * r;
        self.id.push(self.pos.len() as u32);
        self.species.push(species);
        self.radius.push(r);
        self.mass.push(m);
        self.inv_mass.push(1.0 / m);
        self.inv_inertia.push(1.0 / (0.4 * m * r * r));
        self.pos.push(pos);
        self.vel.push(vel);
        self.omega.push(V3::zeros());
        self.force.push(V3::zeros());
        self.torque.push(V3::zeros());
    }

    /// Total translational + rotational kinetic energy, J.
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len()).map(|i| 0.5 * self.mass[i] * self.vel[i].norm_squared() + 0.5 / self.inv_inertia[i] * self.omega[i].norm_squared()).sum()
    }

    /// Largest diameter, m.
    pub fn max_diameter(&self) -> f64 {
        2.0 * self.radius.iter().cloned().fold(0.0, f64::max)
    }
}
