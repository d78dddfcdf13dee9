#!/usr/bin/env bash
# The reproduction study: every folder under docs/results/ and the command that makes it.
#
#   bash docs/results/run.sh                 # list the study's folders and their commands
#   bash docs/results/run.sh highway-paper   # (re)run one folder (resumes), then copy its files here
#   bash docs/results/run.sh all-highway     # every Highway folder (a few minutes on 2 cores)
#   bash docs/results/run.sh compare         # the comparisons across folders (their runs must be there)
#
# The runs go to $STUDY_RUNS/NAME (default results/study/NAME, outside git: a Garnet protocol's
# runs.jsonl is about 200 MB and its command regenerates it bit for bit); what docs/results.md
# reads is copied to docs/results/NAME: config.json, summary.json, paired.json, table.txt and the
# plots (for a tuning: tune.json, chosen.json and the test folder's files). Extra arguments after
# `--` go to every command (for example `-- --threads 2` or `-- --shard 1/4`). A comparison pairs
# the series of two run folders that drew the same datasets (`rcal compare`) into
# docs/results/compare/NAME.json and NAME.txt.
set -euo pipefail
cd "$(dirname "$0")/../.."
rcal=${RCAL:-target/release/rcal}
runs=${STUDY_RUNS:-results/study}

ROUNDS=1,2,5,10,20,30,50,100
LAMBDAS=0,0.01,0.03,0.1,0.3,1,3
DEPTHS=1,2,3,4,6,8,null

# NAME|ARGUMENTS (of `rcal`), in the order of docs/results.md
STUDY=(
  # the paper's four experiments, at the full protocol
  "highway-paper|experiment highway --preset paper"
  "highway-random-paper|experiment highway-random --preset paper"
  "garnet-paper|experiment garnet --preset paper"
  "garnet-random-paper|experiment garnet-random --preset paper"
  # the paper's Garnets with random trajectories on 20 of the 100 datasets (a fifth of the time)
  "garnet-random-20|experiment garnet-random --preset paper --datasets 20"
  # RCAL and the two classifiers on all 100 datasets (SCIRL and RE are 90% of the whole)
  "garnet-random-classifiers|experiment garnet-random --preset paper --algorithms rcal,boosted,tree"
  # the number of weak learners (figures 4b, 6a): a rounds sweep costs one 100-round fit
  "highway-rounds|experiment highway --preset paper --he 20 --algorithms rcal,boosted,tree --sweep rounds=$ROUNDS"
  "highway-random-rounds|experiment highway-random --preset paper --he 20 --algorithms rcal,boosted,tree --sweep rounds=$ROUNDS"
  "garnet-rounds|experiment garnet --preset paper --datasets 20 --he 100 --algorithms rcal,boosted,tree --sweep rounds=$ROUNDS"
  "garnet-random-rounds|experiment garnet-random --preset paper --datasets 20 --he 100 --algorithms rcal,boosted,tree --sweep rounds=$ROUNDS"
  # lambda, and the size of the weak trees
  "highway-lambda|experiment highway --preset paper --he 10,50 --algorithms rcal,boosted --sweep lambda=$LAMBDAS"
  "highway-random-lambda|experiment highway-random --preset paper --he 10,50 --algorithms rcal,boosted --sweep lambda=$LAMBDAS"
  "garnet-lambda|experiment garnet --preset paper --datasets 20 --he 50 --algorithms rcal,boosted --sweep lambda=$LAMBDAS"
  "highway-depth|experiment highway --preset paper --he 20,50 --algorithms rcal,boosted,tree --sweep max_depth=$DEPTHS"
  "highway-random-depth|experiment highway-random --preset paper --he 20,50 --algorithms rcal,boosted,tree --sweep max_depth=$DEPTHS"
  # sensitivity of the verdicts to the training set and the trees' options
  "highway-dc|experiment highway --preset paper --he 10,20,50 --algorithms rcal,boosted,tree --sweep merge_points=false,true --sweep min_samples_split=2,10"
  "highway-random-dc|experiment highway-random --preset paper --he 10,20,50 --algorithms rcal,boosted,tree --sweep merge_points=false,true --sweep min_samples_split=2,10"
  "highway-encoding|experiment highway --preset paper --he 10,20,50 --algorithms rcal,boosted,tree --sweep action_encoding=categorical,onehot,ordinal"
  "highway-weight-fraction|experiment highway --preset paper --he 10,20,50 --algorithms rcal,boosted,tree --sweep min_weight_fraction_leaf=0,0.01,0.05"
  "garnet-dc|experiment garnet --preset paper --datasets 20 --he 25,100 --algorithms rcal,boosted,tree --sweep merge_points=false,true --sweep min_samples_split=2,10"
  "garnet-encoding|experiment garnet --preset paper --datasets 20 --he 25,100 --algorithms rcal,boosted,tree --sweep action_encoding=categorical,onehot,ordinal"
  "garnet-weight-fraction|experiment garnet --preset paper --datasets 20 --he 25,100 --algorithms rcal,boosted,tree --sweep min_weight_fraction_leaf=0,0.01,0.05"
  # local Garnets: the expert's action agrees between grid neighbours
  "garnet-local|experiment garnet --preset paper --datasets 20 --garnet centre_sigma=2"
  "garnet-random-local|experiment garnet-random --preset paper --datasets 20 --garnet centre_sigma=2"
  # LSPI with the true reward beside SCIRL and RE: the level their LSPI step can reach on the same data
  "highway-lspi|experiment highway --preset paper --algorithms rcal,scirl,re,lspi"
  "highway-random-lspi|experiment highway-random --preset paper --algorithms rcal,scirl,re,lspi"
  "garnet-lspi|experiment garnet --preset paper --datasets 20 --algorithms rcal,scirl,re,lspi"
  "garnet-random-lspi|experiment garnet-random --preset paper --datasets 5 --algorithms rcal,scirl,re,lspi"
  "garnet-random-local-lspi|experiment garnet-random --preset paper --datasets 5 --garnet centre_sigma=2 --algorithms rcal,scirl,re,lspi"
  # tuned settings: each algorithm at its best point of its default grid, on validation data
  "tune-highway|tune highway --preset paper"
  "tune-highway-random|tune highway-random --preset paper"
  "tune-garnet|tune garnet --preset paper --validation-datasets 2"
  "tune-garnet-random|tune garnet-random --preset paper --validation-datasets 2"
  # the same tuning tested on 20 of the 100 datasets (its validation phase is the one above)
  "tune-garnet-random-20|tune garnet-random --preset paper --validation-datasets 2 --datasets 20"
  # the same tuning of RCAL and the two classifiers, tested on all 100 datasets
  "tune-garnet-random-classifiers|tune garnet-random --preset paper --validation-datasets 2 --algorithms rcal,boosted,tree"
  # SCIRL and RE at the choices of tune-garnet-random, tested on all 100 datasets (no validation)
  "tune-garnet-random-irl|tune garnet-random --preset paper --validation-datasets 2 --algorithms scirl,re --chosen-from docs/results/tune-garnet-random"
)

# NAME|FIRST|SECOND: `rcal compare` of two run folders (paths under $runs)
COMPARISONS=(
  # tuned against untuned, dataset by dataset, at the full protocol
  "tuned-vs-untuned-highway|tune-highway/test|highway-paper"
  "tuned-vs-untuned-highway-random|tune-highway-random/test|highway-random-paper"
  "tuned-vs-untuned-garnet|tune-garnet/test|garnet-paper"
  "tuned-vs-untuned-garnet-random-classifiers|tune-garnet-random-classifiers/test|garnet-random-classifiers"
  "tuned-vs-untuned-garnet-random-irl|tune-garnet-random-irl/test|garnet-random-paper"
  # every tuned algorithm against every other, at the full protocol
  "tuned-classifiers-vs-tuned-irl-garnet-random|tune-garnet-random-classifiers/test|tune-garnet-random-irl/test"
)

list() {
  for entry in "${STUDY[@]}"; do
    printf '%-24s rcal %s --out %s/%s\n' "${entry%%|*}" "${entry#*|}" "$runs" "${entry%%|*}"
  done
  for entry in "${COMPARISONS[@]}"; do
    IFS='|' read -r n first second <<<"$entry"
    printf 'compare: %s  rcal compare %s/%s %s/%s --out docs/results/compare/%s.json\n' \
      "$n" "$runs" "$first" "$runs" "$second" "$n"
  done
}

compare_all() {
  mkdir -p docs/results/compare
  for entry in "${COMPARISONS[@]}"; do
    IFS='|' read -r n first second <<<"$entry"
    "$rcal" compare "$runs/$first" "$runs/$second" --out "docs/results/compare/$n.json" \
      >"docs/results/compare/$n.txt"
  done
}

# Copy what the page reads from the run folder $1 to docs/results/$2.
keep() {
  local from=$1 to=$2
  mkdir -p "$to"
  for f in config.json summary.json paired.json table.txt tune.json chosen.json "$from"/*.svg; do
    f=$(basename "$f")
    [ -f "$from/$f" ] && cp "$from/$f" "$to/$f"
  done
  if [ -d "$from/test" ]; then keep "$from/test" "$to/test"; fi
  return 0
}

run() {
  local name=$1; shift
  for entry in "${STUDY[@]}"; do
    if [ "${entry%%|*}" = "$name" ]; then
      # shellcheck disable=SC2086 # the arguments are words
      "$rcal" ${entry#*|} --out "$runs/$name" "$@"
      keep "$runs/$name" "docs/results/$name"
      return 0
    fi
  done
  echo "unknown study folder \`$name\` (run without arguments for the list)" >&2
  return 1
}

names=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do names+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
if [ ${#names[@]} -eq 0 ]; then list; exit 0; fi
[ -x "$rcal" ] || cargo build --release --bin rcal
for name in "${names[@]}"; do
  case $name in
    all-highway)
      for entry in "${STUDY[@]}"; do
        n=${entry%%|*}
        case $n in highway-*|tune-highway*) run "$n" "$@" ;; esac
      done ;;
    compare) compare_all ;;
    *) run "$name" "$@" ;;
  esac
done
