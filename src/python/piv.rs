//! PIV on numpy arrays: synthetic pairs with exact truth (`piv synth`), the
//! multi-pass analysis (`piv analyze`) and the score of any vectors against
//! a per-pixel truth (`piv analyze --truth`). Pixel-centre convention: x
//! right, y down, the top-left pixel's centre at (0, 0); displacements px
//! per frame pair (docs/piv.md).

use super::conv::{arg_err, array_nd, f64_data, json, pooled, worker_count};
use crate::instruments::piv::analyse::analyse;
use crate::instruments::piv::exchange::{write_pair, PhysicalScale, PixelVectors};
use crate::instruments::piv::grid::Grid;
use crate::instruments::piv::image::{Img, TruthField};
use crate::instruments::piv::score::score_against_field;
use crate::instruments::piv::settings::Settings;
use crate::instruments::piv::synth::{generate, truth_field, Field, SynthParams};
use crate::instruments::piv::vectors::VectorField;
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

type Frames<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>, Bound<'py, PyArrayDyn<f64>>);

/// Synthetic pair: frames A and B (grey levels, (H, W) float32) and the
/// truth (H, W, 2) float64, px, at every pixel centre.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (width, height, field, dx, dy, rc, vmax, amp, wavelength, ppp, diameter, bits, imax, noise, background, seed))]
fn piv_synth<'py>(
    py: Python<'py>,
    width: usize,
    height: usize,
    field: &str,
    dx: f64,
    dy: f64,
    rc: f64,
    vmax: f64,
    amp: f64,
    wavelength: f64,
    ppp: f64,
    diameter: f64,
    bits: u32,
    imax: f64,
    noise: f64,
    background: f64,
    seed: u64,
) -> PyResult<Frames<'py>> {
    let field = match field {
        "uniform" => Field::Uniform { dx, dy },
        "lamb" => Field::Lamb { rc, vmax, dx, dy },
        "shear" => Field::Shear { amp, wavelength, dx, dy },
        other => return Err(arg_err("field", format!("`{other}` is not one of uniform, lamb, shear"))),
    };
    let p = SynthParams { width, height, ppp, diameter, field, bits, imax, noise, background, sheet: true, seed };
    p.check().map_err(super::conv::input_err)?;
    let (pair, truth) = py.detach(|| (generate(&p), truth_field(&p)));
    let frame = |img: Img| PyArray1::from_vec(py, img.data).reshape([height, width]);
    let t: Vec<f64> = truth.into_iter().flatten().collect();
    Ok((frame(pair.a)?, frame(pair.b)?, array_nd(py, &[height, width, 2], t)?))
}

/// A frame argument as an image.
fn image(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Img> {
    let (d, s) = f64_data(name, a)?;
    Ok(Img { w: s[1], h: s[0], data: d.iter().map(|&v| v as f32).collect() })
}

type Vectors<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>);

/// Multi-pass cross-correlation of frames A and B (grey levels, (H, W)):
/// window centres x, y (px), displacements u, v (px, A -> B) and the
/// validity flag of each window, row-major over the final grid.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (a, b, window, overlap, passes, deform, median_threshold, min_std, threads=None))]
fn piv_analyze<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    window: usize,
    overlap: f64,
    passes: usize,
    deform: bool,
    median_threshold: f64,
    min_std: f64,
    threads: Option<usize>,
) -> PyResult<Vectors<'py>> {
    let (ia, ib) = (image("a", &a)?, image("b", &b)?);
    if (ia.w, ia.h) != (ib.w, ib.h) {
        return Err(arg_err("b", format!("{} x {} px differs from frame a's {} x {} px", ib.w, ib.h, ia.w, ia.h)));
    }
    let set = Settings { window, overlap, passes, deform, median_threshold, min_window_std: min_std, ..Settings::default() };
    set.check(ia.w, ia.h).map_err(|e| arg_err("window/overlap/passes", e.to_string()))?;
    let n = worker_count(threads)?;
    let vf = pooled(py, n, || analyse(&ia, &ib, &set))?.map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("PIV analysis failed: {e}")))?;
    Ok((
        PyArray1::from_vec(py, vf.x),
        PyArray1::from_vec(py, vf.y),
        PyArray1::from_vec(py, vf.u),
        PyArray1::from_vec(py, vf.v),
        PyArray1::from_vec(py, vf.valid),
    ))
}

/// Score vectors (x, y, u, v px; valid flags) against a truth (H, W, 2) px
/// sampled bilinearly at each window centre, leaving out centres closer
/// than `border` px to an edge: the score `piv analyze --truth` prints
/// (JSON of `PivScore`).
#[pyfunction]
#[pyo3(signature = (x, y, u, v, valid, truth, border))]
#[allow(clippy::too_many_arguments)]
fn piv_score(
    x: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray1<'_, f64>,
    u: PyReadonlyArray1<'_, f64>,
    v: PyReadonlyArray1<'_, f64>,
    valid: PyReadonlyArray1<'_, bool>,
    truth: PyReadonlyArray3<'_, f64>,
    border: f64,
) -> PyResult<String> {
    let (t, s) = f64_data("truth", &truth)?;
    if s[2] != 2 {
        return Err(arg_err("truth", format!("shape must be (H, W, 2), got {s:?}")));
    }
    let tf = TruthField { w: s[1], h: s[0], uv: t.chunks_exact(2).map(|p| [p[0], p[1]]).collect() };
    let col = |name: &str, a: &PyReadonlyArray1<'_, f64>| f64_data(name, a).map(|(d, _)| d.to_vec());
    let (x, y, u, v) = (col("x", &x)?, col("y", &y)?, col("u", &u)?, col("v", &v)?);
    let valid = valid.as_slice().map_err(|_| arg_err("valid", "must be a contiguous bool array"))?.to_vec();
    let n = x.len();
    if [y.len(), u.len(), v.len(), valid.len()].iter().any(|&l| l != n) {
        return Err(arg_err("x/y/u/v/valid", "must all have the same length"));
    }
    // The grid is not used by the score; the vectors may come from any algorithm.
    let grid = Grid { win: 0, step: 1, nx: n, ny: 1, x0: 0, y0: 0 };
    let vf = VectorField { grid, x, y, u, v, valid, passes: Vec::new(), fft_fallback: 0 };
    json(&score_against_field(&vf, &tf, border))
}

/// The scale of a pair, checked.
fn scale(px_per_m: f64, frame_interval_s: f64, fov_origin_m: (f64, f64), height_px: usize) -> PyResult<PhysicalScale> {
    if !(px_per_m > 0.0 && px_per_m.is_finite() && frame_interval_s > 0.0 && frame_interval_s.is_finite()) {
        return Err(arg_err("px_per_m/frame_interval_s", format!("must be positive and finite, got {px_per_m}, {frame_interval_s}")));
    }
    Ok(PhysicalScale { px_per_m, frame_interval_s, fov_origin_m: [fov_origin_m.0, fov_origin_m.1], height_px })
}

/// Vector columns of one length.
fn columns(
    x: &PyReadonlyArray1<'_, f64>,
    y: &PyReadonlyArray1<'_, f64>,
    u: &PyReadonlyArray1<'_, f64>,
    v: &PyReadonlyArray1<'_, f64>,
) -> PyResult<[Vec<f64>; 4]> {
    let col = |name: &str, a: &PyReadonlyArray1<'_, f64>| f64_data(name, a).map(|(d, _)| d.to_vec());
    let c = [col("x", x)?, col("y", y)?, col("u", u)?, col("v", v)?];
    if c.iter().any(|a| a.len() != c[0].len()) {
        return Err(arg_err("x/y/u/v", "must all have the same length"));
    }
    Ok(c)
}

type Physical<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Vectors in the bed frame: (x, z) m (z up) and (u, w) m/s, by the
/// mapping of the exchange files (`exchange::PhysicalScale`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (x, y, u, v, px_per_m, frame_interval_s, fov_origin_m, height_px))]
fn piv_physical<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    y: PyReadonlyArray1<'py, f64>,
    u: PyReadonlyArray1<'py, f64>,
    v: PyReadonlyArray1<'py, f64>,
    px_per_m: f64,
    frame_interval_s: f64,
    fov_origin_m: (f64, f64),
    height_px: usize,
) -> PyResult<Physical<'py>> {
    let s = scale(px_per_m, frame_interval_s, fov_origin_m, height_px)?;
    let [x, y, u, v] = columns(&x, &y, &u, &v)?;
    let n = x.len();
    let (mut px, mut pz, mut vu, mut vw) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let ((a, b), (c, d)) = (s.position_m(x[k], y[k]), s.velocity_m_s(u[k], v[k]));
        px.push(a);
        pz.push(b);
        vu.push(c);
        vw.push(d);
    }
    Ok((PyArray1::from_vec(py, px), PyArray1::from_vec(py, pz), PyArray1::from_vec(py, vu), PyArray1::from_vec(py, vw)))
}

/// Write `DIR/STEM_m_s.csv`, `STEM.openpiv.txt` and `STEM.json` (the
/// exchange files a run writes beside each `pair_NNN.csv`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (dir, stem, x, y, u, v, valid, px_per_m, frame_interval_s, fov_origin_m, height_px, time_s=None))]
fn piv_write_exchange(
    dir: &str,
    stem: &str,
    x: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray1<'_, f64>,
    u: PyReadonlyArray1<'_, f64>,
    v: PyReadonlyArray1<'_, f64>,
    valid: PyReadonlyArray1<'_, bool>,
    px_per_m: f64,
    frame_interval_s: f64,
    fov_origin_m: (f64, f64),
    height_px: usize,
    time_s: Option<f64>,
) -> PyResult<()> {
    let s = scale(px_per_m, frame_interval_s, fov_origin_m, height_px)?;
    let [x, y, u, v] = columns(&x, &y, &u, &v)?;
    let valid = valid.as_slice().map_err(|_| arg_err("valid", "must be a contiguous bool array"))?;
    if valid.len() != x.len() {
        return Err(arg_err("valid", "must have the vectors' length"));
    }
    if stem.is_empty() || stem.contains('/') {
        return Err(arg_err("stem", format!("`{stem}` must be a plain file name")));
    }
    write_pair(std::path::Path::new(dir), stem, PixelVectors { x: &x, y: &y, u: &u, v: &v, valid }, &s, time_s).map_err(super::conv::py_err)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(piv_physical, m)?)?;
    m.add_function(wrap_pyfunction!(piv_write_exchange, m)?)?;
    m.add_function(wrap_pyfunction!(piv_synth, m)?)?;
    m.add_function(wrap_pyfunction!(piv_analyze, m)?)?;
    m.add_function(wrap_pyfunction!(piv_score, m)?)?;
    Ok(())
}
