"""Transitions: sampling trajectories, and the forms in which transitions are accepted."""

from __future__ import annotations

from typing import Any, Iterator, Sequence, Tuple, Union

import numpy as np

from . import _rcal

__all__ = ["Transitions", "sample", "as_transitions"]


class Transitions:
    """Sampled steps ``(s, a, s')`` with their trajectory and step numbers.

    Attributes are int64 numpy arrays of one length: ``states``, ``actions``, ``next_states``,
    ``trajectory`` (the trajectory each transition belongs to) and ``step`` (its position in the
    trajectory, from 0). It unpacks as the triple ``(states, actions, next_states)``::

        states, actions, next_states = rcal.sample(mdp, "expert", 5, 50, seed=1)
    """

    __slots__ = ("states", "actions", "next_states", "trajectory", "step")

    def __init__(self, states: Any, actions: Any, next_states: Any, trajectory: Any = None,
                 step: Any = None) -> None:
        self.states = _ints(states, "states")
        self.actions = _ints(actions, "actions")
        self.next_states = _ints(next_states, "next_states")
        n = len(self.states)
        for name in ("actions", "next_states"):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"`{name}` has {len(getattr(self, name))} entries, `states` has {n}")
        if trajectory is None:
            trajectory, derived_step = _chains(self.states, self.next_states)
            if step is None:
                step = derived_step
        self.trajectory = _ints(trajectory, "trajectory")
        if len(self.trajectory) != n:
            raise ValueError(f"`trajectory` has {len(self.trajectory)} entries, `states` has {n}")
        self.step = _steps(self.trajectory) if step is None else _ints(step, "step")
        if len(self.step) != n:
            raise ValueError(f"`step` has {len(self.step)} entries, `states` has {n}")

    def __len__(self) -> int:
        return len(self.states)

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.states, self.actions, self.next_states))

    def __getitem__(self, index: Any) -> Union[np.ndarray, "Transitions"]:
        if isinstance(index, int):
            return (self.states, self.actions, self.next_states)[index]
        return Transitions(self.states[index], self.actions[index], self.next_states[index],
                           self.trajectory[index], self.step[index])

    def __add__(self, other: "Transitions") -> "Transitions":
        other = as_transitions(other)
        offset = int(self.trajectory.max()) + 1 if len(self) else 0
        return Transitions(
            np.concatenate([self.states, other.states]),
            np.concatenate([self.actions, other.actions]),
            np.concatenate([self.next_states, other.next_states]),
            np.concatenate([self.trajectory, other.trajectory + offset]),
            np.concatenate([self.step, other.step]))

    @property
    def num_trajectories(self) -> int:
        """The number of distinct trajectories."""
        return len(np.unique(self.trajectory))

    def _arrays(self) -> Tuple[np.ndarray, ...]:
        return (self.trajectory, self.step, self.states, self.actions, self.next_states)

    def __repr__(self) -> str:
        return f"Transitions({len(self)} transitions, {self.num_trajectories} trajectories)"


def _ints(values: Any, name: str) -> np.ndarray:
    arr = np.asarray(values)
    if arr.size and arr.dtype.kind not in "iu":
        raise ValueError(f"`{name}` must be integers (got an array of dtype {arr.dtype})")
    arr = arr.astype(np.int64, copy=False).reshape(-1) if arr.ndim <= 1 else None
    if arr is None:
        raise ValueError(f"`{name}` must be one-dimensional")
    return arr


def _chains(states: np.ndarray, next_states: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Trajectory ids and steps of a triple: a transition continues the previous one's
    trajectory when it starts where the previous one ended."""
    n = len(states)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    new = np.ones(n, dtype=bool)
    new[1:] = states[1:] != next_states[:-1]
    trajectory = np.cumsum(new) - 1
    return trajectory.astype(np.int64), _steps(trajectory)


def _steps(trajectory: np.ndarray) -> np.ndarray:
    n = len(trajectory)
    if n == 0:
        return np.zeros(0, np.int64)
    start = np.ones(n, dtype=bool)
    start[1:] = trajectory[1:] != trajectory[:-1]
    index = np.arange(n)
    first = np.maximum.accumulate(np.where(start, index, 0))
    return (index - first).astype(np.int64)


TransitionsLike = Union[Transitions, Sequence[Any]]


def as_transitions(data: TransitionsLike) -> Transitions:
    """``data`` as :class:`Transitions`: a :class:`Transitions`, a triple
    ``(states, actions, next_states)`` (consecutive transitions that chain belong to one
    trajectory), or a 4-tuple that adds each transition's trajectory index."""
    if isinstance(data, Transitions):
        return data
    if isinstance(data, (tuple, list)) and len(data) in (3, 4):
        return Transitions(*data)
    raise ValueError(
        "transitions must be rcal.Transitions, a triple (states, actions, next_states) of integer "
        "arrays, or a 4-tuple (states, actions, next_states, trajectory)")


def sample(mdp: "_rcal.TabularMDP", policy: Any, n_trajectories: int, length: int, seed: int,
           first_id: int = 0) -> Transitions:
    """Sample ``n_trajectories`` trajectories of ``length`` steps under ``policy``.

    ``policy`` is ``"expert"`` (the MDP's optimal policy), ``"uniform"`` (uniformly random
    actions), an array of one action per state, or a fitted estimator (its ``policy_``). Each
    trajectory starts from a uniformly drawn state; the draws come from ``seed`` through ChaCha8
    and are those of ``rcal demos`` with the same seed. Trajectories are numbered from
    ``first_id``.
    """
    policy = getattr(policy, "policy_", policy)
    for name, value in (("n_trajectories", n_trajectories), ("length", length), ("seed", seed),
                        ("first_id", first_id)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
            raise ValueError(f"`{name}` must be an integer >= 0, got {value!r}")
    trajectory, step, states, actions, next_states = _rcal.sample_arrays(
        mdp, policy, int(n_trajectories), int(length), int(seed), int(first_id))
    return Transitions(states, actions, next_states, trajectory, step)
