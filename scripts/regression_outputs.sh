#!/usr/bin/env bash
# Produce a fixed set of outputs with one spoutlab binary, so that two builds
# can be compared file by file (a refactor must leave them byte-identical):
#   bash scripts/regression_outputs.sh BINARY OUTDIR
#   bash scripts/regression_outputs.sh --compare DIR_A DIR_B
# Covers the quickstart cases, the PIV settling case, and the PEPT, ECT and
# PIV analysis commands on synthetic inputs. Timing fields of report.json and
# the per-file "runtime"/"_s" timings are stripped before comparing.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" == "--compare" ]]; then
    a=$2; b=$3; bad=0
    while IFS= read -r f; do
        rel=${f#"$a"/}
        if [[ ! -e "$b/$rel" ]]; then echo "missing in $b: $rel"; bad=1; continue; fi
        case "$rel" in
            *.json) python3 scripts/strip_timings.py "$f" > /tmp/ra.json
                    python3 scripts/strip_timings.py "$b/$rel" > /tmp/rb.json
                    cmp -s /tmp/ra.json /tmp/rb.json || { echo "differs: $rel"; bad=1; } ;;
            *.log) ;;
            *) cmp -s "$f" "$b/$rel" || { echo "differs: $rel"; bad=1; } ;;
        esac
    done < <(find "$a" -type f | sort)
    n=$(find "$a" -type f | wc -l)
    [[ $bad == 0 ]] && echo "identical: $n files (timings stripped from json)"
    exit $bad
fi
bin=$(realpath "$1"); out=$2
mkdir -p "$out"; out=$(realpath "$out")
t=${THREADS:-2}
for c in quickstart quickstart_round piv_settling; do
    "$bin" run cases/$c.toml --out "$out/$c" --threads $t > "$out/$c.log" 2>&1
done
p=$out/pept; mkdir -p "$p"
"$bin" pept synth --path circle --rate 20000 --out "$p/c" > /dev/null
"$bin" pept locate "$p/c_lors.csv" --out "$p/c_loc.csv" --fopt auto --truth "$p/c_truth.csv" > "$p/locate.log"
"$bin" pept locate "$p/c_lors.csv" --out "$p/c_loc200.csv" --sample 200 --overlap 0 > /dev/null
"$bin" pept track "$p/c_loc.csv" --out "$p/track" > /dev/null
"$bin" pept locate "$out/quickstart/pept/lors.csv" --out "$p/qs_loc.csv" > /dev/null 2>&1 || true
e=$out/ect; mkdir -p "$e"
"$bin" ect sensitivity --sensor instruments/ect_seed.toml --out "$e/S.csv" > /dev/null
"$bin" ect phantoms --sensor instruments/ect_seed.toml --out "$e/caps.csv" --noise 0.005 > /dev/null
for m in landweber lbp tikhonov; do
    "$bin" ect reconstruct "$e/caps.csv" --sensor instruments/ect_seed.toml --out "$e/img_$m.csv" --method $m > /dev/null
done
"$bin" ect reconstruct "$e/caps.csv" --sensor instruments/ect_seed.toml --out "$e/img_sel.csv" --select --maps "$e/maps" > /dev/null
v=$out/piv; mkdir -p "$v"
"$bin" piv synth --out-dir "$v" --prefix lamb --field lamb --noise 0.02 > /dev/null
"$bin" piv analyze "$v/lamb_a.tif" "$v/lamb_b.tif" --out "$v/vec.csv" > /dev/null
"$bin" piv analyze "$v/lamb_a.tif" "$v/lamb_b.tif" --out "$v/vec_w16.csv" --window 16 --passes 2 > /dev/null
echo "outputs in $out"
