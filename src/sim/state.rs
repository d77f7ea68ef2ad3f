//! A saved particle state (positions, velocities, angular velocities), e.g.
//! a settled bed to start a run or a benchmark from: a raw little-endian f64
//! file (`state.bin`) or the last snapshot of a `truth.h5`.

use crate::dem::DemSystem;
use crate::error::InputError;
use anyhow::Result;
use std::path::Path;

/// Save particle positions, velocities and angular velocities (raw
/// little-endian f64), e.g. a settled bed to time the dense phase alone.
/// Contact histories are not saved (as with LIGGGHTS' dump -> data file).
pub fn save_state(path: &Path, sim: &DemSystem) -> Result<()> {
    let mut bytes = Vec::with_capacity(sim.p.len() * 72);
    for v in sim.p.pos.iter().chain(&sim.p.vel).chain(&sim.p.omega) {
        for x in v.iter() {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    crate::io::atomic::write_atomic(path, &bytes)
}

/// Load a state written by [`save_state`] into a system of the same size.
/// A `.h5` path is read as a truth file (its last particle snapshot). A
/// missing or unreadable file, a size that does not match the case, and a
/// non-finite value are bad input naming the file (exit 2).
pub fn load_state(path: &Path, sim: &mut DemSystem) -> Result<()> {
    let n = sim.p.len();
    let bad = |problem: String| InputError::new(path, "", problem);
    if !path.is_file() {
        return Err(bad("cannot read the saved state: no such file".into()).into());
    }
    if path.extension().is_some_and(|e| e == "h5") {
        let snaps = crate::io::truth::read_snapshots(path).map_err(|e| bad(format!("cannot read the truth file: {e:#}")))?;
        let last = snaps.last().ok_or_else(|| bad("holds no particle snapshot".into()))?;
        if last.id.len() != n {
            return Err(bad(format!("holds {} particles, the case places {n}", last.id.len())).into());
        }
        for (k, &id) in last.id.iter().enumerate() {
            let i = id as usize;
            if i >= n {
                return Err(bad(format!("particle id {id} out of range 0..{n}")).into());
            }
            sim.p.pos[i] = last.position[k].into();
            sim.p.vel[i] = last.velocity[k].into();
            sim.p.omega[i] = last.angular_velocity[k].into();
        }
    } else {
        let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read the saved state: {e}")))?;
        if bytes.len() != n * 72 {
            return Err(bad(format!("holds {} bytes, expected {} for the case's {n} particles", bytes.len(), n * 72)).into());
        }
        let f = |k: usize| f64::from_le_bytes(bytes[8 * k..8 * k + 8].try_into().unwrap_or([0; 8]));
        for i in 0..n {
            for c in 0..3 {
                sim.p.pos[i][c] = f(3 * i + c);
                sim.p.vel[i][c] = f(3 * n + 3 * i + c);
                sim.p.omega[i][c] = f(6 * n + 3 * i + c);
            }
        }
    }
    let finite = |v: &[crate::V3]| v.iter().all(|x| x.iter().all(|c| c.is_finite()));
    if !(finite(&sim.p.pos) && finite(&sim.p.vel) && finite(&sim.p.omega)) {
        return Err(bad("holds a non-finite position or velocity".into()).into());
    }
    Ok(())
}
