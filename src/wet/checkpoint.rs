//! The wet stage's state as a flat list of 64-bit words, bit for bit
//! (`docs/architecture.md`, Checkpoints): every particle's water and
//! temperature (and dry mass and volume), every droplet, the counters,
//! the series, the droplet stream's position. The stream of each flow
//! step is derived from the seed and the step's index, so the step count
//! is the whole random state. The words go into the run's checkpoint
//! section `wet` ([`Checkpoint`]).

use super::{Droplets, Moisture, Wet, WetSeries, WetStats};
use crate::io::checkpoint::{Checkpoint, Decoder, Encoder};
use crate::V3;

/// Format version of the words.
const VERSION: u64 = 1;

fn put(out: &mut Vec<u64>, v: &[f64]) {
    out.push(v.len() as u64);
    out.extend(v.iter().map(|x| x.to_bits()));
}

fn put3(out: &mut Vec<u64>, v: &[V3]) {
    out.push(v.len() as u64);
    for x in v {
        out.extend(x.iter().map(|c| c.to_bits()));
    }
}

/// Reads words back in order, each read bounds-checked.
struct Words<'a>(&'a [u64]);

impl Words<'_> {
    fn word(&mut self) -> Result<u64, String> {
        let (&w, rest) = self.0.split_first().ok_or("wet state ends early")?;
        self.0 = rest;
        Ok(w)
    }
    fn f(&mut self) -> Result<f64, String> {
        self.word().map(f64::from_bits)
    }
    fn vec(&mut self) -> Result<Vec<f64>, String> {
        let n = self.word()? as usize;
        if n > self.0.len() {
            return Err(format!("wet state announces {n} values, {} words left", self.0.len()));
        }
        (0..n).map(|_| self.f()).collect()
    }
    fn vec3(&mut self) -> Result<Vec<V3>, String> {
        let n = self.word()? as usize;
        if n.saturating_mul(3) > self.0.len() {
            return Err(format!("wet state announces {n} vectors, {} words left", self.0.len()));
        }
        (0..n).map(|_| Ok(V3::new(self.f()?, self.f()?, self.f()?))).collect()
    }
}

impl Wet {
    /// The state as words.
    pub fn to_words(&self) -> Vec<u64> {
        let mut o = vec![VERSION, self.steps, self.carry.to_bits(), self.next_sample_s.to_bits()];
        let m = &self.moisture;
        for v in [&m.dry_mass, &m.dry_volume, &m.water, &m.temperature] {
            put(&mut o, v);
        }
        put3(&mut o, &self.drops.pos);
        put3(&mut o, &self.drops.vel);
        put(&mut o, &self.drops.coef);
        let s = &self.stats;
        o.extend([s.injected, s.captured, s.left_top, s.on_walls, s.water_captured_kg.to_bits(), s.water_evaporated_kg.to_bits()]);
        let q = &self.series;
        for v in [&q.t_s, &q.mean_e_n, &q.mean_x_w, &q.sd_x_w, &q.max_x_w, &q.mean_t_k, &q.droplets, &q.bed_height_m, &self.map_sum, &self.map_count] {
            put(&mut o, v);
        }
        o
    }

    /// Replace the state with saved words (the settings stay this run's).
    pub fn restore_words(&mut self, words: &[u64]) -> Result<(), String> {
        let mut r = Words(words);
        let v = r.word()?;
        if v != VERSION {
            return Err(format!("wet state version {v}, this build reads {VERSION}"));
        }
        let (steps, carry, next) = (r.word()?, r.f()?, r.f()?);
        let moisture = Moisture { dry_mass: r.vec()?, dry_volume: r.vec()?, water: r.vec()?, temperature: r.vec()? };
        let n = moisture.dry_mass.len();
        if [moisture.dry_volume.len(), moisture.water.len(), moisture.temperature.len()].iter().any(|&k| k != n) {
            return Err("wet state: particle arrays of different lengths".into());
        }
        let drops = Droplets { pos: r.vec3()?, vel: r.vec3()?, coef: r.vec()?, ..self.drops.clone() };
        if drops.vel.len() != drops.pos.len() || drops.coef.len() != drops.pos.len() {
            return Err("wet state: droplet arrays of different lengths".into());
        }
        let stats = WetStats {
            injected: r.word()?,
            captured: r.word()?,
            left_top: r.word()?,
            on_walls: r.word()?,
            water_captured_kg: r.f()?,
            water_evaporated_kg: r.f()?,
        };
        let series = WetSeries {
            t_s: r.vec()?,
            mean_e_n: r.vec()?,
            mean_x_w: r.vec()?,
            sd_x_w: r.vec()?,
            max_x_w: r.vec()?,
            mean_t_k: r.vec()?,
            droplets: r.vec()?,
            bed_height_m: r.vec()?,
        };
        let (map_sum, map_count) = (r.vec()?, r.vec()?);
        if map_sum.len() != self.map_sum.len() || map_count.len() != self.map_count.len() {
            return Err(format!("wet state: e_n map of {} bins, this run's has {}", map_sum.len(), self.map_sum.len()));
        }
        if !r.0.is_empty() {
            return Err(format!("wet state: {} words left over", r.0.len()));
        }
        (self.steps, self.carry, self.next_sample_s) = (steps, carry, next);
        (self.moisture, self.drops, self.stats, self.series) = (moisture, drops, stats, series);
        (self.map_sum, self.map_count) = (map_sum, map_count);
        Ok(())
    }
}

impl Checkpoint for Wet {
    fn section(&self) -> String {
        "wet".to_string()
    }

    fn save(&self, out: &mut Encoder) {
        let w = self.to_words();
        out.u64(w.len() as u64);
        for x in w {
            out.u64(x);
        }
    }

    fn restore(&mut self, data: &mut Decoder) -> Result<(), String> {
        let n = data.u64()? as usize;
        let words = (0..n).map(|_| data.u64()).collect::<Result<Vec<u64>, String>>()?;
        self.restore_words(&words)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wet::restitution::MoistureRestitution;
    use crate::wet::WetParams;

    fn stage() -> Wet {
        let par = WetParams {
            model: Default::default(),
            law: MoistureRestitution { e_dry: 0.93, e_sat: 0.17 },
            mass_change: true,
            volume_growth: false,
            evaporation: true,
            t_gas: 311.3,
            cp_dry: 790.0,
            every_s: 0.013,
            average_from_s: 0.02,
            end_s: 0.5,
            stages: 3,
            map: crate::wet::MapBins { n: [3, 4], lo: [0.0, 0.0], h: [0.01, 0.02] },
            spray: None,
            seed: 7,
            drag: Default::default(),
            mu: 1.81e-5,
            dt_flow: 1.3e-4,
        };
        let drops = Droplets { d: 3.7e-4, rho: 997.0, t: 301.0, ..Default::default() };
        Wet::new(par, vec![8.1e-5, 7.9e-5, 8.3e-5], vec![3.2e-8, 3.1e-8, 3.3e-8], 1.1e-6, 299.7, drops)
    }

    #[test]
    fn round_trip_is_bit_exact_and_refuses_damage() {
        let mut a = stage();
        a.moisture.water[1] = 0.0;
        a.moisture.temperature[2] = f64::from_bits(0x4072_C123_4567_89AB);
        a.drops.pos = vec![V3::new(0.011, 0.023, 0.0071), V3::new(-0.0, 1e-300, 0.3)];
        a.drops.vel = vec![V3::new(0.1, -0.2, 31.7), V3::new(0.0, 0.0, f64::MIN_POSITIVE)];
        a.drops.coef = vec![1.3e-7, 2.9e-7];
        (a.steps, a.carry, a.next_sample_s) = (12345, 0.4321, 0.052);
        a.stats = WetStats { injected: 99, captured: 90, left_top: 4, on_walls: 3, water_captured_kg: 3.01e-6, water_evaporated_kg: 1.7e-9 };
        a.series.t_s = vec![0.0, 0.013];
        a.series.mean_e_n = vec![0.93, 0.91];
        a.map_sum[5] = 2.71;
        a.map_count[5] = 3.0;
        let w = a.to_words();
        let mut b = stage();
        b.restore_words(&w).unwrap();
        assert_eq!(b.to_words(), w);
        assert_eq!(b.moisture, a.moisture);
        assert_eq!(b.drops, a.drops);
        assert_eq!(b.stats, a.stats);
        assert_eq!(b.series, a.series);
        assert_eq!((b.steps, b.carry.to_bits(), b.next_sample_s.to_bits()), (a.steps, a.carry.to_bits(), a.next_sample_s.to_bits()));
        assert_eq!(b.drops.pos[1].x.to_bits(), (-0.0f64).to_bits());
        assert!(b.restore_words(&w[..w.len() - 1]).is_err());
        let mut longer = w.clone();
        longer.push(0);
        assert!(b.restore_words(&longer).is_err());
        let mut bad = w;
        bad[0] = 2;
        assert!(b.restore_words(&bad).is_err());
    }
}
