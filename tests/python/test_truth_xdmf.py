"""ParaView's XDMF reader (vtkXdmfReader from the `vtk` package) opens a
run's truth.xmf with every snapshot: the particles as points with their
fields, the gas grid with its coordinates, fields and mask.

Needs the release binary (`cargo build --release`), `vtk` and `h5py`:
`python3 -m pytest tests/python` (`.ci/run` installs and runs it).
"""

import os
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from vtkmodules import vtkIOXdmf2 as vtk_xdmf  # noqa: E402
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("SPOUTLAB_BIN", ROOT / "target" / "release" / "spoutlab"))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("viewer_round")
    subprocess.run([str(BIN), "run", str(ROOT / "tests/data/viewer_round.toml"), "--out", str(out), "--threads", "1"], check=True, capture_output=True)
    return out


def blocks(output):
    """The reader's blocks by name (particles, gas)."""
    it = output.NewIterator()
    it.InitTraversal()
    found = {}
    while not it.IsDoneWithTraversal():
        name = it.GetCurrentMetaData().Get(output.NAME())
        found[name] = it.GetCurrentDataObject()
        it.GoToNextItem()
    return found


def test_paraview_reader_opens_every_snapshot(run_dir):
    with h5py.File(run_dir / "truth.h5", "r") as f:
        times = f["particles/time_s"][:]
        n = [f[f"particles/snap_{k:06d}/id"].shape[0] for k in range(len(times))]
        pos = [f[f"particles/snap_{k:06d}/position"][:] for k in range(len(times))]
        gas_times = f["gas/time_s"][:]
        inside = f["gas/inside"][:]
        cells = f["gas"].attrs["cells"]
        h = f["gas"].attrs["cell_size_m"]
        eps_last = f[f"gas/snap_{len(gas_times) - 1:06d}/eps_f"][:]
        assert f["gas/snap_000000/eps_f"].compression == "gzip"
        assert f["particles/snap_000000/velocity"].attrs["units"] == "m/s"
    assert len(times) == 4 and np.array_equal(times, gas_times)

    reader = vtk_xdmf.vtkXdmfReader()
    reader.SetFileName(str(run_dir / "truth.xmf"))
    reader.UpdateInformation()
    key = reader.GetOutputInformation(0).Get
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as sddp

    steps = key(sddp.TIME_STEPS())
    assert steps is not None and np.allclose(steps, times), steps
    for k, t in enumerate(times):
        reader.UpdateTimeStep(t)
        b = blocks(reader.GetOutputDataObject(0))
        parts, gas = b["particles"], b["gas"]
        assert parts.GetNumberOfPoints() == n[k]
        assert np.allclose(vtk_to_numpy(parts.GetPoints().GetData()), pos[k])
        for name in ("id", "radius", "velocity", "angular_velocity"):
            assert parts.GetPointData().GetArray(name) is not None, name
        assert gas.GetNumberOfCells() == int(np.prod(cells))
        # The grid spans the column's bounding box, x and y the 0.06 m
        # diameter, z the 0.3 m height: the viewer's axes are x, y, z.
        xmin, xmax, ymin, ymax, zmin, zmax = gas.GetBounds()
        assert np.allclose([xmax - xmin, ymax - ymin, zmax - zmin], np.array(cells) * h)
        assert np.allclose([xmax, ymax, zmax], [0.06, 0.06, 0.3])
        mask = vtk_to_numpy(gas.GetCellData().GetArray("inside"))
        assert np.array_equal(mask, inside.ravel())
        assert gas.GetCellData().GetArray("u_f").GetNumberOfComponents() == 3
    # The last step's cell data is the file's eps_f in x-fastest order.
    assert np.allclose(vtk_to_numpy(gas.GetCellData().GetArray("eps_f")), eps_last.ravel())
