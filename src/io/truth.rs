//! `truth.h5`: the ground truth of a run (HDF5). Layout:
//!
//! ```text
//! /                       attrs: case, version, seed
//! /particles/time_s       (n_snap)            snapshot times, s
//! /particles/snap_NNNNNN  attrs: time_s
//!     id                  (N)      u32
//!     radius              (N)      m
//!     position            (N, 3)   m
//!     velocity            (N, 3)   m/s
//!     angular_velocity    (N, 3)   rad/s
//! /series/<name>          (n)      time series, attr units (time in /series/time_s)
//! /gas                    attrs: cells (3), cell_size_m (3), origin_m (3)
//! /gas/time_s             (n_gas)             gas snapshot times, s
//! /gas/snap_NNNNNN        attrs: time_s; cell-centre fields, cell index
//!                         (k ny + j) nx + i, shape (nz, ny, nx[, 3])
//!     eps_f               gas volume fraction
//!     u_f                 interstitial gas velocity (m/s)
//!     p                   gauge pressure relative to the outlet (Pa)
//! ```
//!
//! Every dataset carries a `units` attribute. The file is written under a
//! temporary name and renamed by [`TruthWriter::finish`].

use crate::io::atomic::TempTarget;
use crate::V3;
use anyhow::{Context, Result};
use hdf5::types::VarLenUnicode;
use std::path::Path;

/// A truth file being written (under a temporary name until [`TruthWriter::finish`]).
pub struct TruthWriter {
    file: hdf5::File,
    temp: TempTarget,
    times: Vec<f64>,
    gas_times: Vec<f64>,
}

/// The per-particle arrays of one snapshot (SI units).
pub struct ParticleFields<'a> {
    pub id: &'a [u32],
    /// m
    pub radius: &'a [f64],
    /// m
    pub position: &'a [V3],
    /// m/s
    pub velocity: &'a [V3],
    /// rad/s
    pub angular_velocity: &'a [V3],
}

/// Attach a string attribute.
pub fn set_str_attr(loc: &hdf5::Location, name: &str, value: &str) -> Result<()> {
    let v: VarLenUnicode = value.parse().map_err(|e| anyhow::anyhow!("attribute {name}: {e:?}"))?;
    loc.new_attr::<VarLenUnicode>().create(name)?.write_scalar(&v)?;
    Ok(())
}

/// Write a dataset of f64 with a shape and unit.
pub fn write_f64(group: &hdf5::Group, name: &str, shape: &[usize], data: &[f64], units: &str) -> Result<()> {
    let ds = group.new_dataset::<f64>().shape(shape.to_vec()).create(name).with_context(|| format!("creating dataset {name}"))?;
    ds.write_raw(data)?;
    set_str_attr(&ds, "units", units)?;
    Ok(())
}

fn flatten(v: &[V3]) -> Vec<f64> {
    let mut out = Vec::with_capacity(3 * v.len());
    for x in v {
        out.extend_from_slice(&[x.x, x.y, x.z]);
    }
    out
}

impl TruthWriter {
    pub fn create(path: &Path, case: &str, seed: u64) -> Result<Self> {
        let temp = TempTarget::new(path)?;
        let file = hdf5::File::create(temp.path()).with_context(|| format!("creating {}", temp.path().display()))?;
        set_str_attr(&file, "case", case)?;
        set_str_attr(&file, "version", env!("CARGO_PKG_VERSION"))?;
        file.new_attr::<u64>().create("seed")?.write_scalar(&seed)?;
        file.create_group("particles")?;
        file.create_group("series")?;
        Ok(TruthWriter { file, temp, times: Vec::new(), gas_times: Vec::new() })
    }

    pub fn file(&self) -> &hdf5::File {
        &self.file
    }

    /// Append a particle snapshot at time `t` (s).
    pub fn write_particles(&mut self, t: f64, p: &ParticleFields) -> Result<()> {
        let g = self.file.group("particles")?.create_group(&format!("snap_{:06}", self.times.len()))?;
        g.new_attr::<f64>().create("time_s")?.write_scalar(&t)?;
        let n = p.id.len();
        let ids = g.new_dataset::<u32>().shape([n]).create("id")?;
        ids.write_raw(p.id)?;
        set_str_attr(&ids, "units", "1")?;
        write_f64(&g, "radius", &[n], p.radius, "m")?;
        write_f64(&g, "position", &[n, 3], &flatten(p.position), "m")?;
        write_f64(&g, "velocity", &[n, 3], &flatten(p.velocity), "m/s")?;
        write_f64(&g, "angular_velocity", &[n, 3], &flatten(p.angular_velocity), "rad/s")?;
        self.times.push(t);
        Ok(())
    }

    /// Write a named time series under /series.
    pub fn write_series(&self, name: &str, data: &[f64], units: &str) -> Result<()> {
        let g = self.file.group("series")?;
        write_f64(&g, name, &[data.len()], data, units)
    }

    /// Append a gas snapshot at time `t` (s): cell-centre eps_f, u_f (3 per
    /// cell) and gauge p on a grid of `cells` (nx, ny, nz) cells of size `h` (m).
    pub fn write_gas(&mut self, t: f64, cells: [usize; 3], h: [f64; 3], eps: &[f64], u: &[f64], p: &[f64]) -> Result<()> {
        let root = match self.file.group("gas") {
            Ok(g) => g,
            Err(_) => {
                let g = self.file.create_group("gas")?;
                g.new_attr::<u64>().shape([3]).create("cells")?.write_raw(&cells.map(|c| c as u64))?;
                g.new_attr::<f64>().shape([3]).create("cell_size_m")?.write_raw(&h)?;
                g.new_attr::<f64>().shape([3]).create("origin_m")?.write_raw(&[0.0f64; 3])?;
                g
            }
        };
        let g = root.create_group(&format!("snap_{:06}", self.gas_times.len()))?;
        g.new_attr::<f64>().create("time_s")?.write_scalar(&t)?;
        let [nx, ny, nz] = cells;
        write_f64(&g, "eps_f", &[nz, ny, nx], eps, "1")?;
        write_f64(&g, "u_f", &[nz, ny, nx, 3], u, "m/s")?;
        write_f64(&g, "p", &[nz, ny, nx], p, "Pa")?;
        self.gas_times.push(t);
        Ok(())
    }

    /// Number of particle snapshots written.
    pub fn snapshots(&self) -> usize {
        self.times.len()
    }

    /// Close the file and move it to its final name.
    pub fn finish(self) -> Result<()> {
        let g = self.file.group("particles")?;
        write_f64(&g, "time_s", &[self.times.len()], &self.times, "s")?;
        if !self.gas_times.is_empty() {
            write_f64(&self.file.group("gas")?, "time_s", &[self.gas_times.len()], &self.gas_times, "s")?;
        }
        let TruthWriter { file, temp, .. } = self;
        file.close()?;
        temp.commit()
    }

    /// Abandon the file (a failed run): close and remove the temporary.
    pub fn abandon(self) {
        let TruthWriter { file, temp, .. } = self;
        let _ = file.close();
        drop(temp);
    }
}

/// Read one particle snapshot (positions, velocities, radii) back; used by
/// instruments that work on a finished run and by tests.
pub struct Snapshot {
    pub time_s: f64,
    pub id: Vec<u32>,
    pub radius: Vec<f64>,
    pub position: Vec<[f64; 3]>,
    pub velocity: Vec<[f64; 3]>,
    pub angular_velocity: Vec<[f64; 3]>,
}

fn read3(g: &hdf5::Group, name: &str) -> Result<Vec<[f64; 3]>> {
    let v: Vec<f64> = g.dataset(name)?.read_raw()?;
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Read every particle snapshot of a truth file, in time order.
pub fn read_snapshots(path: &Path) -> Result<Vec<Snapshot>> {
    let file = hdf5::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let g = file.group("particles")?;
    let times: Vec<f64> = g.dataset("time_s")?.read_raw()?;
    let mut out = Vec::with_capacity(times.len());
    for (k, &t) in times.iter().enumerate() {
        let s = g.group(&format!("snap_{k:06}"))?;
        out.push(Snapshot {
            time_s: t,
            id: s.dataset("id")?.read_raw()?,
            radius: s.dataset("radius")?.read_raw()?,
            position: read3(&s, "position")?,
            velocity: read3(&s, "velocity")?,
            angular_velocity: read3(&s, "angular_velocity")?,
        });
    }
    Ok(out)
}
