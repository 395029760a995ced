#!/usr/bin/env bash
# The batch-32 edge model's second judging (benchmarks/segmentation.md, "The batch-32 edge model,
# judged again on the plants both measure"): sets renders default_tune18-21; score scores the shipped
# edge model and b32 on them and on field_tune27-30 (rendered by run_fieldmix2.sh optin; the shipped
# pair's runs of that mode are the base there); compare writes the paired tables its rule reads.
# Then b32 continued on field crops ("The batch-32 edge model continued on field crops"): f-sets
# renders its five sets, f-score-base and f-score-cand score them, f-compare writes its tables.
# Then the shipped and b32 edge models averaged ("... averaged, on a thousand paired plants"):
# s-sets-default and s-sets-field render its sets, s-score-default and s-score-field score both
# models on them, s-compare writes its tables.
# Usage: benchmarks/run_b32_paired.sh sets|score-default|score-field|compare|f-sets|f-score-base|
#        f-score-cand|f-compare|s-sets-default|s-sets-field|s-score-default|s-score-field|s-compare
#        (runs under $RUNS, default runs/b32p)
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-runs/b32p}
source benchmarks/judging.sh
DEFAULT="default_tune18 default_tune19 default_tune20 default_tune21"
FIELD="field_tune27 field_tune28 field_tune29 field_tune30"
B32=runs/edge_b32/edge.pt
B32F=runs/edge_b32_field/edge.pt
SOUP=runs/edge_b32/soup_b32.pt
S_DEFAULT="default_tune25 default_tune26 default_tune27 default_tune28 default_tune29 default_tune30 default_tune31"
S_FIELD="field_tune33 field_tune34 field_tune35 field_tune36 field_tune37"
eval_set() {  # eval_set SET NAME EXTRA_ARGS...
  local s=$1 name=$2; shift 2
  $PY benchmarks/eval_field.py "data/$s" --out "$RUNS/$name/$s" --masks model --targets central --threads 1 "$@"
}
case "$1" in
  sets)
    render_sets default default_tune18:1059 default_tune19:1069 default_tune20:1079 default_tune21:1089 ;;
  f-sets)
    render_sets default default_tune22:1099 default_tune23:1109 default_tune24:1119
    render_sets field field_tune31:1118 field_tune32:1128 ;;
  s-sets-default)
    render_sets default default_tune25:1129 default_tune26:1139 default_tune27:1149 default_tune28:1159 \
      default_tune29:1169 default_tune30:1179 default_tune31:1189 ;;
  s-sets-field)
    render_sets field field_tune33:1138 field_tune34:1148 field_tune35:1158 field_tune36:1168 field_tune37:1178 ;;
  s-score-default|s-score-field)
    [ "$1" = s-score-default ] && sets=$S_DEFAULT || sets=$S_FIELD
    for s in $sets; do eval_set "$s" s_base; eval_set "$s" soup --edge-weights $SOUP; done ;;
  s-compare)
    paired_tables soup_b32 "$RUNS/s_base" "$RUNS/soup" benchmarks/results/edge_learning_curve/soup_b32_paired \
      "$S_DEFAULT" "$S_FIELD" ;;
  f-score-base|f-score-cand)
    for s in default_tune22 default_tune23 default_tune24 field_tune31 field_tune32; do
      if [ "$1" = f-score-base ]; then eval_set "$s" f_base; else eval_set "$s" b32f --edge-weights $B32F; fi
    done ;;
  f-compare)
    paired_tables b32f "$RUNS/f_base" "$RUNS/b32f" benchmarks/results/edge_learning_curve/b32f_paired \
      "default_tune22 default_tune23 default_tune24" "field_tune31 field_tune32" ;;
  score-default)
    for s in $DEFAULT; do eval_set "$s" base; eval_set "$s" b32 --edge-weights $B32; done ;;
  score-field)
    for s in $FIELD; do eval_set "$s" b32 --edge-weights $B32; done ;;
  compare)  # the field sets' base: the shipped pair's runs of run_fieldmix2.sh optin
    paired_tables b32 "$RUNS/base" "$RUNS/b32" benchmarks/results/edge_learning_curve/b32_paired "$DEFAULT"
    paired_tables b32 "${BASE_FIELD:-runs/fm2/optin_base}" "$RUNS/b32" benchmarks/results/edge_learning_curve/b32_paired "$FIELD" ;;
esac
