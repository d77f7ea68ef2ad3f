"""DIA (digital image analysis of a pseudo-2D bed, docs/piv.md "DIA"): the
normalised intensity eps_2D [3.2], its conversion to the depth-averaged
solids volume fraction eps_3D = A eps_2D / (B - eps_2D) [3.3] (capped at
0.6) and the least-squares fit of A, B."""

from __future__ import annotations

from typing import Tuple

import numpy as np

from . import _native
from ._util import f64


def normalise(frame: np.ndarray, flat: np.ndarray, dark: np.ndarray) -> np.ndarray:
    """clamp((I - dark) / (flat - dark), 0, 1) pixel by pixel [3.2] (grey levels in)."""
    return _native.dia_normalise(f64(frame), f64(flat), f64(dark))


def eps3d(e2: np.ndarray, a: float, b: float) -> np.ndarray:
    """eps_3D of eps_2D values [3.3] (0 for eps_2D <= 0, capped at 0.6)."""
    return _native.dia_eps3d(f64(e2), float(a), float(b))


def fit(e2: np.ndarray, e3: np.ndarray) -> Tuple[float, float, float]:
    """(A, B, RMS residual) of [3.3] fitted to samples of eps_2D and true
    eps_3D (``spoutlab dia calibrate``)."""
    return _native.dia_fit(f64(e2, 1, "e2"), f64(e3, 1, "e3"))
