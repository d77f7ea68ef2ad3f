//! A saved particle state (positions, velocities, angular velocities), e.g.
//! a settled bed to start a run or a benchmark from: a raw little-endian f64
//! file (`state.bin`) or the last snapshot of a `truth.h5`.

use crate::dem::DemSystem;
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
/// A `.h5` path is read as a truth file (its last particle snapshot).
pub fn load_state(path: &Path, sim: &mut DemSystem) -> Result<()> {
    let n = sim.p.len();
    if path.extension().is_some_and(|e| e == "h5") {
        let snaps = crate::io::truth::read_snapshots(path)?;
        let last = snaps.last().ok_or_else(|| anyhow::anyhow!("{}: no particle snapshot", path.display()))?;
        anyhow::ensure!(last.id.len() == n, "{}: {} particles, the case has {n}", path.display(), last.id.len());
        for (k, &id) in last.id.iter().enumerate() {
            let i = id as usize;
            anyhow::ensure!(i < n, "{}: particle id {id} out of range", path.display());
            sim.p.pos[i] = last.position[k].into();
            sim.p.vel[i] = last.velocity[k].into();
            sim.p.omega[i] = last.angular_velocity[k].into();
        }
        return Ok(());
    }
    let bytes = std::fs::read(path)?;
    anyhow::ensure!(bytes.len() == n * 72, "{}: holds {} bytes, expected {} for {n} particles", path.display(), bytes.len(), n * 72);
    let f = |k: usize| f64::from_le_bytes(bytes[8 * k..8 * k + 8].try_into().unwrap());
    for i in 0..n {
        for c in 0..3 {
            sim.p.pos[i][c] = f(3 * i + c);
            sim.p.vel[i][c] = f(3 * n + 3 * i + c);
            sim.p.omega[i][c] = f(6 * n + 3 * i + c);
        }
    }
    Ok(())
}
