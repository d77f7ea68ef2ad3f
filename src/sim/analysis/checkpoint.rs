//! The on-line analysis's checkpoint section (`docs/architecture.md`,
//! Checkpoints): the sampled series and the cell sums of the averaged
//! fields; its settings are rebuilt from the case.

use super::Analysis;
use crate::io::checkpoint::{same_len, Checkpoint, Decoder, Encoder};

fn save_lists(out: &mut Encoder, v: &[Vec<f64>]) {
    out.u64(v.len() as u64);
    v.iter().for_each(|x| out.f64s(x));
}

fn load_lists(d: &mut Decoder, n: usize, what: &str) -> Result<Vec<Vec<f64>>, String> {
    let saved = d.u64()? as usize;
    if saved != n {
        return Err(format!("{what}: {saved} saved, the case has {n}"));
    }
    (0..n).map(|_| d.f64s()).collect()
}

impl Checkpoint for Analysis {
    fn section(&self) -> String {
        "analysis".into()
    }

    fn save(&self, out: &mut Encoder) {
        let s = &self.series;
        out.f64s(&s.t);
        out.f64s(&s.bed_height);
        save_lists(out, &s.probes);
        save_lists(out, &s.drops);
        out.bool(self.fields.is_some());
        if let Some(f) = &self.fields {
            out.u64(f.samples);
            out.u64s(&f.count);
            out.arr3s(&f.sum_v);
            out.arr3s(&f.sum_v2);
            out.f64s(&f.sum_vol);
            out.arr3s(&f.sum_flux);
        }
    }

    fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
        let s = &mut self.series;
        s.t = d.f64s()?;
        s.bed_height = d.f64s()?;
        s.probes = load_lists(d, s.probes.len(), "probes")?;
        s.drops = load_lists(d, s.drops.len(), "pressure drops")?;
        if d.bool()? != self.fields.is_some() {
            return Err("averaged fields saved for a case without them, or missing".into());
        }
        if let Some(f) = self.fields.as_mut() {
            let n = f.count.len();
            f.samples = d.u64()?;
            f.count = same_len(d.u64s()?, n, "field cells")?;
            f.sum_v = same_len(d.arr3s()?, n, "field cells")?;
            f.sum_v2 = same_len(d.arr3s()?, n, "field cells")?;
            f.sum_vol = same_len(d.f64s()?, n, "field cells")?;
            f.sum_flux = same_len(d.arr3s()?, n, "field cells")?;
        }
        Ok(())
    }
}
