//! What the wet stage reports (`docs/wet.md`, Outputs): counters of the
//! droplets, the time series of the bed's mean restitution and moisture
//! (the thesis's Figure 4.2) and the final moisture distribution.

use super::Wet;
use crate::config::wet::RestitutionModel;
use crate::dem::DemSystem;
use serde::Serialize;

/// Counters of the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct WetStats {
    /// Droplets injected, captured by particles, carried out at the top,
    /// deposited on a wall.
    pub injected: u64,
    pub captured: u64,
    pub left_top: u64,
    pub on_walls: u64,
    /// Water captured by the particles and evaporated from them, kg.
    pub water_captured_kg: f64,
    pub water_evaporated_kg: f64,
}

/// Time series sampled every `wet.every_s`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct WetSeries {
    /// Simulated time, s.
    pub t_s: Vec<f64>,
    /// Mean over the particles of the normal restitution their contacts use.
    pub mean_e_n: Vec<f64>,
    /// Mean, standard deviation and largest moisture content X_w, kg/kg.
    pub mean_x_w: Vec<f64>,
    pub sd_x_w: Vec<f64>,
    pub max_x_w: Vec<f64>,
    /// Mean particle temperature, K.
    pub mean_t_k: Vec<f64>,
    /// Droplets in flight.
    pub droplets: Vec<f64>,
    /// Mean particle height [4.19], m.
    pub bed_height_m: Vec<f64>,
}

/// Histogram of the final moisture contents.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Histogram {
    /// Bin edges, kg/kg (one more than counts).
    pub edges: Vec<f64>,
    pub counts: Vec<u64>,
}

/// report.json "wet".
#[derive(Debug, Clone, Serialize)]
pub struct WetReport {
    pub restitution: String,
    pub mass_change: bool,
    pub volume_growth: bool,
    pub evaporation: bool,
    pub stats: WetStats,
    /// Droplets still in flight at the end.
    pub droplets_in_flight: usize,
    /// Water held by the particles at the end, kg, and the balance
    /// (captured - evaporated - held - initial) / captured (0 without capture).
    pub water_held_kg: f64,
    pub water_balance_error: f64,
    /// Final mean e_n and X_w; their time averages over the samples after
    /// `averages_from_s`.
    pub final_mean_e_n: f64,
    pub final_mean_x_w: f64,
    pub averages_from_s: f64,
    pub time_mean_e_n: f64,
    pub time_mean_x_w: f64,
    pub time_mean_bed_height_m: f64,
    pub x_w_histogram: Histogram,
    /// Time-averaged e_n over (x, z), averaged over y: `e_n_map[k][i]` is
    /// column i, layer k of the map bins (null where no particle came).
    pub e_n_map_bins: [usize; 2],
    pub e_n_map_cell_m: [f64; 2],
    pub e_n_map: Vec<Vec<Option<f64>>>,
    /// Bed height and pressure drop per stage of wetting ([`super::stages`]).
    pub stages: Vec<super::stages::WetStage>,
    pub series: WetSeries,
}

impl Wet {
    /// Mean (over particles) e_n of the contacts.
    pub fn mean_e_n(&self, dem: &DemSystem) -> f64 {
        let n = self.moisture.len().max(1) as f64;
        match (self.par.model, dem.restitution.as_ref()) {
            (RestitutionModel::Variable, Some(r)) => r.e_n.iter().sum::<f64>() / n,
            _ => dem.pp.e_n,
        }
    }

    /// Append a series sample when its time has come.
    pub fn sample(&mut self, dem: &DemSystem, time: f64) {
        if time + 1e-12 < self.next_sample_s {
            return;
        }
        self.next_sample_s += self.par.every_s * ((time + 1e-12 - self.next_sample_s) / self.par.every_s + 1.0).floor().max(1.0);
        let n = self.moisture.len();
        let nf = n.max(1) as f64;
        let xs: Vec<f64> = (0..n).map(|i| self.moisture.x_w(i)).collect();
        let mean = xs.iter().sum::<f64>() / nf;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / nf;
        let s = &mut self.series;
        s.t_s.push(time);
        s.mean_x_w.push(mean);
        s.sd_x_w.push(var.sqrt());
        s.max_x_w.push(xs.iter().cloned().fold(0.0, f64::max));
        s.mean_t_k.push(self.moisture.temperature.iter().sum::<f64>() / nf);
        s.droplets.push(self.drops.len() as f64);
        s.bed_height_m.push(dem.p.pos.iter().map(|x| x.z).sum::<f64>() / nf);
        let e = self.mean_e_n(dem);
        self.series.mean_e_n.push(e);
        if time + 1e-12 >= self.par.average_from_s {
            for (i, x) in dem.p.pos.iter().enumerate() {
                let b = self.par.map.bin(x.x, x.z);
                self.map_sum[b] += match (self.par.model, dem.restitution.as_ref()) {
                    (RestitutionModel::Variable, Some(r)) => r.e_n[i],
                    _ => dem.pp.e_n,
                };
                self.map_count[b] += 1.0;
            }
        }
    }

    /// Time-averaged e_n per map bin (NaN where no particle came), rows along z.
    pub fn e_n_map(&self) -> Vec<f64> {
        self.map_sum.iter().zip(&self.map_count).map(|(s, c)| if *c > 0.0 { s / c } else { f64::NAN }).collect()
    }

    /// The report of the run; averages over samples at or after `from_s`;
    /// `dp` the pressure-drop series (times s, Pa) when there is gas.
    pub fn report(&self, dem: &DemSystem, dp: Option<(&[f64], &[f64])>) -> WetReport {
        let from_s = self.par.average_from_s;
        let initial_water_kg = self.initial_water_kg;
        let s = &self.series;
        let avg = |v: &[f64]| {
            let sel: Vec<f64> = s.t_s.iter().zip(v).filter(|(t, _)| **t >= from_s).map(|(_, x)| *x).collect();
            if sel.is_empty() {
                0.0
            } else {
                sel.iter().sum::<f64>() / sel.len() as f64
            }
        };
        let n = self.moisture.len();
        let xs: Vec<f64> = (0..n).map(|i| self.moisture.x_w(i)).collect();
        let held: f64 = self.moisture.water.iter().sum();
        let st = self.stats;
        let balance =
            if st.water_captured_kg > 0.0 { (st.water_captured_kg - st.water_evaporated_kg - (held - initial_water_kg)) / st.water_captured_kg } else { 0.0 };
        WetReport {
            restitution: format!("{:?}", self.par.model).to_lowercase(),
            mass_change: self.par.mass_change,
            volume_growth: self.par.volume_growth,
            evaporation: self.par.evaporation,
            stats: st,
            droplets_in_flight: self.drops.len(),
            water_held_kg: held,
            water_balance_error: balance,
            final_mean_e_n: self.mean_e_n(dem),
            final_mean_x_w: xs.iter().sum::<f64>() / n.max(1) as f64,
            averages_from_s: from_s,
            time_mean_e_n: avg(&s.mean_e_n),
            time_mean_x_w: avg(&s.mean_x_w),
            time_mean_bed_height_m: avg(&s.bed_height_m),
            x_w_histogram: histogram(&xs, 20),
            e_n_map_bins: self.par.map.n,
            e_n_map_cell_m: self.par.map.h,
            e_n_map: self.e_n_map().chunks(self.par.map.n[0]).map(|r| r.iter().map(|v| v.is_finite().then_some(*v)).collect()).collect(),
            stages: self.stages(dp),
            series: s.clone(),
        }
    }
}

/// `bins` equal bins from 0 to the largest value (one bin [0, 1e-12] when all are 0).
pub fn histogram(xs: &[f64], bins: usize) -> Histogram {
    let top = xs.iter().cloned().fold(0.0, f64::max).max(1e-12);
    let edges: Vec<f64> = (0..=bins).map(|k| top * k as f64 / bins as f64).collect();
    let mut counts = vec![0u64; bins];
    for &x in xs {
        counts[((x / top * bins as f64) as usize).min(bins - 1)] += 1;
    }
    Histogram { edges, counts }
}
