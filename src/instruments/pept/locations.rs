//! The analysis' files (docs/pept.md, Files): locations
//! (`t_ms,x_mm,y_mm,z_mm,error_mm` then `n_used,t_first_ms,t_last_ms,valid`),
//! the track (raw and smoothed positions) and the regression velocities.
//! Times in ms, positions in mm, velocities in mm/s; SI inside the crate.

use super::birmingham::Location;
use super::lor::{header_time_unit, TimeUnit};
use super::post::{Track, VelocitySample};
use crate::error::InputError;
use crate::io::bulk::{Format, H5Out};
use crate::io::npy;
use crate::io::table::{self, fmt::Fixed, TableWriter};
use anyhow::Result;
use std::path::Path;

/// Columns of a locations file.
pub const LOCATIONS_HEADER: [&str; 9] = ["t_ms", "x_mm", "y_mm", "z_mm", "error_mm", "n_used", "t_first_ms", "t_last_ms", "valid"];
const TRACK_HEADER: [&str; 9] = ["t_ms", "x_mm", "y_mm", "z_mm", "x_raw_mm", "y_raw_mm", "z_raw_mm", "dt_ms", "segment"];
const VELOCITY_HEADER: [&str; 9] = ["t_ms", "x_mm", "y_mm", "z_mm", "vx_mm_s", "vy_mm_s", "vz_mm_s", "dt_ms", "segment"];

/// A value in s or m written in ms or mm with 4 decimals.
fn milli(v: f64) -> Fixed<4> {
    Fixed(v * 1e3)
}

/// The columns of [`LOCATIONS_HEADER`] for one location, in ms and mm.
fn location_row(l: &Location) -> [f64; 9] {
    let m = |v: f64| v * 1e3;
    [m(l.t), m(l.pos[0]), m(l.pos[1]), m(l.pos[2]), m(l.error), f64::from(l.n_used), m(l.t_first), m(l.t_last), f64::from(u8::from(l.valid))]
}

/// A location from the columns of [`LOCATIONS_HEADER`] (ms, mm).
fn location_of_row(r: &[f64]) -> Location {
    let si = |v: f64| v * 1e-3;
    Location { t: si(r[0]), pos: [si(r[1]), si(r[2]), si(r[3])], error: si(r[4]), n_used: r[5] as u32, t_first: si(r[6]), t_last: si(r[7]), valid: r[8] != 0.0 }
}

/// Units of the columns of [`LOCATIONS_HEADER`].
const LOCATIONS_UNITS: [&str; 9] = ["ms", "mm", "mm", "mm", "mm", "1", "ms", "ms", "1"];

/// Write locations in the format the extension names: CSV (4 decimals),
/// `.npy` (float64 (n, 9), the CSV's columns and units at full precision)
/// or `.h5` (one dataset per column, named and in the units of the CSV).
pub fn write_locations(path: &Path, locs: &[Location]) -> Result<()> {
    match Format::of(path) {
        Format::Csv => write_locations_csv(path, locs),
        Format::Npy => {
            let data: Vec<f64> = locs.iter().flat_map(location_row).collect();
            npy::write_f64(path, &[locs.len(), LOCATIONS_HEADER.len()], &data)
        }
        Format::Hdf5 => {
            let h = H5Out::create(path)?;
            h.attr_str("description", "PEPT locations (spoutlab pept locate): one value per location in each dataset")?;
            let rows: Vec<[f64; 9]> = locs.iter().map(location_row).collect();
            for (c, (name, units)) in LOCATIONS_HEADER.iter().zip(LOCATIONS_UNITS).enumerate() {
                let col: Vec<f64> = rows.iter().map(|r| r[c]).collect();
                match *name {
                    "n_used" => h.dataset(name, &[col.len()], &col.iter().map(|v| *v as u32).collect::<Vec<_>>(), units, "location")?,
                    "valid" => h.dataset(name, &[col.len()], &col.iter().map(|v| *v as u8).collect::<Vec<_>>(), units, "location")?,
                    _ => h.dataset(name, &[col.len()], &col, units, "location")?,
                }
            }
            h.finish()
        }
    }
}

fn write_locations_csv(path: &Path, locs: &[Location]) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    w.header(LOCATIONS_HEADER)?;
    for l in locs {
        w.row(&(milli(l.t), milli(l.pos[0]), milli(l.pos[1]), milli(l.pos[2]), milli(l.error), l.n_used, milli(l.t_first), milli(l.t_last), l.valid as u8))?;
    }
    w.finish()
}

/// Read a locations file: ours, or any `t,x,y,z[,error]` table (mm; t in
/// the header's unit, else `unit`), e.g. the `pept` library's output.
/// Missing columns: error NaN, n_used 0, the sample's span = t, valid.
/// A `.npy` or `.h5` file written by [`write_locations`] reads back
/// whole.
pub fn read_locations(path: &Path, unit: TimeUnit) -> Result<Vec<Location>, InputError> {
    match Format::of(path) {
        Format::Csv => read_locations_csv(path, unit),
        Format::Npy => {
            let a = npy::read_f64(path)?;
            if a.shape.len() != 2 || a.shape[1] != LOCATIONS_HEADER.len() {
                return Err(InputError::new(
                    path,
                    "shape",
                    format!("expected (n, {}) for the columns {}, got {:?}", LOCATIONS_HEADER.len(), LOCATIONS_HEADER.join(","), a.shape),
                ));
            }
            Ok(a.data.chunks_exact(LOCATIONS_HEADER.len()).map(location_of_row).collect())
        }
        Format::Hdf5 => read_locations_h5(path),
    }
}

fn read_locations_h5(path: &Path) -> Result<Vec<Location>, InputError> {
    let f = hdf5::File::open(path).map_err(|e| InputError::new(path, "", format!("not a readable HDF5 file: {e}")))?;
    let mut cols: Vec<Vec<f64>> = Vec::new();
    for name in LOCATIONS_HEADER {
        let ds = f.dataset(name).map_err(|_| InputError::new(path, name, "missing dataset"))?;
        let v: Vec<f64> = ds.read_raw::<f64>().map_err(|e| InputError::new(path, name, format!("not readable as numbers: {e}")))?;
        if cols.first().is_some_and(|c| c.len() != v.len()) {
            return Err(InputError::new(path, name, format!("{} values, {} in t_ms", v.len(), cols[0].len())));
        }
        cols.push(v);
    }
    Ok((0..cols[0].len()).map(|k| location_of_row(&cols.iter().map(|c| c[k]).collect::<Vec<f64>>())).collect())
}

fn read_locations_csv(path: &Path, unit: TimeUnit) -> Result<Vec<Location>, InputError> {
    let tab = table::read_numeric(path, 4, None)?;
    let ts = header_time_unit(&tab.header, unit).to_s();
    let mut out = Vec::with_capacity(tab.rows.len());
    for r in &tab.rows {
        let t = r[0] * ts;
        let error = r.get(4).map(|e| e * 1e-3).unwrap_or(f64::NAN);
        let n_used = r.get(5).map(|v| *v as u32).unwrap_or(0);
        let t_first = r.get(6).map(|v| v * ts).unwrap_or(t);
        let t_last = r.get(7).map(|v| v * ts).unwrap_or(t);
        let valid = r.get(8).map(|v| *v != 0.0).unwrap_or(true);
        out.push(Location { t, pos: [r[1] * 1e-3, r[2] * 1e-3, r[3] * 1e-3], error, n_used, t_first, t_last, valid });
    }
    Ok(out)
}

/// Track file: t_ms, smoothed and raw position (mm), dt_ms, segment.
pub fn write_track(path: &Path, tr: &Track) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    w.header(TRACK_HEADER)?;
    for p in &tr.points {
        w.row(&(milli(p.t), milli(p.pos[0]), milli(p.pos[1]), milli(p.pos[2]), milli(p.raw[0]), milli(p.raw[1]), milli(p.raw[2]), milli(p.dt), p.segment))?;
    }
    w.finish()
}

/// Velocity file: t_ms, mean position (mm), velocity (mm/s, 3 decimals), dt_ms, segment.
pub fn write_velocities(path: &Path, vs: &[VelocitySample]) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    w.header(VELOCITY_HEADER)?;
    let mm_s = |v: f64| Fixed::<3>(v * 1e3);
    for v in vs {
        w.row(&(milli(v.t), milli(v.pos[0]), milli(v.pos[1]), milli(v.pos[2]), mm_s(v.vel[0]), mm_s(v.vel[1]), mm_s(v.vel[2]), milli(v.dt), v.segment))?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locations_round_trip_and_foreign_tables_read() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("loc.csv");
        let l = Location { t: 0.0125, pos: [0.001, -0.002, 0.0305], error: 2.5e-4, n_used: 50, t_first: 0.01, t_last: 0.015, valid: false };
        write_locations(&p, &[l]).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text, "t_ms,x_mm,y_mm,z_mm,error_mm,n_used,t_first_ms,t_last_ms,valid\n12.5000,1.0000,-2.0000,30.5000,0.2500,50,10.0000,15.0000,0\n");
        let back = read_locations(&p, TimeUnit::S).unwrap();
        assert_eq!(back.len(), 1);
        assert!((back[0].t - 0.0125).abs() < 1e-15 && back[0].n_used == 50 && !back[0].valid);
        // the `pept` library's layout: t in s, no error columns
        std::fs::write(&p, "t_s,x,y,z\n0.5,1,2,3\n").unwrap();
        let back = read_locations(&p, TimeUnit::Ms).unwrap();
        assert!(back[0].t == 0.5 && back[0].error.is_nan() && back[0].valid && back[0].t_first == 0.5);
    }

    #[test]
    fn binary_locations_hold_the_csv_numbers() {
        let d = tempfile::tempdir().unwrap();
        let mut rng = 0.137f64;
        let mut next = || {
            rng = (rng * 3.7 + 0.219).fract();
            rng
        };
        let locs: Vec<Location> = (0..57)
            .map(|k| {
                let t = 0.0123 + k as f64 * 0.00731;
                let pos = [next() * 0.2 - 0.1, next() * 0.3 - 0.15, next() * 0.05];
                Location { t, pos, error: next() * 1e-3, n_used: 100 + k as u32, t_first: t - 1.3e-3, t_last: t + 1.7e-3, valid: k % 5 != 2 }
            })
            .collect();
        let csv = d.path().join("loc.csv");
        write_locations(&csv, &locs).unwrap();
        let text = std::fs::read_to_string(&csv).unwrap();
        for ext in ["npy", "h5"] {
            let p = d.path().join(format!("loc.{ext}"));
            write_locations(&p, &locs).unwrap();
            let back = read_locations(&p, TimeUnit::Ms).unwrap();
            assert_eq!(back.len(), locs.len());
            // the binary file at the CSV's precision is the CSV, line by line
            for (line, l) in text.lines().skip(1).zip(&back) {
                let r = location_row(l);
                let fields: Vec<String> = r.iter().enumerate().map(|(c, v)| if c == 5 || c == 8 { format!("{v}") } else { format!("{v:.4}") }).collect();
                assert_eq!(fields.join(","), line, "{ext}");
            }
            for (a, b) in back.iter().zip(&locs) {
                assert!((a.t - b.t).abs() <= 1e-15 && a.n_used == b.n_used && a.valid == b.valid, "{ext}");
                assert!(a.pos.iter().zip(&b.pos).all(|(x, y)| (x - y).abs() <= 4.0 * f64::EPSILON * y.abs()), "{ext}: full precision");
            }
        }
        let p = d.path().join("bad.npy");
        npy::write_f64(&p, &[2, 3], &[0.0; 6]).unwrap();
        assert!(read_locations(&p, TimeUnit::Ms).unwrap_err().to_string().contains("bad.npy: shape: expected (n, 9)"));
    }
}
