//! Drag closures behind one interface: the interphase momentum-transfer
//! coefficient per unit solids volume, `beta / (1 - eps_f)` in kg/(m^3 s),
//! so that the drag on a particle is `V_p beta/(1 - eps_f) (u_f - v_p)`
//! ([2.4], [2.9]). Returning beta/eps_s directly keeps the dilute limit
//! eps_s -> 0 finite (Stokes drag 3 pi mu d (u_f - v_p)), never 0/0.

use crate::config::gas::DragChoice;

/// Koch & Hill (2001) F0 [2.7]; eps_s ln(eps_s) evaluated as 0 at eps_s = 0.
pub fn koch_hill_f0(eps_s: f64) -> f64 {
    let eps_f = 1.0 - eps_s;
    if eps_s < 0.4 {
        let lnterm = if eps_s > 0.0 { eps_s * eps_s.ln() } else { 0.0 };
        (1.0 + 3.0 * (eps_s / 2.0).sqrt() + 135.0 / 64.0 * lnterm + 16.14 * eps_s) / (1.0 + 0.681 * eps_s - 8.48 * eps_s * eps_s + 8.16 * eps_s.powi(3))
    } else {
        10.0 * eps_s / eps_f.powi(3)
    }
}

/// Koch & Hill F3 [2.8].
pub fn koch_hill_f3(eps_s: f64) -> f64 {
    let eps_f = 1.0 - eps_s;
    0.0673 + 0.212 * eps_s + 0.0232 / eps_f.powi(5)
}

/// Particle Reynolds number [2.6]: eps_f rho_f |u_f - v_p| d_p / mu_f.
#[inline]
pub fn reynolds(eps_f: f64, rho: f64, slip: f64, d: f64, mu: f64) -> f64 {
    eps_f * rho * slip / mu * d
}

/// beta / (1 - eps_f), kg/(m^3 s), for the chosen closure.
///
/// `eps_f` gas fraction at the particle, `slip` = |u_f - v_p| (interstitial),
/// `d` particle diameter, `rho`, `mu` gas density and viscosity.
pub fn beta_over_eps_s(law: DragChoice, eps_f: f64, slip: f64, d: f64, rho: f64, mu: f64) -> f64 {
    let eps_f = eps_f.clamp(1e-3, 1.0);
    let eps_s = 1.0 - eps_f;
    let re = reynolds(eps_f, rho, slip, d, mu);
    match law {
        DragChoice::KochHill => {
            // [2.5] divided by eps_s.
            18.0 * mu * eps_f * eps_f / (d * d) * (koch_hill_f0(eps_s) + 0.5 * koch_hill_f3(eps_s) * re)
        }
        DragChoice::ErgunWenYu => {
            if eps_f < 0.8 {
                // Ergun: beta = 150 eps_s^2 mu/(eps_f d^2) + 1.75 eps_s rho |u - v| / d.
                150.0 * eps_s * mu / (eps_f * d * d) + 1.75 * rho * slip / d
            } else {
                // Wen & Yu: beta = 3/4 Cd eps_s eps_f rho |u-v| / d eps_f^-2.65,
                // Cd = 24/Re (1 + 0.15 Re^0.687) below Re = 1000, else 0.44;
                // 24/Re rho |u - v| / d written as 24 mu / (eps_f d^2) (finite at zero slip).
                if re < 1000.0 {
                    18.0 * mu / (d * d) * (1.0 + 0.15 * re.powf(0.687)) * eps_f.powf(-2.65)
                } else {
                    0.75 * 0.44 * rho * slip / d * eps_f.powf(-1.65)
                }
            }
        }
        DragChoice::Beetstra => {
            // Beetstra, van der Hoef & Kuipers (2007), F normalised by Stokes:
            // beta = 18 mu eps_f^2 eps_s F / d^2.
            let phi = eps_s;
            let e2 = eps_f * eps_f;
            let mut f = 10.0 * phi / e2 + e2 * (1.0 + 1.5 * phi.sqrt());
            if re > 1e-12 {
                let num = 1.0 / eps_f + 3.0 * eps_f * phi + 8.4 * re.powf(-0.343);
                let den = 1.0 + 10f64.powf(3.0 * phi) * re.powf(-(1.0 + 4.0 * phi) / 2.0);
                f += 0.413 * re / (24.0 * e2) * num / den;
            }
            18.0 * mu * e2 / (d * d) * f
        }
    }
}

/// Minimum fluidization velocity of Wen & Yu (1966), m/s:
/// Re_mf = sqrt(33.7^2 + 0.0408 Ar) - 33.7, Ar = d^3 rho_f (rho_p - rho_f) g / mu^2.
pub fn wen_yu_umf(d: f64, rho_p: f64, rho_f: f64, mu: f64, g: f64) -> f64 {
    let ar = d.powi(3) * rho_f * (rho_p - rho_f) * g / (mu * mu);
    let re = (33.7f64 * 33.7 + 0.0408 * ar).sqrt() - 33.7;
    re * mu / (rho_f * d)
}
