"""The GIL is released (two threads fit in parallel), and experiments run from Python as from
the command."""

import json
import os
import threading
import time

import numpy as np
import pytest

import rcal


@pytest.fixture(scope="module")
def data(highway):
    expert = rcal.sample(highway, "expert", 5, 50, seed=1)
    extra = rcal.sample(highway, "uniform", 100, 10, seed=2)
    return expert, extra


def fit_many(highway, data, n):
    expert, extra = data
    for _ in range(n):
        rcal.RCAL(rounds=60).fit(highway, expert, extra)


def test_python_runs_while_rust_fits(highway, data):
    """While a fit runs in another thread, this thread keeps running Python code: the fit
    does not hold the GIL."""
    done = threading.Event()

    def work():
        fit_many(highway, data, 8)
        done.set()

    worker = threading.Thread(target=work)
    ticks = 0
    worker.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.0005)
    worker.join()
    assert ticks > 20


def _busy():
    """Whether other processes keep the cores busy (then a speed-up cannot show)."""
    return hasattr(os, "getloadavg") and os.getloadavg()[0] > (os.cpu_count() or 1) - 1


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
@pytest.mark.skipif(_busy(), reason="the machine is loaded by other processes")
def test_two_threads_fit_faster_than_one(highway, data):
    fit_many(highway, data, 1)  # warm up
    best = np.inf
    for _ in range(3):  # the machine may be loaded: keep the best of three
        t0 = time.perf_counter()
        fit_many(highway, data, 8)
        serial = time.perf_counter() - t0
        threads = [threading.Thread(target=fit_many, args=(highway, data, 4)) for _ in range(2)]
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        parallel = time.perf_counter() - t0
        best = min(best, parallel / serial)
        if best < 0.8:
            break
    assert best < 0.8, f"two threads took {best:.2f} of one thread's time"


def test_experiment_matches_the_command(run_rcal, tmp_path):
    seen = []
    summary = rcal.experiment("highway-random", out=tmp_path / "py", datasets=2, horizons=[5, 10],
                              algorithms=["rcal", "tree"], sweeps={"lambda_": [0.1, 1]},
                              rounds=10, progress=lambda r, done, total: seen.append((r, done, total)))
    run_rcal("experiment", "highway-random", "--out", tmp_path / "cli", "--datasets", 2, "--he",
             "5,10", "--algorithms", "rcal,tree", "--sweep", "lambda=0.1,1", "--rounds", 10)
    theirs = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert summary["results"] == theirs["results"]
    assert summary["config_id"] == theirs["config_id"]
    assert (tmp_path / "py" / "table.txt").read_text() == (tmp_path / "cli" / "table.txt").read_text()
    # 2 H_E x 2 datasets x (2 lambdas of rcal + the tree once)
    assert len(seen) == 12 and seen[-1][1:] == (12, 12)
    assert {r["algorithm"] for r, _, _ in seen} == {"rcal", "tree"}
    # rerun: resumed, nothing left to run
    seen.clear()
    again = rcal.experiment("highway-random", out=tmp_path / "py", datasets=2, horizons=[5, 10],
                            algorithms=["rcal", "tree"], sweeps={"lambda_": [0.1, 1]},
                            rounds=10, progress=lambda *a: seen.append(a))
    assert seen == [] and again["results"] == summary["results"]


def test_experiment_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown experiment `hiway`"):
        rcal.experiment("hiway", out=tmp_path)
    with pytest.raises(ValueError, match="`lambd` is not a parameter of any selected algorithm"):
        rcal.experiment("highway", out=tmp_path, lambd=1)
    with pytest.raises(ValueError, match="`threads` must be at least 1"):
        rcal.experiment("highway", out=tmp_path, threads=0)

    def boom(*_):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rcal.experiment("highway", out=tmp_path / "k", datasets=1, horizons=[5],
                        algorithms=["tree"], progress=boom)
