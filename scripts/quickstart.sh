#!/usr/bin/env bash
# The README's main job: install what a fresh machine lacks, build, and run
# the two small default cases, each with its instruments:
#   cases/quickstart.toml        pseudo-2D spouted bed (flat walls): PEPT, PIV/DIA
#   cases/quickstart_round.toml  cylindrical spouted bed (round wall): ECT, PEPT
# (a PIV camera needs a flat front wall, an ECT sensor a round column, so one
# scene cannot host all three). Extra arguments go to both runs, e.g.
# `bash scripts/quickstart.sh --threads 1`. Results: runs/quickstart/ and
# runs/quickstart_round/ (report.json, truth.h5, plots/*.png, one folder per
# instrument).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# A first build compiles a few hundred crates (about 13 minutes on a fresh
# 2-core machine); cargo prints each crate as it goes.
echo "== building spoutlab (cargo build --release; a first build takes about 13 min on 2 cores)"
SECONDS=0
cargo build --release
echo "== built in ${SECONDS} s"
for case in cases/quickstart.toml cases/quickstart_round.toml; do
    echo "== spoutlab run $case $*"
    target/release/spoutlab run "$case" "$@"
done
echo "== look first at runs/quickstart/plots/bed.png and runs/quickstart_round/plots/bed.png"
