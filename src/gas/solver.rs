//! One flow step of the volume-averaged gas equations [2.1]-[2.3] on the
//! staggered grid (`docs/model.md`, Gas phase), pressure-correction form:
//!
//! 1. Predictor for the interstitial face velocity u* of each component,
//!    per unit gas mass (the momentum equation [2.2] divided by eps rho):
//!    `(u* - u^n)/dt + (u.grad) u* = -grad p^n / rho - (B/(eps rho)) (u* - v_s) + g + nu lap u^n`,
//!    with implicit first-order upwind convection (lagged
//!    advecting velocity, symmetric Gauss-Seidel sweeps), the drag sink
//!    [2.4] implicit (B = sum V_i beta_i/(1-eps_f) W / V_cell, kg/(m^3 s),
//!    v_s its weighted particle velocity) and explicit viscosity (mu_f
//!    Laplacian; the grad-eps and transpose parts of div(eps tau) [2.3] are
//!    dropped - they are small next to the drag in a bed).
//! 2. Pressure correction p' from the linearised continuity equation [2.1]
//!    with rho = p M/(R T) (see [`super::pressure`]), then
//!    `u = u* - grad p' / (a rho)`, `p += p'`, `rho = (p_out + p) M/(R T)`.
//!
//! Mass is conserved to the pressure-solve tolerance: the discrete
//! continuity equation holds for the face mass fluxes rho_f eps_f u A.

use crate::config::gas::{GasCase, PressureSolverChoice};
use crate::error::NumericalError;
use crate::gas::grid::{FaceKind, Grid, GHOST_ANTI, GHOST_SYM};
use crate::gas::multigrid::Multigrid;
use crate::gas::par::{for_chunks, for_chunks2_sum, Blocks, Shared, CHUNK};
use crate::gas::pressure::{self, CgScratch, CholeskyCache, SolveStats, Stencil};
use crate::gas::R_GAS;

mod checkpoint;

/// Gas properties and numerical settings.
#[derive(Debug, Clone)]
pub struct GasParams {
    /// Flow time step, s.
    pub dt: f64,
    /// Dynamic viscosity, Pa s.
    pub mu: f64,
    /// Ideal-gas compressibility M/(R T), s^2/m^2.
    pub psi: f64,
    /// Absolute outlet pressure, Pa.
    pub p_out: f64,
    pub gravity: [f64; 3],
    pub max_cfl: f64,
    pub tol: f64,
    pub max_iter: usize,
    pub solver: PressureSolverChoice,
    pub eps_min: f64,
}

impl GasParams {
    pub fn from_case(g: &GasCase, gravity: [f64; 3]) -> Self {
        GasParams {
            dt: g.dt_flow_s,
            mu: g.viscosity_pa_s,
            psi: g.molar_mass_kg_mol / (R_GAS * g.temperature_k),
            p_out: g.outlet_pressure_pa,
            gravity,
            max_cfl: g.max_cfl,
            tol: g.pressure_tol,
            max_iter: g.pressure_max_iter,
            solver: g.pressure_solver,
            eps_min: g.eps_min,
        }
    }
}

/// Per-step diagnostics.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepStats {
    pub solve: SolveStats,
    /// Gauss-Seidel sweeps of the momentum predictor (largest component).
    pub sweeps: usize,
    /// Largest |u| dt / h over the faces after the step.
    pub cfl: f64,
    /// Mass flow in through the inlets and out through the outlet, kg/s.
    pub mass_in: f64,
    pub mass_out: f64,
    /// Gas mass in the domain after the step, kg.
    pub mass: f64,
    /// Wall time of the step's phases, s: momentum predictor (assembly and
    /// sweeps), pressure system assembly, pressure solve, correction.
    pub phase_s: [f64; 4],
}

pub struct GasSystem {
    pub grid: Grid,
    pub par: GasParams,
    /// Gauge pressure relative to the outlet, Pa (absolute = p_out + p).
    pub p: Vec<f64>,
    /// Density, kg/m^3.
    pub rho: Vec<f64>,
    /// Gas volume fraction now and at the previous step.
    pub eps: Vec<f64>,
    pub eps_old: Vec<f64>,
    /// Interstitial velocity per component on its faces, m/s.
    pub vel: [Vec<f64>; 3],
    /// Drag coefficient B per face, kg/(m^3 s), and B v_s, kg/(m^2 s^2).
    pub sink_b: [Vec<f64>; 3],
    pub sink_bv: [Vec<f64>; 3],
    pub time: f64,
    pub steps: u64,
    pub last: StepStats,
    // Scratch.
    /// Diagonal a_f of the momentum equations, 1/s (1 on faces not solved).
    diag: [Vec<f64>; 3],
    /// Per component, the solved faces' equations in sweep order.
    rows: [Vec<SweepRow>; 3],
    /// Per component, the blocks of its rows for the block-coloured sweeps.
    row_blocks: [Blocks; 3],
    /// Per component, per face: the predictor increment u* - u^n of the
    /// last step (0 on faces not solved), the initial guess of the next
    /// step's sweeps.
    pred_inc: [Vec<f64>; 3],
    /// Per component the fixed (inlet or wall) faces and the cell inside.
    fixed: [Vec<(u32, u32)>; 3],
    centre_vel: [Vec<f64>; 3],
    stencil: Stencil,
    b: Vec<f64>,
    dp: Vec<f64>,
    cg: CgScratch,
    mg: Option<Multigrid>,
    chol: Option<CholeskyCache>,
    /// Per face scratch of the pressure assembly: mass flux after the
    /// predictor (kg/s) and pressure coupling G_f.
    face_flux: [Vec<f64>; 3],
    face_g: [Vec<f64>; 3],
}

impl GasSystem {
    /// Gas at rest in hydrostatic equilibrium, eps_f = 1.
    pub fn new(grid: Grid, par: GasParams) -> Self {
        let nc = grid.ncell();
        let mut p = vec![0.0; nc];
        let top = grid.lo[2] + grid.n[2] as f64 * grid.h[2];
        let rho0 = par.p_out * par.psi;
        for (c, pc) in p.iter_mut().enumerate() {
            let z = grid.centre(c)[2];
            *pc = -rho0 * par.gravity[2] * (top - z);
        }
        let rho = p.iter().map(|q| (par.p_out + q) * par.psi).collect();
        let vel = [0, 1, 2].map(|d| vec![0.0; grid.nface(d)]);
        let zeros = |d: usize| vec![0.0; grid.nface(d)];
        GasSystem {
            p,
            rho,
            eps: vec![1.0; nc],
            eps_old: vec![1.0; nc],
            vel,
            sink_b: [zeros(0), zeros(1), zeros(2)],
            sink_bv: [zeros(0), zeros(1), zeros(2)],
            time: 0.0,
            steps: 0,
            last: StepStats::default(),
            diag: [zeros(0), zeros(1), zeros(2)],
            rows: [Vec::new(), Vec::new(), Vec::new()],
            row_blocks: Default::default(),
            pred_inc: [zeros(0), zeros(1), zeros(2)],
            fixed: [0, 1, 2].map(|d| {
                (0..grid.nface(d))
                    .filter(|&f| grid.kind[d][f] == FaceKind::Fixed)
                    .map(|f| {
                        let mut ijk = grid.face_ijk(d, f);
                        if ijk[d] == grid.n[d] {
                            ijk[d] -= 1;
                        }
                        (f as u32, grid.cell(ijk[0], ijk[1], ijk[2]) as u32)
                    })
                    .collect()
            }),
            centre_vel: [vec![0.0; nc], vec![0.0; nc], vec![0.0; nc]],
            stencil: Stencil::new(nc),
            b: vec![0.0; nc],
            dp: vec![0.0; nc],
            cg: CgScratch::default(),
            mg: None,
            chol: None,
            face_flux: [Vec::new(), Vec::new(), Vec::new()],
            face_g: [Vec::new(), Vec::new(), Vec::new()],
            grid,
            par,
        }
    }

    /// Blocks of the parallel Gauss-Seidel sweeps of the last step: the
    /// multigrid smoother's on the fine level (0 without multigrid) and
    /// each momentum component's (1 means sequential).
    pub fn parallel_blocks(&self) -> (usize, [usize; 3]) {
        (self.mg.as_ref().map_or(0, |m| m.fine_blocks()), [0, 1, 2].map(|d| self.row_blocks[d].count()))
    }

    /// Set a new porosity field (the previous one is kept for the d(eps)/dt
    /// term of [2.1]). Values are clamped to [eps_min, 1].
    pub fn set_porosity(&mut self, eps: &[f64]) {
        std::mem::swap(&mut self.eps, &mut self.eps_old);
        let lo = self.par.eps_min;
        for (e, &v) in self.eps.iter_mut().zip(eps) {
            *e = v.clamp(lo, 1.0);
        }
    }

    fn fixed_face_cell(&self, d: usize, f: usize) -> usize {
        let g = &self.grid;
        let mut ijk = g.face_ijk(d, f);
        if ijk[d] == g.n[d] {
            ijk[d] -= 1;
        }
        g.cell(ijk[0], ijk[1], ijk[2])
    }

    /// Cell-centre velocity (mean of the two faces), m/s.
    fn update_centre_velocities(&mut self) {
        let g = &self.grid;
        for d in 0..3 {
            let v = &self.vel[d];
            for_chunks(&mut self.centre_vel[d][..g.ncell()], |off, out| {
                for (i, o) in out.iter_mut().enumerate() {
                    let f = &g.cell_faces[off + i];
                    *o = 0.5 * (v[f[2 * d] as usize] + v[f[2 * d + 1] as usize]);
                }
            });
        }
    }

    /// Cell-centre velocities of the current field (for interpolation to
    /// particles and output), m/s.
    pub fn centre_velocities(&mut self) -> &[Vec<f64>; 3] {
        self.update_centre_velocities();
        &self.centre_vel
    }

    /// Cell-centre velocities as last computed by [`Self::centre_velocities`]
    /// (or the last step), m/s.
    pub fn centre_vel(&self) -> &[Vec<f64>; 3] {
        &self.centre_vel
    }

    /// Pressure gradient at cell centres (mean of the face gradients), Pa/m.
    pub fn pressure_gradient(&self) -> [Vec<f64>; 3] {
        let mut out = [Vec::new(), Vec::new(), Vec::new()];
        self.pressure_gradient_into(&mut out);
        out
    }

    /// [`Self::pressure_gradient`] into existing vectors (resized).
    pub fn pressure_gradient_into(&self, out: &mut [Vec<f64>; 3]) {
        let g = &self.grid;
        let nc = g.ncell();
        for o in out.iter_mut() {
            o.resize(nc, 0.0);
        }
        for d in 0..3 {
            let fg = |f: usize| -> Option<f64> {
                match g.kind[d][f] {
                    FaceKind::Interior { lo, hi } => Some((self.p[hi as usize] - self.p[lo as usize]) / g.h[d]),
                    FaceKind::Outlet { lo } => Some(-self.p[lo as usize] / (0.5 * g.h[d])),
                    _ => None,
                }
            };
            for c in 0..nc {
                let f = &g.cell_faces[c];
                let a = fg(f[2 * d] as usize);
                let b = fg(f[2 * d + 1] as usize);
                out[d][c] = match (a, b) {
                    (Some(x), Some(y)) => 0.5 * (x + y),
                    (Some(x), None) | (None, Some(x)) => x,
                    (None, None) => 0.0,
                };
            }
        }
    }

    /// Advance the gas by one flow step with the current porosity and sink.
    /// One flow step of dt: inlet velocities, momentum predictor, pressure
    /// correction (assemble, solve, correct), Courant and finiteness checks.
    pub fn step(&mut self) -> Result<StepStats, NumericalError> {
        self.set_inlet_velocities();
        let t0 = std::time::Instant::now();
        self.update_centre_velocities();
        let sweeps = self.momentum_predictor();
        let t1 = std::time::Instant::now();
        self.assemble_pressure();
        let inflow = self.inflow_mass_rate();
        let t2 = std::time::Instant::now();
        let solve = self.solve_pressure(inflow)?;
        let t3 = std::time::Instant::now();
        let (mass_out, mass) = self.correct();
        let (cfl, worst) = self.courant();
        if !self.p.iter().all(|x| x.is_finite()) || !cfl.is_finite() {
            return Err(NumericalError::new(format!(
                "t = {:.6e} s (flow step {}): the gas field became non-finite (pressure or velocity NaN/inf); reduce gas.dt_flow_s",
                self.time, self.steps
            )));
        }
        self.time += self.par.dt;
        self.steps += 1;
        let t4 = std::time::Instant::now();
        let phase_s = [(t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), (t3 - t2).as_secs_f64(), (t4 - t3).as_secs_f64()];
        let st = StepStats { solve, sweeps, cfl, mass_in: inflow, mass_out, mass, phase_s };
        self.last = st;
        if cfl > self.par.max_cfl {
            return Err(self.courant_error(cfl, worst));
        }
        Ok(st)
    }

    /// Inlet faces: the interstitial velocity from the superficial one.
    fn set_inlet_velocities(&mut self) {
        for d in 0..3 {
            for &(f, c) in &self.fixed[d] {
                let us = self.grid.inflow[d][f as usize];
                self.vel[d][f as usize] = if us != 0.0 { us / self.eps[c as usize] } else { 0.0 };
            }
        }
    }

    /// Step 1, the momentum predictor: the three components assembled in
    /// parallel, then swept together (block-coloured symmetric
    /// Gauss-Seidel, [`sweep_components`]); returns the largest number of
    /// sweeps.
    fn momentum_predictor(&mut self) -> usize {
        use rayon::prelude::*;
        let m = MomentumInputs {
            g: &self.grid,
            p: &self.p,
            rho: &self.rho,
            eps: &self.eps,
            centre_vel: &self.centre_vel,
            gravity: self.par.gravity,
            dt: self.par.dt,
            mu: self.par.mu,
        };
        let (sb, sbv) = (&self.sink_b, &self.sink_bv);
        let mut scale = [0.0; 3];
        (
            scale.par_iter_mut(),
            self.vel.par_iter_mut(),
            self.diag.par_iter_mut(),
            self.rows.par_iter_mut(),
            self.pred_inc.par_iter_mut(),
            self.row_blocks.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .for_each(|(d, (sc, vel, diag, rows, inc, bl))| {
                *sc = assemble_component(&m, d, &sb[d], &sbv[d], vel, diag, rows, inc);
                row_blocks(rows, m.g.nface(d), bl);
            });
        let sweeps = sweep_components(&self.rows, &self.row_blocks, &mut self.vel, scale);
        let g = &self.grid;
        (self.vel.par_iter_mut(), self.rows.par_iter(), self.pred_inc.par_iter_mut()).into_par_iter().enumerate().for_each(|(d, (vel, rows, inc))| {
            for row in rows.iter() {
                let f = row.f as usize;
                inc[f] = vel[f] - inc[f];
            }
            copy_aliases(g, d, vel);
        });
        sweeps.into_iter().max().unwrap_or(0)
    }

    /// Step 2a, the pressure-correction system: per face (once, not from both
    /// cells) the mass flux after the predictor and the coupling G_f, then
    /// per cell the stencil row and minus the mass imbalance.
    fn assemble_pressure(&mut self) {
        use rayon::prelude::*;
        let mut flux = std::mem::take(&mut self.face_flux);
        let mut gf = std::mem::take(&mut self.face_g);
        let mut st = std::mem::take(&mut self.stencil);
        let mut rhs = std::mem::take(&mut self.b);
        let this = &*self;
        let g = &this.grid;
        for d in 0..3 {
            let nf = g.nface(d);
            flux[d].resize(nf, 0.0);
            gf[d].resize(nf, 0.0);
            for_chunks2_sum(&mut flux[d], &mut gf[d], |off, fc, gc| {
                for i in 0..fc.len() {
                    fc[i] = this.face_mass_flux(d, off + i);
                    gc[i] = this.face_coupling(d, off + i);
                }
                0.0
            });
        }
        let (flux_r, gf_r) = (&flux, &gf);
        st.diag.par_chunks_mut(CHUNK).zip(st.nbr.par_chunks_mut(CHUNK)).zip(st.off.par_chunks_mut(CHUNK)).zip(rhs.par_chunks_mut(CHUNK)).enumerate().for_each(
            |(k, (((dg, nb), of), bc))| {
                for i in 0..dg.len() {
                    let row = this.pressure_row(k * CHUNK + i, flux_r, gf_r);
                    (dg[i], nb[i], of[i], bc[i]) = row;
                }
            },
        );
        self.face_flux = flux;
        self.face_g = gf;
        self.stencil = st;
        self.b = rhs;
    }

    /// Pressure coupling G_f = A_f eps_f / (a_f h_f) of a face, m s (0 on
    /// fixed faces).
    #[inline]
    fn face_coupling(&self, d: usize, f: usize) -> f64 {
        let g = &self.grid;
        match g.kind[d][f] {
            FaceKind::Interior { lo, hi } => {
                let eps_f = 0.5 * (self.eps[lo as usize] + self.eps[hi as usize]);
                g.area(d) * eps_f / (self.diag[d][f] * g.h[d])
            }
            FaceKind::Outlet { lo } => g.area(d) * self.eps[lo as usize] / (self.diag[d][f] * 0.5 * g.h[d]),
            _ => 0.0,
        }
    }

    /// Cell c's row of the pressure-correction system: diagonal,
    /// neighbours, couplings and right-hand side (minus the mass imbalance).
    #[inline]
    fn pressure_row(&self, c: usize, flux: &[Vec<f64>; 3], gf: &[Vec<f64>; 3]) -> (f64, [u32; 6], [f64; 6], f64) {
        let g = &self.grid;
        let mut nbr = [c as u32; 6];
        let mut off = [0.0; 6];
        if g.blocked[c] {
            return (1.0, nbr, off, 0.0);
        }
        let vol = g.cell_volume();
        let dt = self.par.dt;
        let mut diag = vol * self.eps[c] * self.par.psi / dt;
        // Mass imbalance: storage from the porosity change + net outflow.
        let mut imb = vol * self.rho[c] * (self.eps[c] - self.eps_old[c]) / dt;
        let faces = &g.cell_faces[c];
        for d in 0..3 {
            for s in 0..2 {
                let f = faces[2 * d + s] as usize;
                let sign = if s == 0 { -1.0 } else { 1.0 }; // outward normal along d
                imb += sign * flux[d][f];
                let gcoef = gf[d][f];
                diag += gcoef;
                if let FaceKind::Interior { lo, hi } = g.kind[d][f] {
                    nbr[2 * d + s] = if lo as usize == c { hi } else { lo };
                    off[2 * d + s] = gcoef;
                }
            }
        }
        (diag, nbr, off, -imb)
    }

    /// Step 2b: solve for the pressure correction dp with the case's solver,
    /// warm-started from the previous correction (the corrections of
    /// successive steps are correlated; dp is zero only at the first step).
    fn solve_pressure(&mut self, inflow: f64) -> Result<SolveStats, NumericalError> {
        let g = &self.grid;
        let dt = self.par.dt;
        let vol = g.cell_volume();
        let abs_tol = 1e-14 * (inflow + vol * self.rho.first().copied().unwrap_or(1.2) / dt * 1e-6);
        let cg_par = pressure::CgParams { rel_tol: self.par.tol, abs_tol, max_iter: self.par.max_iter };
        let at = |e: NumericalError, time: f64, steps: u64| NumericalError::new(format!("t = {time:.6e} s (flow step {steps}): {}", e.diagnosis));
        match self.par.solver {
            PressureSolverChoice::Pcg => pressure::pcg(&self.stencil, &self.b, &mut self.dp, cg_par, &mut self.cg),
            PressureSolverChoice::Mgpcg | PressureSolverChoice::MgpcgRb => {
                let rb = self.par.solver == PressureSolverChoice::MgpcgRb;
                let mg = self.mg.get_or_insert_with(|| Multigrid::new(g.n, &g.blocked).red_black(rb));
                pressure::mgpcg(&self.stencil, &self.b, &mut self.dp, cg_par, mg, &mut self.cg)
            }
            PressureSolverChoice::Cholesky => {
                if self.chol.as_ref().is_none_or(|c| !c.matches(&self.stencil)) {
                    self.chol = Some(CholeskyCache::new(&self.stencil).map_err(|e| at(e, self.time, self.steps))?);
                }
                self.chol
                    .as_mut()
                    .map(|c| c.solve(&self.stencil, &self.b, &mut self.dp))
                    .unwrap_or_else(|| pressure::cholesky(&self.stencil, &self.b, &mut self.dp))
            }
        }
        .map_err(|e| at(e, self.time, self.steps))
    }

    /// Step 3: correct the velocities with the old density (as in the flux), then
    /// p and rho; returns the outflow mass rate (kg/s, corrected velocities,
    /// old density) and the stored gas mass (kg).
    fn correct(&mut self) -> (f64, f64) {
        let g = &self.grid;
        let (dp, rho) = (&self.dp, &self.rho);
        for d in 0..3 {
            let diag = &self.diag[d];
            for_chunks(&mut self.vel[d], |off, vc| {
                for (i, v) in vc.iter_mut().enumerate() {
                    let f = off + i;
                    let (lo, hi, dist, dphi) = match g.kind[d][f] {
                        FaceKind::Interior { lo, hi } => (lo as usize, hi as usize, g.h[d], dp[hi as usize]),
                        FaceKind::Outlet { lo } => (lo as usize, lo as usize, 0.5 * g.h[d], 0.0),
                        _ => continue,
                    };
                    let rho_f = 0.5 * (rho[lo] + rho[hi]);
                    *v -= (dphi - dp[lo]) / (dist * diag[f] * rho_f);
                }
            });
            copy_aliases(g, d, &mut self.vel[d]);
        }
        let mass_out = self.outflow_mass_rate();
        let psi = self.par.psi;
        let (dp, p_out) = (&self.dp, self.par.p_out);
        for_chunks2_sum(&mut self.p, &mut self.rho, |off, pc, rc| {
            for i in 0..pc.len() {
                pc[i] += dp[off + i];
                rc[i] = (p_out + pc[i]) * psi;
            }
            0.0
        });
        let vol = g.cell_volume();
        let mass: f64 = (0..g.ncell()).filter(|&c| !g.blocked[c]).map(|c| vol * self.eps[c] * self.rho[c]).sum();
        (mass_out, mass)
    }

    /// Largest Courant number |u| dt / h over all faces (infinite on a NaN)
    /// and the (axis, face) where it occurs.
    fn courant(&self) -> (f64, (usize, usize)) {
        let mut cfl = 0.0f64;
        let mut worst = (0usize, 0usize);
        for d in 0..3 {
            for (f, v) in self.vel[d].iter().enumerate() {
                let c = v.abs() * self.par.dt / self.grid.h[d];
                if !(c <= cfl) {
                    cfl = if c.is_nan() { f64::INFINITY } else { c };
                    worst = (d, f);
                }
            }
        }
        (cfl, worst)
    }

    /// The diagnosis of a Courant number above `gas.max_cfl`.
    fn courant_error(&self, cfl: f64, (d, f): (usize, usize)) -> NumericalError {
        let g = &self.grid;
        let dt = self.par.dt;
        let ijk = g.face_ijk(d, f);
        let axis = ["x", "y", "z"][d];
        NumericalError::new(format!(
            "t = {:.6e} s (flow step {}): Courant number {:.3} above gas.max_cfl = {} at the {axis}-face ({}, {}, {}) (u_{axis} = {:.3} m/s, h = {:.3e} m, dt_flow = {:e} s); reduce gas.dt_flow_s to below {:.3e} s",
            self.time,
            self.steps,
            cfl,
            self.par.max_cfl,
            ijk[0],
            ijk[1],
            ijk[2],
            self.vel[d][f],
            g.h[d],
            dt,
            dt * self.par.max_cfl / cfl
        ))
    }

    /// Mass flux rho_f eps_f u A through a face along +d, kg/s (density of
    /// the current step).
    #[inline]
    pub fn face_mass_flux(&self, d: usize, f: usize) -> f64 {
        let g = &self.grid;
        let area = g.area(d);
        match g.kind[d][f] {
            FaceKind::Interior { lo, hi } => {
                let (lo, hi) = (lo as usize, hi as usize);
                0.5 * (self.rho[lo] + self.rho[hi]) * 0.5 * (self.eps[lo] + self.eps[hi]) * self.vel[d][f] * area
            }
            FaceKind::Outlet { lo } => self.rho[lo as usize] * self.eps[lo as usize] * self.vel[d][f] * area,
            FaceKind::Fixed => {
                let us = g.inflow[d][f];
                if us == 0.0 {
                    0.0
                } else {
                    self.rho[self.fixed_face_cell(d, f)] * us * area
                }
            }
            FaceKind::Alias(_) => 0.0,
        }
    }

    /// Mass inflow through the inlet faces, kg/s.
    pub fn inflow_mass_rate(&self) -> f64 {
        let g = &self.grid;
        (0..g.nface(2)).filter(|&f| g.inflow[2][f] != 0.0).map(|f| self.face_mass_flux(2, f)).sum()
    }

    /// Mass outflow through the outlet, kg/s.
    pub fn outflow_mass_rate(&self) -> f64 {
        let g = &self.grid;
        (0..g.nface(2)).filter(|&f| matches!(g.kind[2][f], FaceKind::Outlet { .. })).map(|f| self.face_mass_flux(2, f)).sum()
    }

    /// Gauge pressure at the bottom plate, Pa: per column of fluid cells
    /// p_0 + (1 - eps_0)(p_0 - p_1)/2, averaged over the columns. This is the
    /// extrapolation for which the discrete momentum sums close: with the
    /// whole drag of the bottom cell on its upper face (the plate face has
    /// no gas control volume) and the one-sided gradient gp_0 = gp_1/2 on its
    /// particles, A (p_plate - p_top) = gas force on the particles + gas
    /// weight - the inflow's momentum flux, for a steady gas (`docs/model.md`,
    /// Gas phase). An empty bottom cell gives p_0.
    pub fn plate_pressure(&self) -> f64 {
        let g = &self.grid;
        let (mut s, mut n) = (0.0, 0usize);
        for j in 0..g.n[1] {
            for i in 0..g.n[0] {
                let c0 = g.cell(i, j, 0);
                if g.blocked[c0] {
                    continue;
                }
                let p1 = if g.n[2] > 1 && !g.blocked[g.cell(i, j, 1)] { self.p[g.cell(i, j, 1)] } else { self.p[c0] };
                s += self.p[c0] + 0.5 * (1.0 - self.eps[c0]) * (self.p[c0] - p1);
                n += 1;
            }
        }
        if n == 0 {
            0.0
        } else {
            s / n as f64
        }
    }

    /// Mean gauge pressure of the fluid cells in the layer containing z, Pa.
    pub fn layer_pressure(&self, z: f64) -> f64 {
        let g = &self.grid;
        let k = (((z - g.lo[2]) / g.h[2]).floor().max(0.0) as usize).min(g.n[2] - 1);
        let mut s = 0.0;
        let mut n = 0usize;
        for j in 0..g.n[1] {
            for i in 0..g.n[0] {
                let c = g.cell(i, j, k);
                if !g.blocked[c] {
                    s += self.p[c];
                    n += 1;
                }
            }
        }
        if n == 0 {
            0.0
        } else {
            s / n as f64
        }
    }
}

fn copy_aliases(g: &Grid, d: usize, vel: &mut [f64]) {
    if g.periodic[d] {
        for f in 0..vel.len() {
            if let FaceKind::Alias(t) = g.kind[d][f] {
                vel[f] = vel[t as usize];
            }
        }
    }
}

/// Read-only inputs of the momentum predictor (shared by the components).
struct MomentumInputs<'a> {
    g: &'a Grid,
    p: &'a [f64],
    rho: &'a [f64],
    eps: &'a [f64],
    centre_vel: &'a [Vec<f64>; 3],
    gravity: [f64; 3],
    dt: f64,
    mu: f64,
}

/// One solved face of a momentum component, divided by its diagonal a_f:
/// `u_f = r + sum_e c_e u_(i_e)` with r = rhs/a_f and c_e = (upwind
/// coefficient along axis e)/a_f; i_e is the upwind neighbour face along e
/// (the face itself with c_e = 0 where the upwind side is a ghost).
#[derive(Debug, Clone, Copy)]
struct SweepRow {
    r: f64,
    c: [f64; 3],
    i: [u32; 3],
    f: u32,
}

/// Momentum predictor of component d, assembly: the implicit-upwind
/// equations of its solved faces and the sweeps' initial guess; returns
/// the velocity scale of the convergence test (m/s). Touches only component
/// d's arrays, so the three components can run concurrently.
///
/// The solved faces' equations are stored once per step as
/// contiguous rows in sweep order, pre-divided by the diagonal, and the
/// x-neighbour (the face updated just before in either sweep direction,
/// faces being numbered x fastest) is added last, so the chain of
/// dependent updates carries one multiply-add per face instead of three
/// adds and a multiply. The sweeps start from u^n plus the
/// previous step's predictor increment u* - u^n (`inc`, which keeps u^n
/// until the sweeps are done) instead of u^n: successive steps' increments
/// are close, so the start is nearer the solution; the converged u*
/// satisfies the same test.
#[allow(clippy::too_many_arguments)]
fn assemble_component(
    m: &MomentumInputs,
    d: usize,
    sink_b: &[f64],
    sink_bv: &[f64],
    vel: &mut [f64],
    diag: &mut [f64],
    rows: &mut Vec<SweepRow>,
    inc: &mut [f64],
) -> f64 {
    let g = m.g;
    let dt = m.dt;
    let nu_mu = m.mu;
    let nf = g.nface(d);
    let hd = g.h[d];
    // Reciprocals once: multiplications instead of divisions per face.
    let inv_dt = 1.0 / dt;
    let inv_h = g.h.map(|h| 1.0 / h);
    let inv_h2 = g.h.map(|h| 1.0 / (h * h));
    rows.clear();
    let mut scale = 0.0f64;
    for f in 0..nf {
        let (lo, hi, dist, p_hi) = match g.kind[d][f] {
            FaceKind::Interior { lo, hi } => (lo as usize, hi as usize, hd, m.p[hi as usize]),
            FaceKind::Outlet { lo } => (lo as usize, lo as usize, 0.5 * hd, 0.0),
            _ => {
                diag[f] = 1.0;
                continue;
            }
        };
        let rho_f = 0.5 * (m.rho[lo] + m.rho[hi]);
        let eps_f = 0.5 * (m.eps[lo] + m.eps[hi]);
        let u0 = vel[f];
        let nbr = &g.nb[d][f];
        let mut a = inv_dt;
        let mut c3 = [0.0; 3];
        let mut i3 = [f as u32; 3];
        let mut visc = 0.0;
        for e in 0..3 {
            let adv = 0.5 * (m.centre_vel[e][lo] + m.centre_vel[e][hi]);
            let cc = adv.abs() * inv_h[e];
            // Upwind side: -e when adv > 0.
            let side = if adv > 0.0 { 0 } else { 1 };
            let code = nbr[2 * e + side];
            a += cc;
            match code {
                GHOST_ANTI => a += cc,
                GHOST_SYM => a -= cc,
                k => {
                    c3[e] = cc;
                    i3[e] = k as u32;
                }
            }
            // Explicit viscous term, nu lap u.
            let val = |code: i32| -> f64 {
                match code {
                    GHOST_ANTI => -u0,
                    GHOST_SYM => u0,
                    k => vel[k as usize],
                }
            };
            visc += (val(nbr[2 * e]) - 2.0 * u0 + val(nbr[2 * e + 1])) * inv_h2[e];
        }
        let inv_rho = 1.0 / rho_f;
        let inv_er = 1.0 / (eps_f * rho_f);
        a += sink_b[f] * inv_er;
        let gradp = (p_hi - m.p[lo]) / dist;
        let rhs_f = u0 * inv_dt - gradp * inv_rho + m.gravity[d] + nu_mu * inv_rho * visc + sink_bv[f] * inv_er;
        diag[f] = a;
        let inv = 1.0 / a;
        scale = scale.max(rhs_f.abs() * inv);
        rows.push(SweepRow { r: rhs_f * inv, c: [c3[0] * inv, c3[1] * inv, c3[2] * inv], i: i3, f: f as u32 });
    }
    // Initial guess u^n + inc (inc keeps u^n until the sweeps are done).
    for row in rows.iter() {
        let f = row.f as usize;
        let u0 = vel[f];
        vel[f] = u0 + inc[f];
        inc[f] = u0;
    }
    scale + 1e-12
}

/// The blocks of one component's rows (`nface` faces) for the
/// block-coloured sweeps: equal blocks of rows, accepted when no row reads
/// a face in another block of its own parity (in face positions: rows are
/// in face order, so a block of rows covers a range of faces).
fn row_blocks(rows: &[SweepRow], nface: usize, bl: &mut Blocks) {
    bl.partition(rows.len(), |rb| {
        let mut faces = Blocks::default();
        faces.bounds.push(0);
        faces.bounds.extend((1..rb.count()).map(|b| rows[rb.bounds[b]].f as usize));
        faces.bounds.push(nface);
        (0..rb.count()).all(|b| {
            let r = faces.range(b);
            rows[rb.range(b)].iter().all(|row| (0..3).all(|e| row.c[e] == 0.0 || faces.allowed(b, &r, row.i[e] as usize)))
        })
    });
}

/// Symmetric Gauss-Seidel sweeps (forward, backward), in place, of the
/// three components together until each has converged: a component's
/// sweep runs over its row blocks (even blocks, then odd; the backward
/// sweep in exactly the reverse order), the blocks of one parity of every
/// unconverged component in parallel. Each component sees the same
/// sequence of updates for any thread count; the largest change is a max
/// (order-independent). Returns the sweeps of each component.
fn sweep_components(rows: &[Vec<SweepRow>; 3], blocks: &[Blocks; 3], vel: &mut [Vec<f64>; 3], scale: [f64; 3]) -> [usize; 3] {
    use rayon::prelude::*;
    let ptr = [Shared::new(&mut vel[0]), Shared::new(&mut vel[1]), Shared::new(&mut vel[2])];
    let mut sweeps = [0usize; 3];
    let mut active = [true; 3];
    let mut tasks: Vec<(usize, usize)> = Vec::new();
    for _ in 0..50 {
        let mut change = [0.0f64; 3];
        for (forward, parity) in [(true, 0), (true, 1), (false, 1), (false, 0)] {
            tasks.clear();
            for d in (0..3).filter(|&d| active[d]) {
                tasks.extend((parity..blocks[d].count()).step_by(2).map(|b| (d, b)));
            }
            let ch: Vec<(usize, f64)> = tasks
                .par_iter()
                .map(|&(d, b)| {
                    let rs = &rows[d][blocks[d].range(b)];
                    // SAFETY: the task writes only the faces of its block's
                    // rows and reads those and faces of blocks of the other
                    // parity (`row_blocks` checked), which no task writes now.
                    let c = unsafe {
                        if forward {
                            sweep_rows(rs.iter(), ptr[d])
                        } else {
                            sweep_rows(rs.iter().rev(), ptr[d])
                        }
                    };
                    (d, c)
                })
                .collect();
            for (d, c) in ch {
                change[d] = change[d].max(c);
            }
        }
        for d in 0..3 {
            if active[d] {
                sweeps[d] += 1;
                // Converged to 1e-9 of the velocity scale (far below the
                // splitting error of the step).
                active[d] = change[d] > 1e-9 * scale[d].max(1.0);
            }
        }
        if !active.iter().any(|&a| a) {
            break;
        }
    }
    sweeps
}

/// Gauss-Seidel updates of `rows` in the given order through `vel`;
/// returns the largest change (a NaN change is ignored, as f64::max does).
///
/// SAFETY (caller): every face a row reads or writes is inside the
/// component's velocity vector, and no other task writes a face read here
/// or writes a face written here.
#[inline]
unsafe fn sweep_rows<'r>(rows: impl Iterator<Item = &'r SweepRow>, vel: Shared) -> f64 {
    let p = vel.ptr();
    let mut change = 0.0f64;
    for row in rows {
        let i = &row.i;
        let u = |k: u32| unsafe { p.add(k as usize).read() };
        let v = row.r + row.c[1] * u(i[1]) + row.c[2] * u(i[2]) + row.c[0] * u(i[0]);
        let f = row.f as usize;
        let dv = (v - u(row.f)).abs();
        if dv > change {
            change = dv;
        }
        unsafe { p.add(f).write(v) };
    }
    change
}
