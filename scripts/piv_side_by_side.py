#!/usr/bin/env python3
"""Side by side: OpenPIV 0.26 (PyPI; scripts/piv_openpiv.py) and
`spoutlab piv analyze` on the SAME synthetic pairs, scored the same way
(truth sampled bilinearly at each vector, vectors closer than 31.5 px to an
edge excluded), printed as the Markdown table of docs/piv.md ("Validation").

    python3 scripts/piv_side_by_side.py DIR --make [--bin target/release/spoutlab]
        [--python ~/.venvs/openpiv/bin/python]

--make first writes the pairs into DIR with `spoutlab piv synth` (1280 x
608 px, 3 px particles, seeds below): uniform shifts s = 0, 0.1, ..., 2 px
along (1, -0.6) at ppp 0.02 and 0.05, a Lamb-Oseen vortex (rc 120 px, 6 px
peak) at ppp 0.02 and 0.05, a sinusoidal shear (4 px, 256 px wavelength),
a 16-bit pair and a noisy one (2% read noise). Without --python only the
spoutlab columns are filled. Plain python3 for this script (no numpy).
"""
import argparse
import json
import os
import subprocess
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def pairs():
    """(name, `piv synth` arguments) of every pair."""
    out = []
    for ppp, seed0 in ((0.02, 100), (0.05, 200)):
        for i in range(21):
            s = i / 10
            out.append((f"uni_ppp{ppp}_s{s:.1f}", ["--ppp", str(ppp), "--dx", f"{s:.2f}", "--dy", f"{-0.6 * s:.3f}", "--seed", str(seed0 + i), "--bits", "8"]))
    for ppp, seed in ((0.02, 7), (0.05, 8)):
        out.append((f"lamb_ppp{ppp}", ["--field", "lamb", "--rc", "120", "--vmax", "6", "--ppp", str(ppp), "--seed", str(seed), "--bits", "8"]))
    out.append(("shear_ppp0.02", ["--field", "shear", "--amp", "4", "--wavelength", "256", "--ppp", "0.02", "--seed", "9", "--bits", "8"]))
    out.append(("uni16_ppp0.02_s0.3", ["--dx", "0.3", "--dy", "-0.18", "--ppp", "0.02", "--seed", "10", "--bits", "16"]))
    out.append(("noisy_ppp0.02_s0.3", ["--dx", "0.3", "--dy", "-0.18", "--ppp", "0.02", "--seed", "11", "--bits", "8", "--noise", "0.02"]))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir")
    ap.add_argument("--make", action="store_true")
    ap.add_argument("--bin", default="target/release/spoutlab")
    ap.add_argument("--python", help="python of an environment with OpenPIV 0.26.1 (scripts/piv_openpiv.py)")
    a = ap.parse_args()
    os.makedirs(a.dir, exist_ok=True)
    if a.make:
        for name, args in pairs():
            subprocess.run([a.bin, "piv", "synth", "--out-dir", a.dir, "--prefix", name, "--format", "png"] + args, check=True, stdout=subprocess.DEVNULL)
    tmp = tempfile.mkdtemp()
    rows = []
    for name, _ in pairs():
        pre = os.path.join(a.dir, name)
        js = os.path.join(tmp, name + ".jsonl")
        subprocess.run([a.bin, "piv", "analyze", pre + "_a.png", pre + "_b.png", "--out", os.path.join(tmp, name + ".csv"), "--truth", pre + "_truth.npy",
                        "--border", "31.5", "--json", js, "--threads", "1"], check=True, stdout=subprocess.DEVNULL)
        ours = json.loads(open(js).read().strip().splitlines()[-1])["score"]
        peer = None
        if a.python:
            pj = os.path.join(tmp, name + "_openpiv.jsonl")
            subprocess.run([a.python, os.path.join(HERE, "piv_openpiv.py"), pre, "--repeat", "0", "--json", pj], check=True, stdout=subprocess.DEVNULL)
            peer = json.loads(open(pj).read().strip().splitlines()[-1])["score"]
        rows.append((name, peer, ours))
    print("| pair | n (OpenPIV/spoutlab) | bias u OpenPIV | bias u spoutlab | RMS OpenPIV (px) | RMS spoutlab (px) | ratio |")
    print("|---|---|---|---|---|---|---|")
    for name, p, o in rows:
        if p:
            ratio = o["rms_total"] / p["rms_total"] if p["rms_total"] > 0 else float("nan")
            print(f"| {name} | {p['n']}/{o['n']} | {p['bias_u']:+.4f} | {o['bias_u']:+.4f} | {p['rms_total']:.4f} | {o['rms_total']:.4f} | {ratio:.2f} |")
        else:
            print(f"| {name} | -/{o['n']} | - | {o['bias_u']:+.4f} | - | {o['rms_total']:.4f} | - |")
    for ppp in ("0.02", "0.05"):
        uni = [r for r in rows if r[0].startswith(f"uni_ppp{ppp}_s")]
        ours = sum(r[2]["rms_total"] for r in uni) / len(uni)
        peer = f"{sum(r[1]['rms_total'] for r in uni) / len(uni):.4f}" if uni[0][1] else "-"
        print(f"\nuniform ppp {ppp}, s = 0..2 px: mean RMS OpenPIV {peer} px, spoutlab {ours:.4f} px")
    if a.python:
        # 1e-6 px: at s = 0 both are exact up to f32 rounding (spoutlab ~1e-7 px)
        worse = [r[0] for r in rows if r[2]["rms_total"] > r[1]["rms_total"] + 1e-6]
        print("pairs where spoutlab's RMS exceeds OpenPIV's by more than 1e-6 px:", worse or "none")


if __name__ == "__main__":
    main()
