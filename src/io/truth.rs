//! `truth.h5`: the ground truth of a run (HDF5). Layout:
//!
//! ```text
//! /                       attrs: case, version, seed, axes
//! /resolved_case          string: the case the run used, as JSON
//! /particles/time_s       (n_snap)            snapshot times, s
//! /particles/snap_NNNNNN  attrs: time_s
//!     id                  (N)      u32
//!     radius              (N)      m
//!     position            (N, 3)   m
//!     velocity            (N, 3)   m/s
//!     angular_velocity    (N, 3)   rad/s
//!     moisture            (N)      kg/kg    X_w [4.16], wet runs only
//! /series/<name>          (n)      time series, attr units (time in /series/time_s)
//! /gas                    attrs: cells (3), cell_size_m (3), origin_m (3), axes
//! /gas/inside             (nz, ny, nx) u8      1 inside the domain, 0 in a solid or outside a round column
//! /gas/time_s             (n_gas)             gas snapshot times, s
//! /gas/snap_NNNNNN        attrs: time_s; cell-centre fields, cell index
//!                         (k ny + j) nx + i, shape (nz, ny, nx[, 3])
//!     eps_f               gas volume fraction
//!     u_f                 interstitial gas velocity (m/s)
//!     p                   gauge pressure relative to the outlet (Pa)
//! /wet                    wet runs only (`docs/wet.md`), attrs: restitution, mass_change, volume_growth, evaporation
//! /wet/<series>           (n)      the wet series every wet.every_s (time in /wet/time_s)
//! ```
//!
//! Every dataset carries `units` and `axes` attributes; every non-empty
//! array is chunked along its first axis (about [`CHUNK_VALUES`] values a
//! chunk) and deflate-compressed with shuffle. The
//! file is written under a temporary name and renamed by
//! [`TruthWriter::finish`], which then writes the XDMF sidecar
//! (`truth.xmf`, [`crate::io::xdmf`]).

use crate::io::atomic::TempTarget;
use crate::io::xdmf::{write_xdmf, GasLayout, ParticleSnap};
use crate::V3;
use anyhow::{Context, Result};
use hdf5::types::VarLenUnicode;
use std::path::{Path, PathBuf};

/// Values per chunk of a chunked dataset (384 kB of f64).
pub const CHUNK_VALUES: usize = 49_152;
/// Deflate level of chunked datasets (1 fastest, 9 smallest).
const DEFLATE_LEVEL: u8 = 4;

/// A truth file being written (under a temporary name until [`TruthWriter::finish`]).
pub struct TruthWriter {
    file: hdf5::File,
    temp: TempTarget,
    path: PathBuf,
    snaps: Vec<ParticleSnap>,
    gas: Option<GasLayout>,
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
    /// Moisture content X_w, kg/kg (wet runs only).
    pub moisture: Option<&'a [f64]>,
}

/// The gas grid of a snapshot: cells along (x, y, z), cell size and lower
/// corner (m), and which cells lie outside the domain (cell index
/// (k ny + j) nx + i).
pub struct GasGrid<'a> {
    pub cells: [usize; 3],
    pub h: [f64; 3],
    pub lo: [f64; 3],
    pub blocked: &'a [bool],
}

/// The gas fields of a snapshot, cell-centred, cell index (k ny + j) nx + i.
pub struct GasFields<'a> {
    /// Gas volume fraction (-).
    pub eps: &'a [f64],
    /// Interstitial gas velocity, 3 per cell, m/s.
    pub u: &'a [f64],
    /// Gauge pressure, Pa.
    pub p: &'a [f64],
}

/// Attach a string attribute.
pub fn set_str_attr(loc: &hdf5::Location, name: &str, value: &str) -> Result<()> {
    let v: VarLenUnicode = value.parse().map_err(|e| anyhow::anyhow!("attribute {name}: {e:?}"))?;
    loc.new_attr::<VarLenUnicode>().create(name)?.write_scalar(&v)?;
    Ok(())
}

/// The axes attribute of an array of `shape`: `row` for per-particle
/// arrays, `z, y, x` for grid arrays (a trailing 3 is `component`).
fn axes_of(shape: &[usize], grid: bool) -> String {
    let mut axes: Vec<&str> = if grid { vec!["z", "y", "x"] } else { vec!["row"] };
    if shape.len() > axes.len() {
        axes.push("component (x, y, z)");
    }
    axes.join(", ")
}

/// A dataset, chunked along the first axis and compressed when it is not
/// empty and the HDF5 library has deflate.
fn create<T: hdf5::H5Type>(group: &hdf5::Group, name: &str, shape: &[usize]) -> Result<hdf5::Dataset> {
    let b = group.new_dataset::<T>().shape(shape.to_vec());
    let ds = if shape.first().is_some_and(|&n| n > 0) && hdf5::filters::deflate_available() {
        let mut chunk = shape.to_vec();
        let row: usize = shape[1..].iter().product();
        chunk[0] = shape[0].min((CHUNK_VALUES / row.max(1)).max(1));
        b.chunk(chunk).shuffle().deflate(DEFLATE_LEVEL).create(name)
    } else {
        b.create(name)
    };
    ds.with_context(|| format!("creating dataset {name}"))
}

/// Write a dataset of `T` with a shape, unit and axes (grid or per-row).
fn write_array<T: hdf5::H5Type>(group: &hdf5::Group, name: &str, shape: &[usize], data: &[T], units: &str, grid: bool) -> Result<()> {
    let ds = create::<T>(group, name, shape)?;
    ds.write_raw(data)?;
    set_str_attr(&ds, "units", units)?;
    set_str_attr(&ds, "axes", &axes_of(shape, grid))?;
    Ok(())
}

/// Write a dataset of f64 with a shape and unit (axes `row[, component]`).
pub fn write_f64(group: &hdf5::Group, name: &str, shape: &[usize], data: &[f64], units: &str) -> Result<()> {
    write_array(group, name, shape, data, units, false)
}

fn flatten(v: &[V3]) -> Vec<f64> {
    let mut out = Vec::with_capacity(3 * v.len());
    for x in v {
        out.extend_from_slice(&[x.x, x.y, x.z]);
    }
    out
}

impl TruthWriter {
    /// Start `path` for case `case` with its seed and the resolved case
    /// (JSON text) stored inside.
    pub fn create(path: &Path, case: &str, seed: u64, resolved_case: &str) -> Result<Self> {
        let temp = TempTarget::new(path)?;
        let file = hdf5::File::create(temp.path()).with_context(|| format!("creating {}", temp.path().display()))?;
        set_str_attr(&file, "case", case)?;
        set_str_attr(&file, "version", env!("CARGO_PKG_VERSION"))?;
        set_str_attr(&file, "axes", "x, y, z in m, z up; grid arrays (nz, ny, nx), x fastest")?;
        file.new_attr::<u64>().create("seed")?.write_scalar(&seed)?;
        let text: VarLenUnicode = resolved_case.parse().map_err(|e| anyhow::anyhow!("resolved case: {e:?}"))?;
        let ds = file.new_dataset::<VarLenUnicode>().create("resolved_case")?;
        ds.write_scalar(&text)?;
        set_str_attr(&ds, "format", "json")?;
        file.create_group("particles")?;
        file.create_group("series")?;
        Ok(TruthWriter { file, temp, path: path.to_path_buf(), snaps: Vec::new(), gas: None })
    }

    pub fn file(&self) -> &hdf5::File {
        &self.file
    }

    /// Append a particle snapshot at time `t` (s).
    pub fn write_particles(&mut self, t: f64, p: &ParticleFields) -> Result<()> {
        let name = format!("snap_{:06}", self.snaps.len());
        let g = self.file.group("particles")?.create_group(&name)?;
        g.new_attr::<f64>().create("time_s")?.write_scalar(&t)?;
        let n = p.id.len();
        write_array(&g, "id", &[n], p.id, "1", false)?;
        write_f64(&g, "radius", &[n], p.radius, "m")?;
        write_f64(&g, "position", &[n, 3], &flatten(p.position), "m")?;
        write_f64(&g, "velocity", &[n, 3], &flatten(p.velocity), "m/s")?;
        write_f64(&g, "angular_velocity", &[n, 3], &flatten(p.angular_velocity), "rad/s")?;
        if let Some(x) = p.moisture {
            write_f64(&g, "moisture", &[n], x, "kg/kg")?;
        }
        self.snaps.push(ParticleSnap { time_s: t, count: n, group: format!("/particles/{name}"), moisture: p.moisture.is_some() });
        Ok(())
    }

    /// Write a named time series under /series.
    pub fn write_series(&self, name: &str, data: &[f64], units: &str) -> Result<()> {
        let g = self.file.group("series")?;
        write_f64(&g, name, &[data.len()], data, units)
    }

    /// The /gas group, created with the grid's attributes and mask on the
    /// first snapshot.
    fn gas_group(&mut self, grid: &GasGrid) -> Result<hdf5::Group> {
        if self.gas.is_some() {
            return Ok(self.file.group("gas")?);
        }
        let g = self.file.create_group("gas")?;
        g.new_attr::<u64>().shape([3]).create("cells")?.write_raw(&grid.cells.map(|c| c as u64))?;
        g.new_attr::<f64>().shape([3]).create("cell_size_m")?.write_raw(&grid.h)?;
        g.new_attr::<f64>().shape([3]).create("origin_m")?.write_raw(&grid.lo)?;
        set_str_attr(&g, "axes", "attributes (x, y, z); arrays (z, y, x), x fastest")?;
        let [nx, ny, nz] = grid.cells;
        let inside: Vec<u8> = grid.blocked.iter().map(|&b| u8::from(!b)).collect();
        write_array(&g, "inside", &[nz, ny, nx], &inside, "1", true)?;
        self.gas = Some(GasLayout { cells: grid.cells, h: grid.h, lo: grid.lo, mask: "/gas/inside".into(), snaps: Vec::new() });
        Ok(g)
    }

    /// Append a gas snapshot at time `t` (s).
    pub fn write_gas(&mut self, t: f64, grid: &GasGrid, f: &GasFields) -> Result<()> {
        let root = self.gas_group(grid)?;
        let layout = self.gas.as_mut().expect("gas layout set by gas_group");
        let name = format!("snap_{:06}", layout.snaps.len());
        let g = root.create_group(&name)?;
        g.new_attr::<f64>().create("time_s")?.write_scalar(&t)?;
        let [nx, ny, nz] = grid.cells;
        write_array(&g, "eps_f", &[nz, ny, nx], f.eps, "1", true)?;
        write_array(&g, "u_f", &[nz, ny, nx, 3], f.u, "m/s", true)?;
        write_array(&g, "p", &[nz, ny, nx], f.p, "Pa", true)?;
        layout.snaps.push((t, format!("/gas/{name}")));
        Ok(())
    }

    /// Number of particle snapshots written.
    pub fn snapshots(&self) -> usize {
        self.snaps.len()
    }

    /// Close the file, move it to its final name and write its XDMF sidecar
    /// (same name, extension `xmf`).
    pub fn finish(self) -> Result<()> {
        let times: Vec<f64> = self.snaps.iter().map(|s| s.time_s).collect();
        write_f64(&self.file.group("particles")?, "time_s", &[times.len()], &times, "s")?;
        if let Some(g) = &self.gas {
            let t: Vec<f64> = g.snaps.iter().map(|s| s.0).collect();
            write_f64(&self.file.group("gas")?, "time_s", &[t.len()], &t, "s")?;
        }
        let TruthWriter { file, temp, path, snaps, gas } = self;
        file.close()?;
        temp.commit()?;
        let h5 = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        write_xdmf(&path.with_extension("xmf"), &h5, &snaps, gas.as_ref())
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

/// Call `f` with every particle snapshot of a truth file in time order,
/// one in memory at a time (a long run's snapshots need not fit together).
pub fn for_each_snapshot(path: &Path, mut f: impl FnMut(usize, Snapshot) -> Result<()>) -> Result<()> {
    let file = hdf5::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let g = file.group("particles")?;
    let times: Vec<f64> = g.dataset("time_s")?.read_raw()?;
    for (k, &t) in times.iter().enumerate() {
        f(k, read_snapshot(&g, k, t)?)?;
    }
    Ok(())
}

fn read_snapshot(g: &hdf5::Group, k: usize, t: f64) -> Result<Snapshot> {
    let s = g.group(&format!("snap_{k:06}"))?;
    Ok(Snapshot {
        time_s: t,
        id: s.dataset("id")?.read_raw()?,
        radius: s.dataset("radius")?.read_raw()?,
        position: read3(&s, "position")?,
        velocity: read3(&s, "velocity")?,
        angular_velocity: read3(&s, "angular_velocity")?,
    })
}

/// Read every particle snapshot of a truth file, in time order.
pub fn read_snapshots(path: &Path) -> Result<Vec<Snapshot>> {
    let mut out = Vec::new();
    for_each_snapshot(path, |_, s| {
        out.push(s);
        Ok(())
    })?;
    Ok(out)
}
