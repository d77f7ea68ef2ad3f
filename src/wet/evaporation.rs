//! Evaporation and heat balance of one particle [4.4]-[4.11]
//! (`docs/wet.md`, Evaporation and heat): mass flux Phi_m = k (w* - w) A_p
//! with w = 0 (dry bulk gas), w* from Clausius-Clapeyron at the particle
//! temperature, k = Sh D_v / d_p and alpha = Nu lambda / d_p from Gunn's
//! correlations, and
//!
//! ```text
//! C dT/dt = alpha A_p (T_g - T) - Phi_m h_lv(T),   C = m_p,0 c_p + m_w c_w.
//! ```
//!
//! Integrated over a flow step by Heun's method; the last of the water
//! evaporates within a step and the moisture never goes negative.

use super::properties::{latent_heat, saturation_concentration, CP_AIR, D_VAPOUR, LAMBDA_AIR};
use super::transfer::gunn;
use std::f64::consts::PI;

/// The gas around a particle.
#[derive(Debug, Clone, Copy)]
pub struct Surroundings {
    /// Gas volume fraction.
    pub eps: f64,
    /// |u_f - v_p|, interstitial slip, m/s.
    pub slip: f64,
    /// Gas density, kg/m^3, and viscosity, Pa s.
    pub rho: f64,
    pub mu: f64,
    /// Gas temperature, K.
    pub t_gas: f64,
}

/// One particle's state in the balance.
#[derive(Debug, Clone, Copy)]
pub struct Drop {
    /// Particle diameter, m.
    pub d: f64,
    /// Dry mass, kg, and water held, kg.
    pub m_dry: f64,
    pub water: f64,
    /// Temperature, K.
    pub t: f64,
}

/// Coefficients of the transfer at a particle: alpha A_p (W/K) and k A_p (m^3/s).
pub fn coefficients(d: f64, env: &Surroundings) -> (f64, f64) {
    let re = env.eps * env.rho * env.slip * d / env.mu;
    let pr = CP_AIR * env.mu / LAMBDA_AIR;
    let sc = env.mu / (env.rho * D_VAPOUR);
    let area = PI * d * d;
    let alpha = gunn(env.eps, re, pr) * LAMBDA_AIR / d;
    let k = gunn(env.eps, re, sc) * D_VAPOUR / d;
    (alpha * area, k * area)
}

/// Evaporation rate (kg/s, >= 0; zero without water or with evaporation
/// off) and dT/dt (K/s) of a particle in state (water, t).
pub fn rates(p: &Drop, water: f64, t: f64, coef: (f64, f64), env: &Surroundings, cp_dry: f64, evaporate: bool) -> (f64, f64) {
    let (ha, ka) = coef;
    let phi = if evaporate && water > 0.0 { ka * saturation_concentration(t) } else { 0.0 };
    let c = p.m_dry * cp_dry + water * super::properties::CP_WATER;
    (phi, (ha * (env.t_gas - t) - phi * latent_heat(t)) / c)
}

/// Advance a particle by `dt` (s); returns the mass evaporated, kg.
pub fn advance(p: &mut Drop, env: &Surroundings, cp_dry: f64, evaporate: bool, dt: f64) -> f64 {
    let coef = coefficients(p.d, env);
    let (phi1, dt1) = rates(p, p.water, p.t, coef, env, cp_dry, evaporate);
    let (w1, t1) = ((p.water - dt * phi1).max(0.0), p.t + dt * dt1);
    let (phi2, dt2) = rates(p, w1, t1, coef, env, cp_dry, evaporate);
    let mut lost = 0.5 * dt * (phi1 + phi2);
    let mut t = p.t + 0.5 * dt * (dt1 + dt2);
    if lost >= p.water {
        // The rest evaporates within the step: its latent heat only.
        let c = p.m_dry * cp_dry + p.water * super::properties::CP_WATER;
        let (ha, _) = coef;
        lost = p.water;
        t = p.t + (dt * ha * (env.t_gas - p.t) - lost * latent_heat(p.t)) / c;
    }
    p.water = if lost >= p.water { 0.0 } else { p.water - lost };
    p.t = t;
    lost
}
