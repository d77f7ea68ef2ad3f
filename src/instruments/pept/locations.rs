//! Locations files (`interface.md`): header `t_ms,x_mm,y_mm,z_mm,error_mm`
//! followed by our extra columns `n_used,t_first_ms,t_last_ms,valid`; and
//! track files (smoothed positions and velocities).

use super::birmingham::Location;
use super::lor::{read_table, TimeUnit};
use super::post::{Track, VelocitySample};
use crate::error::InputError;
use crate::io::atomic::write_atomic;
use anyhow::Result;
use std::fmt::Write as _;
use std::path::Path;

pub const LOCATIONS_HEADER: &str = "t_ms,x_mm,y_mm,z_mm,error_mm,n_used,t_first_ms,t_last_ms,valid";

pub fn write_locations(path: &Path, locs: &[Location]) -> Result<()> {
    let mut s = String::with_capacity(locs.len() * 90 + 100);
    s.push_str(LOCATIONS_HEADER);
    s.push('\n');
    for l in locs {
        let _ = writeln!(
            s,
            "{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.4},{:.4},{}",
            l.t * 1e3,
            l.pos[0] * 1e3,
            l.pos[1] * 1e3,
            l.pos[2] * 1e3,
            l.error * 1e3,
            l.n_used,
            l.t_first * 1e3,
            l.t_last * 1e3,
            l.valid as u8
        );
    }
    write_atomic(path, s.as_bytes())
}

/// Read a locations file: ours, or any `t,x,y,z[,error]` table (mm; t in
/// the header's unit, else `unit`), e.g. the `pept` library's output.
pub fn read_locations(path: &Path, unit: TimeUnit) -> Result<Vec<Location>, InputError> {
    let tab = read_table(path, 4, None)?;
    let ts = super::lor::header_time_unit(&tab.header, unit).to_s();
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

/// Track file: t_ms, raw and smoothed position (mm), dt_ms, segment.
pub fn write_track(path: &Path, tr: &Track) -> Result<()> {
    let mut s = String::from("t_ms,x_mm,y_mm,z_mm,x_raw_mm,y_raw_mm,z_raw_mm,dt_ms,segment\n");
    for p in &tr.points {
        let _ = writeln!(
            s,
            "{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{}",
            p.t * 1e3,
            p.pos[0] * 1e3,
            p.pos[1] * 1e3,
            p.pos[2] * 1e3,
            p.raw[0] * 1e3,
            p.raw[1] * 1e3,
            p.raw[2] * 1e3,
            p.dt * 1e3,
            p.segment
        );
    }
    write_atomic(path, s.as_bytes())
}

/// Velocity file: t_ms, mean position (mm), velocity (mm/s), dt_ms, segment.
pub fn write_velocities(path: &Path, vs: &[VelocitySample]) -> Result<()> {
    let mut s = String::from("t_ms,x_mm,y_mm,z_mm,vx_mm_s,vy_mm_s,vz_mm_s,dt_ms,segment\n");
    for v in vs {
        let _ = writeln!(
            s,
            "{:.4},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{:.4},{}",
            v.t * 1e3,
            v.pos[0] * 1e3,
            v.pos[1] * 1e3,
            v.pos[2] * 1e3,
            v.vel[0] * 1e3,
            v.vel[1] * 1e3,
            v.vel[2] * 1e3,
            v.dt * 1e3,
            v.segment
        );
    }
    write_atomic(path, s.as_bytes())
}

/// Read a track file back (for `pept maps`).
pub fn read_track_points(path: &Path) -> Result<Vec<super::post::TrackPoint>, InputError> {
    let tab = read_table(path, 9, None)?;
    Ok(tab
        .rows
        .iter()
        .map(|r| super::post::TrackPoint {
            t: r[0] * 1e-3,
            pos: [r[1] * 1e-3, r[2] * 1e-3, r[3] * 1e-3],
            raw: [r[4] * 1e-3, r[5] * 1e-3, r[6] * 1e-3],
            dt: r[7] * 1e-3,
            segment: r[8] as u32,
        })
        .collect())
}

pub fn read_velocities(path: &Path) -> Result<Vec<VelocitySample>, InputError> {
    let tab = read_table(path, 9, None)?;
    Ok(tab
        .rows
        .iter()
        .map(|r| VelocitySample {
            t: r[0] * 1e-3,
            pos: [r[1] * 1e-3, r[2] * 1e-3, r[3] * 1e-3],
            vel: [r[4] * 1e-3, r[5] * 1e-3, r[6] * 1e-3],
            dt: r[7] * 1e-3,
            segment: r[8] as u32,
        })
        .collect())
}
