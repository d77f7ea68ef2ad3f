#!/usr/bin/env python3
"""Write the last particle snapshot of a spoutlab truth.h5 as a LIGGGHTS-style
text dump, so the peer's analyze_settle.py measures both codes identically.

usage: truth2dump.py RUN_DIR/truth.h5 OUT.txt    (needs numpy + h5py)
"""
import sys

import h5py
import numpy as np

src, dst = sys.argv[1], sys.argv[2]
with h5py.File(src, "r") as f:
    g = f["particles"]
    k = len(g["time_s"]) - 1
    s = g[f"snap_{k:06d}"]
    ids, r = s["id"][:], s["radius"][:]
    x, v, w = s["position"][:], s["velocity"][:], s["angular_velocity"][:]
n = len(ids)
with open(dst, "w") as out:
    out.write(f"ITEM: TIMESTEP\n{k}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n")
    out.write("ITEM: ATOMS id type radius x y z vx vy vz omegax omegay omegaz\n")
    for i in range(n):
        out.write(f"{ids[i] + 1} 1 {r[i]:.10g} {x[i,0]:.15g} {x[i,1]:.15g} {x[i,2]:.15g} "
                  f"{v[i,0]:.10g} {v[i,1]:.10g} {v[i,2]:.10g} {w[i,0]:.10g} {w[i,1]:.10g} {w[i,2]:.10g}\n")
