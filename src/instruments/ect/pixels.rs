//! The image grid (docs/ect.md, "Sensor and field model"): n x n pixels
//! over [-R, R]^2 (R the inner radius, m), pixel (row, col) centred at
//! x = -R + (col + 0.5) 2R/n, y = -R + (row + 0.5) 2R/n, index row * n + col
//! (row 0 at the bottom); a pixel is active when its centre lies inside
//! r < R. Also the share of each mesh element's area in each pixel, which
//! integrates [6.1] over the pixels.

use super::fem::Fem;

#[derive(Debug, Clone)]
pub struct PixelGrid {
    pub n: usize,
    /// Inner radius R, m.
    pub r: f64,
    pub active: Vec<bool>,
    /// Indices of the active pixels, ascending.
    pub active_idx: Vec<usize>,
}

impl PixelGrid {
    pub fn new(n: usize, r: f64) -> PixelGrid {
        let mut active = vec![false; n * n];
        for row in 0..n {
            for col in 0..n {
                let (x, y) = center(n, r, row, col);
                active[row * n + col] = x * x + y * y < r * r;
            }
        }
        let active_idx = (0..n * n).filter(|&p| active[p]).collect();
        PixelGrid { n, r, active, active_idx }
    }
    pub fn center(&self, row: usize, col: usize) -> (f64, f64) {
        center(self.n, self.r, row, col)
    }
    pub fn width(&self) -> f64 {
        2.0 * self.r / self.n as f64
    }
    /// Pixel index containing (x, y) (m, origin on the axis), if in the grid.
    pub fn index_of(&self, x: f64, y: f64) -> Option<usize> {
        let w = self.width();
        let col = ((x + self.r) / w).floor();
        let row = ((y + self.r) / w).floor();
        if col < 0.0 || row < 0.0 || col >= self.n as f64 || row >= self.n as f64 {
            return None;
        }
        Some(row as usize * self.n + col as usize)
    }
    /// Per-pixel mean of `f(x, y)` over the in-circle part of each pixel
    /// (k x k sub-samples per pixel); inactive pixels get 0.
    pub fn average<F: Fn(f64, f64) -> f64>(&self, k: usize, f: F) -> Vec<f64> {
        let w = self.width();
        let mut out = vec![0.0; self.n * self.n];
        for &p in &self.active_idx {
            let (row, col) = (p / self.n, p % self.n);
            let (x0, y0) = (-self.r + col as f64 * w, -self.r + row as f64 * w);
            let (mut s, mut m) = (0.0, 0usize);
            for i in 0..k {
                for j in 0..k {
                    let x = x0 + (i as f64 + 0.5) * w / k as f64;
                    let y = y0 + (j as f64 + 0.5) * w / k as f64;
                    if x * x + y * y < self.r * self.r {
                        s += f(x, y);
                        m += 1;
                    }
                }
            }
            out[p] = if m > 0 { s / m as f64 } else { 0.0 };
        }
        out
    }
}

fn center(n: usize, r: f64, row: usize, col: usize) -> (f64, f64) {
    let w = 2.0 * r / n as f64;
    (-r + (col as f64 + 0.5) * w, -r + (row as f64 + 0.5) * w)
}

/// For each interior element of `fem` (in `fem.interior` order): the
/// active pixels it overlaps with the share of its area in each (9 equal
/// sub-triangles). Shares falling into inactive pixels are dropped.
pub fn element_pixel_weights(fem: &Fem, grid: &PixelGrid) -> Vec<Vec<(usize, f64)>> {
    fem.interior
        .iter()
        .map(|&e| {
            let pts = fem.mesh.subpoints(e, 3);
            let share = 1.0 / pts.len() as f64;
            let mut v: Vec<(usize, f64)> = Vec::new();
            for p in pts {
                if let Some(px) = grid.index_of(p[0], p[1]) {
                    if grid.active[px] {
                        match v.iter_mut().find(|(q, _)| *q == px) {
                            Some(x) => x.1 += share,
                            None => v.push((px, share)),
                        }
                    }
                }
            }
            v
        })
        .collect()
}
