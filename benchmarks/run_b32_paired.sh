#!/usr/bin/env bash
# The batch-32 edge model's second judging (benchmarks/segmentation.md, "The batch-32 edge model,
# judged again on the plants both measure"): sets renders default_tune18-21; score scores the shipped
# edge model and b32 on them and on field_tune27-30 (rendered by run_fieldmix2.sh optin; the shipped
# pair's runs of that mode are the base there); compare writes the paired tables its rule reads.
# Usage: benchmarks/run_b32_paired.sh sets|score-default|score-field|compare   (runs under $RUNS, default runs/b32p)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
RUNS=${RUNS:-runs/b32p}
export OMP_NUM_THREADS=1
DEFAULT="default_tune18 default_tune19 default_tune20 default_tune21"
FIELD="field_tune27 field_tune28 field_tune29 field_tune30"
B32=runs/edge_b32/edge.pt
eval_set() {  # eval_set SET NAME EXTRA_ARGS...
  local s=$1 name=$2; shift 2
  $PY benchmarks/eval_field.py "data/$s" --out "$RUNS/$name/$s" --masks model --targets central --threads 1 "$@"
}
case "$1" in
  sets)
    for spec in default_tune18:1059 default_tune19:1069 default_tune20:1079 default_tune21:1089; do
      [ -f "data/${spec%%:*}/samples.csv" ] || .venv/bin/sunkit synth "data/${spec%%:*}" --plants 160 --seed "${spec##*:}" -q
    done ;;
  score-default)
    for s in $DEFAULT; do eval_set "$s" base; eval_set "$s" b32 --edge-weights $B32; done ;;
  score-field)
    for s in $FIELD; do eval_set "$s" b32 --edge-weights $B32; done ;;
  compare)
    for group in default field; do
      [ $group = default ] && sets=$DEFAULT || sets=$FIELD
      b=() c=() d=()
      for s in $sets; do
        if [ $group = default ]; then b+=("$RUNS/base/$s"); else b+=("${BASE_FIELD:-runs/fm2/optin_base}/$s"); fi
        c+=("$RUNS/b32/$s"); d+=("data/$s")
      done
      $PY benchmarks/compare_field.py --base "${b[@]}" --cand "${c[@]}" --data "${d[@]}" --name b32 \
        --runs model_central --out "benchmarks/results/edge_learning_curve/b32_paired_${group}.md"
    done ;;
esac
