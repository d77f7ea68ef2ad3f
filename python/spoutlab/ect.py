"""ECT: a sensor (SENSOR.toml) with its normalised sensitivity matrix S
[6.1], forward capacitances of standard phantoms, and spoutlab's analysis of
raw capacitance frames (normalise [6.4], reconstruct, eps_p by a
concentration model [6.3], residual [6.6]).

Images are (n, n) arrays (n = the sensor's pixels per side): pixel (row,
col) is centred at x = -R + (col + 0.5) 2R/n, y = -R + (row + 0.5) 2R/n
(R the inner radius, m), 0 outside the circle; electrode 1 sits on +x and
the numbering runs counter-clockwise. Capacitance vectors hold one value
per electrode pair in the order 1-2, 1-3, ..., 1-N, 2-3, ...
"""

from __future__ import annotations

from typing import Any, Dict, List, NamedTuple, Optional

import numpy as np

from . import _native
from ._util import f64, load


class Phantoms(NamedTuple):
    """Forward data of the standard phantoms (pF/m, the 2-D field model,
    noise free): `empty`, `full` (n_pairs,), `caps` (P, n_pairs), the true
    images `images` (P, n, n) (covered fraction in [0, 1]) and `names`."""

    empty: np.ndarray
    full: np.ndarray
    caps: np.ndarray
    images: np.ndarray
    names: List[str]


class Images(NamedTuple):
    """`eps` (F, n, n) solids volume fraction per frame and `residual` (F,)
    the capacitance residual [6.6] in %."""

    eps: np.ndarray
    residual: np.ndarray


class CapsFile(NamedTuple):
    """A CAPS.csv: frame `labels`, `times` (s; None without a ``t_s``
    column), `frames` (F, n_pairs), the mean `empty` and `full` rows and the
    `unit` its header names (``pF`` of ``c_1_2_pF``; None when plain)."""

    labels: List[str]
    times: Optional[np.ndarray]
    frames: np.ndarray
    empty: np.ndarray
    full: np.ndarray
    unit: Optional[str]


class Sensor:
    """A sensor and its linear model: ``Sensor()`` is the built-in seed
    sensor, ``Sensor("instruments/ect_small.toml", cache_dir="calibration")``
    reads a file (and caches S as ``ect_S_<hash>.csv``). Computing S solves
    the field model once per electrode (seconds)."""

    def __init__(self, path: Optional[str] = None, cache_dir: Optional[str] = None) -> None:
        self._s = _native.EctSensor(None if path is None else str(path), None if cache_dir is None else str(cache_dir))

    @property
    def definition(self) -> Dict[str, Any]:
        """The sensor file with every default filled in (SI units)."""
        return load(self._s.sensor_json())

    @property
    def pixels(self) -> int:
        return self._s.pixels

    @property
    def electrodes(self) -> int:
        return self._s.electrodes

    @property
    def n_pairs(self) -> int:
        return self._s.n_pairs

    @property
    def inner_radius_m(self) -> float:
        return self._s.inner_radius_m

    @property
    def packed_fraction(self) -> float:
        """alpha of [6.3]: the solids fraction of the full calibration."""
        return self._s.packed_fraction

    @property
    def sigma_max(self) -> float:
        """Largest singular value of S (Landweber steps must be below 2 / sigma_max^2)."""
        return self._s.sigma_max

    @property
    def sensitivity(self) -> np.ndarray:
        """Normalised S, (n_pairs, n * n): lambda ~ S g."""
        return self._s.sensitivity()

    @property
    def active(self) -> np.ndarray:
        """(n, n) bool: pixels inside the circle."""
        return self._s.active()

    def phantoms(self, eps_high: Optional[float] = None) -> Phantoms:
        """Empty, full and the five standard phantoms at `eps_high` (default
        the full-calibration permittivity) through the field model
        (``spoutlab ect phantoms``)."""
        e, f, c, i, n = self._s.phantoms(eps_high)
        return Phantoms(e, f, c, i, list(n))

    def read_caps(self, path: str) -> CapsFile:
        """Read a CAPS.csv for this sensor: the plain layout
        ``label,c_1_2,...`` or the timed one ``label,t_s,c_1_2_pF,...`` that
        a run writes as ``ect/caps_plane<k>_timed.csv``."""
        labels, times, frames, empty, full, unit = self._s.read_caps(str(path))
        return CapsFile(list(labels), None if times is None else np.asarray(times), frames, empty, full, unit)

    def reconstruct(
        self,
        frames: np.ndarray,
        empty: np.ndarray,
        full: np.ndarray,
        method: str = "landweber",
        iterations: int = 110,
        relaxation: Optional[float] = None,
        mu_rel: Optional[float] = None,
        concentration: str = "maxwell",
    ) -> Images:
        """Images of raw frames (F, n_pairs) calibrated by `empty`, `full`
        (n_pairs,) in one consistent unit (``spoutlab ect reconstruct``).

        method: ``landweber`` (projected, `iterations`, step `relaxation`
        absolute, default 1.8 / sigma_max^2), ``lbp`` or ``tikhonov``
        (`mu_rel` in units of sigma_max^2, default 1e-3); concentration:
        ``maxwell`` [6.3], ``maxwell-garnett`` or ``parallel``.
        """
        fr = f64(frames, None, "frames")
        if fr.ndim == 1:
            fr = fr[None, :]
        eps, res = self._s.reconstruct(fr, f64(empty, 1, "empty"), f64(full, 1, "full"), method, iterations, relaxation, mu_rel, concentration)
        return Images(eps, res)
