//! The ground-truth recorder of a run: particle (and gas) snapshots at the
//! case's snapshot rate, and the run's time series (kinetic energy, bed
//! height [4.19]).
//!
//! Snapshots go to a spool file beside `truth.h5` (`truth.spool`, one
//! length-prefixed record each) as the run goes; `truth.h5` is written in
//! one pass from it when the run ends, so its bytes do not depend on
//! whether the run was interrupted and resumed: a checkpoint holds the
//! spool's length, and a resumed run cuts the spool back to it
//! (`docs/architecture.md`, Checkpoints).

use super::{bed_height, Simulation};
use crate::io::checkpoint::{Checkpoint, Decoder, Encoder};
use crate::io::truth::{GasFields, GasGrid, ParticleFields, TruthWriter};
use crate::sim::Flow;
use crate::V3;
use anyhow::{Context, Result};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Name of the snapshot spool in the run folder.
pub const SPOOL: &str = "truth.spool";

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

/// Where the truth goes: the final file, what its header holds, and the
/// spool of snapshots so far (`len` bytes of whole records).
struct TruthOut {
    path: PathBuf,
    case: String,
    seed: u64,
    resolved_case: String,
    spool_path: PathBuf,
    spool: std::fs::File,
    len: u64,
}

/// What a run records; `truth` is `None` when the case turns it off.
pub struct Recorder {
    truth: Option<TruthOut>,
    pub series: TimeSeries,
    /// Wall time spent writing, s.
    pub io_s: f64,
    /// Simulated time of the last snapshot taken, s.
    last_snapshot_s: Option<f64>,
}

/// Record kinds of the spool.
const PARTICLES: u64 = 0;
const GAS: u64 = 1;

/// A particle record; `x_w` the moisture contents of a wet run.
fn particle_record(t: f64, p: &crate::dem::particles::Particles, x_w: Option<Vec<f64>>) -> Encoder {
    let mut e = Encoder::default();
    e.u64(PARTICLES);
    e.f64(t);
    e.u32s(&p.id);
    e.f64s(&p.radius);
    e.v3s(&p.pos);
    e.v3s(&p.vel);
    e.v3s(&p.omega);
    e.bool(x_w.is_some());
    e.f64s(x_w.as_deref().unwrap_or(&[]));
    e
}

/// The gas record of a snapshot (`None` when the case writes no fields).
fn gas_record(f: &mut Flow, t: f64) -> Option<Encoder> {
    if !f.write_fields {
        return None;
    }
    let (eps, u, p) = f.fields();
    let g = &f.gas.grid;
    let mut e = Encoder::default();
    e.u64(GAS);
    e.f64(t);
    g.n.iter().for_each(|&n| e.u64(n as u64));
    e.arr3s(&[g.h, g.lo]);
    e.raw(&g.blocked.iter().map(|&b| u8::from(b)).collect::<Vec<_>>());
    e.f64s(&eps);
    e.f64s(&u);
    e.f64s(&p);
    Some(e)
}

/// Write one spooled record into the truth file.
fn replay(w: &mut TruthWriter, rec: &[u8]) -> Result<(), String> {
    let mut d = Decoder::new(rec);
    let kind = d.u64()?;
    let t = d.f64()?;
    let err = |e: anyhow::Error| format!("{e:#}");
    match kind {
        PARTICLES => {
            let id = d.u32s()?;
            let radius = d.f64s()?;
            let (position, velocity, angular_velocity): (Vec<V3>, Vec<V3>, Vec<V3>) = (d.v3s()?, d.v3s()?, d.v3s()?);
            let (wet, x_w) = (d.bool()?, d.f64s()?);
            let moisture = wet.then_some(&x_w[..]);
            w.write_particles(
                t,
                &ParticleFields { id: &id, radius: &radius, position: &position, velocity: &velocity, angular_velocity: &angular_velocity, moisture },
            )
            .map_err(err)
        }
        GAS => {
            let cells = [d.u64()? as usize, d.u64()? as usize, d.u64()? as usize];
            let hl = d.arr3s()?;
            let (h, lo) = match hl.as_slice() {
                [h, lo] => (*h, *lo),
                _ => return Err("gas record without cell size and origin".into()),
            };
            let blocked: Vec<bool> = d.raw()?.iter().map(|&b| b != 0).collect();
            let (eps, u, p) = (d.f64s()?, d.f64s()?, d.f64s()?);
            w.write_gas(t, &GasGrid { cells, h, lo, blocked: &blocked }, &GasFields { eps: &eps, u: &u, p: &p }).map_err(err)
        }
        k => Err(format!("unknown record kind {k}")),
    }
}

impl TruthOut {
    fn append(&mut self, rec: &Encoder) -> Result<()> {
        let mut b = Vec::with_capacity(rec.bytes.len() + 8);
        b.extend_from_slice(&(rec.bytes.len() as u64).to_le_bytes());
        b.extend_from_slice(&rec.bytes);
        self.spool.write_all(&b).with_context(|| format!("writing {}", self.spool_path.display()))?;
        self.len += b.len() as u64;
        Ok(())
    }

    /// The truth file from the spool's records, in order.
    fn write_spooled(&self) -> Result<TruthWriter> {
        let mut w = TruthWriter::create(&self.path, &self.case, self.seed, &self.resolved_case)?;
        let f = std::fs::File::open(&self.spool_path).with_context(|| format!("reading {}", self.spool_path.display()))?;
        let mut r = std::io::BufReader::new(f).take(self.len);
        let mut at = 0u64;
        while at < self.len {
            let mut n = [0u8; 8];
            r.read_exact(&mut n)?;
            let mut rec = vec![0u8; u64::from_le_bytes(n) as usize];
            r.read_exact(&mut rec)?;
            replay(&mut w, &rec).map_err(|e| anyhow::anyhow!("{}: record at byte {at}: {e}", self.spool_path.display()))?;
            at += 8 + rec.len() as u64;
        }
        Ok(w)
    }
}

impl Recorder {
    /// Start recording into `path` (`None`: keep the series only), storing
    /// the resolved case (JSON text) inside. The spool starts empty, or,
    /// with `resume`, is kept for [`Checkpoint::restore`] to cut back.
    pub fn create(path: Option<&Path>, case: &str, seed: u64, resolved_case: &str, resume: bool) -> Result<Self> {
        let truth = match path {
            Some(p) => {
                let spool_path = p.with_file_name(SPOOL);
                let mut o = std::fs::OpenOptions::new();
                if resume {
                    o.append(true).create(true);
                } else {
                    o.write(true).create(true).truncate(true);
                }
                let spool = o.open(&spool_path).with_context(|| format!("opening {}", spool_path.display()))?;
                Some(TruthOut { path: p.to_path_buf(), case: case.into(), seed, resolved_case: resolved_case.into(), spool_path, spool, len: 0 })
            }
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

    /// Spool a particle (and gas) snapshot of the current state.
    pub fn snapshot(&mut self, sim: &mut Simulation) -> Result<()> {
        let Some(t) = self.truth.as_mut() else { return Ok(()) };
        let t_io = Instant::now();
        let time = sim.dem.time;
        t.append(&particle_record(time, &sim.dem.p, sim.wet.as_ref().map(|w| w.x_w_all())))?;
        if let Some(rec) = sim.flow.as_mut().and_then(|f| gas_record(f, time)) {
            t.append(&rec)?;
        }
        self.last_snapshot_s = Some(time);
        self.io_s += t_io.elapsed().as_secs_f64();
        Ok(())
    }

    /// Write `truth.h5`: the spooled snapshots, the final one (unless the
    /// last one is of this very state, as when a stop signal ends the loop
    /// at a snapshot time), the series and the pressure-drop series. The
    /// spool stays until the run is complete (the caller removes it with
    /// the checkpoint), so a run killed while finishing can be resumed.
    pub fn finish(&mut self, sim: &mut Simulation) -> Result<()> {
        let Some(out) = self.truth.take() else { return Ok(()) };
        let t_io = Instant::now();
        let mut t = out.write_spooled()?;
        let fresh = self.last_snapshot_s != Some(sim.dem.time);
        let time = sim.dem.time;
        if fresh {
            replay(&mut t, &particle_record(time, &sim.dem.p, sim.wet.as_ref().map(|w| w.x_w_all())).bytes).map_err(anyhow::Error::msg)?;
        }
        t.write_series("time_s", &self.series.t, "s")?;
        t.write_series("kinetic_energy", &self.series.ke, "J")?;
        t.write_series("bed_height", &self.series.h, "m")?;
        if let Some(f) = sim.flow.as_mut() {
            if fresh {
                if let Some(rec) = gas_record(f, time) {
                    replay(&mut t, &rec.bytes).map_err(anyhow::Error::msg)?;
                }
            }
            t.write_series("pressure_time_s", &f.dp_t, "s")?;
            t.write_series("pressure_drop_pa", &f.dp, "Pa")?;
        }
        if let Some(a) = &sim.analysis {
            super::analysis_truth::write(a, t.file())?;
        }
        if let Some(w) = &sim.wet {
            crate::wet::truth::write(w, t.file())?;
        }
        t.finish()?;
        self.io_s += t_io.elapsed().as_secs_f64();
        Ok(())
    }

    /// Drop the spool (a failed run).
    pub fn abandon(&mut self) {
        if let Some(t) = self.truth.take() {
            let _ = std::fs::remove_file(&t.spool_path);
        }
    }
}

/// The recorder's checkpoint section: the series, the last snapshot time
/// and the length of the spool at the checkpoint.
impl Checkpoint for Recorder {
    fn section(&self) -> String {
        "recorder".into()
    }

    fn save(&self, out: &mut Encoder) {
        out.f64s(&self.series.t);
        out.f64s(&self.series.ke);
        out.f64s(&self.series.h);
        out.bool(self.last_snapshot_s.is_some());
        out.f64(self.last_snapshot_s.unwrap_or(0.0));
        out.bool(self.truth.is_some());
        out.u64(self.truth.as_ref().map_or(0, |t| t.len));
    }

    fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
        self.series = TimeSeries { t: d.f64s()?, ke: d.f64s()?, h: d.f64s()? };
        let some = d.bool()?;
        let last = d.f64()?;
        self.last_snapshot_s = some.then_some(last);
        if d.bool()? != self.truth.is_some() {
            return Err("truth recording on in the checkpoint and off in the case, or the other way".into());
        }
        let len = d.u64()?;
        if let Some(t) = self.truth.as_mut() {
            let have = t.spool.metadata().map_err(|e| format!("{}: {e}", t.spool_path.display()))?.len();
            if have < len {
                return Err(format!("{} holds {have} bytes, the checkpoint needs {len}", t.spool_path.display()));
            }
            t.spool.set_len(len).map_err(|e| format!("{}: {e}", t.spool_path.display()))?;
            t.len = len;
        }
        Ok(())
    }
}
