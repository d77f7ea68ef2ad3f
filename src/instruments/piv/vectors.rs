//! The result of an analysis: displacement vectors on the final grid of
//! interrogation windows (px per frame pair; docs/piv.md, "Files"), and
//! their table `x_px,y_px,dx_px,dy_px,valid`.

use super::grid::Grid;
use crate::io::table::fmt::Fixed;
use crate::io::table::TableWriter;
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

/// Vectors of the final pass.
#[derive(Debug, Clone)]
pub struct VectorField {
    pub grid: Grid,
    /// Window centres, px (pixel-centre convention, x right, y down).
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Displacement A -> B, px per frame pair.
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    /// true = measured and accepted; false = replaced (median test, empty
    /// or low-signal window).
    pub valid: Vec<bool>,
    /// Per pass: (window px, vectors, replaced fraction).
    pub passes: Vec<(usize, usize, f64)>,
    /// Windows of the direct-correlation passes that fell back to the FFT.
    pub fft_fallback: usize,
}

/// One line of a vector table (`docs/piv.md`, "Files").
#[derive(Serialize)]
struct VectorRow {
    x_px: Fixed<2>,
    y_px: Fixed<2>,
    dx_px: Fixed<5>,
    dy_px: Fixed<5>,
    valid: u8,
}

impl VectorField {
    /// Write the table `x_px,y_px,dx_px,dy_px,valid`.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let mut t = TableWriter::create(path)?;
        for k in 0..self.x.len() {
            t.row(&VectorRow { x_px: Fixed(self.x[k]), y_px: Fixed(self.y[k]), dx_px: Fixed(self.u[k]), dy_px: Fixed(self.v[k]), valid: self.valid[k] as u8 })?;
        }
        t.finish()
    }

    /// Fraction of the vectors replaced.
    pub fn replaced_fraction(&self) -> f64 {
        let n = self.x.len();
        (n - self.valid.iter().filter(|v| **v).count()) as f64 / n as f64
    }
}
