"""RCAL on the Highway from Python against the same fit in Rust, in one process.

The data (250 expert transitions: 5 trajectories of 50; 1,000 uniform-policy transitions: 100
of 10, as in the `highway-random` protocol) are numpy arrays. "Rust" times the fit and its
greedy policy inside the extension, the data converted once; "Python" times
``rcal.RCAL().fit(mdp, expert, dynamics)``, which converts the arrays, fits, and computes
``scores_`` and ``policy_``. Rounds alternate between the two; medians and their ratio are
printed.

    python bench/fit_highway.py [--repeats 200]
"""

import argparse
import json
import statistics
import time

import rcal
from rcal import _rcal


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=30)
    args = parser.parse_args()
    mdp = rcal.Highway()
    expert = rcal.sample(mdp, "expert", 5, 50, seed=1)
    extra = rcal.sample(mdp, "uniform", 100, 10, seed=2)
    est = rcal.RCAL(rounds=args.rounds)
    params = json.dumps(est._rust_parameters())
    est.fit(mdp, expert, extra)  # warm up
    rust, python = [], []
    for _ in range(args.repeats):
        rust += _rcal.time_fit("rcal", params, mdp, expert._arrays(), extra._arrays(), 1)
        t0 = time.perf_counter()
        est.fit(mdp, expert, extra)
        python.append(time.perf_counter() - t0)
    r, p = statistics.median(rust), statistics.median(python)
    print(f"RCAL fit, Highway, {len(expert)} expert + {len(extra)} random transitions, "
          f"{args.rounds} rounds, {args.repeats} alternating repeats")
    print(f"  Rust   median {r * 1e3:.2f} ms")
    print(f"  Python median {p * 1e3:.2f} ms")
    print(f"  ratio  {p / r:.3f}")


if __name__ == "__main__":
    main()
