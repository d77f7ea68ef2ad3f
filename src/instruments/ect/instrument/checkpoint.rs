//! The ECT emulator's checkpoint section (`docs/architecture.md`,
//! Checkpoints): the sampled solids-fraction frames of every plane. Noise
//! and reconstruction run at the end from the case's seed, so no random
//! state is carried between samples.

use super::EctEmulator;
use crate::instruments::ect::emulate::PlaneFrame;
use crate::io::checkpoint::{Checkpoint, Decoder, Encoder};

impl Checkpoint for EctEmulator {
    fn section(&self) -> String {
        "instrument.ect".into()
    }

    fn save(&self, out: &mut Encoder) {
        out.u64(self.frames.len() as u64);
        for plane in &self.frames {
            out.u64(plane.len() as u64);
            for f in plane {
                out.f64(f.time_s);
                out.f64s(&f.frac);
            }
        }
    }

    fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
        let planes = d.u64()? as usize;
        if planes != self.frames.len() {
            return Err(format!("{planes} planes saved, the case has {}", self.frames.len()));
        }
        for plane in self.frames.iter_mut() {
            let n = d.u64()? as usize;
            plane.clear();
            for _ in 0..n {
                plane.push(PlaneFrame { time_s: d.f64()?, frac: d.f64s()? });
            }
        }
        Ok(())
    }
}
