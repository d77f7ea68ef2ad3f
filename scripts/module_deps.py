"""Module dependency graph of src/ (from `crate::` and `super::` paths in
code, comments ignored) and its cycles.

    python3 scripts/module_deps.py            # exit 1 and list the cycles, if any
    python3 scripts/module_deps.py --graph    # also print every edge, top-level modules

A module at depth d is the file path under src/ (`dem::contact`); cycles are
checked at every depth from 1 (top-level modules) to 4."""
import collections
import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")


def modules():
    mods = {}
    for dp, _, files in os.walk(ROOT):
        for f in files:
            if f.endswith(".rs"):
                p = os.path.join(dp, f)
                parts = os.path.relpath(p, ROOT)[:-3].split(os.sep)
                if parts[-1] in ("mod", "lib", "main"):
                    parts = parts[:-1]
                mods["::".join(parts)] = p
    return mods


def resolve(mods, path):
    parts = path.split("::")
    for i in range(len(parts), 0, -1):
        m = "::".join(parts[:i])
        if m in mods:
            return m
    return None


def edges(mods):
    out = collections.defaultdict(set)
    for m, p in mods.items():
        code = "\n".join(l for l in open(p).read().split("\n") if not l.strip().startswith("//"))
        targets = [resolve(mods, u.rstrip(":")) for u in re.findall(r"crate::([A-Za-z_0-9:]+)", code)]
        parent = "::".join(m.split("::")[:-1]) if not p.endswith("mod.rs") else m
        up = "::".join(parent.split("::")[:-1]) if p.endswith("mod.rs") else parent
        for u in re.findall(r"super::([A-Za-z_0-9:]+)", code):
            base = up if not p.endswith("mod.rs") else "::".join(m.split("::")[:-1])
            targets.append(resolve(mods, (base + "::" + u) if base else u))
        for t in targets:
            if t and t != m:
                out[m].add(t)
    return out


def cycles(graph):
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in list(graph):
        if v not in index:
            visit(v)
    return found


def main():
    mods = modules()
    e = edges(mods)
    bad = False
    for depth in range(1, 5):
        g = collections.defaultdict(set)
        for a, bs in e.items():
            for b in bs:
                ta, tb = "::".join(a.split("::")[:depth]), "::".join(b.split("::")[:depth])
                if ta != tb and not tb.startswith(ta + "::") and not ta.startswith(tb + "::"):
                    g[ta].add(tb)
        for c in cycles(g):
            bad = True
            print(f"cycle at depth {depth}: {' <-> '.join(c)}")
        if depth == 1 and "--graph" in sys.argv:
            for a in sorted(g):
                print(f"{a} -> {', '.join(sorted(g[a]))}")
    if not bad:
        print(f"no module cycle ({len(mods)} modules)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
