//! The ECT emulator's checkpoint section (`docs/architecture.md`,
//! Checkpoints): the sampled solids-fraction frames of every plane, then,
//! for wet frames only, a trailer with their particle permittivity and
//! water maps (a dry checkpoint has none, so older ones still read). Noise
//! and reconstruction run at the end from the case's seed, so no random
//! state is carried between samples.

use super::EctEmulator;
use crate::instruments::ect::emulate::{PlaneFrame, WetCells};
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
        let wet: Vec<&WetCells> = self.frames.iter().flatten().filter_map(|f| f.wet.as_ref()).collect();
        if !wet.is_empty() {
            for plane in &self.frames {
                for f in plane {
                    out.bool(f.wet.is_some());
                    if let Some(w) = &f.wet {
                        out.f64s(&w.eps_s);
                        out.f64s(&w.water);
                    }
                }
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
                plane.push(PlaneFrame { time_s: d.f64()?, frac: d.f64s()?, wet: None });
            }
        }
        if !d.is_empty() {
            for f in self.frames.iter_mut().flatten() {
                if d.bool()? {
                    f.wet = Some(WetCells { eps_s: d.f64s()?, water: d.f64s()? });
                }
            }
        }
        Ok(())
    }
}
