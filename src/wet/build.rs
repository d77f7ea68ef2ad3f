//! The wet stage of a case: `[wet]` checked and turned into a [`Wet`]
//! around the DEM system, whose contacts get their per-particle e_n here.

use super::{Droplets, MapBins, Moisture, Spray, Wet, WetParams};
use crate::config::wet::{RestitutionModel, WetCase};
use crate::config::Case;
use crate::dem::damping::{PerParticleRestitution, RestitutionTable};
use crate::dem::DemSystem;
use crate::error::InputError;
use std::path::Path;

fn bad(path: &Path, field: &str, problem: impl Into<String>) -> InputError {
    InputError::new(path, format!("wet.{field}"), problem)
}

/// Check `[wet]` against the rest of the case and build the stage; sets
/// the DEM's per-particle restitution (variable model) and, with mass
/// change, the particles' initial wet masses.
pub fn build(path: &Path, case: &Case, w: &WetCase, dem: &mut DemSystem) -> Result<Wet, InputError> {
    let e_dry = w.e_n_dry.unwrap_or(case.contact.pp.e_n);
    if !(e_dry > 0.0 && e_dry <= 1.0) {
        return Err(bad(path, "e_n_dry", format!("{e_dry} is not in (0, 1]")));
    }
    if !(w.e_n_sat > 0.0 && w.e_n_sat <= e_dry) {
        return Err(bad(path, "e_n_sat", format!("{} is not in (0, e_n_dry = {e_dry}]", w.e_n_sat)));
    }
    if !(0.0..0.9).contains(&w.initial_moisture) {
        return Err(bad(path, "initial_moisture", format!("{} is not in [0, 0.9)", w.initial_moisture)));
    }
    for (f, v) in
        [("particle_temperature_k", w.particle_temperature_k), ("particle_heat_capacity_j_kg_k", w.particle_heat_capacity_j_kg_k), ("every_s", w.every_s)]
    {
        if !(v > 0.0 && v.is_finite()) {
            return Err(bad(path, f, format!("{v} must be positive")));
        }
    }
    if !(1..=100).contains(&w.stages) {
        return Err(bad(path, "stages", format!("{} is not in 1..=100", w.stages)));
    }
    let gas = case.gas.as_ref();
    if (w.evaporation || w.droplets.is_some()) && gas.is_none() {
        return Err(bad(path, if w.evaporation { "evaporation" } else { "droplets" }, "needs a [gas] stage"));
    }
    let (spray, drops) = match &w.droplets {
        Some(d) => {
            let g = gas.ok_or_else(|| bad(path, "droplets", "needs a [gas] stage"))?;
            let inlet =
                g.inlet.iter().find(|i| i.name == d.inlet).ok_or_else(|| bad(path, "droplets.inlet", format!("no [[gas.inlet]] named {:?}", d.inlet)))?;
            let r_min = 0.5 * case.species.iter().map(|s| crate::config::diameter_bounds(s).0).fold(f64::INFINITY, f64::min);
            if !(d.diameter_m > 0.0 && d.diameter_m <= r_min) {
                return Err(bad(path, "droplets.diameter_m", format!("{} is not in (0, smallest particle radius {r_min}]", d.diameter_m)));
            }
            for (f, v) in [("droplets.density_kg_m3", d.density_kg_m3), ("droplets.temperature_k", d.temperature_k)] {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(bad(path, f, format!("{v} must be positive")));
                }
            }
            if !(d.rate_per_s >= 0.0 && d.rate_per_s.is_finite()) {
                return Err(bad(path, "droplets.rate_per_s", format!("{} must be >= 0", d.rate_per_s)));
            }
            let end_s = d.end_s.unwrap_or(f64::INFINITY);
            if !(d.start_s >= 0.0 && end_s >= d.start_s) {
                return Err(bad(path, "droplets.end_s", "must not precede start_s (>= 0)"));
            }
            let spray = Spray {
                min: inlet.min_m,
                max: inlet.max_m,
                u_sup: inlet.velocity_m_s,
                rate_per_s: d.rate_per_s,
                start_s: d.start_s,
                end_s,
                injection: d.injection,
            };
            (Some(spray), Droplets { d: d.diameter_m, rho: d.density_kg_m3, t: d.temperature_k, ..Default::default() })
        }
        None => (None, Droplets::default()),
    };
    let par = WetParams {
        model: w.restitution,
        law: super::restitution::MoistureRestitution { e_dry, e_sat: w.e_n_sat },
        mass_change: w.mass_change,
        volume_growth: w.volume_growth,
        evaporation: w.evaporation,
        t_gas: gas.map_or(w.particle_temperature_k, |g| g.temperature_k),
        cp_dry: w.particle_heat_capacity_j_kg_k,
        every_s: w.every_s,
        average_from_s: case.analysis.as_ref().map_or((0.1 * case.time.end_s).min(2.0), |a| a.start_s),
        end_s: case.time.end_s,
        stages: w.stages,
        map: map_bins(case),
        spray,
        seed: case.seed,
        drag: gas.map_or(Default::default(), |g| g.drag),
        mu: gas.map_or(1.8e-5, |g| g.viscosity_pa_s),
        dt_flow: gas.map_or(case.time.dt_coll_s, |g| g.dt_flow_s),
    };
    let p = &dem.p;
    let dry_mass = p.mass.clone();
    let dry_volume: Vec<f64> = p.radius.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r).collect();
    let mut wet = Wet::new(par, dry_mass, dry_volume, 0.0, w.particle_temperature_k, drops);
    for i in 0..wet.moisture.len() {
        wet.moisture.water[i] = Moisture::water_for(wet.moisture.dry_mass[i], w.initial_moisture);
    }
    wet.initial_water_kg = wet.moisture.water.iter().sum();
    install(&mut wet, dem, case.contact.pw.e_n);
    if w.volume_growth {
        wet.fit_skin(dem, 0.0).map_err(|e| bad(path, "initial_moisture", format!("{}: {e}", w.initial_moisture)))?;
    }
    Ok(wet)
}

/// The e_n map's bins: the gas grid's columns and layers, or 20 x 20 over
/// the vessel without gas.
fn map_bins(case: &Case) -> MapBins {
    let (lo, hi) = crate::config::domain_bounds(&case.domain);
    let n = case.gas.as_ref().map_or([20, 20], |g| [g.cells[0], g.cells[2]]);
    MapBins { n, lo: [lo[0], lo[2]], h: [(hi[0] - lo[0]) / n[0] as f64, (hi[2] - lo[2]) / n[1] as f64] }
}

/// Give the DEM the stage's per-particle e_n (variable model) and, with
/// mass change or volume growth, the particles' wet masses and radii.
pub fn install(wet: &mut Wet, dem: &mut DemSystem, e_wall: f64) {
    wet.design_skin = dem.nl.skin;
    if wet.par.model == RestitutionModel::Variable && !dem.p.is_empty() {
        let law = wet.par.law;
        let (lo, hi) = (law.e_sat.min(e_wall), law.e_dry.max(e_wall));
        let m = dem.p.mass[0];
        dem.restitution = Some(PerParticleRestitution {
            e_n: (0..dem.p.len()).map(|i| wet.e_n(i)).collect(),
            e_wall,
            pp: RestitutionTable::new(&dem.pp, lo, hi, 0.5 * m, dem.dt),
            pw: RestitutionTable::new(&dem.pw, lo, hi, m, dem.dt),
        });
    }
    let changed: Vec<usize> = (0..dem.p.len()).filter(|&i| wet.moisture.water[i] > 0.0).collect();
    if !changed.is_empty() && (wet.par.mass_change || wet.par.volume_growth) {
        for &i in &changed {
            super::step::set_particle_mass(wet, dem, i);
        }
        dem.particles_changed(wet.par.volume_growth);
    }
}
