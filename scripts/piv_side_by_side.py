#!/usr/bin/env python3
"""Side by side: OpenPIV 0.26 (the peer, /work/shared/peers/piv) and
`spoutlab piv analyze` on the SAME pairs, scored the same way (truth
sampled bilinearly at each reported vector position, a 32 px border
excluded: the same 2695 of 2923 windows for both).

  1. the peer makes the pairs and scores OpenPIV (its sweep.py, windef only):
       $PEERS_ENV/venv/bin/python ../shared/peers/piv/sweep.py --data D --methods windef
  2. this script runs spoutlab on every pair in D and prints the table:
       python3 scripts/piv_side_by_side.py D [--bin target/release/spoutlab]
Timing (CPU s per pair) is measured separately, back to back, with
run_openpiv.py --repeat and `spoutlab piv analyze --repeat` (see docs/piv.md).
Plain python3 (no numpy needed).
"""
import json, os, subprocess, sys, tempfile

def main():
    d = sys.argv[1]
    b = sys.argv[sys.argv.index("--bin") + 1] if "--bin" in sys.argv else "target/release/spoutlab"
    peer = {}
    for line in open(os.path.join(d, "results.jsonl")):
        r = json.loads(line)
        if r["method"] == "windef":
            peer[os.path.basename(r["pair"]).rsplit("_a.", 1)[0]] = r
    out = tempfile.mkdtemp()
    rows = []
    for pre, r in sorted(peer.items()):
        ext = "tif" if os.path.exists(os.path.join(d, pre + "_a.tif")) else "png"
        js = os.path.join(out, "ours.jsonl")
        if os.path.exists(js):
            os.remove(js)
        subprocess.run([b, "piv", "analyze", os.path.join(d, f"{pre}_a.{ext}"), os.path.join(d, f"{pre}_b.{ext}"),
                        "--out", os.path.join(out, pre + ".csv"), "--truth", os.path.join(d, pre + "_truth.npy"),
                        "--border", "31.5", "--json", js, "--threads", "1"], check=True, stdout=subprocess.DEVNULL)
        o = json.loads(open(js).read().strip().splitlines()[-1])["score"]
        rows.append((pre, r["n_scored"], o["n"], r["bias_u"], o["bias_u"], r["rms_total"], o["rms_total"]))
    print("| pair | n (peer/ours) | bias u OpenPIV | bias u spoutlab | RMS OpenPIV (px) | RMS spoutlab (px) | ratio |")
    print("|---|---|---|---|---|---|---|")
    for pre, n1, n2, b1, b2, r1, r2 in rows:
        ratio = r2 / r1 if r1 > 0 else float("nan")
        print(f"| {pre} | {n1}/{n2} | {b1:+.4f} | {b2:+.4f} | {r1:.4f} | {r2:.4f} | {ratio:.2f} |")
    uni = [r for r in rows if r[0].startswith("uni_ppp0.02_s")]
    if uni:
        print(f"\nuniform ppp 0.02, s = 0..2: mean RMS OpenPIV {sum(r[5] for r in uni)/len(uni):.4f} px, spoutlab {sum(r[6] for r in uni)/len(uni):.4f} px")
    uni = [r for r in rows if r[0].startswith("uni_ppp0.05_s")]
    if uni:
        print(f"uniform ppp 0.05, s = 0..2: mean RMS OpenPIV {sum(r[5] for r in uni)/len(uni):.4f} px, spoutlab {sum(r[6] for r in uni)/len(uni):.4f} px")
    worse = [r[0] for r in rows if r[6] > r[5] + 1e-12]
    print("cases where spoutlab's RMS is not below OpenPIV's:", worse or "none")

if __name__ == "__main__":
    main()
