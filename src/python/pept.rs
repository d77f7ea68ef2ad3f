//! PEPT on numpy arrays, in the units of the files (docs/interface.md,
//! LORS.csv and Locations): time ms, positions mm, velocities mm/s, in the
//! camera frame (y between the heads). Synthetic LoRs from an analytic path
//! (`pept synth`), the Birmingham method (`pept locate`), the track and its
//! velocities [5.1] (`pept track`) and the scores against a true trajectory
//! (`pept score`).

use super::conv::{arg_err, array2, input_err, json, pooled, py_err, rows, worker_count};
use crate::instruments::pept::birmingham::{locate_all, prepare, Fopt, LocateOpts, Location};
use crate::instruments::pept::camera::{load_camera, Camera};
use crate::instruments::pept::emulate::{activity_for_rate, emulate, EmuParams};
use crate::instruments::pept::locations::read_locations;
use crate::instruments::pept::lor::{Lor, TimeUnit};
use crate::instruments::pept::post::{build_track, TrackOpts, VelocitySample};
use crate::instruments::pept::score::{score_locations, score_velocities};
use crate::instruments::pept::track::{read_truth, AnalyticPath, Trajectory};
use numpy::{PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use std::path::Path;

/// mm -> m for a 3-vector starting at column `c` of a row.
fn m3(r: &[f64], c: usize) -> [f64; 3] {
    [r[c] * 1e-3, r[c + 1] * 1e-3, r[c + 2] * 1e-3]
}

fn mm3(v: [f64; 3]) -> [f64; 3] {
    [v[0] * 1e3, v[1] * 1e3, v[2] * 1e3]
}

/// A 3-vector argument in mm, as m.
fn vec_mm(name: &str, v: &PyReadonlyArray1<'_, f64>) -> PyResult<[f64; 3]> {
    let (d, _) = super::conv::f64_data(name, v)?;
    match d {
        [x, y, z] => Ok([x * 1e-3, y * 1e-3, z * 1e-3]),
        _ => Err(arg_err(name, format!("needs 3 values (mm), got {}", d.len()))),
    }
}

/// A table written as CSV text with `header` (exact decimal round trip) to
/// a temporary file and read back by `read`: user arrays go through the
/// same readers as the command's files.
fn through_file<T>(header: &str, data: &[f64], cols: usize, read: impl FnOnce(&Path) -> Result<T, crate::error::InputError>) -> PyResult<T> {
    use std::fmt::Write;
    let mut text = String::with_capacity(data.len() * 12);
    text.push_str(header);
    text.push('\n');
    for r in data.chunks_exact(cols) {
        let line: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        let _ = writeln!(text, "{}", line.join(","));
    }
    let dir = tempfile::tempdir().map_err(|e| py_err(e.into()))?;
    let p = dir.path().join("table.csv");
    std::fs::write(&p, text).map_err(|e| py_err(e.into()))?;
    read(&p).map_err(input_err)
}

/// A truth array (t_ms, x, y, z mm[, vx, vy, vz mm/s[, segment[, particle]]])
/// as the `pept score --truth` reader makes it (missing velocities from
/// central differences).
fn truth_of(truth: &PyReadonlyArray2<'_, f64>) -> PyResult<Trajectory> {
    let (d, _, c) = rows("truth", truth, 4)?;
    let names = ["t_ms", "x_mm", "y_mm", "z_mm", "vx_mm_s", "vy_mm_s", "vz_mm_s", "segment", "particle_id"];
    if c > names.len() {
        return Err(arg_err("truth", format!("has {c} columns, at most {}", names.len())));
    }
    through_file(&names[..c].join(","), d, c, |p| read_truth(p, TimeUnit::Ms))
}

/// Locations (t_ms, x, y, z mm[, error_mm, n_used, t_first_ms, t_last_ms,
/// valid]) as the `pept score` / `pept track` reader makes them.
fn locations_of(locs: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Location>> {
    let (d, _, c) = rows("locations", locs, 4)?;
    let names = crate::instruments::pept::locations::LOCATIONS_HEADER;
    if c > names.len() {
        return Err(arg_err("locations", format!("has {c} columns, at most {}", names.len())));
    }
    through_file(&names[..c].join(","), d, c, |p| read_locations(p, TimeUnit::Ms))
}

/// Locations as an (n, 9) array in the LOCATIONS layout.
fn locations_array<'py>(py: Python<'py>, locs: &[Location]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let mut out = Vec::with_capacity(locs.len() * 9);
    for l in locs {
        let p = mm3(l.pos);
        out.extend_from_slice(&[l.t * 1e3, p[0], p[1], p[2], l.error * 1e3, l.n_used as f64, l.t_first * 1e3, l.t_last * 1e3, l.valid as u8 as f64]);
    }
    array2(py, locs.len(), 9, out)
}

type SynthOut<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, String);

/// LoRs of an analytic tracer path through the emulator (`pept synth`):
/// lors (n, 7) = t_ms, x1, y1, z1, x2, y2, z2 mm; truth (m, 7) = t_ms, x,
/// y, z mm, vx, vy, vz mm/s every 1 ms; and a JSON summary (counts of
/// random and scattered lines, activity MBq).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (path, duration_s, centre_mm, radius_mm, freq, pitch_mm, from_mm, to_mm, rate, activity_mbq, random_fraction, scatter_fraction, positron_range_mm, acollinearity_deg, camera, fwhm_mm, seed))]
fn pept_synth<'py>(
    py: Python<'py>,
    path: &str,
    duration_s: f64,
    centre_mm: PyReadonlyArray1<'py, f64>,
    radius_mm: f64,
    freq: f64,
    pitch_mm: f64,
    from_mm: PyReadonlyArray1<'py, f64>,
    to_mm: PyReadonlyArray1<'py, f64>,
    rate: Option<f64>,
    activity_mbq: f64,
    random_fraction: f64,
    scatter_fraction: f64,
    positron_range_mm: f64,
    acollinearity_deg: f64,
    camera: &str,
    fwhm_mm: Option<f64>,
    seed: u64,
) -> PyResult<SynthOut<'py>> {
    if !(duration_s > 0.0 && duration_s.is_finite() && duration_s <= 3600.0) {
        return Err(arg_err("duration_s", format!("{duration_s} must be in (0, 3600] s")));
    }
    let centre = vec_mm("centre_mm", &centre_mm)?;
    let p = match path {
        "circle" => AnalyticPath::Circle { centre, radius: radius_mm * 1e-3, freq },
        "helix" => AnalyticPath::Helix { centre, radius: radius_mm * 1e-3, freq, pitch: pitch_mm * 1e-3 },
        "line" => AnalyticPath::Line { from: vec_mm("from_mm", &from_mm)?, to: vec_mm("to_mm", &to_mm)?, duration: duration_s },
        "static" => AnalyticPath::Static { at: centre },
        other => return Err(arg_err("path", format!("`{other}` is not one of circle, line, helix, static"))),
    };
    let mut def = load_camera(camera, None, "camera").map_err(input_err)?;
    if let Some(f) = fwhm_mm {
        def.resolution_fwhm_mm = f;
        def.validate(Path::new("<python>")).map_err(input_err)?;
    }
    let cam = Camera::centred(def, [0.0; 3]);
    let mut ep = EmuParams {
        activity_mbq,
        positron_range_rms_mm: positron_range_mm,
        acollinearity_fwhm_deg: acollinearity_deg,
        random_fraction,
        scatter_fraction,
        seed,
        ..EmuParams::default()
    };
    for (name, v) in [("random_fraction", random_fraction), ("scatter_fraction", scatter_fraction)] {
        if !(0.0..1.0).contains(&v) {
            return Err(arg_err(name, format!("{v} must be in [0, 1)")));
        }
    }
    let traj = p.sample(duration_s, 1e-4);
    if let Some(r) = rate {
        if !(r > 0.0 && r.is_finite() && r * duration_s <= 5e7) {
            return Err(arg_err("rate", format!("{r} lines/s must be positive, at most 5e7 lines in all")));
        }
        ep.activity_mbq = activity_for_rate(&cam, traj.pos[0], r);
    }
    let em = py.detach(|| emulate(&traj, &cam, &ep));
    let mut l = Vec::with_capacity(em.lors.len() * 7);
    for lor in &em.lors {
        let (a, b) = (mm3(lor.p1), mm3(lor.p2));
        l.extend_from_slice(&[lor.t * 1e3, a[0], a[1], a[2], b[0], b[1], b[2]]);
    }
    let truth = p.sample(duration_s, 1e-3);
    let mut t = Vec::with_capacity(truth.len() * 7);
    for k in 0..truth.len() {
        let (x, v) = (mm3(truth.pos[k]), mm3(truth.vel[k]));
        t.extend_from_slice(&[truth.t[k] * 1e3, x[0], x[1], x[2], v[0], v[1], v[2]]);
    }
    use crate::instruments::pept::emulate::LorKind;
    let summary = serde_json::json!({
        "lors": em.lors.len(), "random": em.count(LorKind::Random), "scattered": em.count(LorKind::Scattered),
        "decays": em.decays, "activity_mbq": ep.activity_mbq, "camera": cam.def,
    });
    Ok((array2(py, em.lors.len(), 7, l)?, array2(py, truth.len(), 7, t)?, json(&summary)?))
}

/// The Birmingham method on LoRs (n, 7) (t_ms, x1..z2 mm): locations (m, 9)
/// = t_ms, x, y, z, error_mm, n_used, t_first_ms, t_last_ms, valid, and a
/// JSON summary (f_opt used, the error limit, the automatic estimate).
#[pyfunction]
#[pyo3(signature = (lors, sample, overlap, fopt, max_error_mm, threads=None))]
fn pept_locate<'py>(
    py: Python<'py>,
    lors: PyReadonlyArray2<'py, f64>,
    sample: usize,
    overlap: usize,
    fopt: Option<f64>,
    max_error_mm: Option<f64>,
    threads: Option<usize>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, String)> {
    let (d, n, c) = rows("lors", &lors, 7)?;
    if sample < 3 || overlap >= sample {
        return Err(arg_err("sample/overlap", format!("need sample >= 3 and overlap < sample, got {sample}, {overlap}")));
    }
    if n < sample {
        return Err(arg_err("lors", format!("{n} lines are fewer than one sample of {sample}")));
    }
    let mut v: Vec<Lor> = Vec::with_capacity(n);
    for r in d.chunks_exact(c) {
        if v.last().is_some_and(|l: &Lor| r[0] * 1e-3 < l.t) {
            return Err(arg_err("lors", format!("time goes backwards at row {}", v.len())));
        }
        v.push(Lor { t: r[0] * 1e-3, p1: m3(r, 1), p2: m3(r, 4) });
    }
    let fopt = match fopt {
        None => Fopt::Auto,
        Some(f) => Fopt::fixed(f).map_err(|e| arg_err("fopt", e.to_string()))?,
    };
    let o = LocateOpts { sample, overlap, fopt, max_error: max_error_mm.map(|e| e * 1e-3) };
    let located = pooled(py, worker_count(threads)?, || locate_all(&prepare(&v), &o))?;
    let summary = serde_json::json!({
        "fopt": located.fopt, "max_error_mm": located.max_error_m * 1e3, "auto": located.auto,
        "locations": located.locations.len(), "valid": located.locations.iter().filter(|l| l.valid).count(),
    });
    Ok((locations_array(py, &located.locations)?, json(&summary)?))
}

type TrackOut<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, String);

/// The track of locations (`pept track`): points (p, 9) = t_ms, x, y, z
/// (smoothed), x_raw, y_raw, z_raw mm, dt_ms, segment; velocities (v, 9) =
/// t_ms, x, y, z mm, vx, vy, vz mm/s, dt_ms, segment; a JSON summary.
#[pyfunction]
#[pyo3(signature = (locations, gap_factor, drop, spline, window))]
fn pept_track<'py>(
    py: Python<'py>,
    locations: PyReadonlyArray2<'py, f64>,
    gap_factor: f64,
    drop: usize,
    spline: bool,
    window: usize,
) -> PyResult<TrackOut<'py>> {
    let locs = locations_of(&locations)?;
    if window < 2 {
        return Err(arg_err("window", "must be >= 2"));
    }
    let o = TrackOpts { gap_factor, drop, spline, window, ..TrackOpts::default() };
    let tr = py.detach(|| build_track(&locs, &o));
    let mut p = Vec::with_capacity(tr.points.len() * 9);
    for q in &tr.points {
        let (s, r) = (mm3(q.pos), mm3(q.raw));
        p.extend_from_slice(&[q.t * 1e3, s[0], s[1], s[2], r[0], r[1], r[2], q.dt * 1e3, q.segment as f64]);
    }
    let mut v = Vec::with_capacity(tr.velocities.len() * 9);
    for q in &tr.velocities {
        let (x, u) = (mm3(q.pos), mm3(q.vel));
        v.extend_from_slice(&[q.t * 1e3, x[0], x[1], x[2], u[0], u[1], u[2], q.dt * 1e3, q.segment as f64]);
    }
    let summary = serde_json::json!({
        "points": tr.points.len(), "velocities": tr.velocities.len(), "removed_fov": tr.removed_fov,
        "removed_invalid": tr.removed_invalid, "exits": tr.exits, "sigma_mm": mm3(tr.sigma),
    });
    Ok((array2(py, tr.points.len(), 9, p)?, array2(py, tr.velocities.len(), 9, v)?, json(&summary)?))
}

/// Location error of `locations` against a true trajectory (`pept score`):
/// JSON of `LocationScore` (mm).
#[pyfunction]
#[pyo3(signature = (locations, truth, valid_only))]
fn pept_score(locations: PyReadonlyArray2<'_, f64>, truth: PyReadonlyArray2<'_, f64>, valid_only: bool) -> PyResult<String> {
    let locs = locations_of(&locations)?;
    let tr = truth_of(&truth)?;
    json(&score_locations(&locs, &tr, valid_only))
}

/// Location error against a run's or `pept synth`'s truth file.
#[pyfunction]
#[pyo3(signature = (locations, truth_file, valid_only))]
fn pept_score_file(locations: PyReadonlyArray2<'_, f64>, truth_file: &str, valid_only: bool) -> PyResult<String> {
    let locs = locations_of(&locations)?;
    let tr = read_truth(Path::new(truth_file), TimeUnit::Ms).map_err(input_err)?;
    json(&score_locations(&locs, &tr, valid_only))
}

/// Velocity error of velocity samples (t_ms, x, y, z mm, vx, vy, vz mm/s)
/// against a true trajectory (the score of `pept track --truth`): JSON of
/// `VelocityScore` (mm/s).
#[pyfunction]
#[pyo3(signature = (velocities, truth))]
fn pept_score_velocities(velocities: PyReadonlyArray2<'_, f64>, truth: PyReadonlyArray2<'_, f64>) -> PyResult<String> {
    let (d, _, c) = rows("velocities", &velocities, 7)?;
    let vs: Vec<VelocitySample> = d.chunks_exact(c).map(|r| VelocitySample { t: r[0] * 1e-3, pos: m3(r, 1), vel: m3(r, 4), dt: 0.0, segment: 0 }).collect();
    let tr = truth_of(&truth)?;
    json(&score_velocities(&vs, &tr))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(pept_synth, m)?)?;
    m.add_function(wrap_pyfunction!(pept_locate, m)?)?;
    m.add_function(wrap_pyfunction!(pept_track, m)?)?;
    m.add_function(wrap_pyfunction!(pept_score, m)?)?;
    m.add_function(wrap_pyfunction!(pept_score_file, m)?)?;
    m.add_function(wrap_pyfunction!(pept_score_velocities, m)?)?;
    Ok(())
}
