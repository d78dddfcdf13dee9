#!/usr/bin/env bash
# Stop the daemons .ci/slurm-up.sh started (by the pids it recorded), then remove its folder's
# state. Safe to run when nothing is running.
set -uo pipefail

DIR=${SLURM_CI_DIR:-/tmp/rcal-slurm-ci}

stop() { # stop NAME: TERM the pid in its pid file, then KILL it if it lingers
    local file="$DIR/run/$1.pid" pid
    [ -s "$file" ] || return 0
    pid=$(cat "$file")
    if kill -0 "$pid" 2>/dev/null; then
        kill -TERM "$pid" 2>/dev/null
        for _ in $(seq 1 50); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.1
        done
        if kill -0 "$pid" 2>/dev/null; then
            echo "slurm-down: $1 ($pid) ignored TERM: killing it" >&2
            kill -KILL "$pid" 2>/dev/null
        fi
    fi
    rm -f "$file"
}

if [ -s "$DIR/etc/slurm.conf" ] && command -v scancel >/dev/null; then
    SLURM_CONF="$DIR/etc/slurm.conf" timeout 10 scancel --full --quiet --user=root 2>/dev/null || true
fi
stop slurmd
stop slurmctld
stop munged
rm -rf "$DIR/state" "$DIR/spool"
