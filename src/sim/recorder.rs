//! The ground-truth recorder of a run: particle (and gas) snapshots in
//! `truth.h5` at the case's snapshot rate, and the run's time series
//! (kinetic energy, bed height [4.19]) written when the run ends.

use super::{bed_height, Simulation};
use crate::io::truth::{GasFields, GasGrid, ParticleFields, TruthWriter};
use crate::sim::Flow;
use anyhow::Result;
use std::path::Path;
use std::time::Instant;

/// Time series sampled during the run.
#[derive(Debug, Clone, Default)]
pub struct TimeSeries {
    /// s
    pub t: Vec<f64>,
    /// Kinetic energy (translational + rotational), J.
    pub ke: Vec<f64>,
    /// Mean particle height, m.
    pub h: Vec<f64>,
}

/// What a run records; `truth` is `None` when the case turns it off.
pub struct Recorder {
    truth: Option<TruthWriter>,
    pub series: TimeSeries,
    /// Wall time spent writing, s.
    pub io_s: f64,
    /// Simulated time of the last snapshot written, s.
    last_snapshot_s: Option<f64>,
}

fn fields(p: &crate::dem::particles::Particles) -> ParticleFields<'_> {
    ParticleFields { id: &p.id, radius: &p.radius, position: &p.pos, velocity: &p.vel, angular_velocity: &p.omega }
}

/// One gas snapshot (when the case writes fields).
fn write_gas_snapshot(f: &mut Flow, t: &mut TruthWriter, time: f64) -> Result<()> {
    if !f.write_fields {
        return Ok(());
    }
    let (eps, u, p) = f.fields();
    let g = &f.gas.grid;
    t.write_gas(time, &GasGrid { cells: g.n, h: g.h, lo: g.lo, blocked: &g.blocked }, &GasFields { eps: &eps, u: &u, p: &p })
}

impl Recorder {
    /// Start recording into `path` (`None`: keep the series only), storing
    /// the resolved case (JSON text) inside.
    pub fn create(path: Option<&Path>, case: &str, seed: u64, resolved_case: &str) -> Result<Self> {
        let truth = match path {
            Some(p) => Some(TruthWriter::create(p, case, seed, resolved_case)?),
            None => None,
        };
        Ok(Recorder { truth, series: TimeSeries::default(), io_s: 0.0, last_snapshot_s: None })
    }

    /// Append a point to the time series.
    pub fn sample_series(&mut self, sim: &Simulation) {
        self.series.t.push(sim.time());
        self.series.ke.push(sim.dem.p.kinetic_energy());
        self.series.h.push(bed_height(&sim.dem));
    }

    /// Write a particle (and gas) snapshot of the current state.
    pub fn snapshot(&mut self, sim: &mut Simulation) -> Result<()> {
        let Some(t) = self.truth.as_mut() else { return Ok(()) };
        let t_io = Instant::now();
        t.write_particles(sim.dem.time, &fields(&sim.dem.p))?;
        if let Some(f) = sim.flow.as_mut() {
            write_gas_snapshot(f, t, sim.dem.time)?;
        }
        self.last_snapshot_s = Some(sim.dem.time);
        self.io_s += t_io.elapsed().as_secs_f64();
        Ok(())
    }

    /// The final snapshot (unless the last one is of this very state, as
    /// when a stop signal ends the loop at a snapshot time), the series and
    /// the pressure-drop series; the file moves to its final name.
    pub fn finish(&mut self, sim: &mut Simulation) -> Result<()> {
        let Some(mut t) = self.truth.take() else { return Ok(()) };
        let fresh = self.last_snapshot_s != Some(sim.dem.time);
        if fresh {
            t.write_particles(sim.dem.time, &fields(&sim.dem.p))?;
        }
        t.write_series("time_s", &self.series.t, "s")?;
        t.write_series("kinetic_energy", &self.series.ke, "J")?;
        t.write_series("bed_height", &self.series.h, "m")?;
        if let Some(f) = sim.flow.as_mut() {
            if fresh {
                write_gas_snapshot(f, &mut t, sim.dem.time)?;
            }
            t.write_series("pressure_time_s", &f.dp_t, "s")?;
            t.write_series("pressure_drop_pa", &f.dp, "Pa")?;
        }
        if let Some(a) = &sim.analysis {
            super::analysis_truth::write(a, t.file())?;
        }
        t.finish()
    }

    /// Drop the unfinished file (a failed run).
    pub fn abandon(&mut self) {
        if let Some(t) = self.truth.take() {
            t.abandon();
        }
    }
}
