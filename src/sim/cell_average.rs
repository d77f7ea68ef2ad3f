//! Time-averaged particle fields per averaging cell (`docs/scenes.md`,
//! Analysis): the particle velocity averaged over all particles whose centre
//! lies in the cell and all samples [2.36], its RMS, the solids volume
//! fraction and the volumetric particle flux <eps_p v>. Sums only, so the
//! accumulator can be saved with a run's state and continued.

use serde::{Deserialize, Serialize};

/// A regular grid of averaging cells over [lo, lo + n h] (cell index
/// (k ny + j) nx + i, as the gas grid and truth.h5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AvgGrid {
    pub n: [usize; 3],
    /// Cell size, m.
    pub h: [f64; 3],
    /// Lower corner, m.
    pub lo: [f64; 3],
}

impl AvgGrid {
    pub fn ncell(&self) -> usize {
        self.n.iter().product()
    }

    /// Cell containing `x` (clamped to the grid).
    pub fn locate(&self, x: [f64; 3]) -> usize {
        let ijk = [0, 1, 2].map(|d| (((x[d] - self.lo[d]) / self.h[d]).floor().max(0.0) as usize).min(self.n[d] - 1));
        (ijk[2] * self.n[1] + ijk[1]) * self.n[0] + ijk[0]
    }

    /// Cell volume, m^3.
    pub fn cell_volume(&self) -> f64 {
        self.h.iter().product()
    }

    /// Centre of cell `c`, m.
    pub fn centre(&self, c: usize) -> [f64; 3] {
        let (nx, ny) = (self.n[0], self.n[1]);
        let ijk = [c % nx, (c / nx) % ny, c / (nx * ny)];
        [0, 1, 2].map(|d| self.lo[d] + (ijk[d] as f64 + 0.5) * self.h[d])
    }
}

/// Running sums per cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CellSums {
    pub grid: AvgGrid,
    /// Samples taken.
    pub samples: u64,
    /// Particle visits per cell (particles x samples).
    pub count: Vec<u64>,
    /// Sum of v and of v^2 (per component) over the visits, m/s, m^2/s^2.
    pub sum_v: Vec<[f64; 3]>,
    pub sum_v2: Vec<[f64; 3]>,
    /// Sum of particle volumes V_p, m^3, and of V_p v, m^4/s.
    pub sum_vol: Vec<f64>,
    pub sum_flux: Vec<[f64; 3]>,
}

/// The averages of [`CellSums`], cell-major (per cell, x y z for vectors).
#[derive(Debug, Clone, Default)]
pub struct CellFields {
    /// Mean particle velocity [2.36], m/s; NaN in cells no particle visited.
    pub mean_v: Vec<[f64; 3]>,
    /// RMS of the velocity fluctuations, `sqrt(<v^2> - <v>^2)`, m/s (NaN likewise).
    pub rms_v: Vec<[f64; 3]>,
    /// Time-averaged solids volume fraction sum(V_p) / V_cell (centre binning).
    pub solids_fraction: Vec<f64>,
    /// Time-averaged volumetric particle flux sum(V_p v) / V_cell, m/s.
    pub solids_flux: Vec<[f64; 3]>,
    /// Particle visits per cell.
    pub count: Vec<u64>,
}

impl CellSums {
    pub fn new(grid: AvgGrid) -> Self {
        let n = grid.ncell();
        CellSums {
            grid,
            samples: 0,
            count: vec![0; n],
            sum_v: vec![[0.0; 3]; n],
            sum_v2: vec![[0.0; 3]; n],
            sum_vol: vec![0.0; n],
            sum_flux: vec![[0.0; 3]; n],
        }
    }

    /// Add one sample: positions (m), velocities (m/s) and radii (m).
    pub fn add(&mut self, pos: &[[f64; 3]], vel: &[[f64; 3]], radius: &[f64]) {
        self.samples += 1;
        for ((x, v), r) in pos.iter().zip(vel).zip(radius) {
            let c = self.grid.locate(*x);
            let vol = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
            self.count[c] += 1;
            self.sum_vol[c] += vol;
            for d in 0..3 {
                self.sum_v[c][d] += v[d];
                self.sum_v2[c][d] += v[d] * v[d];
                self.sum_flux[c][d] += vol * v[d];
            }
        }
    }

    /// The averaged fields.
    pub fn fields(&self) -> CellFields {
        let n = self.grid.ncell();
        let per_sample = if self.samples > 0 { 1.0 / (self.samples as f64 * self.grid.cell_volume()) } else { 0.0 };
        let mut f = CellFields { count: self.count.clone(), ..Default::default() };
        for c in 0..n {
            let k = self.count[c] as f64;
            let mean = self.sum_v[c].map(|s| if k > 0.0 { s / k } else { f64::NAN });
            let rms = [0, 1, 2].map(|d| if k > 0.0 { (self.sum_v2[c][d] / k - mean[d] * mean[d]).max(0.0).sqrt() } else { f64::NAN });
            f.mean_v.push(mean);
            f.rms_v.push(rms);
            f.solids_fraction.push(self.sum_vol[c] * per_sample);
            f.solids_flux.push(self.sum_flux[c].map(|s| s * per_sample));
        }
        f
    }
}
