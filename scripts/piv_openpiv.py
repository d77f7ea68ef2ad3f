#!/usr/bin/env python3
"""OpenPIV 0.26 (PyPI) on frame pairs: the reference `spoutlab piv analyze`
is compared against (docs/piv.md, "Validation").

Setup (once; OpenPIV 0.26.1 and its numpy/scipy/scikit-image stack):
    python3 -m venv ~/.venvs/openpiv
    ~/.venvs/openpiv/bin/pip install openpiv==0.26.1 imageio

Usage:
    ~/.venvs/openpiv/bin/python scripts/piv_openpiv.py PREFIX [--repeat N]
        [--border 31.5] [--json FILE] [--out V.csv]

PREFIX names a pair written by `spoutlab piv synth` (PREFIX_a.tif or .png,
PREFIX_b.*, PREFIX_truth.npy). Prints the CPU time per pair of the PIV call
(mean of N runs after a warm-up, N = 0: no timing; image reading excluded)
and, with a truth, the bias and RMS error of the vectors at least BORDER px
from the edges, the truth sampled bilinearly at the positions OpenPIV
reports, as spoutlab's `--truth` does at its own.

Settings (the comparison in docs/piv.md): window deformation (`windef`),
windows 64 -> 32 -> 32 px with 50% overlap (32, 16, 16 px), circular
correlation, symmetric deformation with cubic (order 3) image
interpolation, three-point Gaussian sub-pixel fit, validation by
peak-to-mean signal-to-noise >= 1, |u|, |v| <= 30 px, global std 10 and
local median 3 (3 x 3), outliers replaced by local means (kernel 2, up to 4
iterations), no smoothing. The passes run through OpenPIV's batch path
(windef.first_pass, validation.typical_validation, filters.replace_outliers,
then windef.multipass_img_deform per pass), in image coordinates (x right,
y down, v > 0 downwards), like spoutlab.
"""
import argparse
import contextlib
import io
import json
import os
import time

import numpy as np


def settings(windows=(64, 32, 32), overlaps=(32, 16, 16), interp_order=3, subpixel="gaussian"):
    """The comparison's OpenPIV settings (module docstring)."""
    from openpiv.settings import PIVSettings

    s = PIVSettings()
    s.windowsizes = tuple(windows)
    s.overlap = tuple(overlaps)
    s.num_iterations = len(windows)
    s.correlation_method = "circular"
    s.normalized_correlation = False
    s.subpixel_method = subpixel
    s.deformation_method = "symmetric"
    s.interpolation_order = interp_order
    s.sig2noise_method = "peak2mean"
    s.sig2noise_validate = True
    s.sig2noise_threshold = 1.0
    s.validation_first_pass = True
    s.min_max_u_disp = (-30, 30)
    s.min_max_v_disp = (-30, 30)
    s.std_threshold = 10
    s.median_threshold = 3
    s.median_size = 1
    s.median_normalized = False
    s.replace_vectors = True
    s.filter_method = "localmean"
    s.max_filter_iteration = 4
    s.filter_kernel_size = 2
    s.smoothn = False
    return s


def analyse(fa, fb, s):
    """All passes on frames fa, fb (float arrays): x, y (window centres,
    px), u, v (px, image axes), flags (True = replaced in the last pass)."""
    from openpiv import filters, validation, windef

    with contextlib.redirect_stdout(io.StringIO()):
        x, y, u, v, s2n = windef.first_pass(fa, fb, s)
        u = np.ma.masked_array(u, mask=np.zeros_like(u, dtype=bool))
        v = np.ma.masked_array(v, mask=np.zeros_like(v, dtype=bool))
        flags = validation.typical_validation(u, v, s2n, s)
        u, v = filters.replace_outliers(u, v, flags, method=s.filter_method, max_iter=s.max_filter_iteration, kernel_size=s.filter_kernel_size)
        for i in range(1, s.num_iterations):
            x, y, u, v, _mask, flags = windef.multipass_img_deform(fa, fb, i, x, y, u, v, s)
    u = np.ma.fix_invalid(u, fill_value=0.0).data
    v = np.ma.fix_invalid(v, fill_value=0.0).data
    return np.asarray(x, float), np.asarray(y, float), u, v, np.asarray(flags, dtype=bool)


def load_pair(prefix):
    import imageio.v3 as iio

    for ext in ("tif", "png"):
        if os.path.exists(f"{prefix}_a.{ext}"):
            fa = iio.imread(f"{prefix}_a.{ext}").astype(np.float64)
            fb = iio.imread(f"{prefix}_b.{ext}").astype(np.float64)
            truth = np.load(f"{prefix}_truth.npy") if os.path.exists(f"{prefix}_truth.npy") else None
            return fa, fb, truth
    raise SystemExit(f"{prefix}: no {prefix}_a.tif or {prefix}_a.png")


def sample(truth, x, y):
    """Bilinear sample of an (H, W, 2) truth at (x, y) px, clamped."""
    h, w = truth.shape[:2]
    xf, yf = np.clip(x, 0, w - 1), np.clip(y, 0, h - 1)
    x0 = np.minimum(np.floor(xf).astype(int), w - 2)
    y0 = np.minimum(np.floor(yf).astype(int), h - 2)
    fx, fy = (xf - x0)[..., None], (yf - y0)[..., None]
    g = lambda c, r: truth[r, c]
    return (1 - fy) * ((1 - fx) * g(x0, y0) + fx * g(x0 + 1, y0)) + fy * ((1 - fx) * g(x0, y0 + 1) + fx * g(x0 + 1, y0 + 1))


def score(x, y, u, v, truth, border):
    """Bias and RMS (px) of the vectors at least `border` px inside."""
    h, w = truth.shape[:2]
    m = (x >= border) & (y >= border) & (x <= w - border) & (y <= h - border)
    t = sample(truth, x[m], y[m])
    eu, ev = u[m] - t[:, 0], v[m] - t[:, 1]
    return dict(n=int(m.sum()), bias_u=float(eu.mean()), bias_v=float(ev.mean()), rms_total=float(np.sqrt(np.mean(eu**2 + ev**2))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("prefix")
    ap.add_argument("--repeat", type=int, default=1, help="timed runs after one warm-up")
    ap.add_argument("--border", type=float, default=31.5)
    ap.add_argument("--json", help="append a JSON line with the results")
    ap.add_argument("--out", help="write the vectors as CSV (x_px,y_px,dx_px,dy_px,valid)")
    a = ap.parse_args()
    fa, fb, truth = load_pair(a.prefix)
    s = settings()
    x, y, u, v, fl = analyse(fa, fb, s)
    cpu = []
    for _ in range(a.repeat):
        c0 = time.process_time()
        x, y, u, v, fl = analyse(fa, fb, s)
        cpu.append(time.process_time() - c0)
    rec = dict(pair=a.prefix, vectors=int(u.size), cpu_mean_s=float(np.mean(cpu)) if cpu else None, cpu_times_s=cpu)
    line = f"{a.prefix}: {u.size} vectors" + (f", CPU {np.mean(cpu):.3f} s per pair (mean of {len(cpu)})" if cpu else "")
    if truth is not None:
        sc = score(x.ravel(), y.ravel(), u.ravel(), v.ravel(), truth, a.border)
        rec["score"] = sc
        line += f", scored {sc['n']}: bias u {sc['bias_u']:+.4f} v {sc['bias_v']:+.4f} px, RMS {sc['rms_total']:.4f} px"
    print(line)
    if a.out:
        np.savetxt(a.out, np.c_[x.ravel(), y.ravel(), u.ravel(), v.ravel(), ~fl.ravel()], delimiter=",", fmt=["%.2f", "%.2f", "%.5f", "%.5f", "%d"], header="x_px,y_px,dx_px,dy_px,valid", comments="")
    if a.json:
        with open(a.json, "a") as f:
            f.write(json.dumps(rec) + "\n")


if __name__ == "__main__":
    main()
