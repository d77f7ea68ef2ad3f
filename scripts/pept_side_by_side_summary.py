#!/usr/bin/env python3
"""Markdown tables from the output of scripts/pept_side_by_side.sh (peer.jsonl:
pept 0.5.1 (PyPI); ours.jsonl: `spoutlab pept bench`).

    python3 scripts/pept_side_by_side_summary.py [OUTDIR]
"""
import json, os, sys
D = sys.argv[1] if len(sys.argv) > 1 else "runs/pept_side_by_side"
peer = [json.loads(l) for l in open(os.path.join(D, "peer.jsonl"))]
ours = [json.loads(l) for l in open(os.path.join(D, "ours.jsonl"))]
def key(p): return os.path.basename(p).replace("_lors.csv", "")
print("| file | peer 3-D RMS f0.5 | ours 3-D RMS f0.5 | ours auto: f_opt / 3-D RMS | peer seq. loc/CPU-s | peer kernel loc/CPU-s | ours 1 thread loc/CPU-s (wall loc/s) | ours 2 threads loc/CPU-s (wall loc/s) | speed-up vs peer seq. (CPU) | ours auto 1 thread loc/CPU-s |")
print("|---|---|---|---|---|---|---|---|---|---|")
agg = {}
for p in peer:
    lab = p["label"]
    o5 = [o for o in ours if key(o["lors"]) == lab and abs(o["fopt"] - 0.5) < 1e-9]
    oa = [o for o in ours if key(o["lors"]) == lab and abs(o["fopt"] - 0.5) > 1e-9]
    t1 = next(o for o in o5 if o["threads"] == 1); t2 = next(o for o in o5 if o["threads"] == 2)
    a1 = next(o for o in oa if o["threads"] == 1)
    seq = p["timings"]["sequential"]["locations_per_cpu_s"]; ker = p["timings"]["core"]["locations_per_cpu_s"]
    print(f"| {lab} | {p['rms_3d']:.3f} | {t1['score']['rms_3d_mm']:.3f} | {a1['fopt']:.3f} / {a1['score']['rms_3d_mm']:.3f} | {seq:.0f} | {ker:.0f} | "
          f"{t1['locations_per_cpu_s']:.0f} ({t1['locations_per_s']:.0f}) | {t2['locations_per_cpu_s']:.0f} ({t2['locations_per_s']:.0f}) | {t1['locations_per_cpu_s']/seq:.1f}x | {a1['locations_per_cpu_s']:.0f} |")
    rf = lab.split("_")[0]
    a = agg.setdefault(rf, [])
    a.append((p['rms_3d'], t1['score']['rms_3d_mm'], a1['score']['rms_3d_mm'], seq, t1['locations_per_cpu_s'], t2['locations_per_cpu_s'], a1['locations_per_cpu_s']))
print()
print("| random fraction | seeds | peer 3-D RMS (f 0.5) | ours 3-D RMS (f 0.5) | ours 3-D RMS (auto) | peer seq. loc/CPU-s | ours 1 thread | ours 2 threads | ours auto | speed-up (1 thread, f 0.5) |")
print("|---|---|---|---|---|---|---|---|---|---|")
for rf, a in agg.items():
    m = [sum(x[k] for x in a) / len(a) for k in range(7)]
    print(f"| {rf[2:]} | {len(a)} | {m[0]:.3f} | {m[1]:.3f} | {m[2]:.3f} | {m[3]:.0f} | {m[4]:.0f} | {m[5]:.0f} | {m[6]:.0f} | {m[4]/m[3]:.1f}x |")
j = os.path.join(D, "peer_joblib.jsonl")
if os.path.exists(j):
    print()
    for l in open(j):
        p = json.loads(l)
        print(f"- peer joblib(2) on {p['label']}: {p['timings']['joblib']['locations_per_s']:.0f} locations/s (wall)")
