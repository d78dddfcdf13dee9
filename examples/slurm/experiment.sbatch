#!/usr/bin/env bash
# One shard of an rcal experiment per task of a Slurm job array: the array's task ids are the
# shard numbers, 1 to N, and each task writes its own folder $OUT/shard-I.
#
#   OUT=results/garnet-random-paper sbatch --array=1-40 examples/slurm/experiment.sbatch \
#       garnet-random --preset paper
#
# The arguments are those of `rcal experiment` (without --shard and --out). Every task runs the
# same configuration; `rcal summarize` (merge.sbatch) then merges the folders. A task that fails
# or is killed can be rerun alone: its folder resumes where it stopped. The array no longer says N
# then, so give it in SHARDS:
#
#   OUT=results/garnet-random-paper SHARDS=40 sbatch --array=7 examples/slurm/experiment.sbatch \
#       garnet-random --preset paper
#
# Environment: OUT (required), SHARDS (only to rerun some shards), RCAL (the binary, default
# `rcal` on the PATH). The worker threads default to --cpus-per-task.
#SBATCH --job-name=rcal-experiment
#SBATCH --array=1-8
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

: "${OUT:?set OUT to the folder of the experiment (its shards go to OUT/shard-I)}"
: "${SLURM_ARRAY_TASK_ID:?submit this with sbatch --array=1-N}"
[ $# -ge 1 ] || { echo "usage: sbatch --array=1-N experiment.sbatch EXPERIMENT [OPTIONS]" >&2; exit 2; }

exec "${RCAL:-rcal}" experiment "$@" \
    --shard "auto${SHARDS:+/$SHARDS}" \
    --out "$OUT/shard-$SLURM_ARRAY_TASK_ID"
