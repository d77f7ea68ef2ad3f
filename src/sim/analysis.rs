//! The on-line bed analysis of a run (`docs/scenes.md`, Analysis), sampled
//! at a fixed rate after the start-up: per-cell time-averaged particle
//! velocity, RMS, solids fraction and flux ([`super::cell_average`]); the
//! bed height [4.19]; gauge pressure at probe points and pressure drops
//! between heights; at the end their mean, RMS, power spectrum and dominant
//! frequency ([`super::spectrum`]) and the averaged fields along lines.
//! Only sums and sampled series are kept (no per-step dumps); everything is
//! serde-serialisable so a saved run state can carry it.

use super::cell_average::{AvgGrid, CellFields, CellSums};
use super::spectrum::{dominant_frequency, mean_rms, power_spectrum};
use crate::config::analysis::AnalysisCase;
use crate::config::{domain_bounds, Case};
use crate::dem::DemSystem;
use crate::error::InputError;
use crate::gas::GasSystem;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

mod checkpoint;

/// A line of [`AnalysisCase::profile`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Line {
    pub name: String,
    pub from_m: [f64; 3],
    pub to_m: [f64; 3],
    pub points: usize,
}

/// Series sampled at every analysis time.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Sampled {
    /// s
    pub t: Vec<f64>,
    /// Mean particle height [4.19], m.
    pub bed_height: Vec<f64>,
    /// Gauge pressure per probe, Pa.
    pub probes: Vec<Vec<f64>>,
    /// Pressure drop per height pair, Pa.
    pub drops: Vec<Vec<f64>>,
}

/// The analysis state of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Analysis {
    /// First sample time, s.
    pub start_s: f64,
    /// Sampling interval in collision steps and the collision step, s.
    pub every_steps: u64,
    pub dt_s: f64,
    pub fields: Option<CellSums>,
    /// (name, gas cell) per probe.
    pub probes: Vec<(String, usize)>,
    /// (name, [z_a, z_b]) per pressure drop.
    pub drops: Vec<(String, [f64; 2])>,
    pub lines: Vec<Line>,
    pub series: Sampled,
}

/// Mean, RMS of the fluctuations and dominant frequency of a series.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SeriesStats {
    pub mean: f64,
    pub rms: f64,
    /// Frequency of the largest peak of the power spectrum above 0, Hz.
    pub dominant_frequency_hz: f64,
    pub samples: usize,
}

/// The analysis in report.json ("analysis"): pressures in Pa, heights in m.
#[derive(Debug, Clone, Default, Serialize)]
pub struct AnalysisReport {
    pub start_s: f64,
    pub sample_rate_hz: f64,
    pub samples: usize,
    pub bed_height_m: SeriesStats,
    pub probes_pa: BTreeMap<String, SeriesStats>,
    pub pressure_drops_pa: BTreeMap<String, SeriesStats>,
    /// Averaging cells (nx, ny, nz) of the fields in truth.h5 /analysis/fields.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_cells: Option<[usize; 3]>,
}

fn bad(path: &Path, field: String, msg: impl Into<String>) -> InputError {
    InputError::new(path, field, msg.into())
}

fn inside(x: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> bool {
    (0..3).all(|d| x[d] >= lo[d] && x[d] <= hi[d])
}

/// Names become HDF5 dataset names: non-empty, unique, no '/'.
fn check_names<'a>(path: &Path, what: &str, names: impl Iterator<Item = &'a String>) -> Result<(), InputError> {
    let mut seen = std::collections::BTreeSet::new();
    for (i, n) in names.enumerate() {
        if n.is_empty() || n.contains('/') || !seen.insert(n.clone()) {
            return Err(bad(path, format!("analysis.{what}[{i}].name"), format!("`{n}` must be non-empty, unique and without '/'")));
        }
    }
    Ok(())
}

impl Analysis {
    /// Build the analysis of a validated case; `gas` is the scene's gas
    /// system (probes and pressure drops need it) and `granularity` the
    /// collision steps of one indivisible advance.
    pub fn build(path: &Path, case: &Case, a: &AnalysisCase, gas: Option<&GasSystem>, granularity: u64) -> Result<Self, InputError> {
        if !(a.every_s.is_finite() && a.every_s > 0.0) {
            return Err(bad(path, "analysis.every_s".into(), format!("must be positive, got {}", a.every_s)));
        }
        if !(a.start_s.is_finite() && a.start_s >= 0.0) {
            return Err(bad(path, "analysis.start_s".into(), format!("must be >= 0, got {}", a.start_s)));
        }
        let (lo, hi) = domain_bounds(&case.domain);
        let dt = case.time.dt_coll_s;
        let k = granularity.max(1);
        let every_steps = (((a.every_s / dt).round() as u64).max(1)).div_ceil(k) * k;
        check_names(path, "probe", a.probe.iter().map(|p| &p.name))?;
        check_names(path, "pressure_drop", a.pressure_drop.iter().map(|p| &p.name))?;
        check_names(path, "profile", a.profile.iter().map(|p| &p.name))?;
        let need_gas = |what: &str| bad(path, format!("analysis.{what}"), "needs a [gas] section");
        let mut probes = Vec::new();
        for (i, p) in a.probe.iter().enumerate() {
            let g = gas.ok_or_else(|| need_gas("probe"))?;
            if !inside(p.position_m, lo, hi) {
                return Err(bad(path, format!("analysis.probe[{i}].position_m"), format!("{:?} lies outside the domain {lo:?} .. {hi:?} m", p.position_m)));
            }
            let c = g.grid.locate(&p.position_m);
            if g.grid.blocked[c] {
                return Err(bad(path, format!("analysis.probe[{i}].position_m"), "lies in a gas cell blocked by a solid"));
            }
            probes.push((p.name.clone(), c));
        }
        let mut drops = Vec::new();
        for (i, p) in a.pressure_drop.iter().enumerate() {
            gas.ok_or_else(|| need_gas("pressure_drop"))?;
            let [za, zb] = p.heights_m;
            if !(za >= lo[2] && za < zb && zb <= hi[2]) {
                return Err(bad(
                    path,
                    format!("analysis.pressure_drop[{i}].heights_m"),
                    format!("need {} <= z_a < z_b <= {} m, got [{za}, {zb}]", lo[2], hi[2]),
                ));
            }
            drops.push((p.name.clone(), p.heights_m));
        }
        let mut lines = Vec::new();
        for (i, p) in a.profile.iter().enumerate() {
            if p.points < 2 {
                return Err(bad(path, format!("analysis.profile[{i}].points"), format!("must be >= 2, got {}", p.points)));
            }
            for (f, x) in [("from_m", p.from_m), ("to_m", p.to_m)] {
                if !inside(x, lo, hi) {
                    return Err(bad(path, format!("analysis.profile[{i}].{f}"), format!("{x:?} lies outside the domain {lo:?} .. {hi:?} m")));
                }
            }
            lines.push(Line { name: p.name.clone(), from_m: p.from_m, to_m: p.to_m, points: p.points });
        }
        let fields = if a.fields || !lines.is_empty() {
            let n = match (a.cells, gas) {
                (Some(n), _) => n,
                (None, Some(g)) => g.grid.n,
                (None, None) => return Err(bad(path, "analysis.cells".into(), "required without [gas] (the averaging cells)")),
            };
            if n.iter().any(|&m| m == 0 || m > 4096) {
                return Err(bad(path, "analysis.cells".into(), format!("each must lie in 1..=4096, got {n:?}")));
            }
            let h = [0, 1, 2].map(|d| (hi[d] - lo[d]) / n[d] as f64);
            Some(CellSums::new(AvgGrid { n, h, lo }))
        } else {
            None
        };
        let series = Sampled { probes: vec![Vec::new(); probes.len()], drops: vec![Vec::new(); drops.len()], ..Default::default() };
        Ok(Analysis { start_s: a.start_s, every_steps, dt_s: dt, fields, probes, drops, lines, series })
    }

    /// Sampling rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        1.0 / (self.every_steps as f64 * self.dt_s)
    }

    /// Sample if the system's time is a sample time after the start-up.
    pub fn after_step(&mut self, dem: &DemSystem, gas: Option<&GasSystem>) {
        let s = (dem.time / self.dt_s).round() as u64;
        if s == 0 || !s.is_multiple_of(self.every_steps) || dem.time < self.start_s - 0.5 * self.dt_s {
            return;
        }
        let pos: Vec<[f64; 3]> = dem.p.pos.iter().map(|x| [x.x, x.y, x.z]).collect();
        let vel: Vec<[f64; 3]> = dem.p.vel.iter().map(|x| [x.x, x.y, x.z]).collect();
        let (probes, drops) = match gas {
            Some(g) => (self.probes.iter().map(|(_, c)| g.p[*c]).collect(), self.drops.iter().map(|(_, h)| pressure_drop(g, *h)).collect()),
            None => (Vec::new(), Vec::new()),
        };
        self.record(dem.time, &pos, &vel, &dem.p.radius, &probes, &drops);
    }

    /// Record one sample: particle positions (m), velocities (m/s), radii
    /// (m), the probe pressures and pressure drops (Pa, in case order).
    pub fn record(&mut self, t: f64, pos: &[[f64; 3]], vel: &[[f64; 3]], radius: &[f64], probes: &[f64], drops: &[f64]) {
        let s = &mut self.series;
        s.t.push(t);
        let h = if pos.is_empty() { 0.0 } else { pos.iter().map(|x| x[2]).sum::<f64>() / pos.len() as f64 };
        s.bed_height.push(h);
        for (v, x) in s.probes.iter_mut().zip(probes) {
            v.push(*x);
        }
        for (v, x) in s.drops.iter_mut().zip(drops) {
            v.push(*x);
        }
        if let Some(f) = self.fields.as_mut() {
            f.add(pos, vel, radius);
        }
    }

    /// Statistics of one sampled series.
    pub fn stats(&self, x: &[f64]) -> SeriesStats {
        let (mean, rms) = mean_rms(x);
        SeriesStats { mean, rms, dominant_frequency_hz: dominant_frequency(&power_spectrum(x, self.rate_hz())), samples: x.len() }
    }

    /// The report.json summary.
    pub fn report(&self) -> AnalysisReport {
        let s = &self.series;
        AnalysisReport {
            start_s: self.start_s,
            sample_rate_hz: self.rate_hz(),
            samples: s.t.len(),
            bed_height_m: self.stats(&s.bed_height),
            probes_pa: self.probes.iter().zip(&s.probes).map(|((n, _), x)| (n.clone(), self.stats(x))).collect(),
            pressure_drops_pa: self.drops.iter().zip(&s.drops).map(|((n, _), x)| (n.clone(), self.stats(x))).collect(),
            field_cells: self.fields.as_ref().map(|f| f.grid.n),
        }
    }

    /// Averaged fields along a line: the points (m) and the cell of each
    /// (nearest averaging cell, the one containing the point).
    pub fn line_cells(&self, l: &Line) -> Vec<([f64; 3], usize)> {
        let Some(f) = self.fields.as_ref() else { return Vec::new() };
        (0..l.points)
            .map(|i| {
                let s = i as f64 / (l.points - 1) as f64;
                let x = [0, 1, 2].map(|d| l.from_m[d] + s * (l.to_m[d] - l.from_m[d]));
                (x, f.grid.locate(x))
            })
            .collect()
    }

    /// The averaged per-cell fields (None when the case averages none).
    pub fn cell_fields(&self) -> Option<CellFields> {
        self.fields.as_ref().map(|f| f.fields())
    }
}

/// p(z_a) - p(z_b) with layer-averaged gauge pressures (the outlet at the
/// top is 0, the bottom of the domain is the plate pressure), Pa.
pub fn pressure_drop(g: &GasSystem, [za, zb]: [f64; 2]) -> f64 {
    let grid = &g.grid;
    let top = grid.lo[2] + grid.n[2] as f64 * grid.h[2];
    let p_at = |z: f64| {
        if z >= top - 1e-12 {
            0.0
        } else if z <= grid.lo[2] + 1e-12 {
            g.plate_pressure()
        } else {
            g.layer_pressure(z)
        }
    };
    p_at(za) - p_at(zb)
}
