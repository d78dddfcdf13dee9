"""The paper's experiments from Python: the protocol of ``rcal experiment``."""

from __future__ import annotations

import json
import os
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

from . import _rcal
from ._estimators import _TO_RUST, _plain

__all__ = ["experiment"]

_CONFIG_KEYS = {"datasets", "garnets", "horizons", "algorithms", "seed", "expert_trajectories",
                "random_trajectories", "random_length", "gamma", "garnet"}


def experiment(name: str, preset: str = "quick", out: Optional[Any] = None,
               sweeps: Optional[Dict[str, Sequence[Any]]] = None, threads: Optional[int] = None,
               shard: Optional[Tuple[int, int]] = None,
               progress: Optional[Callable[[dict, int, int], Any]] = None,
               **overrides: Any) -> Dict[str, Any]:
    """Run one of the paper's experiments, as ``rcal experiment NAME --preset PRESET`` does:
    the same runs, the same folder (``runs.jsonl``, ``summary.json``, ``table.txt``, plots),
    resumable (rerun it to finish a killed experiment), parallel over ``threads`` (default all
    cores) with results independent of the thread count.

    - ``name``: ``"highway"``, ``"highway-random"``, ``"garnet"`` or ``"garnet-random"``;
    - ``preset``: ``"quick"`` or ``"paper"``;
    - ``out``: the folder (default ``results/NAME-PRESET``, plus ``-KEY`` per sweep);
    - ``sweeps``: ``{parameter: [values]}``, a grid when several;
    - ``shard``: ``(index, count)``, 1-based, to run one share of the runs;
    - ``progress``: called as ``progress(record, done, total)`` after each run, ``record``
      being the run's line of ``runs.jsonl`` as a dict;
    - ``overrides``: the configuration's fields (``datasets``, ``garnets``, ``horizons``,
      ``algorithms``, ``seed``, ``expert_trajectories``, ``random_trajectories``,
      ``random_length``, ``gamma``, ``garnet``), and any algorithm parameter (``lambda_``,
      ``rounds``, ``max_depth``, ...), set on every selected algorithm that has it.

    Returns the summary (the content of ``summary.json``) as a dict. The GIL is released while
    the runs go on.
    """
    config = json.loads(_rcal.experiment_preset(name, preset))
    for key, value in overrides.items():
        value = _plain(value)
        if key == "he":
            key = "horizons"
        if key in _CONFIG_KEYS:
            if key == "garnet":
                config["garnet"].update(value)
            else:
                config[key] = list(value) if key in ("horizons", "algorithms") else value
        else:
            config["overrides"][_TO_RUST.get(key, key)] = value
    for key, values in (sweeps or {}).items():
        config["sweeps"].append({"key": _TO_RUST.get(key, key),
                                 "values": [_plain(v) for v in values]})
    if out is None:
        out = os.path.join("results", "-".join([name, preset] + [s["key"] for s in config["sweeps"]]))
    callback = None
    if progress is not None:
        def callback(record: str, done: int, total: int) -> None:
            progress(json.loads(record), done, total)
    summary = _rcal.run_experiment(json.dumps(config), os.fspath(out), threads=threads,
                                   shard=shard, progress=callback)
    return json.loads(summary)
