"""PEPT: synthetic lines of response from an analytic tracer path, the
Birmingham method, tracks and their velocities [5.1].

Units are those of spoutlab's files (docs/interface.md): time in ms,
positions in mm, velocities in mm/s, in the camera frame (origin at the
centre of the field of view, y along the axis between the two heads, z up).

Arrays:

- LoRs (n, 7): ``t_ms, x1, y1, z1, x2, y2, z2``;
- locations (m, 9): ``t_ms, x, y, z, error_mm, n_used, t_first_ms,
  t_last_ms, valid`` (any algorithm's (m, 4) ``t_ms, x, y, z`` is accepted
  by the scores);
- truth (k, 7): ``t_ms, x, y, z, vx, vy, vz`` (mm, mm/s; (k, 4) without
  velocities is accepted).
"""

from __future__ import annotations

from typing import Any, Dict, NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _native
from ._util import f64, load, vec3


class Synth(NamedTuple):
    """`lors` (n, 7), `truth` (k, 7) sampled every 1 ms, and `info` (line
    counts by kind, activity MBq, the camera)."""

    lors: np.ndarray
    truth: np.ndarray
    info: Dict[str, Any]


class Located(NamedTuple):
    """`locations` (m, 9) and `info` (f_opt used, error limit mm, counts)."""

    locations: np.ndarray
    info: Dict[str, Any]


class Track(NamedTuple):
    """`points` (p, 9) = t_ms, x, y, z (smoothed), x_raw, y_raw, z_raw mm,
    dt_ms, segment; `velocities` (v, 9) = t_ms, x, y, z mm, vx, vy, vz
    mm/s, dt_ms, segment; `info` (exits, removed points, noise mm)."""

    points: np.ndarray
    velocities: np.ndarray
    info: Dict[str, Any]


def synth(
    path: str = "circle",
    duration_s: float = 3.0,
    centre_mm: Sequence[float] = (0.0, 0.0, 0.0),
    radius_mm: float = 50.0,
    freq: float = 1.0,
    pitch_mm: float = 50.0,
    from_mm: Sequence[float] = (-50.0, 0.0, -100.0),
    to_mm: Sequence[float] = (50.0, 50.0, 100.0),
    rate: Optional[float] = None,
    activity_mbq: float = 2.0,
    random_fraction: float = 0.0,
    scatter_fraction: float = 0.0,
    positron_range_mm: float = 0.2,
    acollinearity_deg: float = 0.5,
    camera: str = "pept_forte",
    fwhm_mm: Optional[float] = None,
    seed: int = 1,
) -> Synth:
    """LoRs of a tracer on an analytic path through the emulator
    (``spoutlab pept synth``).

    path: ``circle`` (radius_mm about centre_mm in the x-y plane at freq
    rev/s), ``helix`` (the circle rising pitch_mm per revolution),
    ``line`` (from_mm to to_mm over the duration) or ``static``
    (at centre_mm). rate: detected lines/s at the start (sets the
    activity, else activity_mbq MBq); random_fraction, scatter_fraction:
    fractions of the recorded lines; positron range rms mm, acollinearity
    FWHM degrees; camera: a name (``instruments/NAME.toml``, the built-in
    ``pept_forte``) or a path; fwhm_mm: hit blur replacing the camera's.
    """
    lors, truth, info = _native.pept_synth(
        path, duration_s, vec3(centre_mm, "centre_mm"), radius_mm, freq, pitch_mm, vec3(from_mm, "from_mm"), vec3(to_mm, "to_mm"),
        rate, activity_mbq, random_fraction, scatter_fraction, positron_range_mm, acollinearity_deg, camera, fwhm_mm, seed,
    )
    return Synth(lors, truth, load(info))


def locate(
    lors: np.ndarray,
    sample: int = 200,
    overlap: int = 0,
    fopt: Union[float, str] = 0.5,
    max_error_mm: Optional[float] = None,
    threads: Optional[int] = None,
) -> Located:
    """Birmingham-method locations of LoRs (n, 7) in ms and mm
    (``spoutlab pept locate``).

    sample: lines per location; overlap: lines shared by consecutive
    samples; fopt: fraction of lines kept in (0, 1], or ``"auto"``
    (estimated from the data); max_error_mm: locations with a larger error
    estimate are flagged invalid (default 5 x the median error).
    """
    f = None if isinstance(fopt, str) and fopt.lower() == "auto" else float(fopt)
    locs, info = _native.pept_locate(f64(lors, 2, "lors"), sample, overlap, f, max_error_mm, threads)
    return Located(locs, load(info))


def track(locations: np.ndarray, gap_factor: float = 3.0, drop: int = 2, spline: bool = True, window: int = 6) -> Track:
    """Track and 6-point regression velocities [5.1] of locations (m, >= 4)
    (``spoutlab pept track``).

    gap_factor: a time step longer than this many median steps is a
    field-of-view exit; drop: locations removed either side of an exit;
    spline: smooth positions first; window: points per regression.
    """
    p, v, info = _native.pept_track(f64(locations, 2, "locations"), gap_factor, drop, spline, window)
    return Track(p, v, load(info))
