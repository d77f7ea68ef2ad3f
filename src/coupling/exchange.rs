//! The particle-gas exchange of one flow step (`docs/model.md`, section
//! Coupling): porosity and the drag sink [2.4] mapped to the grid with the
//! cube kernel [2.32]-[2.34], and the gas velocity and pressure gradient
//! interpolated back to the particles [2.9]. Every pass goes over the
//! particles once, in chunks that scatter into their own grids, combined in
//! a fixed order (bit-identical for any thread count).

use super::{drag, kernel, scatter};
use crate::config::gas::DragChoice;
use crate::dem::DemSystem;
use crate::gas::grid::FaceKind;
use crate::gas::GasSystem;
use crate::V3;
use rayon::prelude::*;

/// State and scratch of the exchange, kept between flow steps (no per-step
/// allocation).
pub struct Coupling {
    pub law: DragChoice,
    pub kernel_radii: f64,
    /// Mapped particle volume per cell, m^3 (before any clamping).
    pub solid_vol: Vec<f64>,
    /// Volume per cell (m^3) of a dispersed phase other than the particles
    /// (droplets, `docs/wet.md`), added to the solids in the porosity;
    /// empty when there is none.
    pub extra_volume: Vec<f64>,
    /// Gas fraction at each particle (interpolated), for diagnostics.
    pub eps_at_particle: Vec<f64>,
    cell_b: Vec<f64>,
    cell_bv: [Vec<f64>; 3],
    /// Kernel of each particle at its position of this flow step.
    kern: Vec<kernel::ParticleKernel>,
    /// Per-chunk scatter grids.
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

impl Coupling {
    /// An exchange for a grid of `ncell` cells.
    pub fn new(law: DragChoice, kernel_radii: f64, ncell: usize) -> Self {
        Coupling {
            law,
            kernel_radii,
            solid_vol: vec![0.0; ncell],
            extra_volume: Vec::new(),
            eps_at_particle: Vec::new(),
            cell_b: vec![0.0; ncell],
            cell_bv: [vec![0.0; ncell], vec![0.0; ncell], vec![0.0; ncell]],
            kern: Vec::new(),
            chunks: scatter::ChunkScatter::default(),
            eps_buf: Vec::new(),
            gradp_buf: [Vec::new(), Vec::new(), Vec::new()],
            cells_before: Vec::new(),
            cells_after: Vec::new(),
            drag_out: Vec::new(),
        }
    }

    /// Step 1: kernels of all particles at their current positions,
    /// mapped solids volume and porosity (one pass over the particles: each
    /// chunk builds its particles' kernels and scatters their volume).
    pub fn map_porosity(&mut self, gas: &mut GasSystem, dem: &DemSystem) {
        let g = &gas.grid;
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
        if self.extra_volume.is_empty() {
            eps.extend(sv.iter().map(|v| 1.0 - v / vcell));
        } else {
            eps.extend(sv.iter().zip(&self.extra_volume).map(|(v, x)| 1.0 - (v + x) / vcell));
        }
        self.solid_vol = sv;
        gas.set_porosity(&eps);
        self.eps_buf = eps;
    }

    /// Step 2: drag coefficients at the particles and the sink on the faces
    /// (one pass over the particles: each chunk interpolates eps_f, u_f and
    /// rho at its particles, evaluates the drag law and scatters B and B v_s).
    pub fn map_drag(&mut self, gas: &mut GasSystem, dem: &mut DemSystem) {
        let n = dem.p.len();
        gas.centre_velocities();
        let g = &gas.grid;
        let nc = g.ncell();
        let uc = gas.centre_vel();
        let mu = gas.par.mu;
        let law = self.law;
        let vcell = g.cell_volume();
        let (eps, rho) = (&gas.eps, &gas.rho);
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
        // the exchange; `docs/model.md`, section Coupling).
        for d in 0..3 {
            gas.sink_b[d].fill(0.0);
            gas.sink_bv[d].fill(0.0);
        }
        add_sink_to_faces(gas, &self.cell_b, &self.cell_bv);
        dem.drag_coef.clear();
        dem.drag_coef.extend(self.drag_out.iter().map(|o| o[0]));
    }

    /// Step 4: gas velocity and pressure-gradient force at the particles
    /// (interleaved cell fields, written straight into the DEM's arrays).
    pub fn interpolate_back(&mut self, gas: &mut GasSystem, dem: &mut DemSystem) {
        gas.centre_velocities();
        let mut gp = std::mem::take(&mut self.gradp_buf);
        gas.pressure_gradient_into(&mut gp);
        let uc = gas.centre_vel();
        let g = &gas.grid;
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
}

/// Add a cell-centred drag sink B (kg/(m^3 s)) and its velocity moment
/// B v (kg/(m^2 s^2)) to the gas faces: each cell hands its sink to its
/// solved faces along d, half to each, or all of it to the one solved face
/// when the other is an inlet or a wall, so every newton of drag the
/// dispersed phase receives is taken from some gas control volume.
pub fn add_sink_to_faces(gas: &mut GasSystem, cell_b: &[f64], cell_bv: &[Vec<f64>; 3]) {
    let g = &gas.grid;
    let solved = |d: usize, f: u32| matches!(g.kind[d][f as usize], FaceKind::Interior { .. } | FaceKind::Outlet { .. });
    for d in 0..3 {
        for c in 0..g.ncell() {
            if g.blocked[c] || cell_b[c] == 0.0 {
                continue;
            }
            let (f0, f1) = (g.cell_faces[c][2 * d], g.cell_faces[c][2 * d + 1]);
            let (s0, s1) = (solved(d, f0), solved(d, f1));
            let share = match (s0, s1) {
                (true, true) => 0.5,
                (false, false) => continue,
                _ => 1.0,
            };
            let (b, bv) = (share * cell_b[c], share * cell_bv[d][c]);
            for (f, s) in [(f0, s0), (f1, s1)] {
                if s {
                    gas.sink_b[d][f as usize] += b;
                    gas.sink_bv[d][f as usize] += bv;
                }
            }
        }
    }
}

/// Union of two half-open cell ranges (`lo >= hi`: empty).
#[inline]
fn span(a: (usize, usize), b: (usize, usize)) -> (usize, usize) {
    (a.0.min(b.0), a.1.max(b.1))
}
