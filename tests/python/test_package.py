"""The Python package `spoutlab` (python/, the crate's `python` feature):
its analyses against known truth, reading a run, and the scoring API on
an external algorithm. Every tolerance is set from the physics or the
instrument's known precision, not from the output.

Needs the package installed (`pip install ./python`; `.ci/run` does it
into target/ci-venv): `python -m pytest tests/python/test_package.py`.
"""

from pathlib import Path

import numpy as np
import pytest

import spoutlab as sl

ROOT = Path(__file__).resolve().parents[2]


# --- PIV -----------------------------------------------------------------

DX, DY = 2.37, -1.41  # generic sub-pixel displacement, px


@pytest.fixture(scope="module")
def pair():
    return sl.piv.synth(width=384, height=256, field="uniform", dx=DX, dy=DY, ppp=0.03, seed=11)


def test_synthetic_pair_has_its_truth(pair):
    assert pair.a.shape == pair.b.shape == (256, 384)
    assert pair.truth.shape == (256, 384, 2)
    assert np.all(pair.truth[..., 0] == DX) and np.all(pair.truth[..., 1] == DY)
    # particles images in the 16-bit range, not a blank frame
    assert 0 <= pair.a.min() and pair.a.max() <= 65535 and pair.a.std() > 100


def test_piv_recovers_a_known_displacement(pair):
    vec = sl.piv.analyze(pair.a, pair.b)
    assert vec.valid.mean() > 0.95
    inner = (vec.x > 32) & (vec.x < 384 - 32) & (vec.y > 32) & (vec.y < 256 - 32)
    # noise-free images, 3 passes with deformation: ~0.02 px is typical; 0.05 px bounds it
    assert abs(np.mean(vec.u[inner]) - DX) < 0.05
    assert abs(np.mean(vec.v[inner]) - DY) < 0.05
    s = sl.score.piv(vec, pair.truth)
    assert s["rms_total"] < 0.1
    # the score is the RMS it says it is
    e2 = (vec.u - DX) ** 2 + (vec.v - DY) ** 2
    keep = (vec.x >= 32) & (vec.y >= 32) & (vec.x <= 384 - 32) & (vec.y <= 256 - 32)
    assert s["n"] == keep.sum()
    assert s["rms_total"] == pytest.approx(np.sqrt(e2[keep].mean()), rel=1e-9)


def test_vectors_in_exchange_formats(pair, tmp_path):
    vec = sl.piv.analyze(pair.a, pair.b)
    m, dt, origin, h = 4000.0, 2.5e-4, (0.01, 0.02), 256
    vec.write_exchange(tmp_path, "pair_000", px_per_m=m, frame_interval_s=dt, fov_origin_m=origin, height_px=h, time_s=0.3)
    # OpenPIV's tools.save layout: '# x y u v flags mask', %.4e, m and m/s, y up
    txt = (tmp_path / "pair_000.openpiv.txt").read_text().splitlines()
    assert txt[0] == "# x\ty\tu\tv\tflags\tmask"
    assert all(len(t.split("\t")) == 6 for t in txt[1:])
    op = np.loadtxt(tmp_path / "pair_000.openpiv.txt")
    assert op.shape == (len(vec.x), 6)
    x_m = origin[0] + (vec.x + 0.5) / m
    z_m = origin[1] + (h - vec.y - 0.5) / m
    assert np.allclose(op[:, 0], x_m, rtol=1e-4) and np.allclose(op[:, 1], z_m, rtol=1e-4)
    assert np.allclose(op[:, 2], vec.u / (m * dt), rtol=1e-4) and np.allclose(op[:, 3], -vec.v / (m * dt), rtol=1e-4)
    assert np.array_equal(op[:, 4], (~vec.valid).astype(float)) and np.all(op[:, 5] == 0)
    # the known displacement in m/s: 2.37 px in 0.25 ms at 4000 px/m = 2.37 m/s; y down = z up
    assert abs(np.median(op[:, 2]) - DX / (m * dt)) < 0.05 and abs(np.median(op[:, 3]) + DY / (m * dt)) < 0.05
    ms = np.loadtxt(tmp_path / "pair_000_m_s.csv", delimiter=",", skiprows=1)
    assert (tmp_path / "pair_000_m_s.csv").read_text().startswith("x_m,z_m,u_m_s,w_m_s,valid\n")
    assert np.allclose(ms[:, :4], np.c_[vec.physical(m, dt, origin, h)], atol=1e-6)
    side = __import__("json").loads((tmp_path / "pair_000.json").read_text())
    assert side["frame_interval_s"] == dt and side["m_per_px"] == 1 / m and side["time_s"] == 0.3
    assert side["vectors"] == len(vec.x)


def fft_piv(a, b, win=32, step=16):
    """An OpenPIV-like single-pass FFT cross-correlation written here (the
    external algorithm): windows of `win` px every `step` px, circular
    correlation, 3-point Gaussian sub-pixel peak. Returns x, y, u, v in
    spoutlab's pixel-centre convention."""
    a = a.astype(float)
    b = b.astype(float)
    h, w = a.shape
    xs, ys, us, vs = [], [], [], []
    for r0 in range(0, h - win + 1, step):
        for c0 in range(0, w - win + 1, step):
            wa = a[r0:r0 + win, c0:c0 + win]
            wb = b[r0:r0 + win, c0:c0 + win]
            wa = wa - wa.mean()
            wb = wb - wb.mean()
            corr = np.fft.fftshift(np.real(np.fft.ifft2(np.conj(np.fft.fft2(wa)) * np.fft.fft2(wb))))
            i, j = np.unravel_index(np.argmax(corr), corr.shape)
            i = min(max(i, 1), win - 2)
            j = min(max(j, 1), win - 2)
            c = np.log(np.maximum(corr[i - 1:i + 2, j - 1:j + 2], 1e-12))
            di = (c[0, 1] - c[2, 1]) / (2 * c[0, 1] - 4 * c[1, 1] + 2 * c[2, 1])
            dj = (c[1, 0] - c[1, 2]) / (2 * c[1, 0] - 4 * c[1, 1] + 2 * c[1, 2])
            xs.append(c0 + (win - 1) / 2)
            ys.append(r0 + (win - 1) / 2)
            us.append(j + dj - win // 2)
            vs.append(i + di - win // 2)
    return tuple(np.array(q) for q in (xs, ys, us, vs))


def test_scoring_an_external_piv_algorithm(pair):
    x, y, u, v = fft_piv(pair.a, pair.b)
    s = sl.score.piv((x, y, u, v), pair.truth, border=15)
    # a single pass without window offset loses particle pairs at 2.4 px in
    # 32 px windows but still finds the peak: RMS well under 0.5 px
    assert s["n"] == len(x) and s["valid_fraction"] == 1.0
    assert s["rms_total"] < 0.5
    assert s["bias_u"] == pytest.approx(np.mean(u - DX), abs=1e-12)
    assert s["rms_v"] == pytest.approx(np.sqrt(np.mean((v - DY) ** 2)), rel=1e-9)
    # an algorithm that is off by one pixel is scored as such
    bad = sl.score.piv((x, y, u + 1.0, v), pair.truth, border=15)
    assert bad["bias_u"] == pytest.approx(s["bias_u"] + 1.0, abs=1e-9)
    assert bad["frac_gt_0p5"] > 0.9


def test_bad_piv_input_is_a_value_error(pair):
    with pytest.raises(ValueError, match="window"):
        sl.piv.analyze(pair.a[:20, :20], pair.b[:20, :20], window=32)
    with pytest.raises(ValueError, match="field"):
        sl.piv.synth(field="vortex")


# --- PEPT ----------------------------------------------------------------

SOURCE_MM = (12.3, -7.7, 21.9)


def test_pept_locates_a_point_source():
    s = sl.pept.synth(path="static", duration_s=1.0, centre_mm=SOURCE_MM, rate=20000.0, seed=7)
    assert s.lors.shape[1] == 7 and 15000 < len(s.lors) < 25000
    loc, info = sl.pept.locate(s.lors, sample=200, fopt=0.5)
    assert info["fopt"] == 0.5 and len(loc) == len(s.lors) // 200
    good = loc[loc[:, 8] == 1]
    # 5 mm FWHM hits, 100 lines kept per location: each location within a
    # few mm; the mean of ~100 locations within 0.3 mm of the source
    for axis in range(3):
        assert abs(good[:, 1 + axis].mean() - SOURCE_MM[axis]) < 0.3
    sc = sl.score.pept(loc, s.truth)
    assert sc["rms_3d_mm"] < 3.0
    d = np.linalg.norm(loc[:, 1:4] - np.array(SOURCE_MM), axis=1)
    assert sc["rms_3d_mm"] == pytest.approx(np.sqrt(np.mean(d**2)), rel=1e-9)


def test_pept_track_recovers_the_speed_of_a_circle():
    r_mm, f = 43.0, 0.7
    s = sl.pept.synth(path="circle", duration_s=2.0, radius_mm=r_mm, freq=f, rate=30000.0, seed=3)
    loc, _ = sl.pept.locate(s.lors, sample=150)
    tr = sl.pept.track(loc)
    assert tr.velocities.shape[1] == 9 and len(tr.velocities) > 100
    speed = np.linalg.norm(tr.velocities[:, 4:7], axis=1)
    true_speed = 2 * np.pi * r_mm * f  # mm/s
    assert abs(np.median(speed) / true_speed - 1) < 0.05
    vs = sl.score.pept_velocities(tr.velocities, s.truth)
    assert abs(vs["mean_speed_rel_error"]) < 0.05
    assert vs["mean_true_speed_mm_s"] == pytest.approx(true_speed, rel=1e-3)


# --- ECT -----------------------------------------------------------------


@pytest.fixture(scope="module")
def sensor(tmp_path_factory):
    return sl.ect.Sensor(str(ROOT / "instruments/ect_small.toml"), cache_dir=str(tmp_path_factory.mktemp("ect_cache")))


def test_ect_sensitivity_is_normalised(sensor):
    s = sensor.sensitivity
    assert s.shape == (66, 32 * 32)
    act = sensor.active.ravel()
    assert act.sum() == np.sum(np.hypot(*np.meshgrid(np.arange(32) - 15.5, np.arange(32) - 15.5)) < 16)
    assert np.all(s[:, ~act] == 0)
    # capacitance rises with permittivity: raising it everywhere raises
    # every pair's capacitance to first order (positive row sums)
    assert np.all(s[:, act].sum(axis=1) > 0)


def test_ect_reconstructs_a_phantom(sensor):
    ph = sensor.phantoms()
    k = ph.names.index("offcentre_disc_r0.3R_at(0.5R,0)")
    alpha = sensor.packed_fraction
    truth = alpha * ph.images[k:k + 1]
    scores = {}
    for method in ("lbp", "landweber"):
        im = sensor.reconstruct(ph.caps[k], ph.empty, ph.full, method=method, concentration="parallel")
        assert im.eps.shape == (1, 32, 32)
        scores[method] = sl.score.ect(sensor, im.eps, truth, im.residual)
    lw = scores["landweber"]
    # thresholds set before looking: a 0.3R disc off centre is imaged with
    # correlation > 0.8; Landweber improves on the linear back projection
    assert lw["frame_correlation"] > 0.8
    assert lw["frame_rel_error"] < 0.6
    assert lw["frame_rel_error"] < scores["lbp"]["frame_rel_error"]
    assert lw["residual_percent"] < scores["lbp"]["residual_percent"]


def test_timed_caps_file_has_units_and_times(sensor, tmp_path):
    ph = sensor.phantoms()
    pairs = [f"c_{i}_{j}_pF" for i in range(1, 13) for j in range(i + 1, 13)]
    txt = lambda v: ",".join(repr(float(x)) for x in v)  # noqa: E731 (exact decimal round trip)
    rows = ["label,t_s," + ",".join(pairs), "empty,," + txt(ph.empty), "full,," + txt(ph.full)]
    times = [0.0125 * (k + 1) for k in range(len(ph.names))]
    for k, t in enumerate(times):
        rows.append(f"p{k},{t}," + txt(ph.caps[k]))
    f = tmp_path / "caps_timed.csv"
    f.write_text("\n".join(rows) + "\n")
    c = sensor.read_caps(str(f))
    assert c.unit == "pF" and c.labels == [f"p{k}" for k in range(len(times))]
    assert c.times.tolist() == times
    assert np.array_equal(c.frames, ph.caps) and np.array_equal(c.empty, ph.empty)
    a = sensor.reconstruct(c.frames, c.empty, c.full)
    b = sensor.reconstruct(ph.caps, ph.empty, ph.full)
    assert np.array_equal(a.eps, b.eps)
    f.write_text(f.read_text().replace("p1,0.025,", "p1,soon,"))
    with pytest.raises(ValueError, match=r"line 5, column 2 \(t_s\): not a number"):
        sensor.read_caps(str(f))


# --- DIA -----------------------------------------------------------------


def test_dia_fit_recovers_a_and_b():
    a, b = 0.37, 0.93
    e2 = np.linspace(0.02, 0.6, 40)
    e3 = sl.dia.eps3d(e2, a, b)
    keep = e3 < 0.6
    fa, fb, rms = sl.dia.fit(e2[keep], e3[keep])
    assert (fa, fb) == pytest.approx((a, b), rel=1e-6)
    assert rms < 1e-9
    n = sl.dia.normalise(np.array([50.0, 150.0, 400.0]), np.full(3, 300.0), np.full(3, 100.0))
    assert n.tolist() == pytest.approx([0.0, 0.25, 1.0])


# --- a run ---------------------------------------------------------------


@pytest.fixture(scope="module")
def pept_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("python_run")
    cache = tmp_path_factory.mktemp("ect_run_cache")
    over = ["seed=6", f'instruments.ect.calibration_dir="{cache}"']
    return sl.run(ROOT / "tests/data/python_run.toml", out=out, threads=1, set=over, force=True)


def test_reading_a_run(pept_run):
    rep = pept_run.report
    assert rep["case"] == "python_run" and "seed=6" in rep["overrides"]
    assert rep["dem"]["particles"] == 240
    with pept_run.truth() as t:
        assert t.resolved_case["seed"] == 6
        times = t.snapshot_times
        assert times[0] == 0.0 and times[-1] == pytest.approx(0.23)
        p = t.particles()
        assert p["position"].shape == (240, 3) and p["time_s"] == pytest.approx(0.23)
        # the beads fell: nothing below the plate, the bed lower than placed
        assert p["position"][:, 2].min() > 0
        assert p["position"][:, 2].mean() < t.particles(0)["position"][:, 2].mean()
        assert not t.has_gas


def test_rescoring_a_runs_locations_gives_the_reports_scores(pept_run):
    m = pept_run.metrics("pept")
    loc = pept_run.table("pept/locations.csv")
    s = sl.score.pept(loc, pept_run, valid_only=True)
    assert s["n"] == m["location_scored"] > 0
    # the files hold 4 decimals of mm: the same score to 1e-3 mm
    assert s["rms_3d_mm"] == pytest.approx(m["location_rms_3d_mm"], abs=1e-3)
    assert s["bias_mm"][2] == pytest.approx(m["location_bias_z_mm"], abs=1e-3)


def test_rescoring_a_runs_ect_images_gives_the_reports_scores(pept_run, sensor):
    m = pept_run.metrics("ect")
    labels, meas, truth = pept_run.ect_images(1)
    assert meas.shape == truth.shape == (24, 32, 32) and len(labels) == 24
    # the beads fall through the plane: some frames hold solids, the last ones none
    assert truth.sum(axis=(1, 2)).max() > 1.0 and truth[-1].sum() == 0
    s = sl.score.ect(sensor, meas, truth)
    assert s["frames"] == m["plane1_frames"] == 24
    # the tables hold 6 decimals of eps_p: the same scores to 1e-4
    for key in ("mean_map_rel_error", "mean_map_correlation", "rms_map_rel_error", "frame_rms_error_eps_p", "true_mean_eps_p"):
        assert s[key] == pytest.approx(m[f"plane1_{key}"], abs=1e-4), key
    assert "residual_percent" not in s


def test_a_bad_case_is_a_value_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[domain]\nshape = "sphere"\n')
    with pytest.raises(ValueError, match="bad.toml"):
        sl.run(bad, out=tmp_path / "out")
