#!/usr/bin/env bash
# The study executors through a real one-node Slurm (started here by
# scripts/slurm_local.sh and always stopped), run by .ci/run:
#  1. cases/studies/tiny_restitution.toml (3 variants) as a job array gives
#     a collected table identical to the local executor's;
#  2. a longer study: one running array task is cancelled (scancel), the
#     study shows that variant pending, a resubmission runs only that task,
#     and the table again equals the local one.
#   bash scripts/study_slurm_test.sh [SPOUTLAB_BINARY]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(realpath "${1:-target/release/spoutlab}")
work=$(mktemp -d)
cleanup() { bash scripts/slurm_local.sh stop || true; rm -rf "$work"; }
trap cleanup EXIT
bash scripts/slurm_local.sh start
fail() { echo "study_slurm_test: FAIL: $*" >&2; exit 1; }

echo "== 1. three variants, local and as a job array"
"$bin" study run cases/studies/tiny_restitution.toml --out "$work/local" >/dev/null
"$bin" study collect "$work/local" >/dev/null
"$bin" study run cases/studies/tiny_restitution.toml --out "$work/slurm" --executor slurm --wait 600 > "$work/slurm.out"
grep -q "3 done, 0 failed, 0 pending" "$work/slurm.out" || { cat "$work/slurm.out"; fail "not every Slurm task finished"; }
grep -q '"executor": "slurm ' "$work/slurm/tasks/v0001.json" || fail "v0001 did not run under Slurm"
"$bin" study collect "$work/slurm" >/dev/null
cmp "$work/local/collected.csv" "$work/slurm/collected.csv" || fail "Slurm and local tables differ"
echo "identical tables: $(($(wc -l < "$work/slurm/collected.csv") - 1)) rows"

echo "== 2. cancel one running task, resubmit, only it runs again"
long="$work/long.toml"
sed -e 's/^name = "tiny_restitution"/name = "tiny_long"/' -e "s|^base = \"tiny.toml\"|base = \"$PWD/cases/studies/tiny.toml\"\nset = [\"time.end_s=0.6\"]|" cases/studies/tiny_restitution.toml > "$long"
"$bin" study run "$long" --out "$work/long_local" >/dev/null
"$bin" study collect "$work/long_local" >/dev/null
out=$("$bin" study run "$long" --out "$work/long" --executor slurm)
job=$(echo "$out" | sed -n 's/^submitted job array \([0-9]*\).*/\1/p')
[[ -n $job ]] || fail "no job id in: $out"
for _ in $(seq 600); do
    st=$(squeue -h -j "${job}_1" -o %T 2>/dev/null || true)
    [[ $st == RUNNING ]] && break
    sleep 0.2
done
[[ $st == RUNNING ]] || fail "task ${job}_1 never ran (state '$st')"
sleep 0.5
scancel "${job}_1"
for _ in $(seq 600); do
    [[ -z $(squeue -h -j "$job" -o %i 2>/dev/null || true) ]] && break
    sleep 0.5
done
"$bin" study status "$work/long" > "$work/status.txt" || true
grep -q "^v0001 .*: pending" "$work/status.txt" || { cat "$work/status.txt"; fail "the cancelled variant is not pending"; }
grep -q "2 done, 0 failed, 1 pending" "$work/status.txt" || { cat "$work/status.txt"; fail "expected the two others done"; }
stamp0=$(stat -c %y "$work/long/tasks/v0000.json")
"$bin" study run "$long" --out "$work/long" --executor slurm --wait 600 > "$work/resub.out" 2> "$work/resub.err"
grep -q "3 variants, 1 to run" "$work/resub.err" || { cat "$work/resub.err"; fail "the resubmission did not run exactly the cancelled task"; }
[[ $(stat -c %y "$work/long/tasks/v0000.json") == "$stamp0" ]] || fail "a finished task ran again"
grep -q "3 done, 0 failed, 0 pending" "$work/resub.out" || { cat "$work/resub.out"; fail "not all done after the resubmission"; }
"$bin" study collect "$work/long" >/dev/null
cmp "$work/long_local/collected.csv" "$work/long/collected.csv" || fail "resumed Slurm table differs from the local one"
echo "study_slurm_test: OK"
