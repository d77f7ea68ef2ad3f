//! Shared helpers for the DEM tests: build small systems directly.
#![allow(dead_code)]

use spoutlab::config::case::{Integrator, PairLaw, TangentialRule, TangentialStiffness};
use spoutlab::dem::contact::{LawConst, V3};
use spoutlab::dem::particles::Particles;
use spoutlab::dem::walls::Wall;
use spoutlab::dem::DemSystem;
use std::f64::consts::PI;

/// 3 mm glass of the seed's chapter 5 (2505 kg/m3).
pub const D: f64 = 3.0e-3;
pub const RHO: f64 = 2505.0;

pub fn mass(d: f64) -> f64 {
    RHO * PI * d * d * d / 6.0
}

pub fn law(e_n: f64, e_t: f64, mu: f64, k_n: f64, matched: bool) -> PairLaw {
    PairLaw {
        e_n,
        e_t,
        mu,
        k_n,
        k_t: Some(TangentialStiffness::Named(if matched { TangentialRule::Matched } else { TangentialRule::TwoSevenths })),
    }
}

/// A system with the given particles and walls, no gravity unless given.
pub fn system(p: Particles, walls: Vec<Wall>, pp: &PairLaw, pw: &PairLaw, g: V3, dt: f64, integ: Integrator, lo: V3, hi: V3) -> DemSystem {
    DemSystem::new(p, walls, LawConst::from_law(pp), LawConst::from_law(pw), g, dt, integ, 0.5, (lo, hi), 0.2)
}

/// Contact duration of the linear law for reduced mass m_ab.
pub fn t_c(l: &PairLaw, m_ab: f64) -> f64 {
    LawConst::from_law(l).contact_time(m_ab)
}

pub fn plane(point: [f64; 3], normal: [f64; 3]) -> Wall {
    Wall::Plane { point: V3::from(point), normal: V3::from(normal) }
}
