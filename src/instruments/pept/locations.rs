//! The analysis' files (docs/pept.md, Files): locations
//! (`t_ms,x_mm,y_mm,z_mm,error_mm` then `n_used,t_first_ms,t_last_ms,valid`),
//! the track (raw and smoothed positions) and the regression velocities.
//! Times in ms, positions in mm, velocities in mm/s; SI inside the crate.

use super::birmingham::Location;
use super::lor::{header_time_unit, TimeUnit};
use super::post::{Track, VelocitySample};
use crate::error::InputError;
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

pub fn write_locations(path: &Path, locs: &[Location]) -> Result<()> {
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
pub fn read_locations(path: &Path, unit: TimeUnit) -> Result<Vec<Location>, InputError> {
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
}
