"""PIV: synthetic tracer pairs with exact truth, spoutlab's multi-pass
cross-correlation analysis, and vectors in physical units.

Conventions (docs/piv.md): pixel (row r, col c) is centred at x = c, y = r,
x to the right, y downwards; displacements are px per frame pair (A -> B);
frames are grey levels, shape (H, W).
"""

from __future__ import annotations

from typing import NamedTuple, Optional, Tuple

import numpy as np

from . import _native
from ._util import f64


class Pair(NamedTuple):
    """A synthetic pair: frames `a`, `b` (H, W) float32 grey levels and the
    true displacement `truth` (H, W, 2) float64, px, at every pixel centre
    (``truth[..., 0]`` = u along x, ``truth[..., 1]`` = v along y)."""

    a: np.ndarray
    b: np.ndarray
    truth: np.ndarray


class Vectors(NamedTuple):
    """Vectors on the final grid of windows, row-major: centres `x`, `y`
    (px), displacements `u`, `v` (px per pair) and `valid` (False where the
    vector was replaced by the median of its neighbours or the window was
    empty)."""

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    valid: np.ndarray

    def in_m_s(self, dt_s: float, m_per_px: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x_m, y_m, u_m_s, v_m_s): positions in m and velocities in m/s for
        frames `dt_s` s apart imaged at `m_per_px` m per pixel (same axes:
        y downwards)."""
        if not (dt_s > 0 and m_per_px > 0):
            raise ValueError("<python>: dt_s/m_per_px: must be positive")
        return self.x * m_per_px, self.y * m_per_px, self.u * m_per_px / dt_s, self.v * m_per_px / dt_s


def synth(
    width: int = 1280,
    height: int = 608,
    field: str = "uniform",
    dx: float = 0.0,
    dy: float = 0.0,
    rc: float = 120.0,
    vmax: float = 6.0,
    amp: float = 4.0,
    wavelength: float = 256.0,
    ppp: float = 0.02,
    diameter: float = 3.0,
    bits: int = 16,
    imax: float = 0.7,
    noise: float = 0.0,
    background: float = 0.0,
    seed: int = 1,
) -> Pair:
    """Synthetic tracer pair with exact truth (``spoutlab piv synth``).

    field: ``uniform`` (dx, dy px), ``lamb`` (Lamb-Oseen vortex of core
    radius `rc` px and peak displacement `vmax` px, plus dx, dy) or
    ``shear`` (u = amp sin(2 pi y / wavelength) + dx, v = dy; px).
    ppp: particles per pixel; diameter: particle image e^-2 diameter, px;
    bits: 8, 12 or 16; imax, noise, background: fractions of full scale.
    Deterministic for a given seed.
    """
    a, b, t = _native.piv_synth(width, height, field, dx, dy, rc, vmax, amp, wavelength, ppp, diameter, bits, imax, noise, background, seed)
    return Pair(a, b, t)


def analyze(
    a: np.ndarray,
    b: np.ndarray,
    window: int = 32,
    overlap: float = 0.5,
    passes: int = 3,
    deform: bool = True,
    median_threshold: float = 2.0,
    min_std: float = 0.0,
    threads: Optional[int] = None,
) -> Vectors:
    """spoutlab's multi-pass cross-correlation (``spoutlab piv analyze``)
    on two grey frames of one shape (any numeric dtype).

    window: final window, px (the first pass uses twice it); overlap:
    fraction in [0, 0.95); passes: 1..10; deform: symmetric image
    deformation (False: integer window offset); median_threshold: the
    normalised median test; min_std: windows whose grey-level standard
    deviation is below it (grey levels) count as empty. Results do not
    depend on `threads`.
    """
    x, y, u, v, valid = _native.piv_analyze(f64(a, 2, "a"), f64(b, 2, "b"), window, overlap, passes, deform, median_threshold, min_std, threads)
    return Vectors(x, y, u, v, valid)
