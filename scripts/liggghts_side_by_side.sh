#!/usr/bin/env bash
# DEM throughput beside LIGGGHTS 3.8.0 (Debian package `liggghts`), back to back
# in one session, same deck (cases/bench/settle_pseudo2d.toml = in.settle):
#   1. settle from the loose lattice for STEPS steps (default 20000 = 0.2 s:
#      the free fall and the collapse), 1 rank / 1 thread;
#   2. the dense bed: 10k further steps from that state, 1 and 2 ranks/threads.
# Wall and CPU (user+sys) rates are printed for both codes; on a shared
# machine compare the per-CPU-second rates. For the full 1 s settle and the
# packing both codes reach, run with STEPS=100000 and analyse the final
# dumps with the peer's analyze_settle.py (scripts/truth2dump.py converts ours).
# usage: scripts/liggghts_side_by_side.sh OUTDIR [STEPS]
set -euo pipefail
OUT=${1:-/tmp/sbs_liggghts}
STEPS=${2:-20000}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
# The LIGGGHTS decks and drivers (run_bed.sh, dump2data.py) live outside the
# repository; point LIGGGHTS_PEER_DIR at them.
PEERS="${LIGGGHTS_PEER_DIR:?set LIGGGHTS_PEER_DIR to the folder with run_bed.sh and dump2data.py}"
export PEERS_ENV=${PEERS_ENV:-$HOME/.cache/spoutlab-peers}
PY="$PEERS_ENV/venv/bin/python"
export RUNS="$OUT/liggghts"
BIN="$ROOT/target/release/spoutlab"
CASE="$ROOT/cases/bench/settle_pseudo2d.toml"
mkdir -p "$OUT"
cargo build --release --manifest-path "$ROOT/Cargo.toml" >/dev/null 2>&1
echo "== LIGGGHTS settle, 1 rank, $STEPS steps from the lattice"
"$PEERS/run_bed.sh" settle 1 "$STEPS" np1 | tee "$OUT/liggghts_settle_np1.txt"
echo "== spoutlab settle, 1 thread, $STEPS steps from the lattice"
"$BIN" bench "$CASE" --warmup 0 --steps "$STEPS" --threads 1 | tee "$OUT/spoutlab_settle_t1.txt"
"$BIN" bench "$CASE" --warmup "$STEPS" --steps 1 --threads 2 --save-state "$OUT/spoutlab_dense.bin" >/dev/null
echo "== dense bed: LIGGGHTS, 10k steps from its state after $STEPS steps"
LAST=$(ls "$RUNS"/settle_np1/dump.*.txt | sort | tail -1)
"$PY" "$PEERS/dump2data.py" "$LAST" 2505 "$RUNS/inputs/settle_dense.data"
"$PEERS/run_bed.sh" settle 1 10000 dense_np1 "$RUNS/inputs/settle_dense.data" | grep -E "particle-steps|loadavg|Pair|Other" | tee "$OUT/liggghts_dense_np1.txt"
"$PEERS/run_bed.sh" settle 2 10000 dense_np2 "$RUNS/inputs/settle_dense.data" | grep -E "particle-steps|loadavg|Pair|Other" | tee "$OUT/liggghts_dense_np2.txt"
echo "== dense bed: spoutlab, 10k steps from its state after $STEPS steps"
"$BIN" bench "$CASE" --from-state "$OUT/spoutlab_dense.bin" --steps 10000 --threads 1,2 | tee "$OUT/spoutlab_dense.txt"
