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

    def physical(
        self, px_per_m: float, frame_interval_s: float, fov_origin_m: Tuple[float, float] = (0.0, 0.0), height_px: int = 0
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x_m, z_m, u_m_s, w_m_s): window centres in the bed frame (m, z
        up) and velocities (m/s) for frames `frame_interval_s` s apart at
        magnification `px_per_m` px/m, the field of view's lower-left corner
        at `fov_origin_m` (m) and `height_px` the image height:
        x = x0 + (x_px + 0.5) / M, z = z0 + (H - y_px - 0.5) / M,
        u = dx / (M dt), w = -dy / (M dt) (the mapping of the run's files)."""
        return _native.piv_physical(f64(self.x), f64(self.y), f64(self.u), f64(self.v), px_per_m, frame_interval_s, tuple(fov_origin_m), height_px)

    def write_exchange(
        self,
        folder: str,
        stem: str,
        px_per_m: float,
        frame_interval_s: float,
        fov_origin_m: Tuple[float, float] = (0.0, 0.0),
        height_px: int = 0,
        time_s: Optional[float] = None,
    ) -> None:
        """Write ``STEM_m_s.csv`` (x_m, z_m, u_m_s, w_m_s, valid),
        ``STEM.openpiv.txt`` (OpenPIV's ``tools.save`` layout: x, y, u, v,
        flags, mask in m and m/s, y up) and the sidecar ``STEM.json``
        (frame interval, scale, mapping) into `folder`, as a run does
        beside each ``vectors/pair_NNN.csv``."""
        _native.piv_write_exchange(
            str(folder), stem, f64(self.x), f64(self.y), f64(self.u), f64(self.v), np.ascontiguousarray(self.valid, dtype=bool),
            px_per_m, frame_interval_s, tuple(fov_origin_m), height_px, time_s,
        )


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
