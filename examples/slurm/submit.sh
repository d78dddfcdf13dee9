#!/usr/bin/env bash
# Submit an rcal experiment as a Slurm job array of N shards, and its merge after it:
#
#   examples/slurm/submit.sh N OUT EXPERIMENT [OPTIONS]
#   examples/slurm/submit.sh 40 results/garnet-random-paper garnet-random --preset paper
#
# Prints the two job ids. Extra sbatch options (a partition, an account, a time limit) go in
# SBATCH_ARGS, for example SBATCH_ARGS="--partition=short --time=02:00:00".
set -euo pipefail

[ $# -ge 3 ] || { echo "usage: $0 N OUT EXPERIMENT [OPTIONS]" >&2; exit 2; }
n=$1 out=$2
shift 2
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
# shellcheck disable=SC2086 # SBATCH_ARGS is a list of options
array=$(OUT=$out sbatch --parsable ${SBATCH_ARGS:-} --array="1-$n" \
    --output="$out/slurm-%A_%a.out" "$here/experiment.sbatch" "$@")
array=${array%%;*}
# shellcheck disable=SC2086
merge=$(OUT=$out SHARDS=$n sbatch --parsable ${SBATCH_ARGS:-} --dependency="afterok:$array" \
    --output="$out/slurm-merge-%j.out" "$here/merge.sbatch")
merge=${merge%%;*}
echo "array job $array ($n shards), merge job $merge; outputs in $out"
