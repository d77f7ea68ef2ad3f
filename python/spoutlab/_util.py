"""Argument conversion shared by the modules."""

from __future__ import annotations

import json
from typing import Any, Dict

import numpy as np


def f64(a: Any, ndim: int | None = None, name: str = "array") -> np.ndarray:
    """A C-contiguous float64 copy or view of `a`, checked for `ndim`."""
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"<python>: {name}: needs {ndim} dimensions, got shape {arr.shape}")
    return arr


def flags(a: Any, n: int, name: str = "valid") -> np.ndarray:
    """A C-contiguous bool array of length n (all True when `a` is None)."""
    if a is None:
        return np.ones(n, dtype=bool)
    arr = np.ascontiguousarray(a, dtype=bool).ravel()
    if arr.shape[0] != n:
        raise ValueError(f"<python>: {name}: needs {n} values, got {arr.shape[0]}")
    return arr


def vec3(v: Any, name: str) -> np.ndarray:
    arr = f64(v, 1, name)
    if arr.shape[0] != 3:
        raise ValueError(f"<python>: {name}: needs 3 values, got {arr.shape[0]}")
    return arr


def load(text: str) -> Dict[str, Any]:
    """A JSON result of the native module as a dict."""
    return json.loads(text)
