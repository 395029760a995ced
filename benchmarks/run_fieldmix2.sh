#!/usr/bin/env bash
# The two field-mix candidates of benchmarks/field.md ("Field scenes in the averaged edge model's
# training"), each on one core with one thread: its data, its training run, then its scoring on the
# judging sets. Usage: benchmarks/run_fieldmix2.sh edge|main|pair   (logs under logs/, runs under runs/fm2/)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
export OMP_NUM_THREADS=1
SETS="field_tune18 field_tune19 field_tune20 default_tune8 default_tune9"
score() {  # score NAME EXTRA_ARGS...
  local name=$1; shift
  for s in $SETS; do
    $PY benchmarks/eval_field.py data/$s --out runs/fm2/$name/$s --masks model --targets central --threads 1 "$@"
  done
  $PY benchmarks/pool_field.py runs/fm2/$name/field_tune18/model_central data/field_tune18 \
    runs/fm2/$name/field_tune19/model_central data/field_tune19 \
    runs/fm2/$name/field_tune20/model_central data/field_tune20 > runs/fm2/$name/field_pooled.json
  $PY benchmarks/pool_field.py runs/fm2/$name/default_tune8/model_central data/default_tune8 \
    runs/fm2/$name/default_tune9/model_central data/default_tune9 > runs/fm2/$name/default_pooled.json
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
esac
