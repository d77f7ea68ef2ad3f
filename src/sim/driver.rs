//! The time loop of a run: advance the simulation in blocks between events
//! (series points, truth snapshots, each observer's samples), all at whole
//! collision steps; with gas every interval is rounded up to whole flow
//! steps.

use super::{Observer, Recorder, SampleContext, Simulation};
use anyhow::Result;
use std::time::Instant;

/// Series points per run (at most).
const SERIES_POINTS: u64 = 500;
/// Largest block of collision steps between progress reports.
const BLOCK: u64 = 200;

/// Wall time of the loop's parts, s.
#[derive(Debug, Clone, Default)]
pub struct LoopTimes {
    /// Advancing the simulation (DEM, or the whole coupled step).
    pub advance_s: f64,
    /// Sampling each observer, in the order given.
    pub observers_s: Vec<f64>,
    /// The stop signal that ended the loop early (after a whole block of
    /// steps), if one arrived ([`crate::runtime::signals`]).
    pub interrupted: Option<i32>,
}

/// Step `sim` to `end_s` (s): a snapshot at the start and every
/// `snapshot_every_s` after it (when that is positive), series points, and
/// each observer at multiples of its interval (also at t = 0). `progress`
/// gets the simulated time after every block. A stop signal ends the loop
/// after the block in progress (`LoopTimes::interrupted`).
pub fn run(
    sim: &mut Simulation,
    end_s: f64,
    snapshot_every_s: f64,
    recorder: &mut Recorder,
    observers: &mut [&mut dyn Observer],
    progress: &mut dyn FnMut(f64),
) -> Result<LoopTimes> {
    let dt = sim.dem.dt;
    let k = sim.granularity();
    let up = |e: u64| if e == 0 { 0 } else { e.div_ceil(k) * k };
    let total = up((end_s / dt).round() as u64);
    let snap_every = up(if snapshot_every_s > 0.0 { ((snapshot_every_s / dt).round() as u64).max(1) } else { 0 });
    let series_every = up((total / SERIES_POINTS).max(1));
    let next_multiple = |s: u64, every: u64| s.checked_div(every).map_or(u64::MAX, |q| (q + 1) * every);
    let obs_every: Vec<u64> = observers.iter().map(|o| up(((o.sample_interval_s() / dt).round() as u64).max(1))).collect();
    let mut times = LoopTimes { advance_s: 0.0, observers_s: vec![0.0; observers.len()], interrupted: None };

    recorder.sample_series(sim);
    if snap_every > 0 {
        recorder.snapshot(sim)?;
    }
    sample_due(observers, &obs_every, &mut times.observers_s, 0, sim)?;
    let mut s = 0u64;
    while s < total {
        let mut next = total.min(s + up(BLOCK)).min(next_multiple(s, series_every)).min(next_multiple(s, snap_every));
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
        if let Some(sig) = crate::runtime::signals::requested() {
            times.interrupted = Some(sig);
            break;
        }
    }
    Ok(times)
}

/// Sample every observer whose interval divides step `s`.
fn sample_due(observers: &mut [&mut dyn Observer], every: &[u64], spent: &mut [f64], s: u64, sim: &Simulation) -> Result<()> {
    for (k, o) in observers.iter_mut().enumerate() {
        if s.is_multiple_of(every[k]) {
            let t = Instant::now();
            o.sample(&SampleContext { time_s: sim.dem.time, particles: &sim.dem.p })?;
            spent[k] += t.elapsed().as_secs_f64();
        }
    }
    Ok(())
}
