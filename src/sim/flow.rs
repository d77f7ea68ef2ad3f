//! The gas phase and its coupling to the particles, advanced one flow step
//! at a time (`docs/model.md`, section Flow step): map the particles to the
//! grid, solve the gas for dt_flow, interpolate back, sub-cycle the DEM
//! dt_flow / dt_coll collision steps. Keeps the gas statistics of the run
//! and the pressure-drop series.

use crate::config::gas::{substeps, DragChoice, GasCase};
use crate::config::Case;
use crate::coupling::{kernel, Coupling, FlowHook};
use crate::dem::DemSystem;
use crate::error::{InputError, NumericalError};
use crate::gas::solver::StepStats;
use crate::gas::GasSystem;
use crate::runtime::clock::process_cpu_s;
use crate::sim::stages::StageTimes;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

mod checkpoint;

/// Running statistics of the gas stage (report.json "gas").
#[derive(Debug, Clone, Default, Serialize)]
pub struct GasReport {
    pub cells: [usize; 3],
    pub cell_size_m: [f64; 3],
    pub dt_flow_s: f64,
    pub substeps: u64,
    pub flow_steps: u64,
    pub pressure_solver: String,
    pub pressure_tol: f64,
    pub pressure_iterations_mean: f64,
    pub pressure_iterations_max: usize,
    pub pressure_residual_max: f64,
    pub pressure_residual_mean: f64,
    pub momentum_sweeps_max: usize,
    pub max_cfl: f64,
    /// Gas mass that entered / left (kg) and the change of the stored mass.
    pub mass_in_kg: f64,
    pub mass_out_kg: f64,
    pub mass_stored_change_kg: f64,
    /// (out - in + stored change) / in: discrete mass balance error.
    pub mass_balance_error: f64,
    /// Time-averaged pressure drop and its RMS after the start-up (first
    /// 10% of the run or 2 s, whichever is shorter), Pa.
    pub pressure_drop_mean_pa: f64,
    pub pressure_drop_rms_pa: f64,
    pub pressure_drop_heights_m: [f64; 2],
    pub drag: String,
    /// CPU time (user + sys, all threads) per stage, s: gas, coupling, dem.
    pub cpu_gas_s: f64,
    pub cpu_coupling_s: f64,
    pub cpu_dem_s: f64,
    /// The windbox (`[gas.windbox]`): pressure and split of the gas.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub windbox: Option<crate::gas::windbox::WindboxReport>,
}

/// The solver's name as written in the case file ("mgpcg_rb", ...).
fn solver_name(s: crate::config::gas::PressureSolverChoice) -> String {
    serde_json::to_value(s).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_else(|| format!("{s:?}").to_lowercase())
}

/// The gas stage of a coupled run.
pub struct Flow {
    pub gas: GasSystem,
    pub coupling: Coupling,
    /// Collision steps per flow step.
    pub substeps: u64,
    /// Do not move the particles (frozen bed): the DEM sub-steps are skipped.
    pub frozen: bool,
    /// Write gas fields at each particle snapshot.
    pub write_fields: bool,
    pub times: StageTimes,
    pub report: GasReport,
    /// Pressure-drop series: time (s) and p(z_a) - p(z_b) (Pa).
    pub dp_t: Vec<f64>,
    pub dp: Vec<f64>,
    pub dp_heights: [f64; 2],
    /// The windbox feeding the plate (`[gas.windbox]`).
    pub windbox: Option<crate::gas::windbox::Windbox>,
    dp_every: u64,
    iter_sum: u64,
    resid_sum: f64,
    mass0: f64,
}

impl Flow {
    /// Build the gas stage of a validated case around its DEM system: the
    /// gas checks that need the grid and the kernel run here.
    pub fn build(path: &Path, case: &Case, g: &GasCase, dem: &DemSystem) -> Result<Self, InputError> {
        kernel::check_footprint(path, case, g)?;
        let gas = crate::gas::build::build(path, case, g)?;
        let k = substeps(g.dt_flow_s, case.time.dt_coll_s).ok_or_else(|| InputError::new(path, "gas.dt_flow_s", "not a whole multiple of time.dt_coll_s"))?;
        let grid = &gas.grid;
        let top = grid.lo[2] + grid.n[2] as f64 * grid.h[2];
        let dp_heights = g.pressure_drop_heights_m.unwrap_or([grid.lo[2], top]);
        let dp_every = ((g.pressure_every_s / g.dt_flow_s).round() as u64).max(1);
        let mut s = Self::new(gas, g.drag, g.kernel_radii, k);
        s.dp_heights = dp_heights;
        s.dp_every = dp_every;
        s.write_fields = g.write_fields;
        s.report.pressure_solver = solver_name(g.pressure_solver);
        s.map_porosity(dem);
        s.windbox = crate::gas::windbox::Windbox::build(path, g, &s.gas)?;
        // Start from the mapped bed (no d(eps)/dt transient in the first step).
        let eps: Vec<f64> = s.gas.eps.clone();
        s.gas.eps_old.copy_from_slice(&eps);
        s.mass0 = s.stored_mass();
        Ok(s)
    }

    /// A gas stage around an existing gas system (tests, sweeps).
    pub fn new(gas: GasSystem, law: DragChoice, kernel_radii: f64, substeps: u64) -> Self {
        let nc = gas.grid.ncell();
        let report = GasReport {
            cells: gas.grid.n,
            cell_size_m: gas.grid.h,
            dt_flow_s: gas.par.dt,
            substeps,
            pressure_tol: gas.par.tol,
            drag: format!("{law:?}"),
            pressure_solver: solver_name(gas.par.solver),
            ..Default::default()
        };
        let top = gas.grid.lo[2] + gas.grid.n[2] as f64 * gas.grid.h[2];
        let lo = gas.grid.lo[2];
        Flow {
            coupling: Coupling::new(law, kernel_radii, nc),
            substeps,
            frozen: false,
            write_fields: true,
            times: StageTimes::default(),
            report,
            dp_t: Vec::new(),
            dp: Vec::new(),
            dp_heights: [lo, top],
            windbox: None,
            dp_every: 1,
            iter_sum: 0,
            resid_sum: 0.0,
            mass0: 0.0,
            gas,
        }
    }

    /// Gas mass in the domain, kg.
    pub fn stored_mass(&self) -> f64 {
        let g = &self.gas.grid;
        let v = g.cell_volume();
        (0..g.ncell()).filter(|&c| !g.blocked[c]).map(|c| v * self.gas.eps[c] * self.gas.rho[c]).sum()
    }

    /// Kernels, mapped solids volume and porosity at the particles' positions.
    pub fn map_porosity(&mut self, dem: &DemSystem) {
        self.coupling.map_porosity(&mut self.gas, dem);
    }

    /// Set every open bottom face (non-zero inflow) to the superficial
    /// velocity `u`, m/s: a uniform distributor's flow changed during a run.
    pub fn set_bottom_inflow(&mut self, u: f64) {
        for v in self.gas.grid.inflow[2].iter_mut() {
            if *v != 0.0 {
                *v = u;
            }
        }
    }

    /// One flow step: map, gas, interpolate, sub-cycle the particles.
    pub fn flow_step(&mut self, dem: &mut DemSystem) -> Result<StepStats, NumericalError> {
        self.flow_step_with(dem, None)
    }

    /// [`Self::flow_step`] with a stage that also exchanges with the gas
    /// (droplets, [`FlowHook`]).
    pub fn flow_step_with(&mut self, dem: &mut DemSystem, mut hook: Option<&mut dyn FlowHook>) -> Result<StepStats, NumericalError> {
        let c0 = process_cpu_s();
        let t0 = Instant::now();
        let has_p = !dem.p.is_empty();
        if let Some(h) = hook.as_deref_mut() {
            h.before_map(&mut self.gas, &mut self.coupling);
        }
        if has_p {
            self.coupling.map_porosity(&mut self.gas, dem);
            self.coupling.map_drag(&mut self.gas, dem);
            if let Some(h) = hook.as_deref_mut() {
                h.add_sink(&mut self.gas);
            }
        } else {
            let eps = self.gas.eps.clone();
            self.gas.set_porosity(&eps);
        }
        let t1 = Instant::now();
        let c1 = process_cpu_s();
        if let Some(w) = self.windbox.as_mut() {
            let dt = self.gas.par.dt;
            w.step(&mut self.gas, dt);
        }
        let st = self.gas.step()?;
        let c2 = process_cpu_s();
        let t2 = Instant::now();
        if has_p {
            self.coupling.interpolate_back(&mut self.gas, dem);
        }
        let t3 = Instant::now();
        let c3 = process_cpu_s();
        if has_p && !self.frozen {
            for _ in 0..self.substeps {
                dem.step()?;
            }
        } else {
            // Keep the clocks together when the particles do not move.
            dem.time += self.substeps as f64 * dem.dt;
        }
        if let Some(h) = hook {
            h.after_step(&mut self.gas, &self.coupling, dem)?;
        }
        let t4 = Instant::now();
        let c4 = process_cpu_s();
        self.report.cpu_coupling_s += (c1 - c0) + (c3 - c2);
        self.report.cpu_gas_s += c2 - c1;
        self.report.cpu_dem_s += c4 - c3;
        self.times.coupling += (t1 - t0).as_secs_f64() + (t3 - t2).as_secs_f64();
        self.times.gas += (t2 - t1).as_secs_f64();
        self.times.dem += (t4 - t3).as_secs_f64();
        self.record(&st);
        Ok(st)
    }

    fn record(&mut self, st: &StepStats) {
        let r = &mut self.report;
        let dt = self.gas.par.dt;
        r.flow_steps += 1;
        self.iter_sum += st.solve.iterations as u64;
        self.resid_sum += st.solve.rel_residual;
        r.pressure_iterations_max = r.pressure_iterations_max.max(st.solve.iterations);
        r.pressure_residual_max = r.pressure_residual_max.max(st.solve.rel_residual);
        r.pressure_iterations_mean = self.iter_sum as f64 / r.flow_steps as f64;
        r.pressure_residual_mean = self.resid_sum / r.flow_steps as f64;
        r.momentum_sweeps_max = r.momentum_sweeps_max.max(st.sweeps);
        r.max_cfl = r.max_cfl.max(st.cfl);
        r.mass_out_kg += st.mass_out * dt;
        r.mass_stored_change_kg = st.mass - self.mass0;
        match &self.windbox {
            Some(w) => {
                r.mass_in_kg = w.fed_kg;
                r.mass_stored_change_kg += w.stored_mass() - w.mass0_kg;
            }
            None => r.mass_in_kg += st.mass_in * dt,
        }
        r.mass_balance_error = if r.mass_in_kg > 0.0 { (r.mass_out_kg - r.mass_in_kg + r.mass_stored_change_kg) / r.mass_in_kg } else { 0.0 };
        if self.gas.steps.is_multiple_of(self.dp_every) {
            self.dp_t.push(self.gas.time);
            self.dp.push(self.pressure_drop());
        }
    }

    /// p(z_a) - p(z_b) with layer-averaged pressures; the outlet (top) is 0
    /// and a height at the bottom means the plate ([`GasSystem::plate_pressure`]).
    pub fn pressure_drop(&self) -> f64 {
        let g = &self.gas.grid;
        let top = g.lo[2] + g.n[2] as f64 * g.h[2];
        let p_at = |z: f64| {
            if z >= top - 1e-12 {
                0.0
            } else if z <= g.lo[2] + 1e-12 {
                self.gas.plate_pressure()
            } else {
                self.gas.layer_pressure(z)
            }
        };
        p_at(self.dp_heights[0]) - p_at(self.dp_heights[1])
    }

    /// Fill the time-averaged pressure-drop statistics of the report.
    pub fn finish_report(&mut self) -> GasReport {
        let n = self.dp.len();
        let t_end = self.dp_t.last().copied().unwrap_or(0.0);
        let t_skip = (0.1 * t_end).min(2.0);
        let vals: Vec<f64> = self.dp_t.iter().zip(&self.dp).filter(|(t, _)| **t >= t_skip).map(|(_, v)| *v).collect();
        if n > 0 && !vals.is_empty() {
            let m = vals.iter().sum::<f64>() / vals.len() as f64;
            let rms = (vals.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / vals.len() as f64).sqrt();
            self.report.pressure_drop_mean_pa = m;
            self.report.pressure_drop_rms_pa = rms;
        }
        self.report.pressure_drop_heights_m = self.dp_heights;
        self.report.windbox = self.windbox.as_ref().map(|w| w.report());
        self.report.clone()
    }

    /// Cell-centre fields for output: eps_f (N), u_f (N x 3 flattened), p (N).
    pub fn fields(&mut self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let uc = self.gas.centre_velocities().clone();
        let n = self.gas.grid.ncell();
        let mut u = Vec::with_capacity(3 * n);
        for c in 0..n {
            u.extend_from_slice(&[uc[0][c], uc[1][c], uc[2][c]]);
        }
        (self.gas.eps.clone(), u, self.gas.p.clone())
    }
}
