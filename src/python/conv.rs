//! Conversions at the Python boundary: errors to exceptions (bad input ->
//! `ValueError` with the crate's one-line `FILE: FIELD: PROBLEM`, anything
//! else -> `RuntimeError`), arrays in and out, JSON results.

use crate::error::InputError;
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// An error of the crate as a Python exception.
pub fn py_err(e: anyhow::Error) -> PyErr {
    match e.downcast_ref::<InputError>() {
        Some(ie) => PyValueError::new_err(ie.to_string()),
        None => PyRuntimeError::new_err(format!("{e:#}")),
    }
}

/// Bad input as `ValueError`.
pub fn input_err(e: InputError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A `ValueError` about argument `name`, in the crate's one-line form.
pub fn arg_err(name: &str, problem: impl Into<String>) -> PyErr {
    input_err(InputError::new("<python>", name, problem))
}

/// A serialisable result as JSON text (the Python side makes a dict of it).
pub fn json<T: serde::Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// A row-major `rows` x `cols` float64 array.
pub fn array2<'py>(py: Python<'py>, rows: usize, cols: usize, data: Vec<f64>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    PyArray1::from_vec(py, data).reshape([rows, cols])
}

/// A C-order float64 array of any shape.
pub fn array_nd<'py>(py: Python<'py>, shape: &[usize], data: Vec<f64>) -> PyResult<Bound<'py, numpy::PyArrayDyn<f64>>> {
    PyArray1::from_vec(py, data).reshape(shape.to_vec())
}

/// The contiguous data and shape of a float64 array argument `name` of `ndim` dimensions.
pub fn f64_data<'a, D: numpy::ndarray::Dimension>(name: &str, a: &'a numpy::PyReadonlyArray<'_, f64, D>) -> PyResult<(&'a [f64], Vec<usize>)> {
    let shape = a.shape().to_vec();
    let data = a.as_slice().map_err(|_| arg_err(name, "must be a C-contiguous float64 array"))?;
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(arg_err(name, format!("element {i} is not finite ({})", data[i])));
    }
    Ok((data, shape))
}

/// Rows of an (n, k) table with at least `min_cols` columns.
pub fn rows<'a>(name: &str, a: &'a numpy::PyReadonlyArray2<'_, f64>, min_cols: usize) -> PyResult<(&'a [f64], usize, usize)> {
    let (d, s) = f64_data(name, a)?;
    if s[1] < min_cols {
        return Err(arg_err(name, format!("needs at least {min_cols} columns, got shape ({}, {})", s[0], s[1])));
    }
    Ok((d, s[0], s[1]))
}

/// The worker count of an optional `threads` argument (docs: results do not depend on it).
pub fn worker_count(t: Option<usize>) -> PyResult<usize> {
    match t {
        Some(0) => Err(arg_err("threads", "must be >= 1")),
        t => Ok(crate::runtime::threads::thread_count(t)),
    }
}

/// Run `f` without the GIL in a pool of `threads` workers.
pub fn pooled<T: Send>(py: Python<'_>, threads: usize, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| crate::runtime::threads::with_pool(threads, f)).map_err(py_err)
}
