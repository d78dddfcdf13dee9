"""Shared fixtures: the Highway, its expert data, and the `rcal` command to compare against."""

import json
import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

import rcal

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _rcal_binary():
    path = os.environ.get("RCAL_BIN") or shutil.which("rcal")
    if path is None:
        for profile in ("release", "debug"):
            candidate = ROOT / "target" / profile / "rcal"
            if candidate.exists():
                return str(candidate)
    return path


@pytest.fixture(scope="session")
def rcal_bin():
    """The `rcal` command (RCAL_BIN, the PATH, or the checkout's target/release/rcal)."""
    path = _rcal_binary()
    if path is None:
        pytest.skip("the `rcal` command is not built (set RCAL_BIN; .ci/python.sh does)")
    return path


@pytest.fixture(scope="session")
def run_rcal(rcal_bin):
    def run(*args):
        out = subprocess.run([rcal_bin, *map(str, args)], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        return out.stdout
    return run


@pytest.fixture(scope="session")
def highway():
    return rcal.Highway()


def read_jsonl(path):
    rows = [json.loads(line) for line in pathlib.Path(path).read_text().splitlines() if line]
    cols = ("state", "action", "next_state", "trajectory", "step")
    return rcal.Transitions(*(np.array([r[c] for r in rows], dtype=np.int64) for c in cols))
