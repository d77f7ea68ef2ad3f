#!/bin/bash
# Issue 19's wet runs of scene A B1 (docs/wet.md, docs/notes/issue-19.md):
# every wet case for 2 s from the settled scene A bed (spray from t = 0,
# averages from 0.5 s), plus the constant-e_n case at the variable case's
# time-mean e_n, for the bed-height comparison. Rerun to go on: finished
# runs are skipped, interrupted ones resumed from their checkpoints.
#
#   bash scripts/wet_runs.sh [OUT_DIR (runs/wet2s)] [UNTIL_S (2)]
#
# Needs a release build (cargo build --release). The settled bed is made
# first if missing (about 5 minutes on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/wet2s}
UNTIL=${2:-2}
BIN=${SPOUTLAB_BIN:-target/release/spoutlab}
if ! python3 -c "import math,sys; v=float(sys.argv[1]); sys.exit(0 if math.isfinite(v) and v > 0 else 1)" "$UNTIL" 2>/dev/null; then
  echo "wet_runs.sh: UNTIL_S must be a positive number of seconds, got '$UNTIL'" >&2
  exit 2
fi
STATE=runs/settled/scene_a.bin
mkdir -p "$OUT" runs/settled
if [ ! -f "$STATE" ]; then
  "$BIN" bench cases/scene_a/b1.toml --warmup 30000 --steps 1 --threads 2 --save-state "$STATE"
fi
run_case() { # name case [--set ...]
  local name=$1 case=$2
  shift 2
  local out=$OUT/$name
  if [ -f "$out/report.json" ]; then echo "$name: done"; return 0; fi
  local resume=()
  if [ -f "$out/checkpoint.bin" ]; then resume=(--resume); else resume=(--from-state "$STATE" --force); fi
  echo "$(date +%T) $name: start ${resume[0]}"
  local rc=0
  "$BIN" run "$case" --until "$UNTIL" --threads 2 --checkpoint-every 0.1 \
    --set wet.droplets.start_s=0 --set analysis.start_s=0.5 "$@" --out "$out" "${resume[@]}" > "$OUT/$name.log" 2>&1 || rc=$?
  echo "$(date +%T) $name: exit $rc"
}
run_case variable_en cases/wet/variable_en.toml
if [ ! -f "$OUT/variable_en/report.json" ]; then
  echo "constant_en_at_mean: skipped (variable_en did not finish, see $OUT/variable_en.log)"
  E=none
else
  E=$(python3 -c "import json,sys; print(round(json.load(open(sys.argv[1]))['wet']['time_mean_e_n'], 4))" "$OUT/variable_en/report.json")
  echo "time-mean e_n of variable_en: $E"
fi
if [ "$E" = none ]; then
  :
elif [ "$E" = "0.0" ]; then
  echo "constant_en_at_mean: skipped (the variable run has no samples after analysis.start_s = 0.5 s)"
else
  run_case constant_en_at_mean cases/wet/constant_en.toml --set contact.pp.e_n="$E" --set contact.pw.e_n="$E"
fi
for c in wetting evaporation_25c evaporation_60c constant_en; do
  run_case $c cases/wet/$c.toml
done
