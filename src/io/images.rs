//! Stacks of square images (frames x rows x cols, C order) as `.npy` or
//! HDF5 (docs/interface.md, "IMAGE.npy, IMAGE.h5"). Pixel (row, col) has
//! its centre at x = x0 + (col + 0.5) h, y = y0 + (row + 0.5) h; pixels
//! outside the imaged region are NaN.
//!
//! - `.npy`: the first field in `PATH` (float64, shape (frames, n, n)), each
//!   further field in `PATH_<name>.npy`, the frame labels in
//!   `PATH_labels.csv` (`frame,label`).
//! - `.h5`: one file, a dataset per field (frames, n, n) with `units` and
//!   `axes`, `labels` (frames), `active` (n, n; u8, 1 inside), `x_m` and
//!   `y_m` (pixel centres, n each), root attributes `pixels`,
//!   `pixel_size_m`, `origin_m` (x0, y0), and the caller's extra attributes.

use crate::io::atomic::AtomicFile;
use crate::io::bulk::{sibling, H5Out};
use crate::io::table::TableWriter;
use anyhow::{Context, Result};
use npyz::WriterBuilder;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Where the pixels of a stack lie.
#[derive(Clone, Copy)]
pub struct StackGeometry<'a> {
    /// Pixels per side.
    pub n: usize,
    /// Pixel size h, m.
    pub pixel_size_m: f64,
    /// Lower corner (x0, y0) of pixel (0, 0), m.
    pub origin_m: [f64; 2],
    /// Inside the imaged region, per pixel (row n + col).
    pub active: &'a [bool],
}

/// One field of a stack: name, unit, and its value at (frame, pixel index).
pub struct Field<'a> {
    pub name: &'a str,
    pub units: &'a str,
    pub value: &'a (dyn Fn(usize, usize) -> f64 + Sync),
}

/// The values of `field` for all frames, NaN outside the region.
fn values(frames: usize, g: StackGeometry, field: &Field) -> Vec<f64> {
    let np = g.n * g.n;
    let mut v = vec![f64::NAN; frames * np];
    for (j, img) in v.chunks_exact_mut(np.max(1)).enumerate() {
        for (p, x) in img.iter_mut().enumerate() {
            if g.active[p] {
                *x = (field.value)(j, p);
            }
        }
    }
    v
}

/// Write one float64 array (C order, little-endian) to `path`, atomically.
fn write_npy_array(path: &Path, shape: &[u64], data: &[f64]) -> Result<()> {
    let mut file = BufWriter::with_capacity(1 << 20, AtomicFile::create(path)?);
    {
        let mut w =
            npyz::WriteOptions::new().default_dtype().shape(shape).writer(&mut file).begin_nd().with_context(|| format!("writing {}", path.display()))?;
        w.extend(data.iter().copied()).with_context(|| format!("writing {}", path.display()))?;
        w.finish().with_context(|| format!("writing {}", path.display()))?;
    }
    file.flush().with_context(|| format!("writing {}", path.display()))?;
    file.into_inner().map_err(|e| anyhow::anyhow!("writing {}: {}", path.display(), e.error()))?.commit()
}

/// The stack as `.npy` files: `path` holds `fields[0]`, `PATH_<name>.npy`
/// the others, `PATH_labels.csv` the labels.
pub fn write_npy(path: &Path, labels: &[String], g: StackGeometry, fields: &[Field]) -> Result<()> {
    let shape = [labels.len() as u64, g.n as u64, g.n as u64];
    for (k, f) in fields.iter().enumerate() {
        let p = if k == 0 { path.to_path_buf() } else { sibling(path, &format!("_{}", f.name), "npy") };
        write_npy_array(&p, &shape, &values(labels.len(), g, f))?;
    }
    let mut w = TableWriter::create(&sibling(path, "_labels", "csv"))?;
    w.header(["frame", "label"])?;
    for (j, l) in labels.iter().enumerate() {
        w.row(&(j, l))?;
    }
    w.finish()
}

/// The stack as one HDF5 file; `attrs` are extra root attributes (name,
/// value, unit in the name).
pub fn write_h5(path: &Path, labels: &[String], g: StackGeometry, fields: &[Field], attrs: &[(&str, f64)], description: &str) -> Result<()> {
    let h = H5Out::create(path)?;
    h.attr_str("description", description)?;
    h.attr_str("axes", "frame, row (y), col (x); pixel (row, col) centred at x = x0 + (col + 0.5) h, y = y0 + (row + 0.5) h")?;
    h.root().new_attr::<u64>().create("pixels")?.write_scalar(&(g.n as u64))?;
    h.attr_f64("pixel_size_m", &[g.pixel_size_m])?;
    h.attr_f64("origin_m", &g.origin_m)?;
    for (name, v) in attrs {
        h.attr_f64(name, &[*v])?;
    }
    let shape = [labels.len(), g.n, g.n];
    for f in fields {
        h.dataset(f.name, &shape, &values(labels.len(), g, f), f.units, "frame, row (y), col (x); NaN outside the imaged region")?;
    }
    h.strings("labels", labels, "frame")?;
    let active: Vec<u8> = g.active.iter().map(|&a| a as u8).collect();
    h.dataset("active", &[g.n, g.n], &active, "1", "row (y), col (x); 1 inside the imaged region")?;
    let centres = |x0: f64| (0..g.n).map(|k| x0 + (k as f64 + 0.5) * g.pixel_size_m).collect::<Vec<f64>>();
    h.dataset("x_m", &[g.n], &centres(g.origin_m[0]), "m", "col")?;
    h.dataset("y_m", &[g.n], &centres(g.origin_m[1]), "m", "row")?;
    h.finish()
}
