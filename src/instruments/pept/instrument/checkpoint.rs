//! The PEPT emulator's checkpoint section (`docs/architecture.md`,
//! Checkpoints): the chosen tracers, their recorded trajectories, the
//! all-particle truth maps and the next map time. The LoRs are emulated
//! from these at the end, from the case's seed, so no random state is
//! carried between samples.

use super::{PeptInstrument, VelocityMap};
use crate::io::checkpoint::{same_len, Checkpoint, Decoder, Encoder};

fn save_map(out: &mut Encoder, m: &VelocityMap) {
    out.f64s(&m.w);
    out.arr3s(&m.wv);
    out.u64s(&m.count);
}

fn load_map(d: &mut Decoder, m: &mut VelocityMap) -> Result<(), String> {
    let n = m.w.len();
    m.w = same_len(d.f64s()?, n, "truth map cells")?;
    m.wv = same_len(d.arr3s()?, n, "truth map cells")?;
    m.count = same_len(d.u64s()?, n, "truth map cells")?;
    Ok(())
}

impl Checkpoint for PeptInstrument {
    fn section(&self) -> String {
        "instrument.pept".into()
    }

    fn save(&self, out: &mut Encoder) {
        out.u64s(&self.tracer_idx.iter().map(|&i| i as u64).collect::<Vec<_>>());
        out.u32s(&self.tracer_ids);
        out.f64s(&self.rec.t);
        for k in 0..self.tracer_idx.len() {
            out.arr3s(&self.rec.pos[k]);
            out.arr3s(&self.rec.vel[k]);
        }
        save_map(out, &self.truth_xz);
        out.bool(self.truth_rz.is_some());
        if let Some(m) = &self.truth_rz {
            save_map(out, m);
        }
        out.f64(self.next_truth);
    }

    fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
        self.tracer_idx = d.u64s()?.into_iter().map(|i| i as usize).collect();
        self.tracer_ids = d.u32s()?;
        self.rec.t = d.f64s()?;
        let (n, samples) = (self.tracer_idx.len(), self.rec.t.len());
        self.rec.pos = Vec::with_capacity(n);
        self.rec.vel = Vec::with_capacity(n);
        for _ in 0..n {
            self.rec.pos.push(same_len(d.arr3s()?, samples, "tracer positions")?);
            self.rec.vel.push(same_len(d.arr3s()?, samples, "tracer velocities")?);
        }
        load_map(d, &mut self.truth_xz)?;
        if d.bool()? != self.truth_rz.is_some() {
            return Err("(r, z) truth map saved for a scene without one, or missing".into());
        }
        if let Some(m) = self.truth_rz.as_mut() {
            load_map(d, m)?;
        }
        self.next_truth = d.f64()?;
        Ok(())
    }
}
