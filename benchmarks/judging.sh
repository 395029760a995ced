# Sourced by the judging scripts (run_fieldmix2.sh, run_b32_paired.sh, run_resolve.sh) from the
# repository root: the Python that runs the benchmarks ($PY, default the project's .venv) and one
# OpenMP thread for every process they start.
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1
# render_sets PROFILE SET:SEED...: each set data/SET of 160 plants (sunkit synth --profile PROFILE,
# default or field) that is not rendered yet.
render_sets() {
  local profile=$1 spec
  shift
  for spec in "$@"; do
    [ -f "data/${spec%%:*}/samples.csv" ] || .venv/bin/sunkit synth "data/${spec%%:*}" --plants 160 \
      --seed "${spec##*:}" --profile "$profile" -q
  done
}
# paired_tables NAME BASE CAND PREFIX GROUP...: for each GROUP (a quoted list of set names), the
# paired table of compare_field.py for the model-mask runs BASE/SET against CAND/SET on data/SET,
# written to PREFIX_KIND.md, KIND the first set's name before "_tune" (default, field).
paired_tables() {
  local name=$1 base=$2 cand=$3 prefix=$4 group s first
  shift 4
  for group in "$@"; do
    local b=() c=() d=()
    for s in $group; do b+=("$base/$s"); c+=("$cand/$s"); d+=("data/$s"); done
    first=${group%% *}
    $PY benchmarks/compare_field.py --base "${b[@]}" --cand "${c[@]}" --data "${d[@]}" --name "$name" \
      --runs model_central --out "${prefix}_${first%_tune*}.md"
  done
}
