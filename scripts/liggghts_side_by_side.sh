#!/usr/bin/env bash
# Settling benchmark beside LIGGGHTS (shared/peers/liggghts), in one session:
# the full 1.0 s settle (100k steps) on 2 ranks / 2 threads, then the dense
# settled bed (10k steps) on 1 and 2 ranks / threads. Prints wall and CPU
# rates and the packing both codes reached (the peer's analyze_settle.py).
# usage: scripts/liggghts_side_by_side.sh OUTDIR   (after bash scripts/setup.sh --peers
#        and bash ../shared/peers/setup.sh for the analysis Python)
set -euo pipefail
OUT=${1:-/tmp/sbs_liggghts}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
PEERS="$ROOT/../shared/peers/liggghts"
export PEERS_ENV=${PEERS_ENV:-$HOME/.cache/spoutlab-peers}
PY="$PEERS_ENV/venv/bin/python"
export RUNS="$OUT/liggghts"
BIN="$ROOT/target/release/spoutlab"
CASE="$ROOT/cases/bench/settle_pseudo2d.toml"
mkdir -p "$OUT"
cargo build --release --manifest-path "$ROOT/Cargo.toml" >/dev/null 2>&1
echo "== LIGGGHTS settle, 2 ranks, 100k steps"
"$PEERS/run_bed.sh" settle 2 100000 np2 | tee "$OUT/liggghts_settle_np2.txt"
echo "== spoutlab settle, 2 threads, 100k steps"
/usr/bin/time -v -o "$OUT/spoutlab_settle_t2.time" "$BIN" run "$CASE" --threads 2 --out "$OUT/spoutlab_settle_t2" > "$OUT/spoutlab_settle_t2.txt" 2>&1
grep -E "particle_steps_per_s|max_overlap" "$OUT/spoutlab_settle_t2/report.json"
grep -E "User time|System time|Elapsed" "$OUT/spoutlab_settle_t2.time"
"$PY" "$ROOT/scripts/truth2dump.py" "$OUT/spoutlab_settle_t2/truth.h5" "$OUT/spoutlab_settle_t2/final_dump.txt"
"$PY" "$PEERS/analyze_settle.py" "$OUT/spoutlab_settle_t2/final_dump.txt" 0.087 0.015 0.75 | sed 's/^/  /'
echo "== dense bed: LIGGGHTS from its settled state, 10k steps"
LAST=$(ls "$RUNS"/settle_np2/dump.*.txt | sort | tail -1)
"$PY" "$PEERS/dump2data.py" "$LAST" 2505 "$RUNS/inputs/settle_settled.data"
"$PEERS/run_bed.sh" settle 1 10000 dense_np1 "$RUNS/inputs/settle_settled.data" | grep -E "particle-steps|loadavg" | tee "$OUT/liggghts_dense_np1.txt"
"$PEERS/run_bed.sh" settle 2 10000 dense_np2 "$RUNS/inputs/settle_settled.data" | grep -E "particle-steps|loadavg" | tee "$OUT/liggghts_dense_np2.txt"
echo "== dense bed: spoutlab from its settled state, 10k steps"
"$BIN" bench "$CASE" --from-state "$OUT/spoutlab_settle_t2/truth.h5" --steps 10000 --threads 1,2 | tee "$OUT/spoutlab_dense.txt"
