//! Droplets: Lagrangian point particles sprayed with the gas of an inlet
//! (`docs/wet.md`, Droplets). They feel drag (the case's closure with the
//! droplet's Reynolds number and diameter), the pressure gradient and
//! gravity [4.3]; they do not collide with each other. Mapped to the grid
//! and interpolated from it with a cube of half-width one grid cell.

use crate::V3;

/// Droplets in flight (structure of arrays) and their common properties.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Droplets {
    /// Position (m) and velocity (m/s) of each droplet.
    pub pos: Vec<V3>,
    pub vel: Vec<V3>,
    /// Drag coefficient C_d = V_d beta / (1 - eps_f) (kg/s) of each droplet
    /// at the start of the current flow step.
    pub coef: Vec<f64>,
    /// Diameter (m), density (kg/m^3), temperature (K), all droplets.
    pub d: f64,
    pub rho: f64,
    pub t: f64,
}

impl Droplets {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Volume V_d (m^3) and mass m_d (kg) of one droplet.
    pub fn volume(&self) -> f64 {
        std::f64::consts::PI / 6.0 * self.d * self.d * self.d
    }

    pub fn mass(&self) -> f64 {
        self.rho * self.volume()
    }

    /// Total momentum of the droplets in flight, kg m/s.
    pub fn momentum(&self) -> V3 {
        self.vel.iter().fold(V3::zeros(), |a, v| a + v) * self.mass()
    }

    /// Remove droplet k (order kept, so results do not depend on it).
    pub fn remove_where(&mut self, keep: &[bool]) {
        let mut k = 0;
        self.pos.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        k = 0;
        self.vel.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        k = 0;
        self.coef.retain(|_| {
            k += 1;
            keep[k - 1]
        });
    }
}

/// Motion of one droplet over `dt` (s) with constant drag coefficient
/// `c` (kg/s), gas velocity `u` (m/s) and acceleration `a` = g - grad p / rho_d
/// (m/s^2), mass `m` (kg): the exact solution of m dv/dt = c (u - v) + m a,
/// v -> v_inf = u + a tau with tau = m / c. Returns (x, v) at the end.
#[inline]
pub fn move_exact(x: V3, v: V3, u: V3, a: V3, c: f64, m: f64, dt: f64) -> (V3, V3) {
    if c <= 0.0 {
        return (x + v * dt + a * (0.5 * dt * dt), v + a * dt);
    }
    let tau = m / c;
    let v_inf = u + a * tau;
    let decay = (-dt / tau).exp();
    let x1 = x + v_inf * dt + (v - v_inf) * (tau * (-(-dt / tau).exp_m1()));
    (x1, v_inf + (v - v_inf) * decay)
}
