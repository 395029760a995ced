#!/usr/bin/env bash
# The judging of candidate R, a close call that the plant's other view settles (benchmarks/field.md,
# "A close call that the plant's other view settles"): sets renders its eight sets, score scores each
# with the shipped pair without R (base) and resumes that run with R (cand: only the second opinions
# are measured), compare writes the paired tables its rule reads; cards scores the two benchmark cards
# the same way, once, after R was adopted (runs under $RUNS/cards), and writes their tables.
# Then candidate S, the runner-up of an ambiguous side view ("The runner-up of an ambiguous side
# view"): s-sets-field and s-sets-default render its sets, s-score scores them the same way (base
# without S, cand resumed with it; runs under $RUNS/s), s-compare writes its tables.
# Then candidate F, no thickness from two views more than half apart ("Two views more than half
# apart: whose thickness is it?"): f-sets-field and f-sets-default render its sets, f-score measures
# them once (model and label masks; runs under $RUNS/f), f-judge fuses their views both ways; f-cards
# does both for the two benchmark cards, once, after F was adopted.
# Usage: benchmarks/run_resolve.sh sets|score|compare|cards|s-sets-field|s-sets-default|s-score|s-compare|
#        f-sets-field|f-sets-default|f-score|f-judge|f-cards
#        (runs under $RUNS, default runs/resolve; score, s-score and f-score score the sets in $SETS,
#        default all eight)
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-runs/resolve}
source benchmarks/judging.sh
FIELD="field_tune38 field_tune39 field_tune40 field_tune41"
DEFAULT="default_tune32 default_tune33 default_tune34 default_tune35"
S_FIELD="field_tune42 field_tune43 field_tune44 field_tune45"
S_DEFAULT="default_tune36 default_tune37 default_tune38 default_tune39"
F_FIELD=${F_FIELD:-field_tune46 field_tune47 field_tune48 field_tune49}
F_DEFAULT=${F_DEFAULT:-default_tune40 default_tune41 default_tune42 default_tune43}
score() {  # score NAME_OFF NAME_ON SET...: SET scored without --NAME, then that run resumed with it
  local off=$1 on=$2 s
  shift 2
  for s in "$@"; do
    $PY benchmarks/eval_field.py "data/$s" --out "$RUNS/base/$s" --masks model --targets central --threads 1 \
      "--$off"
    if [ ! -f "$RUNS/cand/$s/summary.json" ]; then
      rm -rf "$RUNS/cand/$s" && mkdir -p "$RUNS/cand" && cp -r "$RUNS/base/$s" "$RUNS/cand/$s"
      $PY -m sunkit.cli measure "data/$s/samples.csv" --masks model --target central --threads 1 --no-report \
        --quiet --out "$RUNS/cand/$s/model_central" --resume "--$on"
      rm "$RUNS/cand/$s/summary.json"
      $PY benchmarks/eval_field.py "data/$s" --out "$RUNS/cand/$s" --masks model --targets central
    fi
  done
}
case "$1" in
  sets)
    render_sets field field_tune38:1188 field_tune39:1198 field_tune40:1208 field_tune41:1218
    render_sets default default_tune32:1199 default_tune33:1209 default_tune34:1219 default_tune35:1229 ;;
  score)
    score no-resolve-indistinct resolve-indistinct ${SETS:-$FIELD $DEFAULT} ;;
  compare)
    paired_tables R "$RUNS/base" "$RUNS/cand" benchmarks/results/field/resolve_indistinct "$FIELD" "$DEFAULT" ;;
  cards)
    RUNS=$RUNS/cards SETS="field_benchmark benchmark" benchmarks/run_resolve.sh score
    paired_tables R "$RUNS/cards/base" "$RUNS/cards/cand" benchmarks/results/field/resolve_indistinct_card \
      field_benchmark benchmark ;;
  s-sets-field)
    render_sets field field_tune42:1228 field_tune43:1238 field_tune44:1248 field_tune45:1258 ;;
  s-sets-default)
    render_sets default default_tune36:1239 default_tune37:1249 default_tune38:1259 default_tune39:1269 ;;
  s-score)
    RUNS=$RUNS/s score no-rechoose-ambiguous-side rechoose-ambiguous-side ${SETS:-$S_FIELD $S_DEFAULT} ;;
  s-compare)
    paired_tables S "$RUNS/s/base" "$RUNS/s/cand" benchmarks/results/field/rechoose_side "$S_FIELD" "$S_DEFAULT" ;;
  f-sets-field)
    render_sets field field_tune46:1268 field_tune47:1278 field_tune48:1288 field_tune49:1298 ;;
  f-sets-default)
    render_sets default default_tune40:1279 default_tune41:1289 default_tune42:1299 default_tune43:1309 ;;
  f-score)
    for s in ${SETS:-$F_FIELD $F_DEFAULT}; do
      $PY benchmarks/eval_field.py "data/$s" --out "$RUNS/f/$s" --masks model labels --targets central --threads 1
    done ;;
  f-cards)
    SETS="field_benchmark benchmark" benchmarks/run_resolve.sh f-score
    F_FIELD=field_benchmark F_DEFAULT=benchmark KIND_SUFFIX=_card benchmarks/run_resolve.sh f-judge ;;
  f-judge)  # each group's views fused without and with F (refuse.py), model and label masks
    for kind in field default; do
      [ $kind = field ] && sets=$F_FIELD || sets=$F_DEFAULT
      for masks in model_central labels; do
        args=()
        for s in $sets; do args+=("$RUNS/f/$s/$masks" "data/$s/truth.csv"); done
        $PY benchmarks/refuse.py "${args[@]}" --withhold-far-apart 0.5 \
          > "benchmarks/results/field/far_apart${KIND_SUFFIX:-}_${masks%_central}_$kind.md"
      done
    done ;;
esac
