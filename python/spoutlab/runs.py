"""Running a case (``spoutlab run``) and reading a run folder: its report
(``report.json``), its ground truth (``truth.h5``) and the instruments'
files (docs/interface.md, "A run directory")."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Tuple, Union

import numpy as np

from . import _native

PathLike = Union[str, Path]


class Truth:
    """The ground truth of a run, read lazily from ``truth.h5`` (SI units:
    m, m/s, rad/s, Pa; grid arrays (nz, ny, nx[, 3]), x fastest)."""

    def __init__(self, path: PathLike) -> None:
        import h5py

        self.path = Path(path)
        self._h5 = h5py.File(self.path, "r")

    def close(self) -> None:
        self._h5.close()

    def __enter__(self) -> "Truth":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def resolved_case(self) -> Dict[str, Any]:
        """The case the run used, after the overrides, every default filled in."""
        return json.loads(self._h5["resolved_case"][()])

    @property
    def snapshot_times(self) -> np.ndarray:
        """Particle snapshot times, s."""
        return self._h5["particles/time_s"][()]

    def particles(self, k: int = -1) -> Dict[str, np.ndarray]:
        """Snapshot k (default the last): id, radius (m), position (N, 3) m,
        velocity (N, 3) m/s, angular_velocity (N, 3) rad/s, and its time_s."""
        names = sorted(n for n in self._h5["particles"] if n.startswith("snap_"))
        g = self._h5["particles"][names[k]]
        out = {n: g[n][()] for n in g}
        out["time_s"] = float(g.attrs["time_s"])
        return out

    @property
    def series(self) -> Dict[str, np.ndarray]:
        """The time series: time_s, kinetic_energy (J), bed_height (m), and
        with gas pressure_time_s (s), pressure_drop_pa (Pa)."""
        g = self._h5["series"]
        return {n: g[n][()] for n in g}

    @property
    def has_gas(self) -> bool:
        return "gas" in self._h5

    @property
    def gas_times(self) -> np.ndarray:
        """Gas snapshot times, s (empty without gas fields)."""
        return self._h5["gas/time_s"][()] if self.has_gas else np.zeros(0)

    def gas(self, k: int = -1) -> Dict[str, Any]:
        """Gas snapshot k: eps_f (-), u_f (m/s), p (Pa gauge), (nz, ny, nx[, 3]);
        with inside (the domain mask), cell_size_m, origin_m, cells (x, y, z)."""
        g = self._h5["gas"]
        names = sorted(n for n in g if n.startswith("snap_"))
        s = g[names[k]]
        out: Dict[str, Any] = {n: s[n][()] for n in s}
        out["time_s"] = float(s.attrs["time_s"])
        out["inside"] = g["inside"][()]
        for a in ("cells", "cell_size_m", "origin_m"):
            out[a] = np.asarray(g.attrs[a])
        return out


class Run:
    """A finished run folder (``report.json`` is its completion mark)."""

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        if not (self.path / "report.json").is_file():
            raise ValueError(f"{self.path}: report.json: missing (not a finished run folder)")

    @property
    def report(self) -> Dict[str, Any]:
        """report.json as a dict (keys in docs/interface.md and docs/metrics.md)."""
        return json.loads((self.path / "report.json").read_text())

    def metrics(self, instrument: str) -> Dict[str, Any]:
        """The metrics of one instrument (``pept``, ``piv``, ``ect``)."""
        inst = self.report.get("instruments", {})
        if instrument not in inst:
            raise KeyError(f"{instrument}: not in this run (has {sorted(inst)})")
        return inst[instrument]["metrics"]

    @property
    def files(self) -> List[str]:
        return list(self.report.get("files", []))

    def truth(self) -> Truth:
        """The ground truth (use as a context manager to close the file)."""
        return Truth(self.path / "truth.h5")

    def table(self, relpath: str) -> np.ndarray:
        """A numeric CSV table of the run (header skipped), e.g.
        ``pept/locations.csv``, as a 2-D float array."""
        return np.atleast_2d(np.loadtxt(self.path / relpath, delimiter=",", skiprows=1))

    def ect_images(self, plane: int = 1, pixels: Optional[int] = None) -> Tuple[List[str], np.ndarray, np.ndarray]:
        """Frame labels, measured and true eps_p images (F, n, n) of ECT
        plane `plane` (1-based) from ``ect/image_planeK.csv`` and
        ``ect/truth_planeK.csv`` (0 outside the circle; n = `pixels`, else
        the tables' largest row + 1)."""
        labels, meas = _pixel_table(self.path / "ect" / f"image_plane{plane}.csv", "eps_p", pixels)
        tl, truth = _pixel_table(self.path / "ect" / f"truth_plane{plane}.csv", "eps_p", meas.shape[1])
        if tl != labels:
            raise ValueError(f"{self.path}: ect: image and truth tables of plane {plane} hold different frames")
        return labels, meas, truth

    def pept_truth_file(self) -> Path:
        """The tracer's true trajectory (t_ms, x, y, z mm, vx, vy, vz mm/s, segment, particle_id)."""
        return self.path / "pept" / "truth_trajectory.csv"


def _pixel_table(path: Path, column: str, n: Optional[int]) -> Tuple[List[str], np.ndarray]:
    """A `label,row,col,...` pixel table (IMAGE.csv layout) as (labels, (F, n, n))."""
    import csv

    with open(path, newline="") as f:
        rows = csv.reader(f)
        head = next(rows)
        c = head.index(column)
        recs = [(r[0], int(r[1]), int(r[2]), float(r[c])) for r in rows]
    labels: List[str] = []
    for r in recs:
        if not labels or labels[-1] != r[0]:
            labels.append(r[0])
    size = n if n is not None else max(max(r[1], r[2]) for r in recs) + 1
    out = np.zeros((len(labels), size, size))
    index = {name: k for k, name in enumerate(labels)}
    for lab, row, col, v in recs:
        out[index[lab], row, col] = v
    return labels, out


def run(
    case: PathLike,
    out: Optional[PathLike] = None,
    seed: Optional[int] = None,
    until: Optional[float] = None,
    set: Iterable[str] = (),
    threads: Optional[int] = None,
    force: bool = False,
    quiet: bool = True,
) -> Run:
    """Run a case file as ``spoutlab run`` does and return its folder.

    out: the run folder (default ``runs/<case name>``); seed, until (s):
    like ``--seed``, ``--until``; set: ``KEY=VALUE`` overrides like
    ``--set``; force: replace another run's outputs there. Results do not
    depend on `threads`. Bad input raises ValueError with the command's
    one-line message.
    """
    d = _native.run_case(str(case), None if out is None else str(out), seed, until, list(set), threads, force, quiet)
    return Run(d)
