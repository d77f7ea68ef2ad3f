//! `spoutlab bench CASE --coupled`: the coupled flow step (mapping, gas,
//! interpolation, DEM sub-steps) on a case with `[gas]`, per thread count,
//! with each stage's cost per particle-step or per cell-step, so a change to
//! one stage can be judged on its own.

use crate::config::load_case;
use crate::dem;
use crate::error::InputError;
use crate::runtime::clock::process_cpu_s;
use crate::sim::state::{load_state, save_state};
use crate::sim::Flow;
use anyhow::Result;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// One measurement of the coupled step (all times wall unless named CPU).
#[derive(Debug, Clone, Serialize)]
pub struct CoupledRow {
    pub threads: usize,
    pub particles: usize,
    pub cells: usize,
    pub flow_steps: u64,
    pub substeps: u64,
    pub simulated_s: f64,
    pub wall_s: f64,
    pub cpu_s: f64,
    /// Simulated seconds per wall minute.
    pub simulated_s_per_wall_min: f64,
    /// DEM particle-steps (particles x collision steps) per wall second of
    /// the whole coupled step.
    pub particle_steps_per_s: f64,
    /// DEM sub-steps, ns per particle-step; of which neighbour-list rebuilds.
    pub dem_ns_per_particle_step: f64,
    pub dem_rebuild_ns_per_particle_step: f64,
    /// Mapping and interpolation, ns per particle and flow step.
    pub coupling_ns_per_particle_flow_step: f64,
    /// Gas step, ns per cell-step, and its phases: momentum predictor,
    /// pressure assembly, pressure solve, correction.
    pub gas_ns_per_cell_step: f64,
    pub gas_phase_ns_per_cell_step: [f64; 4],
    /// Wall share of the stages: dem, gas, coupling.
    pub share_dem_gas_coupling: [f64; 3],
    pub pressure_iterations_mean: f64,
}

/// Where the timed bed comes from and where its state goes: `from` a saved
/// particle state (instead of the case's placement), `save` the state after
/// the warm-up.
#[derive(Debug, Clone, Copy, Default)]
pub struct BenchState<'a> {
    pub from: Option<&'a Path>,
    pub save: Option<&'a Path>,
}

/// Run `warmup` then `steps` flow steps of the case on `threads` workers,
/// the particles placed by the case or loaded from `state.from` (before the
/// gas is built, so that its porosity is the loaded bed's).
pub fn bench_one(path: &Path, set: &[String], steps: u64, warmup: u64, threads: usize, state: BenchState) -> Result<CoupledRow> {
    let case = load_case(path, set)?;
    let g = case.gas.as_ref().ok_or_else(|| InputError::new(path, "gas", "the case has no [gas] section (bench --coupled needs one)"))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    pool.install(|| {
        let mut sim = dem::build(path, &case)?;
        if let Some(f) = state.from {
            load_state(f, &mut sim)?;
        }
        let mut flow = Flow::build(path, &case, g, &sim)?;
        for _ in 0..warmup {
            flow.flow_step(&mut sim)?;
        }
        if let Some(s) = state.save {
            save_state(s, &sim)?;
        }
        let (times0, it0, steps0) = (flow.times, flow.report.pressure_iterations_mean * flow.report.flow_steps as f64, flow.report.flow_steps);
        let rebuild0 = sim.stats.rebuild_s;
        let mut phase = [0.0f64; 4];
        let c0 = process_cpu_s();
        let t0 = Instant::now();
        for _ in 0..steps {
            let st = flow.flow_step(&mut sim)?;
            for k in 0..4 {
                phase[k] += st.phase_s[k];
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        let cpu = process_cpu_s() - c0;
        let np = sim.p.len() as f64;
        let nc = flow.gas.grid.ncell() as f64;
        let n = steps.max(1) as f64;
        let psteps = np * n * flow.substeps as f64;
        let (dem_s, gas_s, cpl_s) = (flow.times.dem - times0.dem, flow.times.gas - times0.gas, flow.times.coupling - times0.coupling);
        let sim_s = n * flow.gas.par.dt;
        let its = flow.report.pressure_iterations_mean * flow.report.flow_steps as f64 - it0;
        let tot = (dem_s + gas_s + cpl_s).max(1e-300);
        Ok(CoupledRow {
            threads,
            particles: sim.p.len(),
            cells: flow.gas.grid.ncell(),
            flow_steps: steps,
            substeps: flow.substeps,
            simulated_s: sim_s,
            wall_s: wall,
            cpu_s: cpu,
            simulated_s_per_wall_min: 60.0 * sim_s / wall,
            particle_steps_per_s: psteps / wall,
            dem_ns_per_particle_step: 1e9 * dem_s / psteps,
            dem_rebuild_ns_per_particle_step: 1e9 * (sim.stats.rebuild_s - rebuild0) / psteps,
            coupling_ns_per_particle_flow_step: 1e9 * cpl_s / (np * n),
            gas_ns_per_cell_step: 1e9 * gas_s / (nc * n),
            gas_phase_ns_per_cell_step: phase.map(|s| 1e9 * s / (nc * n)),
            share_dem_gas_coupling: [dem_s / tot, gas_s / tot, cpl_s / tot],
            pressure_iterations_mean: its / (flow.report.flow_steps - steps0).max(1) as f64,
        })
    })
}

/// The command: one row per thread count, printed and optionally written
/// as JSON.
pub fn bench_cli(path: &Path, set: &[String], steps: u64, warmup: u64, threads: &[usize], out: Option<&Path>, state: BenchState) -> Result<()> {
    let mut rows = Vec::new();
    for &t in threads {
        let r = bench_one(path, set, steps, warmup, t, state)?;
        println!(
            "{} thread(s): {} particles, {} cells, {} flow steps x {} sub-steps ({:.3} s simulated) in {:.2} s wall, {:.2} s CPU: {:.3} simulated s per wall minute, {:.3e} particle-steps/s",
            r.threads, r.particles, r.cells, r.flow_steps, r.substeps, r.simulated_s, r.wall_s, r.cpu_s, r.simulated_s_per_wall_min, r.particle_steps_per_s
        );
        let ph = r.gas_phase_ns_per_cell_step;
        println!(
            "  dem {:.1} ns/particle-step (rebuilds {:.1}); coupling {:.1} ns/particle per flow step; gas {:.1} ns/cell-step (momentum {:.1}, assembly {:.1}, solve {:.1}, correction {:.1}; {:.1} CG iterations); wall shares dem/gas/coupling {:.0}/{:.0}/{:.0}%",
            r.dem_ns_per_particle_step,
            r.dem_rebuild_ns_per_particle_step,
            r.coupling_ns_per_particle_flow_step,
            r.gas_ns_per_cell_step,
            ph[0],
            ph[1],
            ph[2],
            ph[3],
            r.pressure_iterations_mean,
            100.0 * r.share_dem_gas_coupling[0],
            100.0 * r.share_dem_gas_coupling[1],
            100.0 * r.share_dem_gas_coupling[2]
        );
        rows.push(r);
    }
    if let Some(o) = out {
        crate::io::atomic::write_atomic(o, serde_json::to_string_pretty(&rows)?.as_bytes())?;
    }
    Ok(())
}
