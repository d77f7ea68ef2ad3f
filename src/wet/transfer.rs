//! Gunn's (1978) correlations for heat and mass transfer between a
//! particle and the gas of a bed [4.6]-[4.8] (`docs/wet.md`, Evaporation).

/// Gunn's Nusselt (or, with Sc for Pr, Sherwood) number at gas fraction
/// `eps`, particle Reynolds number `re` (as [2.6]) and Prandtl (Schmidt)
/// number `pr`:
/// (7 - 10 eps + 5 eps^2)(1 + 0.7 Re^0.2 Pr^(1/3)) + (1.33 - 2.4 eps + 1.2 eps^2) Re^0.7 Pr^(1/3).
#[inline]
pub fn gunn(eps: f64, re: f64, pr: f64) -> f64 {
    let p3 = pr.cbrt();
    let re = re.max(0.0);
    (7.0 - 10.0 * eps + 5.0 * eps * eps) * (1.0 + 0.7 * re.powf(0.2) * p3) + (1.33 - 2.4 * eps + 1.2 * eps * eps) * re.powf(0.7) * p3
}
