//! PIV on numpy arrays: synthetic pairs with exact truth (`piv synth`), the
//! multi-pass analysis (`piv analyze`) and the score of any vectors against
//! a per-pixel truth (`piv analyze --truth`). Pixel-centre convention: x
//! right, y down, the top-left pixel's centre at (0, 0); displacements px
//! per frame pair (docs/piv.md).

use super::conv::{arg_err, array_nd, f64_data, json, pooled, worker_count};
use crate::instruments::piv::analyse::analyse;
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

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(piv_synth, m)?)?;
    m.add_function(wrap_pyfunction!(piv_analyze, m)?)?;
    m.add_function(wrap_pyfunction!(piv_score, m)?)?;
    Ok(())
}
