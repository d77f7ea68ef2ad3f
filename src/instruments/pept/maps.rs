//! Time-averaged Eulerian maps from a tracer track (docs/pept.md, Maps and
//! occupancy): velocity on a vertical (x, z) grid (averaged over y),
//! axisymmetric (r, z) velocity for round columns (all azimuths folded
//! together, plotted mirrored about the axis), each cell's mean the
//! dt-weighted mean of the regression velocities in it, and occupancy
//! sigma = N_cell (sum of dt in cell) / (sum of dt) [6.7] (1 = the tracer
//! spends equal time everywhere). The same maps are filled with all
//! particles of a simulation for the Eulerian truth.

use super::post::{TrackPoint, VelocitySample};
use crate::io::table::fmt::{Fixed, Sci};
use crate::io::table::TableWriter;
use anyhow::Result;
use std::path::Path;

/// Which plane a map lives in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plane {
    /// Horizontal coordinate x, vertical z; y averaged out.
    Xz,
    /// Radius from the axis at (xc, yc), vertical z.
    Rz { xc: f64, yc: f64 },
}

/// A regular 2D grid: cells of `cell` m from `lo`, `n` cells per axis
/// (axis 0 horizontal: x or r; axis 1 vertical: z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub plane: Plane,
    pub lo: [f64; 2],
    pub cell: [f64; 2],
    pub n: [usize; 2],
}

impl Grid {
    pub fn cells(&self) -> usize {
        self.n[0] * self.n[1]
    }

    /// Map coordinates (horizontal, vertical) of a 3D point, m.
    pub fn coords(&self, p: [f64; 3]) -> [f64; 2] {
        match self.plane {
            Plane::Xz => [p[0], p[2]],
            Plane::Rz { xc, yc } => [((p[0] - xc).powi(2) + (p[1] - yc).powi(2)).sqrt(), p[2]],
        }
    }

    /// Cell index (row-major, row = vertical index) of a 3D point.
    pub fn index(&self, p: [f64; 3]) -> Option<usize> {
        let c = self.coords(p);
        let i = ((c[0] - self.lo[0]) / self.cell[0]).floor();
        let j = ((c[1] - self.lo[1]) / self.cell[1]).floor();
        if !(i >= 0.0 && j >= 0.0) || i >= self.n[0] as f64 || j >= self.n[1] as f64 {
            return None;
        }
        Some(j as usize * self.n[0] + i as usize)
    }

    /// Velocity components in the map's frame: (vx, vy, vz) or (v_r, v_theta, v_z).
    pub fn components(&self, p: [f64; 3], v: [f64; 3]) -> [f64; 3] {
        match self.plane {
            Plane::Xz => v,
            Plane::Rz { xc, yc } => {
                let (dx, dy) = (p[0] - xc, p[1] - yc);
                let r = (dx * dx + dy * dy).sqrt();
                if r < 1e-12 {
                    return [0.0, 0.0, v[2]];
                }
                let (ex, ey) = (dx / r, dy / r);
                [v[0] * ex + v[1] * ey, -v[0] * ey + v[1] * ex, v[2]]
            }
        }
    }

    /// Centre of cell (i, j), m.
    pub fn centre(&self, i: usize, j: usize) -> [f64; 2] {
        [self.lo[0] + (i as f64 + 0.5) * self.cell[0], self.lo[1] + (j as f64 + 0.5) * self.cell[1]]
    }
}

/// Weighted mean velocity per cell.
#[derive(Debug, Clone)]
pub struct VelocityMap {
    pub grid: Grid,
    pub w: Vec<f64>,
    pub wv: Vec<[f64; 3]>,
    pub count: Vec<u64>,
}

impl VelocityMap {
    pub fn new(grid: Grid) -> Self {
        let n = grid.cells();
        VelocityMap { grid, w: vec![0.0; n], wv: vec![[0.0; 3]; n], count: vec![0; n] }
    }

    /// Add a velocity `v` (m/s) at `p` with weight `w` (e.g. its duration).
    pub fn add(&mut self, p: [f64; 3], v: [f64; 3], w: f64) {
        if let Some(k) = self.grid.index(p) {
            let c = self.grid.components(p, v);
            self.w[k] += w;
            for (dst, ca) in self.wv[k].iter_mut().zip(c) {
                *dst += w * ca;
            }
            self.count[k] += 1;
        }
    }

    pub fn from_velocities(grid: Grid, vs: &[VelocitySample]) -> Self {
        let mut m = VelocityMap::new(grid);
        for v in vs {
            m.add(v.pos, v.vel, v.dt);
        }
        m
    }

    /// Mean velocity of cell k (None with fewer than `min_count` samples).
    pub fn mean(&self, k: usize, min_count: u64) -> Option<[f64; 3]> {
        if self.count[k] < min_count.max(1) || self.w[k] <= 0.0 {
            return None;
        }
        Some([self.wv[k][0] / self.w[k], self.wv[k][1] / self.w[k], self.wv[k][2] / self.w[k]])
    }

    /// One component per cell (NaN where empty), row-major with row 0 at the bottom.
    pub fn component(&self, a: usize, min_count: u64) -> Vec<f64> {
        (0..self.grid.cells()).map(|k| self.mean(k, min_count).map(|v| v[a]).unwrap_or(f64::NAN)).collect()
    }

    /// Speed in the plotted plane (|(v_h, v_z)|) per cell.
    pub fn in_plane_speed(&self, min_count: u64) -> Vec<f64> {
        (0..self.grid.cells()).map(|k| self.mean(k, min_count).map(|v| (v[0] * v[0] + v[2] * v[2]).sqrt()).unwrap_or(f64::NAN)).collect()
    }

    /// Write the map: cell centre (mm), samples, weight (s), mean velocity
    /// (mm/s; NaN below `min_count` samples) and occupancy (NaN when not given).
    pub fn write_csv(&self, path: &Path, occupancy: Option<&[f64]>, min_count: u64) -> Result<()> {
        let (h, comps) = match self.grid.plane {
            Plane::Xz => ("x_mm", ["vx_mm_s", "vy_mm_s", "vz_mm_s"]),
            Plane::Rz { .. } => ("r_mm", ["vr_mm_s", "vtheta_mm_s", "vz_mm_s"]),
        };
        let mut w = TableWriter::create(path)?;
        w.header([h, "z_mm", "samples", "weight_s", comps[0], comps[1], comps[2], "occupancy"])?;
        for j in 0..self.grid.n[1] {
            for i in 0..self.grid.n[0] {
                let k = j * self.grid.n[0] + i;
                let c = self.grid.centre(i, j);
                let v = self.mean(k, min_count).unwrap_or([f64::NAN; 3]);
                let occ = occupancy.map(|o| o[k]).unwrap_or(f64::NAN);
                let mm_s = |x: f64| Fixed::<4>(x * 1e3);
                w.row(&(
                    Fixed::<3>(c[0] * 1e3),
                    Fixed::<3>(c[1] * 1e3),
                    self.count[k],
                    Sci::<6>(self.w[k]),
                    mm_s(v[0]),
                    mm_s(v[1]),
                    mm_s(v[2]),
                    Fixed::<5>(occ),
                ))?;
            }
        }
        w.finish()
    }
}

/// Map grids over a bed with lower and upper corners `lo`, `hi` (m): the
/// (x, z) grid spans the bed's width and rises to `z_top` in cells of about
/// `cell` m (whole cells across the width, `cell` high); a round column of
/// `column_diameter` also gets the (r, z) grid about its axis.
pub fn bed_grids(lo: [f64; 3], hi: [f64; 3], z_top: f64, cell: f64, column_diameter: Option<f64>) -> (Grid, Option<Grid>) {
    let nx = ((hi[0] - lo[0]) / cell).ceil().max(1.0) as usize;
    let nz = ((z_top - lo[2]) / cell).ceil().max(1.0) as usize;
    let xz = Grid { plane: Plane::Xz, lo: [lo[0], lo[2]], cell: [(hi[0] - lo[0]) / nx as f64, cell], n: [nx, nz] };
    let rz = column_diameter.map(|d| {
        let nr = ((0.5 * d) / cell).ceil().max(1.0) as usize;
        Grid { plane: Plane::Rz { xc: 0.5 * d, yc: 0.5 * d }, lo: [0.0, lo[2]], cell: [0.5 * d / nr as f64, cell], n: [nr, nz] }
    });
    (xz, rz)
}

/// Map grids around a track (no bed known): square cells of `cell` m on a
/// lattice through the origin, covering every point; the (r, z) axis at
/// `axis` (x, y in m), else at the points' mean position.
pub fn track_grids(points: &[TrackPoint], cell: f64, axis: Option<[f64; 2]>) -> (Grid, Grid) {
    let c = cell;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p.pos[a]);
            hi[a] = hi[a].max(p.pos[a]);
        }
    }
    let snap = |v: f64| (v / c).floor() * c;
    let nx = (((hi[0] - snap(lo[0])) / c).floor() as usize + 1).max(1);
    let nz = (((hi[2] - snap(lo[2])) / c).floor() as usize + 1).max(1);
    let xz = Grid { plane: Plane::Xz, lo: [snap(lo[0]), snap(lo[2])], cell: [c, c], n: [nx, nz] };
    let [xc, yc] = axis.unwrap_or_else(|| {
        let n = points.len() as f64;
        [points.iter().map(|p| p.pos[0]).sum::<f64>() / n, points.iter().map(|p| p.pos[1]).sum::<f64>() / n]
    });
    let rmax = points.iter().map(|p| ((p.pos[0] - xc).powi(2) + (p.pos[1] - yc).powi(2)).sqrt()).fold(0.0, f64::max);
    let rz = Grid { plane: Plane::Rz { xc, yc }, lo: [0.0, snap(lo[2])], cell: [c, c], n: [((rmax / c).floor() as usize + 1).max(1), nz] };
    (xz, rz)
}

/// Occupancy [6.7]: sigma_k = N_cell T_k / T, T_k the time spent in cell k
/// (each track point stands for its `dt`), T the total, N_cell the number
/// of cells of the grid.
pub fn occupancy(grid: &Grid, points: &[TrackPoint]) -> Vec<f64> {
    let mut tk = vec![0.0; grid.cells()];
    let mut total = 0.0;
    for p in points {
        total += p.dt;
        if let Some(k) = grid.index(p.pos) {
            tk[k] += p.dt;
        }
    }
    let nc = grid.cells() as f64;
    tk.iter().map(|t| if total > 0.0 { nc * t / total } else { f64::NAN }).collect()
}

/// Mirror an (r, z) field about the axis for plotting: 2 nr columns, the
/// left half the reflection of the right.
pub fn mirror(values: &[f64], nr: usize, nz: usize) -> Vec<f64> {
    let mut out = vec![f64::NAN; 2 * nr * nz];
    for j in 0..nz {
        for i in 0..nr {
            let v = values[j * nr + i];
            out[j * 2 * nr + nr + i] = v;
            out[j * 2 * nr + nr - 1 - i] = v;
        }
    }
    out
}
