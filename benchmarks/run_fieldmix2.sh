#!/usr/bin/env bash
# The two field-mix candidates of benchmarks/field.md ("Field scenes in the averaged edge model's
# training"), each on one core with one thread: its data, its training run, then its scoring on the
# judging sets; then the pair on the new sets of "The field-mix main model as a thickness candidate",
# and the main model alone on the further sets of "The field-mix main model alone, on further new sets".
# Then the pair's last judging ("The next judging of the field-mix pair"): sets3 renders its six
# sets, judge3-base and judge3-pair score them, compare3 writes the paired tables its rule reads.
# Usage: benchmarks/run_fieldmix2.sh edge|main|pair|judge-base|judge-pair|judge2-base|judge2-main|
#        sets3|judge3-base|judge3-pair|compare3   (scoring runs under $RUNS, default runs/fm2)
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-runs/fm2}  # where the scoring runs go
source benchmarks/judging.sh
FIELD="field_tune18 field_tune19 field_tune20"
DEFAULT="default_tune8 default_tune9"
pool() {  # pool NAME OUT SET...: the sets' model-mask runs of NAME pooled into $RUNS/NAME/OUT
  local name=$1 out=$2; shift 2
  local args=()
  for s in "$@"; do args+=("$RUNS/$name/$s/model_central" "data/$s"); done
  $PY benchmarks/pool_field.py "${args[@]}" > "$RUNS/$name/$out"
}
score() {  # score NAME EXTRA_ARGS...
  local name=$1; shift
  for s in $FIELD $DEFAULT; do
    $PY benchmarks/eval_field.py data/$s --out $RUNS/$name/$s --masks model --targets central --threads 1 "$@"
  done
  pool "$name" field_pooled.json $FIELD
  pool "$name" default_pooled.json $DEFAULT
  pool "$name" all_pooled.json $FIELD $DEFAULT
}
case "$1" in
  edge)
    .venv/bin/sunkit synth-crops data/edge_crops/field_s6000 --crops 2000 --seed 6000 --profile field -q
    $PY benchmarks/crop_mix.py data/edge_crops/field_mix2 data/edge_crops/field_s6000:2000 data/edge_crops/ship_5000:2000
    .venv/bin/sunkit train --config benchmarks/recipes/edge.field_mix2.train.yaml --export runs/edge_field_mix2/edge.pt
    score edge --edge-weights runs/edge_field_mix2/edge.pt ;;
  main)
    [ -f data/field_train/samples.csv ] || .venv/bin/sunkit dataset build field_train --out data/field_train -q
    [ -f data/train/samples.csv ] || .venv/bin/sunkit dataset build train --out data/train -q
    $PY benchmarks/crop_mix.py data/field_mix_train data/field_train:600 data/train:1300
    .venv/bin/sunkit train --config benchmarks/recipes/mbla-yolo.field-mix2.train.yaml --export runs/train_field_mix2/main.pt
    score main --weights runs/train_field_mix2/main.pt ;;
  pair)
    score pair --weights runs/train_field_mix2/main.pt --edge-weights runs/edge_field_mix2/edge.pt ;;
  judge-base|judge-pair|judge2-base|judge2-main|judge3-base|judge3-pair)
    round=${1%%-*}; round=${round#judge}; who=${1##*-}
    case "${round:-1}" in
      1) FIELD="field_tune21 field_tune22" DEFAULT="default_tune10 default_tune11" ;;
      2) FIELD="field_tune23 field_tune24" DEFAULT="default_tune12 default_tune13" ;;
      3) FIELD="field_tune25 field_tune26" DEFAULT="default_tune14 default_tune15 default_tune16 default_tune17" ;;
    esac
    case "$who" in
      base) score "judge${round}_base" ;;
      main) score "judge${round}_main" --weights runs/train_field_mix2/main.pt ;;
      pair) score "judge${round}_pair" --weights runs/train_field_mix2/main.pt --edge-weights runs/edge_field_mix2/edge.pt ;;
    esac ;;
  sets3)
    render_sets default default_tune14:1019 default_tune15:1029 default_tune16:1039 default_tune17:1049
    render_sets field field_tune25:1058 field_tune26:1068 ;;
  judge3-base)
    FIELD="field_tune25 field_tune26" DEFAULT="default_tune14 default_tune15 default_tune16 default_tune17"
    score judge3_base ;;
  judge3-pair)
    FIELD="field_tune25 field_tune26" DEFAULT="default_tune14 default_tune15 default_tune16 default_tune17"
    score judge3_pair --weights runs/train_field_mix2/main.pt --edge-weights runs/edge_field_mix2/edge.pt ;;
  optin)
    render_sets field field_tune27:1078 field_tune28:1088 field_tune29:1098 field_tune30:1108
    FIELD="field_tune27 field_tune28 field_tune29 field_tune30" DEFAULT=""
    for s in $FIELD; do
      $PY benchmarks/eval_field.py data/$s --out $RUNS/optin_base/$s --masks model --targets central --threads 1
      $PY benchmarks/eval_field.py data/$s --out $RUNS/optin_field/$s --masks model --targets central --threads 1 \
        --weights runs/train_field_mix2/main.pt --edge-weights runs/edge_field_mix2/edge.pt
    done
    pool optin_base field_pooled.json $FIELD
    pool optin_field field_pooled.json $FIELD
    paired_tables field-pair "$RUNS/optin_base" "$RUNS/optin_field" benchmarks/results/field/fieldmix2/optin "$FIELD" ;;
  compare3)
    paired_tables pair "$RUNS/judge3_base" "$RUNS/judge3_pair" benchmarks/results/field/fieldmix2/judge3 \
      "field_tune25 field_tune26" "default_tune14 default_tune15 default_tune16 default_tune17" ;;
esac
