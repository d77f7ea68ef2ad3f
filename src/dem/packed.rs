//! Packed per-particle records of one force evaluation (scratch of
//! [`super::DemSystem`], filled by `forces.rs`): what the pair loop reads of
//! each partner, and what it sums per particle.

use crate::dem::contact::PairMass;
use crate::dem::damping::DampingTable;
use crate::V3;

/// What every listed pair reads of a partner: position x (m), radius r (m).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C)]
pub(crate) struct KinX {
    pub x: V3,
    pub r: f64,
}

/// What a pair in contact reads of a partner: mass m (kg), stored velocity
/// v and r w (m/s), and the half kicks of the last force dv = dt/2 F/m and
/// dwr = r dt/2 T/I (m/s).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C)]
pub(crate) struct KinM {
    pub m: f64,
    pub v: V3,
    pub wr: V3,
    pub dv: V3,
    pub dwr: V3,
}

/// A particle's weight plus the sum of its own pairs' forces (N) and of
/// their n x F_t (N), from the pair loop.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Own {
    pub f: V3,
    pub nct: V3,
}

/// Constants of a monodisperse system (all masses and radii equal): the
/// pair-mass constants of particle pairs (m_ab = m/2) and of wall contacts
/// (m_ab = m), and the diameter (m).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Mono {
    pub pp: PairMass,
    pub pw: PairMass,
    pub d: f64,
}

impl Mono {
    /// The constants when every particle has the same mass and radius.
    pub fn of(mass: &[f64], radius: &[f64], pp: &DampingTable, pw: &DampingTable) -> Option<Mono> {
        let (m, r) = (*mass.first()?, *radius.first()?);
        let same = mass.iter().all(|&x| x == m) && radius.iter().all(|&x| x == r);
        same.then(|| Mono { pp: pp.pair_mass(m * m / (m + m)), pw: pw.pair_mass(m), d: 2.0 * r })
    }
}
