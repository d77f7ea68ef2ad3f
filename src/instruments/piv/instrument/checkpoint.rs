//! The PIV/DIA emulator's checkpoint section (`docs/architecture.md`,
//! Checkpoints): the recorded particle snapshots of every frame pair, the
//! pending first frame and the next pair time. Images are rendered at the
//! end from the case's seed, so no random state is carried between samples.
//! Wet beads add a trailer with every snapshot's X_w (their shade follows
//! from it), so a dry checkpoint is unchanged.

use super::{Bead, PivEmulator, Snapshot};
use crate::io::checkpoint::{same_len, Checkpoint, Decoder, Encoder};

fn save_snap(out: &mut Encoder, s: &Snapshot) {
    out.f64(s.t);
    out.u32s(&s.ids);
    out.f64s(&s.mass);
    out.u64(s.beads.len() as u64);
    for b in &s.beads {
        for v in [b.x, b.y, b.z, b.r, b.vel[0], b.vel[1], b.vel[2]] {
            out.f64(v);
        }
        out.u64(u64::from(b.index));
    }
}

fn load_snap(d: &mut Decoder) -> Result<Snapshot, String> {
    let t = d.f64()?;
    let ids = d.u32s()?;
    let mass = same_len(d.f64s()?, ids.len(), "bead masses")?;
    let n = d.u64()? as usize;
    if n != ids.len() {
        return Err(format!("{n} beads saved beside {} ids", ids.len()));
    }
    let mut beads = Vec::with_capacity(n);
    for _ in 0..n {
        let (x, y, z, r) = (d.f64()?, d.f64()?, d.f64()?, d.f64()?);
        let vel = [d.f64()?, d.f64()?, d.f64()?];
        let index = u32::try_from(d.u64()?).map_err(|_| "bead index beyond u32".to_string())?;
        beads.push(Bead { x, y, z, r, vel, index, shade: 1.0 });
    }
    Ok(Snapshot { t, beads, ids, mass, x_w: Vec::new() })
}

impl PivEmulator {
    /// The pending snapshot, then every pair's A and B.
    fn snapshots(&self) -> impl Iterator<Item = &Snapshot> {
        self.pending.iter().chain(self.pairs.iter().flat_map(|(a, b)| [a, b]))
    }
}

impl Checkpoint for PivEmulator {
    fn section(&self) -> String {
        "instrument.piv".into()
    }

    fn save(&self, out: &mut Encoder) {
        out.f64(self.next_a);
        out.bool(self.pending.is_some());
        if let Some(s) = &self.pending {
            save_snap(out, s);
        }
        out.u64(self.pairs.len() as u64);
        for (a, b) in &self.pairs {
            save_snap(out, a);
            save_snap(out, b);
        }
        if self.snapshots().any(|s| !s.x_w.is_empty()) {
            for s in self.snapshots() {
                out.f64s(&s.x_w);
            }
        }
    }

    fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
        self.next_a = d.f64()?;
        self.pending = if d.bool()? { Some(load_snap(d)?) } else { None };
        let n = d.u64()? as usize;
        self.pairs.clear();
        for _ in 0..n {
            let a = load_snap(d)?;
            self.pairs.push((a, load_snap(d)?));
        }
        if !d.is_empty() {
            let k = self.cfg.wet_darkening;
            let mut snaps: Vec<&mut Snapshot> = self.pending.iter_mut().chain(self.pairs.iter_mut().flat_map(|(a, b)| [a, b])).collect();
            for s in snaps.iter_mut() {
                let x_w = d.f64s()?;
                if !x_w.is_empty() {
                    let x_w = same_len(x_w, s.beads.len(), "bead moisture")?;
                    for b in s.beads.iter_mut() {
                        b.shade = crate::instruments::piv::emulate::wet_shade(k, x_w[b.index as usize]);
                    }
                    s.x_w = x_w;
                }
            }
        }
        Ok(())
    }
}
