#!/usr/bin/env bash
# Merge the shards of an rcal experiment (the folders $OUT/shard-I that experiment.sbatch wrote)
# into $OUT: config.json, summary.json, table.txt and the plots. Submit it to start when every
# task of the array has succeeded:
#
#   jid=$(OUT=results/x sbatch --parsable --array=1-40 examples/slurm/experiment.sbatch ...)
#   OUT=results/x SHARDS=40 sbatch --dependency=afterok:$jid examples/slurm/merge.sbatch
#
# (examples/slurm/submit.sh does both.) With SHARDS set, the runs that are missing (a shard that
# never ran) are listed with their shard, to rerun just those.
#
# Environment: OUT (required), SHARDS (optional), RCAL (default `rcal` on the PATH).
#SBATCH --job-name=rcal-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail

: "${OUT:?set OUT to the folder of the experiment (holding its shard-I folders)}"
shopt -s nullglob
dirs=("$OUT"/shard-*)
[ ${#dirs[@]} -ge 1 ] || { echo "no shard folders in $OUT" >&2; exit 1; }

exec "${RCAL:-rcal}" summarize "${dirs[@]}" --out "$OUT" ${SHARDS:+--shards "$SHARDS"}
