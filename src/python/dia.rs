//! DIA on numpy arrays (docs/piv.md, "DIA"): flat-field normalisation
//! [3.2], the conversion eps_2D -> eps_3D [3.3] and the least-squares fit
//! of its A, B (`dia calibrate`).

use super::conv::{arg_err, f64_data};
use crate::instruments::dia::analyse::{eps3d, fit_ab, normalised};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// Least-squares A, B of [3.3] on (eps_2D, eps_3D) samples: (A, B, RMS residual).
#[pyfunction]
fn dia_fit(e2: PyReadonlyArray1<'_, f64>, e3: PyReadonlyArray1<'_, f64>) -> PyResult<(f64, f64, f64)> {
    let (a, _) = f64_data("e2", &e2)?;
    let (b, _) = f64_data("e3", &e3)?;
    if a.len() != b.len() {
        return Err(arg_err("e2/e3", format!("lengths differ: {} and {}", a.len(), b.len())));
    }
    fit_ab(a, b).map_err(|e| arg_err("e2/e3", e.to_string()))
}

/// eps_3D [3.3] (capped at random close packing) of eps_2D values, any shape.
#[pyfunction]
fn dia_eps3d<'py>(py: Python<'py>, e2: PyReadonlyArrayDyn<'py, f64>, a: f64, b: f64) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let shape = e2.shape().to_vec();
    let d = e2.as_slice().map_err(|_| arg_err("e2", "must be C-contiguous float64"))?;
    PyArray1::from_vec(py, d.iter().map(|&x| eps3d(x, a, b)).collect()).reshape(shape)
}

/// Normalised intensity [3.2] clamp((I - dark) / (flat - dark), 0, 1) of a
/// frame, pixel by pixel (all three of one shape, grey levels).
#[pyfunction]
fn dia_normalise<'py>(
    py: Python<'py>,
    frame: PyReadonlyArrayDyn<'py, f64>,
    flat: PyReadonlyArrayDyn<'py, f64>,
    dark: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let shape = frame.shape().to_vec();
    if flat.shape() != shape.as_slice() || dark.shape() != shape.as_slice() {
        return Err(arg_err("flat/dark", "must have the frame's shape"));
    }
    let f32s = |name: &str, a: &PyReadonlyArrayDyn<'_, f64>| -> PyResult<Vec<f32>> {
        Ok(a.as_slice().map_err(|_| arg_err(name, "must be C-contiguous float64"))?.iter().map(|&v| v as f32).collect())
    };
    let n = normalised(&f32s("frame", &frame)?, &f32s("flat", &flat)?, &f32s("dark", &dark)?);
    PyArray1::from_vec(py, n.into_iter().map(f64::from).collect()).reshape(shape)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(dia_fit, m)?)?;
    m.add_function(wrap_pyfunction!(dia_eps3d, m)?)?;
    m.add_function(wrap_pyfunction!(dia_normalise, m)?)?;
    Ok(())
}
