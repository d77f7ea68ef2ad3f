"""The metrics spoutlab computes against the truth, on your own results: the
same code as the command line's scores (``piv analyze --truth``, ``pept
score``, ``pept track --truth``, a run's ECT plane metrics). Each returns a
dict whose keys carry their units (``_mm``, ``_mm_s``, px for PIV)."""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Union

import numpy as np

from . import _native
from ._util import f64, flags, load
from .ect import Sensor
from .runs import PathLike, Run


def piv(vectors: Union[Sequence[np.ndarray], Any], truth: np.ndarray, border: float = 32.0) -> Dict[str, Any]:
    """Score PIV vectors against a true displacement field (H, W, 2) px,
    sampled bilinearly at each vector's position, leaving out vectors
    closer than `border` px to an edge.

    vectors: (x, y, u, v) or (x, y, u, v, valid) arrays of one length, or a
    :class:`spoutlab.piv.Vectors`; px, pixel-centre convention.
    Returns n, bias_u/v, rms_u/v, rms_total (px), frac_within_0p1/0p5,
    frac_gt_0p5 (|error| in px) and valid_fraction.
    """
    v = list(vectors)
    if len(v) not in (4, 5):
        raise ValueError("<python>: vectors: needs (x, y, u, v[, valid])")
    x, y, u, w = (f64(a, None, n).ravel() for a, n in zip(v[:4], "xyuv"))
    valid = flags(v[4] if len(v) == 5 else None, x.shape[0])
    return load(_native.piv_score(x, y, u, w, valid, f64(truth, 3, "truth"), float(border)))


def pept(locations: np.ndarray, truth: Union[np.ndarray, PathLike, Run], valid_only: bool = False) -> Dict[str, Any]:
    """Location error (mm) of locations (m, >= 4: t_ms, x, y, z[, error_mm,
    ..., valid]) against a true trajectory: an array (k, 4 or 7) in ms and
    mm, a truth file (``pept synth``'s ``_truth.csv``) or a :class:`Run`
    (its ``pept/truth_trajectory.csv``). Returns n, bias_mm, rms_mm (per
    axis), rms_3d_mm, median_3d_mm, p95_3d_mm, mean_error_estimate_mm."""
    loc = f64(locations, 2, "locations")
    if isinstance(truth, Run):
        return load(_native.pept_score_file(loc, str(truth.pept_truth_file()), valid_only))
    if isinstance(truth, (str,)) or hasattr(truth, "__fspath__"):
        return load(_native.pept_score_file(loc, str(truth), valid_only))
    return load(_native.pept_score(loc, f64(truth, 2, "truth"), valid_only))


def pept_velocities(velocities: np.ndarray, truth: np.ndarray) -> Dict[str, Any]:
    """Velocity error (mm/s) of samples (v, >= 7: t_ms, x, y, z mm, vx, vy,
    vz mm/s) against a true trajectory array (k, 4 or 7)."""
    return load(_native.pept_score_velocities(f64(velocities, 2, "velocities"), f64(truth, 2, "truth")))


def ect(sensor: Sensor, measured: np.ndarray, truth: np.ndarray, residual: Optional[np.ndarray] = None) -> Dict[str, Any]:
    """Plane metrics of eps_p images (F, n, n) against true ones (the ECT
    metrics of a run, docs/metrics.md): time-mean and RMS map relative
    error, correlation and RMS error, per-frame errors; with the frames'
    residuals [6.6] (%) also residual_percent."""
    m = f64(measured, None, "measured")
    t = f64(truth, None, "truth")
    if m.ndim == 2:
        m, t = m[None], t[None]
    r = None if residual is None else f64(residual, 1, "residual")
    return load(sensor._s.score(m, t, r))
