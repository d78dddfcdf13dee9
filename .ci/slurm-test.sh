#!/usr/bin/env bash
# rcal on a real single-node Slurm cluster (brought up by .ci/slurm-up.sh, stopped at the end):
#   1. an experiment submitted as a job array of shards (examples/slurm/submit.sh) and merged by
#      a job that depends on it gives a summary.json byte-identical to the same experiment run
#      on one machine;
#   2. a shard that fails: the merge never starts, `rcal summarize` lists the missing runs and
#      their shard, resubmitting only that array index completes the experiment, with the same
#      summary.json;
#   3. `--shard auto` outside a job is refused.
# Takes about a minute. Needs root (apt-get, the daemons).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
export SLURM_CI_DIR=${SLURM_CI_DIR:-/tmp/rcal-slurm-ci}
export SLURM_CONF="$SLURM_CI_DIR/etc/slurm.conf"
JOB_TIMEOUT=${SLURM_TEST_JOB_TIMEOUT:-300} # seconds for any one wait on jobs
N=4                                        # shards
EXPERIMENT=(highway-random --preset quick)
WORK=$(mktemp -d /tmp/rcal-slurm-test.XXXXXX)
RCAL="$ROOT/target/release/rcal"
SUBMIT="$ROOT/examples/slurm/submit.sh"
# Two tasks at a time on a 2-CPU node.
export SBATCH_ARGS="--cpus-per-task=1"

log() { echo "slurm-test: $*" >&2; }

cleanup() {
    local rc=$?
    if [ $rc -ne 0 ]; then
        log "FAILED (exit $rc); job outputs and daemon logs follow"
        for f in "$WORK"/*/slurm-*.out; do
            [ -f "$f" ] || continue
            echo "---- $f" >&2
            tail -n 20 "$f" >&2
        done
        for f in "$SLURM_CI_DIR"/log/*.log; do
            [ -f "$f" ] || continue
            echo "---- $f" >&2
            tail -n 20 "$f" >&2
        done
    fi
    "$ROOT/.ci/slurm-down.sh" || true
    rm -rf "$WORK"
    exit $rc
}
trap cleanup EXIT

fail() {
    log "$*"
    exit 1
}

# The state of each task of job $1, as lines `JOBID STATE REASON`, while Slurm remembers the job
# (MinJobAge in slurm.conf). No accounting daemon: scontrol, not sacct.
states() {
    scontrol -o show job "$1" 2>/dev/null |
        sed -E 's/.*ArrayJobId=([0-9]+) ArrayTaskId=([0-9]+).*JobState=([A-Z_]+) Reason=([^ ]+).*/\1_\2 \3 \4/;
                s/^JobId=([0-9]+) .*JobState=([A-Z_]+) Reason=([^ ]+).*/\1 \2 \3/'
}

# Wait until no task of job $1 is pending or running; fail after JOB_TIMEOUT seconds.
wait_done() {
    local deadline=$((SECONDS + JOB_TIMEOUT)) s
    while [ $SECONDS -lt $deadline ]; do
        s=$(states "$1")
        [ -n "$s" ] || fail "job $1 is unknown to Slurm"
        if ! grep -qE ' (PENDING|RUNNING|CONFIGURING|COMPLETING|REQUEUED|RESIZING|SUSPENDED) ' <<<"$s"; then
            return 0
        fi
        sleep 1
    done
    fail "job $1 not done after ${JOB_TIMEOUT} s: $(states "$1" | tr '\n' ';')"
}

# Fail unless every task of job $1 is COMPLETED.
all_completed() {
    local s
    s=$(states "$1")
    if grep -qvE ' COMPLETED ' <<<"$s"; then
        fail "job $1 did not complete: $(tr '\n' ';' <<<"$s")"
    fi
}

# submit.sh's output -> "ARRAY MERGE" job ids.
job_ids() { sed -E 's/^array job ([0-9]+) .*merge job ([0-9]+);.*/\1 \2/'; }

bash "$ROOT/.ci/slurm-up.sh"

log "building rcal"
(cd "$ROOT" && cargo build --release --quiet --bin rcal)

cd "$WORK"

log "3. --shard auto outside a job is refused"
if env -u SLURM_ARRAY_TASK_ID "$RCAL" experiment "${EXPERIMENT[@]}" --shard auto --out "$WORK/x" 2>err.txt; then
    fail "--shard auto outside a Slurm job was accepted"
fi
grep -q "not in a Slurm array job" err.txt || fail "unexpected refusal: $(cat err.txt)"

log "the reference: ${EXPERIMENT[*]} on this machine"
"$RCAL" experiment "${EXPERIMENT[@]}" --out "$WORK/local" >/dev/null 2>local.err ||
    fail "the local run failed: $(cat local.err)"

log "1. the same as an array of $N shards and a merge job"
read -r array merge < <(RCAL=$RCAL "$SUBMIT" $N "$WORK/cluster" "${EXPERIMENT[@]}" | job_ids)
[ -n "${merge:-}" ] || fail "submit.sh did not print the job ids"
wait_done "$array"
all_completed "$array"
wait_done "$merge"
all_completed "$merge"
cmp "$WORK/local/summary.json" "$WORK/cluster/summary.json" ||
    fail "the merged summary.json differs from the one-machine run"
log "1. ok: $N shards merged, summary.json byte-identical"

log "2. one shard fails"
mkdir -p "$WORK/retry"
# A file where shard 2's folder should go: that task fails before its first run.
echo "not a folder" >"$WORK/retry/shard-2"
read -r array merge < <(RCAL=$RCAL "$SUBMIT" $N "$WORK/retry" "${EXPERIMENT[@]}" | job_ids)
[ -n "${merge:-}" ] || fail "submit.sh did not print the job ids"
wait_done "$array"
s=$(states "$array")
grep -qE "^${array}_2 FAILED " <<<"$s" || fail "task 2 did not fail: $(tr '\n' ';' <<<"$s")"
[ "$(grep -c ' COMPLETED ' <<<"$s")" = $((N - 1)) ] ||
    fail "the other tasks did not all complete: $(tr '\n' ';' <<<"$s")"
# The merge (afterok) can never start.
deadline=$((SECONDS + 60))
until states "$merge" | grep -q ' PENDING DependencyNeverSatisfied'; do
    [ $SECONDS -lt $deadline ] || fail "the merge job is not held: $(states "$merge")"
    sleep 1
done
scancel "$merge"
rm "$WORK/retry/shard-2"
"$RCAL" summarize "$WORK"/retry/shard-* --out "$WORK/retry" --shards $N >/dev/null 2>summarize.err ||
    fail "summarize of the partial experiment failed: $(cat summarize.err)"
grep -q "runs are missing" summarize.err || fail "summarize did not list the missing runs: $(cat summarize.err)"
grep -q "missing shards of $N: 2 " summarize.err ||
    fail "summarize did not name shard 2: $(cat summarize.err)"
if cmp -s "$WORK/local/summary.json" "$WORK/retry/summary.json"; then
    fail "a partial summary equals the whole one"
fi
log "2. summarize reports: $(grep -m1 'runs are missing' summarize.err)"
log "2. resubmitting array index 2 only"
rerun=$(OUT="$WORK/retry" SHARDS=$N RCAL=$RCAL sbatch --parsable $SBATCH_ARGS --array=2 \
    --output="$WORK/retry/slurm-%A_%a.out" "$ROOT/examples/slurm/experiment.sbatch" "${EXPERIMENT[@]}")
rerun=${rerun%%;*}
merge=$(OUT="$WORK/retry" SHARDS=$N RCAL=$RCAL sbatch --parsable $SBATCH_ARGS \
    --dependency="afterok:$rerun" --output="$WORK/retry/slurm-merge-%j.out" \
    "$ROOT/examples/slurm/merge.sbatch")
merge=${merge%%;*}
wait_done "$rerun"
all_completed "$rerun"
wait_done "$merge"
all_completed "$merge"
if grep -q "missing" "$WORK"/retry/slurm-merge-*.out; then
    fail "runs still missing after the rerun: $(cat "$WORK"/retry/slurm-merge-*.out)"
fi
cmp "$WORK/local/summary.json" "$WORK/retry/summary.json" ||
    fail "the summary.json after the rerun differs from the one-machine run"
log "2. ok: after rerunning shard 2, summary.json byte-identical"
echo "slurm-test: 3 passed, 0 failed"
