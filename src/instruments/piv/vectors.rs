//! The result of an analysis: displacement vectors on the final grid of
//! interrogation windows (px per frame pair; docs/piv.md, "Files"), and
//! their table `x_px,y_px,dx_px,dy_px,valid`.

use super::grid::Grid;
use crate::io::bulk::{Format, H5Out};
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

    /// Write the vectors in the format the extension names: the CSV table,
    /// or (`.h5`) a stack of one pair in the layout of [`write_stack_h5`].
    pub fn write(&self, path: &Path) -> Result<()> {
        match Format::of(path) {
            Format::Hdf5 => write_stack_h5(path, &[self], None),
            Format::Npy => anyhow::bail!("{}: vectors are written as .csv or .h5", path.display()),
            Format::Csv => self.write_csv(path),
        }
    }

    /// Fraction of the vectors replaced.
    pub fn replaced_fraction(&self) -> f64 {
        let n = self.x.len();
        (n - self.valid.iter().filter(|v| **v).count()) as f64 / n as f64
    }
}

/// A stack of vector fields on one grid as HDF5 (docs/interface.md,
/// "VECTORS.h5"): `x_px`, `y_px` (n) window centres; `dx_px`, `dy_px`
/// (pairs, n) displacements; `valid` (pairs, n; u8); `time_s` (pairs) when
/// given; root attributes `grid_nx`, `grid_ny` (vector k at row k / nx,
/// column k % nx), `window_px`, `step_px`. All fields must share the grid.
pub fn write_stack_h5(path: &Path, fields: &[&VectorField], times: Option<&[f64]>) -> Result<()> {
    let first = fields.first().ok_or_else(|| anyhow::anyhow!("{}: no vector fields to write", path.display()))?;
    if let Some(k) = fields.iter().position(|f| f.x != first.x || f.y != first.y) {
        anyhow::bail!("{}: pair {k} has another vector grid than pair 0", path.display());
    }
    let (pairs, n) = (fields.len(), first.x.len());
    let h = H5Out::create(path)?;
    h.attr_str("description", "PIV vector fields (spoutlab piv): displacement A -> B per frame pair, px; x right, y down, pixel-centre origin")?;
    let g = &first.grid;
    for (name, v) in [("grid_nx", g.nx), ("grid_ny", g.ny), ("window_px", g.win), ("step_px", g.step)] {
        h.root().new_attr::<u64>().create(name)?.write_scalar(&(v as u64))?;
    }
    h.dataset("x_px", &[n], &first.x, "px", "vector")?;
    h.dataset("y_px", &[n], &first.y, "px", "vector")?;
    let stack = |get: &dyn Fn(&VectorField) -> &[f64]| fields.iter().flat_map(|f| get(f).iter().copied()).collect::<Vec<f64>>();
    h.dataset("dx_px", &[pairs, n], &stack(&|f| &f.u), "px", "pair, vector")?;
    h.dataset("dy_px", &[pairs, n], &stack(&|f| &f.v), "px", "pair, vector")?;
    let valid: Vec<u8> = fields.iter().flat_map(|f| f.valid.iter().map(|&b| u8::from(b))).collect();
    h.dataset("valid", &[pairs, n], &valid, "1", "pair, vector; 1 measured, 0 replaced")?;
    if let Some(t) = times {
        anyhow::ensure!(t.len() == pairs, "{}: {} times for {pairs} pairs", path.display(), t.len());
        h.dataset("time_s", &[pairs], t, "s", "pair")?;
    }
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(shift: f64) -> VectorField {
        let grid = Grid { win: 32, step: 16, nx: 3, ny: 2, x0: 4, y0: 6 };
        let x: Vec<f64> = (0..6).map(|k| 19.5 + 16.0 * (k % 3) as f64).collect();
        let y: Vec<f64> = (0..6).map(|k| 21.5 + 16.0 * (k / 3) as f64).collect();
        let u = (0..6).map(|k| 0.37 * k as f64 - 1.13 + shift).collect();
        let v = (0..6).map(|k| -0.291 * k as f64 + 0.7 * shift).collect();
        VectorField { grid, x, y, u, v, valid: (0..6).map(|k| k != 4).collect(), passes: vec![], fft_fallback: 0 }
    }

    #[test]
    fn a_stack_holds_the_numbers_of_the_csv_tables() {
        let d = tempfile::tempdir().unwrap();
        let fs = [field(0.0), field(0.613)];
        let p = d.path().join("v.h5");
        write_stack_h5(&p, &[&fs[0], &fs[1]], Some(&[0.1, 0.2])).unwrap();
        let f = hdf5::File::open(&p).unwrap();
        let dx = f.dataset("dx_px").unwrap();
        assert_eq!(dx.shape(), vec![2, 6]);
        let (dx, dy) = (dx.read_raw::<f64>().unwrap(), f.dataset("dy_px").unwrap().read_raw::<f64>().unwrap());
        let valid = f.dataset("valid").unwrap().read_raw::<u8>().unwrap();
        let (x, y) = (f.dataset("x_px").unwrap().read_raw::<f64>().unwrap(), f.dataset("y_px").unwrap().read_raw::<f64>().unwrap());
        assert_eq!(f.attr("grid_nx").unwrap().read_scalar::<u64>().unwrap(), 3);
        for (j, vf) in fs.iter().enumerate() {
            let csv = d.path().join(format!("p{j}.csv"));
            vf.write(&csv).unwrap();
            let text = std::fs::read_to_string(&csv).unwrap();
            for (k, line) in text.lines().skip(1).enumerate() {
                let i = j * 6 + k;
                assert_eq!(line, format!("{:.2},{:.2},{:.5},{:.5},{}", x[k], y[k], dx[i], dy[i], valid[i]));
            }
        }
        let mut other = field(0.0);
        other.x[2] += 1.0;
        assert!(write_stack_h5(&d.path().join("w.h5"), &[&fs[0], &other], None).unwrap_err().to_string().contains("pair 1 has another vector grid"));
    }
}
