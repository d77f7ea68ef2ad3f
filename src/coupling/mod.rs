//! Two-way gas-particle coupling and the flow-step algorithm (physics.md 2
//! and 5): map particles to the grid (porosity and the drag sink [2.4]),
//! solve the gas for dt_flow, interpolate u_f and grad p back to the
//! particles and sub-cycle the DEM dt_flow/dt_coll collision steps.
//!
//! Per flow step:
//! 1. eps_f(cell) = 1 - (1/V_cell) sum_i V_i W_i(cell) [2.32]-[2.34].
//! 2. At each particle (same kernel): eps_f, u_f of the current gas field;
//!    beta/(1-eps_f) from the drag closure with the particle's velocity now;
//!    drag_coef_i = V_i beta/(1-eps_f) (kg/s). The sink per cell is
//!    B = sum_i drag_coef_i W / V_cell and B v_s = sum_i drag_coef_i v_i W / V_cell
//!    (particle velocities of this flow step), averaged to the faces.
//! 3. Gas step ([`crate::gas::solver`]).
//! 4. u_f and grad p of the new gas field at each particle: the DEM sees
//!    F = drag_coef (u_f - v) with its current v in every sub-step, plus
//!    -V_p grad p (ext_force) [2.9].

pub mod drag;
pub mod kernel;
pub mod output;
pub mod scatter;
pub mod sweep;

use crate::config::case::Case;
use crate::dem::contact::V3;
use crate::dem::DemSystem;
use crate::error::{InputError, NumericalError};
use crate::gas::config::{substeps, DragChoice, GasCase};
use crate::gas::grid::{FaceKind, Grid};
use crate::gas::solver::{GasParams, GasSystem, StepStats};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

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
}

/// CPU time of the process (all threads), s, nanosecond resolution
/// (clock_gettime(CLOCK_PROCESS_CPUTIME_ID); NaN where unavailable).
pub fn process_cpu_s() -> f64 {
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clk: i32, ts: *mut Timespec) -> i32;
    }
    let mut ts = Timespec { sec: 0, nsec: 0 };
    // SAFETY: clock_gettime writes one timespec into the valid pointer.
    let rc = unsafe { clock_gettime(2, &mut ts) };
    if rc == 0 {
        ts.sec as f64 + 1e-9 * ts.nsec as f64
    } else {
        f64::NAN
    }
}

/// The solver's name as written in the case file ("mgpcg_rb", ...).
fn solver_name(s: crate::gas::config::PressureSolverChoice) -> String {
    serde_json::to_value(s).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_else(|| format!("{s:?}").to_lowercase())
}

/// Wall time per stage, s.
#[derive(Debug, Clone, Copy, Default)]
pub struct StageTimes {
    pub gas: f64,
    pub coupling: f64,
    pub dem: f64,
}

pub struct CfdDem {
    pub gas: GasSystem,
    pub law: DragChoice,
    pub kernel_radii: f64,
    /// Collision steps per flow step.
    pub substeps: u64,
    /// Mapped particle volume per cell, m^3 (before any clamping).
    pub solid_vol: Vec<f64>,
    /// Gas fraction at each particle (interpolated), for diagnostics.
    pub eps_at_particle: Vec<f64>,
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
    dp_every: u64,
    iter_sum: u64,
    resid_sum: f64,
    mass0: f64,
    cell_b: Vec<f64>,
    cell_bv: [Vec<f64>; 3],
    /// Kernel of each particle at its position of this flow step.
    kern: Vec<kernel::ParticleKernel>,
    /// Per-chunk scatter grids, kept between steps (no per-step allocation).
    chunks: scatter::ChunkScatter,
    /// Porosity and pressure-gradient scratch grids.
    eps_buf: Vec<f64>,
    gradp_buf: [Vec<f64>; 3],
    /// Cell fields interleaved per cell for the interpolation to particles:
    /// [eps_f, u_x, u_y, u_z, rho] before and [u_x, u_y, u_z, dp/dx, dp/dy,
    /// dp/dz] after the gas step (one cache line per visited cell instead
    /// of one per field).
    cells_before: Vec<[f64; 5]>,
    cells_after: Vec<[f64; 6]>,
    /// Per particle (drag_coef, eps_f) of the drag pass.
    drag_out: Vec<[f64; 2]>,
}

impl CfdDem {
    /// Build the gas stage of a validated case.
    pub fn build(path: &Path, case: &Case, g: &GasCase, dem: &DemSystem) -> Result<Self, InputError> {
        let grid = Grid::from_case(case, g);
        let k = substeps(g.dt_flow_s, case.time.dt_coll_s).ok_or_else(|| InputError::new(path, "gas.dt_flow_s", "not a whole multiple of time.dt_coll_s"))?;
        if grid.blocked.iter().all(|&b| b) {
            return Err(InputError::new(path, "gas.cells", "every cell is blocked by solids"));
        }
        let par = GasParams::from_case(g, case.gravity_m_s2);
        let top = grid.lo[2] + grid.n[2] as f64 * grid.h[2];
        let dp_heights = g.pressure_drop_heights_m.unwrap_or([grid.lo[2], top]);
        let dp_every = ((g.pressure_every_s / g.dt_flow_s).round() as u64).max(1);
        let mut s = Self::new(GasSystem::new(grid, par), g.drag, g.kernel_radii, k);
        s.dp_heights = dp_heights;
        s.dp_every = dp_every;
        s.write_fields = g.write_fields;
        s.report.pressure_solver = solver_name(g.pressure_solver);
        s.map_porosity(dem);
        // Start from the mapped bed (no d(eps)/dt transient in the first step).
        let eps: Vec<f64> = s.gas.eps.clone();
        s.gas.eps_old.copy_from_slice(&eps);
        s.mass0 = s.stored_mass();
        Ok(s)
    }

    /// A coupling stage around an existing gas system (tests, sweeps).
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
        CfdDem {
            law,
            kernel_radii,
            substeps,
            solid_vol: vec![0.0; nc],
            eps_at_particle: Vec::new(),
            frozen: false,
            write_fields: true,
            times: StageTimes::default(),
            report,
            dp_t: Vec::new(),
            dp: Vec::new(),
            dp_heights: [lo, top],
            dp_every: 1,
            iter_sum: 0,
            resid_sum: 0.0,
            mass0: 0.0,
            cell_b: vec![0.0; nc],
            cell_bv: [vec![0.0; nc], vec![0.0; nc], vec![0.0; nc]],
            kern: Vec::new(),
            chunks: scatter::ChunkScatter::default(),
            eps_buf: Vec::new(),
            gradp_buf: [Vec::new(), Vec::new(), Vec::new()],
            cells_before: Vec::new(),
            cells_after: Vec::new(),
            drag_out: Vec::new(),
            gas,
        }
    }

    /// Gas mass in the domain, kg.
    pub fn stored_mass(&self) -> f64 {
        let g = &self.gas.grid;
        let v = g.cell_volume();
        (0..g.ncell()).filter(|&c| !g.blocked[c]).map(|c| v * self.gas.eps[c] * self.gas.rho[c]).sum()
    }

    /// Step 1: kernels of all particles at their current positions,
    /// mapped solids volume and porosity (one pass over the particles: each
    /// chunk builds its particles' kernels and scatters their volume).
    pub fn map_porosity(&mut self, dem: &DemSystem) {
        let g = &self.gas.grid;
        let nc = g.ncell();
        let vcell = g.cell_volume();
        let kr = self.kernel_radii;
        let p = &dem.p;
        self.kern.resize(p.len(), kernel::ParticleKernel::EMPTY);
        let mut out = [std::mem::take(&mut self.solid_vol)];
        self.chunks.run(
            nc,
            &mut self.kern,
            |first, ks, buf| {
                let mut range = (usize::MAX, 0);
                for (j, k) in ks.iter_mut().enumerate() {
                    let i = first + j;
                    let x = p.pos[i];
                    k.fill(g, kr, &[x.x, x.y, x.z], p.radius[i]);
                    let v = 4.0 / 3.0 * std::f64::consts::PI * p.radius[i].powi(3);
                    k.for_each(g, |c, w| buf[c] += v * w);
                    range = span(range, k.cell_range(g));
                }
                range
            },
            &mut out,
        );
        let [sv] = out;
        let mut eps = std::mem::take(&mut self.eps_buf);
        eps.clear();
        eps.extend(sv.iter().map(|v| 1.0 - v / vcell));
        self.solid_vol = sv;
        self.gas.set_porosity(&eps);
        self.eps_buf = eps;
    }

    /// Step 2: drag coefficients at the particles and the sink on the faces
    /// (one pass over the particles: each chunk interpolates eps_f, u_f and
    /// rho at its particles, evaluates the drag law and scatters B and B v_s).
    fn map_drag(&mut self, dem: &mut DemSystem) {
        let n = dem.p.len();
        self.gas.centre_velocities();
        let g = &self.gas.grid;
        let nc = g.ncell();
        let uc = self.gas.centre_vel();
        let mu = self.gas.par.mu;
        let law = self.law;
        let vcell = g.cell_volume();
        let (eps, rho) = (&self.gas.eps, &self.gas.rho);
        self.cells_before.clear();
        self.cells_before.extend((0..nc).map(|c| [eps[c], uc[0][c], uc[1][c], uc[2][c], rho[c]]));
        let cells = &self.cells_before;
        let kern = &self.kern;
        let p = &dem.p;
        self.drag_out.resize(n, [0.0; 2]);
        let mut out = [
            std::mem::take(&mut self.cell_b),
            std::mem::take(&mut self.cell_bv[0]),
            std::mem::take(&mut self.cell_bv[1]),
            std::mem::take(&mut self.cell_bv[2]),
        ];
        self.chunks.run(
            nc,
            &mut self.drag_out,
            |first, outs, buf| {
                let mut range = (usize::MAX, 0);
                for (j, o) in outs.iter_mut().enumerate() {
                    let i = first + j;
                    let k = &kern[i];
                    let mut at = [0.0; 5];
                    k.for_each(g, |c, w| {
                        let f = &cells[c];
                        for q in 0..5 {
                            at[q] += w * f[q];
                        }
                    });
                    let [eps, ux, uy, uz, rho] = at;
                    let v = p.vel[i];
                    let slip = (V3::new(ux, uy, uz) - v).norm();
                    let d = 2.0 * p.radius[i];
                    let vp = std::f64::consts::PI / 6.0 * d * d * d;
                    let coef = vp * drag::beta_over_eps_s(law, eps, slip, d, rho, mu);
                    *o = [coef, eps];
                    let cv = coef / vcell;
                    let val = [cv, cv * v.x, cv * v.y, cv * v.z];
                    k.for_each(g, |c, w| {
                        let b = &mut buf[c * 4..c * 4 + 4];
                        for q in 0..4 {
                            b[q] += val[q] * w;
                        }
                    });
                    range = span(range, k.cell_range(g));
                }
                range
            },
            &mut out,
        );
        self.eps_at_particle.clear();
        self.eps_at_particle.extend(self.drag_out.iter().map(|o| o[1]));
        let [b, bx, by, bz] = out;
        self.cell_b = b;
        self.cell_bv = [bx, by, bz];
        // Faces: each cell hands its sink to its solved faces along d, half
        // to each, or all of it to the one solved face when the other is an
        // inlet or a wall: every newton of drag the particles receive is
        // taken from some gas control volume ([2.4], momentum conserved in
        // the exchange; docs/gas.md "sink at fixed faces").
        let g = &self.gas.grid;
        let solved = |d: usize, f: u32| matches!(g.kind[d][f as usize], FaceKind::Interior { .. } | FaceKind::Outlet { .. });
        for d in 0..3 {
            self.gas.sink_b[d].fill(0.0);
            self.gas.sink_bv[d].fill(0.0);
            for c in 0..g.ncell() {
                if g.blocked[c] || self.cell_b[c] == 0.0 {
                    continue;
                }
                let (f0, f1) = (g.cell_faces[c][2 * d], g.cell_faces[c][2 * d + 1]);
                let (s0, s1) = (solved(d, f0), solved(d, f1));
                let share = match (s0, s1) {
                    (true, true) => 0.5,
                    (false, false) => continue,
                    _ => 1.0,
                };
                let (b, bv) = (share * self.cell_b[c], share * self.cell_bv[d][c]);
                for (f, s) in [(f0, s0), (f1, s1)] {
                    if s {
                        self.gas.sink_b[d][f as usize] += b;
                        self.gas.sink_bv[d][f as usize] += bv;
                    }
                }
            }
        }
        dem.drag_coef.clear();
        dem.drag_coef.extend(self.drag_out.iter().map(|o| o[0]));
    }

    /// Step 4: gas velocity and pressure-gradient force at the particles
    /// (interleaved cell fields, written straight into the DEM's arrays).
    fn interpolate_back(&mut self, dem: &mut DemSystem) {
        self.gas.centre_velocities();
        let mut gp = std::mem::take(&mut self.gradp_buf);
        self.gas.pressure_gradient_into(&mut gp);
        let uc = self.gas.centre_vel();
        let g = &self.gas.grid;
        self.cells_after.clear();
        self.cells_after.extend((0..g.ncell()).map(|c| [uc[0][c], uc[1][c], uc[2][c], gp[0][c], gp[1][c], gp[2][c]]));
        self.gradp_buf = gp;
        let (cells, kern) = (&self.cells_after, &self.kern);
        let n = dem.p.len();
        let p = &dem.p;
        dem.drag_gas_vel.resize(n, V3::zeros());
        dem.ext_force.resize(n, V3::zeros());
        dem.drag_gas_vel.par_iter_mut().zip(dem.ext_force.par_iter_mut()).enumerate().with_min_len(256).for_each(|(i, (u, f))| {
            let mut a = [0.0; 6];
            kern[i].for_each(g, |c, w| {
                let v = &cells[c];
                for q in 0..6 {
                    a[q] += w * v[q];
                }
            });
            *u = V3::new(a[0], a[1], a[2]);
            *f = -V3::new(a[3], a[4], a[5]) * (4.0 / 3.0 * std::f64::consts::PI * p.radius[i].powi(3));
        });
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
        let c0 = process_cpu_s();
        let t0 = Instant::now();
        let has_p = !dem.p.is_empty();
        if has_p {
            self.map_porosity(dem);
            self.map_drag(dem);
        } else {
            let eps = self.gas.eps.clone();
            self.gas.set_porosity(&eps);
        }
        let t1 = Instant::now();
        let c1 = process_cpu_s();
        let st = self.gas.step()?;
        let c2 = process_cpu_s();
        let t2 = Instant::now();
        if has_p {
            self.interpolate_back(dem);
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
        r.mass_in_kg += st.mass_in * dt;
        r.mass_out_kg += st.mass_out * dt;
        r.mass_stored_change_kg = st.mass - self.mass0;
        r.mass_balance_error = if r.mass_in_kg > 0.0 { (r.mass_out_kg - r.mass_in_kg + r.mass_stored_change_kg) / r.mass_in_kg } else { 0.0 };
        if self.gas.steps % self.dp_every == 0 {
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

/// Union of two half-open cell ranges (`lo >= hi`: empty).
#[inline]
fn span(a: (usize, usize), b: (usize, usize)) -> (usize, usize) {
    (a.0.min(b.0), a.1.max(b.1))
}
