#!/usr/bin/env bash
# Side by side: pept 0.5.1 (PyPI) and `spoutlab pept` on the SAME LoR files,
# made by the peer's generator (a tracer on a circle, then a straight
# segment; 20 000 LoRs/s, 5 mm FWHM heads), 3 seeds x (0, 20 %) randoms.
#
#   bash scripts/pept_side_by_side.sh [OUTDIR]        # from the repository root, after cargo build --release
#   python3 scripts/pept_side_by_side_summary.py [OUTDIR]
#
# Needs the peer's drivers and a Python environment with pept 0.5.1:
#   PEPT_PEER_DIR   folder holding gen_lors.py (LoR generator) and run_pept.py
#                   (pept.tracking.BirminghamMethod, timed and scored); required
#   PEPT_PYTHON     python with pept 0.5.1 installed
#                   (default $PEERS_ENV/venv/bin/python, PEERS_ENV default ~/.cache/spoutlab-peers)
#   SPOUTLAB        our binary (default target/release/spoutlab)
set -euo pipefail
: "${PEPT_PEER_DIR:?set PEPT_PEER_DIR to the folder with the peer drivers gen_lors.py and run_pept.py}"
P=$PEPT_PEER_DIR
V=${PEPT_PYTHON:-${PEERS_ENV:-$HOME/.cache/spoutlab-peers}/venv/bin/python}
D=${1:-runs/pept_side_by_side}
B=${SPOUTLAB:-target/release/spoutlab}
mkdir -p "$D"
rm -f "$D/peer.jsonl" "$D/ours.jsonl" "$D/peer_joblib.jsonl"
for seed in 1 2 3; do
  for rf in 0 0.2; do
    pre=rf${rf}_seed${seed}
    $V "$P/gen_lors.py" --prefix "$pre" --random-frac "$rf" --seed "$seed" --out-dir "$D" > /dev/null
    # peer: sequential executor and its bare compiled kernel, 7 repeats; then ours back to back
    $V "$P/run_pept.py" "$D/$pre" --sample-size 200 --overlap 0 --fopt 0.5 --executors sequential,core --repeat 7 \
       --json "$D/peer.jsonl" --label "$pre" --out "$D/${pre}_peer_locations.csv"
    for f in 0.5 auto; do
      $B pept bench "$D/${pre}_lors.csv" --time-unit s --truth "$D/${pre}_truth.csv" --truth-time-unit s \
         --sample 200 --overlap 0 --fopt $f --threads 1,2 --repeat 7 --json "$D/ours.jsonl"
    done
    $B pept locate "$D/${pre}_lors.csv" --time-unit s --out "$D/${pre}_ours_locations.csv" --sample 200 --fopt 0.5 --threads 1 \
       --truth "$D/${pre}_truth.csv" --truth-time-unit s
  done
done
# the peer with 2 joblib workers (its parallel executor) on seed 1
for rf in 0 0.2; do
  $V "$P/run_pept.py" "$D/rf${rf}_seed1" --sample-size 200 --fopt 0.5 --executors joblib --workers 2 --repeat 3 \
     --json "$D/peer_joblib.jsonl" --label "rf${rf}_seed1 joblib2" --out "$D/rf${rf}_seed1_peer_joblib.csv"
done
# error against run time on the seed-1 files
for rf in 0 0.2; do
  $B pept sweep "$D/rf${rf}_seed1_lors.csv" --time-unit s --truth "$D/rf${rf}_seed1_truth.csv" --truth-time-unit s \
     --out "$D/sweep_rf${rf}" --samples 50,100,200,400,800 --fopts 0.3,0.5,0.7,0.9,auto --threads 1 --repeat 3
done
