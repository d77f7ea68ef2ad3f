//! Properties of water, water vapour and air used by the evaporation and
//! heat balance (`docs/wet.md`, Properties). SI units.

/// Universal gas constant, J/(mol K).
pub const R_GAS: f64 = 8.314462618;
/// Molar mass of water, kg/mol.
pub const M_WATER: f64 = 0.018015;
/// Specific heat of liquid water, J/(kg K).
pub const CP_WATER: f64 = 4182.0;
/// Specific heat of air, J/(kg K).
pub const CP_AIR: f64 = 1005.0;
/// Thermal conductivity of air, W/(m K).
pub const LAMBDA_AIR: f64 = 0.0262;
/// Diffusivity of water vapour in air, m^2/s.
pub const D_VAPOUR: f64 = 2.6e-5;
/// Reference point of the Clausius-Clapeyron relation: saturation
/// pressure 3169.9 Pa at 298.15 K.
pub const P_SAT_REF: f64 = 3169.9;
pub const T_SAT_REF: f64 = 298.15;
/// Latent heat at the reference point, J/kg (the relation's constant).
pub const H_LV_REF: f64 = 2.442e6;

/// Latent heat of evaporation at T (K), J/kg: linear fit 2.501e6 - 2370 (T - 273.15).
#[inline]
pub fn latent_heat(t: f64) -> f64 {
    2.501e6 - 2370.0 * (t - 273.15)
}

/// Saturation vapour pressure (Clausius-Clapeyron with constant latent
/// heat), Pa: p* = p_ref exp(h_lv M_w / R (1/T_ref - 1/T)).
#[inline]
pub fn saturation_pressure(t: f64) -> f64 {
    P_SAT_REF * (H_LV_REF * M_WATER / R_GAS * (1.0 / T_SAT_REF - 1.0 / t)).exp()
}

/// Saturated vapour concentration at the particle surface w* = p* M_w / (R T), kg/m^3.
#[inline]
pub fn saturation_concentration(t: f64) -> f64 {
    saturation_pressure(t) * M_WATER / (R_GAS * t)
}
