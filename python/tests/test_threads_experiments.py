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


def test_two_fits_overlap_in_time(highway, data):
    """Two threads are inside rcal's fit at the same moment: each call records when it ran, and
    with the GIL held for a whole call the intervals of the two threads could never overlap.
    This holds on a loaded machine too (it shows the GIL released, not a speed-up)."""
    expert, extra = data
    spans = {0: [], 1: []}
    barrier = threading.Barrier(2)

    def work(i):
        barrier.wait()
        for _ in range(4):
            t0 = time.perf_counter()
            rcal.RCAL(rounds=60).fit(highway, expert, extra)
            spans[i].append((t0, time.perf_counter()))

    threads = [threading.Thread(target=work, args=(i,)) for i in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    overlap = sum(max(0.0, min(b1, b2) - max(a1, a2))
                  for a1, b1 in spans[0] for a2, b2 in spans[1])
    total = sum(b - a for a, b in spans[0])
    assert overlap > 0.1 * total, (overlap, total)


def _idle_cores(seconds=0.5):
    """How many cores were idle over the last ``seconds`` (from /proc/stat; None elsewhere): the
    load right now, not the one-minute load average, which lags after a build."""
    def sample():
        with open("/proc/stat") as f:
            fields = [float(x) for x in f.readline().split()[1:]]
        return fields[3] + fields[4], sum(fields)  # idle + iowait, total (in ticks)

    try:
        idle0, total0 = sample()
        time.sleep(seconds)
        idle1, total1 = sample()
    except OSError:
        return None
    cores = os.cpu_count() or 1
    return cores * (idle1 - idle0) / max(total1 - total0, 1.0)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_two_threads_fit_faster_than_one(highway, data):
    """With two idle cores, two threads fit in about half the time of one: the fits run in
    parallel. Skipped only while other processes keep the cores busy right now."""
    idle = _idle_cores()
    if idle is not None and idle < 1.6:
        pytest.skip(f"only {idle:.1f} cores are idle: other processes are running")
    fit_many(highway, data, 1)  # warm up
    best = np.inf
    for _ in range(5):  # a process starting meanwhile may take a core: keep the best of five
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
        if best < 0.75:
            break
    assert best < 0.75, f"two threads took {best:.2f} of one thread's time"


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
