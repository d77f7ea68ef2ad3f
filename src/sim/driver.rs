//! The time loop of a run: advance the simulation in blocks between events
//! (series points, truth snapshots, each observer's samples, checkpoints),
//! all at whole collision steps; with gas every interval is rounded up to
//! whole flow steps. A checkpoint (`docs/architecture.md`, Checkpoints)
//! holds the step reached, so a resumed loop meets exactly the same events.

use super::{Observer, Recorder, SampleContext, Simulation};
use crate::error::InputError;
use crate::io::checkpoint::{Checkpoint, Decoder, Encoder, Sections};
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Series points per run (at most).
const SERIES_POINTS: u64 = 500;
/// Largest block of collision steps between progress reports.
const BLOCK: u64 = 200;
/// Test hook: abort the process (as SIGKILL would end it) after the first
/// block that reaches this collision step, right after any checkpoint due.
pub const ABORT_ENV: &str = "SPOUTLAB_TEST_ABORT_AT_STEP";
/// Name of the checkpoint section of the loop itself.
const LOOP: &str = "run";

/// Wall time of the loop's parts, s.
#[derive(Debug, Clone, Default)]
pub struct LoopTimes {
    /// Advancing the simulation (DEM, or the whole coupled step).
    pub advance_s: f64,
    /// Sampling each observer, in the order given.
    pub observers_s: Vec<f64>,
    /// Writing checkpoints.
    pub checkpoint_s: f64,
    /// Checkpoints written and the size of the last one, bytes.
    pub checkpoints: u64,
    pub checkpoint_bytes: u64,
    /// The stop signal that ended the loop early (after a whole block of
    /// steps), if one arrived ([`crate::runtime::signals`]).
    pub interrupted: Option<i32>,
}

/// What ties a checkpoint to its run: a hash of the resolved case (its
/// JSON text) and the seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunKey {
    pub case_hash: u64,
    pub seed: u64,
}

impl RunKey {
    /// The key of a resolved case (JSON text) and seed: 64-bit FNV-1a of the text.
    pub fn of(resolved_case: &str, seed: u64) -> Self {
        let case_hash = resolved_case.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
        RunKey { case_hash, seed }
    }
}

/// The checkpoints of a run: the file, the interval in simulated seconds
/// (0: only when a stop signal arrives), and, for a resumed run, the step
/// the checkpoint reached (its events are already done).
#[derive(Debug, Clone)]
pub struct Checkpoints {
    pub path: PathBuf,
    pub every_s: f64,
    pub key: RunKey,
    pub resume_at: Option<u64>,
}

/// The step a checkpoint reached, after checking it belongs to this run
/// (`key`); refused as bad input naming the file otherwise.
pub fn resume_step(sections: &Sections, file: &Path, key: RunKey) -> Result<u64, InputError> {
    let bad = |p: String| InputError::new(file, LOOP, p);
    let mut d = Decoder::new(sections.get(LOOP).ok_or_else(|| bad("section missing from the checkpoint".into()))?);
    let (hash, seed, step) = (d.u64().map_err(bad)?, d.u64().map_err(bad)?, d.u64().map_err(bad)?);
    if seed != key.seed {
        return Err(bad(format!("written by a run with seed {seed}, this one has seed {}; resume with the same case, --set and --seed", key.seed)));
    }
    if hash != key.case_hash {
        return Err(bad("written by a run of another case (the resolved case differs); resume with the same case, --set, --seed and --until".into()));
    }
    Ok(step)
}

/// Write the checkpoint of step `s`: the loop's own section, every stage,
/// the recorder, every observer.
fn write_checkpoint(plan: &Checkpoints, s: u64, sim: &Simulation, recorder: &Recorder, observers: &[&mut dyn Observer], times: &mut LoopTimes) -> Result<()> {
    let t0 = Instant::now();
    let mut stages: Vec<&dyn Checkpoint> = sim.stages();
    stages.push(recorder);
    for o in observers {
        let c: &dyn Checkpoint = &**o;
        stages.push(c);
    }
    let mut sections = Sections::of(&stages);
    let mut e = Encoder::default();
    e.u64(plan.key.case_hash);
    e.u64(plan.key.seed);
    e.u64(s);
    sections.insert(LOOP, e.bytes);
    let bytes = sections.to_bytes();
    crate::io::atomic::write_atomic(&plan.path, &bytes)?;
    times.checkpoint_s += t0.elapsed().as_secs_f64();
    times.checkpoints += 1;
    times.checkpoint_bytes = bytes.len() as u64;
    Ok(())
}

/// The collision step of the test hook [`ABORT_ENV`], if set.
fn abort_step() -> Option<u64> {
    std::env::var(ABORT_ENV).ok().and_then(|v| v.parse().ok())
}

/// Step `sim` to `end_s` (s): a snapshot at the start and every
/// `snapshot_every_s` after it (when that is positive), series points, and
/// each observer at multiples of its interval (also at t = 0); a
/// checkpoint every `plan.every_s`, at the end of the loop and when a stop
/// signal arrives. A resumed loop (`plan.resume_at`) starts at the saved
/// step without repeating its events. `progress` gets the simulated time
/// after every block. A stop signal ends the loop after the block in
/// progress (`LoopTimes::interrupted`).
pub fn run(
    sim: &mut Simulation,
    end_s: f64,
    snapshot_every_s: f64,
    recorder: &mut Recorder,
    observers: &mut [&mut dyn Observer],
    plan: Option<&Checkpoints>,
    progress: &mut dyn FnMut(f64),
) -> Result<LoopTimes> {
    let dt = sim.dem.dt;
    let k = sim.granularity();
    let up = |e: u64| if e == 0 { 0 } else { e.div_ceil(k) * k };
    let steps_of = |t: f64| if t > 0.0 { ((t / dt).round() as u64).max(1) } else { 0 };
    let total = up((end_s / dt).round() as u64);
    let snap_every = up(steps_of(snapshot_every_s));
    let series_every = up((total / SERIES_POINTS).max(1));
    let ckpt_every = plan.map_or(0, |p| up(steps_of(p.every_s)));
    let next_multiple = |s: u64, every: u64| s.checked_div(every).map_or(u64::MAX, |q| (q + 1) * every);
    let obs_every: Vec<u64> = observers.iter().map(|o| up(((o.sample_interval_s() / dt).round() as u64).max(1))).collect();
    let mut times = LoopTimes { observers_s: vec![0.0; observers.len()], ..Default::default() };
    let abort_at = abort_step();

    let mut s = match plan.and_then(|p| p.resume_at) {
        Some(s0) => s0,
        None => {
            recorder.sample_series(sim);
            if snap_every > 0 {
                recorder.snapshot(sim)?;
            }
            sample_due(observers, &obs_every, &mut times.observers_s, 0, sim)?;
            0
        }
    };
    while s < total {
        let mut next = total.min(s + up(BLOCK)).min(next_multiple(s, series_every)).min(next_multiple(s, snap_every)).min(next_multiple(s, ckpt_every));
        for &e in &obs_every {
            next = next.min(next_multiple(s, e));
        }
        let t0 = Instant::now();
        sim.advance(next - s)?;
        times.advance_s += t0.elapsed().as_secs_f64();
        s = next;
        if s.is_multiple_of(series_every) {
            recorder.sample_series(sim);
        }
        if snap_every > 0 && s.is_multiple_of(snap_every) && s < total {
            recorder.snapshot(sim)?;
        }
        sample_due(observers, &obs_every, &mut times.observers_s, s, sim)?;
        progress(sim.time());
        let signal = crate::runtime::signals::requested();
        if let Some(p) = plan {
            let due = (ckpt_every > 0 && (s.is_multiple_of(ckpt_every) || s == total)) || signal.is_some();
            if due {
                write_checkpoint(p, s, sim, recorder, observers, &mut times)?;
            }
        }
        if abort_at.is_some_and(|a| s >= a) {
            std::process::abort();
        }
        if let Some(sig) = signal {
            times.interrupted = Some(sig);
            break;
        }
    }
    Ok(times)
}

/// Sample every observer whose interval divides step `s`.
fn sample_due(observers: &mut [&mut dyn Observer], every: &[u64], spent: &mut [f64], s: u64, sim: &Simulation) -> Result<()> {
    let due = every.iter().any(|e| s.is_multiple_of(*e));
    let wetness = if due { sim.wet.as_ref().map(super::Wetness::of) } else { None };
    for (k, o) in observers.iter_mut().enumerate() {
        if s.is_multiple_of(every[k]) {
            let t = Instant::now();
            o.sample(&SampleContext { time_s: sim.dem.time, particles: &sim.dem.p, wetness: wetness.as_ref() })?;
            spent[k] += t.elapsed().as_secs_f64();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_checkpoint_of_another_case_or_seed_is_refused() {
        let key = RunKey::of("{\"name\": \"a\"}", 7);
        let mut e = Encoder::default();
        [key.case_hash, key.seed, 1234].iter().for_each(|&v| e.u64(v));
        let mut s = Sections::default();
        s.insert(LOOP, e.bytes);
        let f = Path::new("d/checkpoint.bin");
        assert_eq!(resume_step(&s, f, key).unwrap(), 1234);
        let e = resume_step(&s, f, RunKey::of("{\"name\": \"b\"}", 7)).unwrap_err().to_string();
        assert!(e.starts_with("d/checkpoint.bin: run: ") && e.contains("another case"), "{e}");
        let e = resume_step(&s, f, RunKey { seed: 8, ..key }).unwrap_err().to_string();
        assert!(e.contains("seed 7") && e.contains("seed 8"), "{e}");
        assert!(resume_step(&Sections::default(), f, key).unwrap_err().to_string().contains("section missing"));
    }
}
