#!/usr/bin/env python3
"""PIV on emulated frames: spoutlab vs OpenPIV 0.26 windef, scored against the
same per-IA truth, with an error table by region and by displacement.

Usage (an environment with OpenPIV 0.26 from PyPI, see scripts/piv_openpiv.py;
matplotlib for --map):
    ~/.venvs/openpiv/bin/python scripts/piv_emu_compare.py RUN_DIR [--openpiv] [--truth vis|bulk]
        [--md OUT.md] [--map OUT.png]

RUN_DIR is a finished `spoutlab run` output (RUN_DIR/piv/ia_truth.csv,
RUN_DIR/piv/frames/pair_KKK_{a,b}.tif) or a `spoutlab piv phantom` output
(same layout). spoutlab's vectors are the dx_px, dy_px columns of
ia_truth.csv; the truth is vis_dx_px, vis_dy_px (the "visible" truth,
pixel-weighted over the visible bead surfaces of the IA in both frames).

--openpiv runs OpenPIV 0.26 on the same TIFF frames with the settings of
scripts/piv_openpiv.py (windef 64 -> 32 -> 32, 50% overlap, symmetric
deformation, cubic image interpolation, Gaussian 3-point fit, peak2mean
s/n >= 1, local median 3, localmean replacement), through OpenPIV's batch
path (windef.first_pass -> typical_validation -> replace_outliers ->
windef.multipass_img_deform, what windef.piv() does): windef.simple_multipass
replaces the first-pass outliers with the filter's defaults, leaves NaN
vectors of empty windows in place and then fails ("Something happened in
the validation") on these frames (black freeboard). OpenPIV's windows are the same as ours
(window k covers columns 16k .. 16k+31 for 608 / 1280 px frames), so each
OpenPIV vector is scored against the truth of the same IA (matched on the
window's first pixel).
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def load_truth(run):
    return np.genfromtxt(os.path.join(run, "piv", "ia_truth.csv"), delimiter=",", names=True)


def run_openpiv(fa, fb, windows="64,32,32", overlaps="32,16,16"):
    import piv_openpiv

    s = piv_openpiv.settings(tuple(int(w) for w in windows.split(",")), tuple(int(o) for o in overlaps.split(",")))
    return piv_openpiv.analyse(fa, fb, s)


def regions(d):
    """Masks by region (on the truth rows)."""
    eps = d["eps3d_true"]
    mag = np.hypot(d["vis_dx_px"], d["vis_dy_px"])
    x = d["x_px"]
    out = []
    for lo, hi in [(0, 0.05), (0.05, 0.2), (0.2, 0.4), (0.4, 1.01)]:
        out.append((f"eps3D in [{lo}, {hi})", (eps >= lo) & (eps < hi)))
    for lo, hi in [(0, 0.5), (0.5, 1), (1, 2), (2, 4), (4, 8), (8, 1e9)]:
        out.append((f"|d_true| in [{lo}, {hi:g}) px", (mag >= lo) & (mag < hi)))
    out.append(("walls (IA centre < 32 px from a side wall)", (x < 32) | ((x > 492) & (x < 557))))
    return out


def stats(e, m):
    if m.sum() == 0:
        return None
    em = e[m]
    return dict(n=int(m.sum()), rms=float(np.sqrt(np.mean(em ** 2))), med=float(np.median(em)), f01=float(np.mean(em <= 0.1)), f05=float(np.mean(em <= 0.5)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--openpiv", action="store_true")
    ap.add_argument("--truth", choices=["vis", "bulk"], default="vis")
    ap.add_argument("--windows", default="64,32,32", help="OpenPIV passes (default 64,32,32)")
    ap.add_argument("--overlaps", default="32,16,16")
    ap.add_argument("--md")
    ap.add_argument("--map")
    a = ap.parse_args()
    d = load_truth(a.run)
    tx, ty = f"{a.truth}_dx_px", f"{a.truth}_dy_px"
    pairs = sorted(set(d["pair"].astype(int)))
    ours_e, op_e, rows = [], [], []
    for k in pairs:
        dk = d[d["pair"] == k]
        ok = np.isfinite(dk[tx])
        e_ours = np.hypot(dk["dx_px"] - dk[tx], dk["dy_px"] - dk[ty])
        e_op = np.full(len(dk), np.nan)
        if a.openpiv:
            import imageio.v3 as iio
            fa = iio.imread(os.path.join(a.run, "piv", "frames", f"pair_{k:03d}_a.tif")).astype(np.float64)
            fb = iio.imread(os.path.join(a.run, "piv", "frames", f"pair_{k:03d}_b.tif")).astype(np.float64)
            x, y, u, v, fl = run_openpiv(fa, fb, a.windows, a.overlaps)
            # OpenPIV position = window start + 16; ours = window start + 15.5
            key = {(int(round(xx - 16)), int(round(yy - 16))): (uu, vv) for xx, yy, uu, vv in zip(x.ravel(), y.ravel(), u.ravel(), v.ravel())}
            for i in range(len(dk)):
                kk = (int(round(dk["x_px"][i] - 15.5)), int(round(dk["y_px"][i] - 15.5)))
                if kk in key:
                    uu, vv = key[kk]
                    e_op[i] = np.hypot(uu - dk[tx][i], vv - dk[ty][i])
            if a.map and k == 0:
                np.save(a.map + ".openpiv_pair0.npy", np.c_[x.ravel(), y.ravel(), u.ravel(), v.ravel()])
        ours_e.append(e_ours[ok])
        op_e.append(e_op[ok])
        rows.append(dk[ok])
    e1 = np.concatenate(ours_e)
    e2 = np.concatenate(op_e)
    dd = np.concatenate(rows)
    lines = [f"# {a.run}: PIV error vs {a.truth} truth ({len(dd)} IAs with a visible bead, {len(pairs)} pairs)", "",
             "| region | n | spoutlab RMS px | median | <= 0.1 px | <= 0.5 px | share of spoutlab SSE | OpenPIV RMS px | median | <= 0.1 px | <= 0.5 px |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    sse = np.sum(e1 ** 2)
    for name, m in [("all", np.ones(len(dd), bool))] + regions(dd):
        s1 = stats(e1, m)
        if s1 is None:
            continue
        has = m & np.isfinite(e2)
        s2 = stats(e2, has) if a.openpiv else None
        op = f"{s2['rms']:.3f} | {s2['med']:.3f} | {s2['f01']:.2f} | {s2['f05']:.2f}" if s2 else "- | - | - | -"
        lines.append(f"| {name} | {s1['n']} | {s1['rms']:.3f} | {s1['med']:.3f} | {s1['f01']:.2f} | {s1['f05']:.2f} | {np.sum(e1[m]**2)/sse:.2f} | {op} |")
    txt = "\n".join(lines)
    print(txt)
    if a.md:
        with open(a.md, "w") as f:
            f.write(txt + "\n")
    if a.map:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        d0 = d[d["pair"] == pairs[0]]
        nx = len(set(d0["x_px"]))
        ny = len(set(d0["y_px"]))
        e = np.hypot(d0["dx_px"] - d0[tx], d0["dy_px"] - d0[ty]).reshape(ny, nx)
        mag = np.hypot(d0[tx], d0[ty]).reshape(ny, nx)
        eps = d0["eps3d_true"].reshape(ny, nx)
        fig, ax = plt.subplots(1, 3, figsize=(10, 8))
        for axx, img, t, vmax in [(ax[0], mag, "|d_true| px", 10), (ax[1], eps, "eps3D true", 0.6), (ax[2], e, "|error| px (spoutlab)", 2)]:
            im = axx.imshow(img, vmin=0, vmax=vmax, extent=[0, 608, 1280, 0])
            axx.set_title(t)
            fig.colorbar(im, ax=axx, shrink=0.6)
        fig.tight_layout()
        fig.savefig(a.map, dpi=80)


if __name__ == "__main__":
    main()
