"""Estimators with scikit-learn's conventions over rcal's algorithms."""

from __future__ import annotations

import inspect
import json
from typing import Any, Callable, Dict, Optional, Type

import numpy as np

from . import _rcal
from ._data import TransitionsLike, as_transitions

__all__ = [
    "RCAL", "BoostedClassification", "ClassificationTree", "SCIRL", "RelativeEntropyIRL",
    "LSPI", "load",
]

# Python keyword -> rcal parameter name (Python reserves `lambda`).
_TO_RUST = {"lambda_": "lambda"}
_TO_PYTHON = {v: k for k, v in _TO_RUST.items()}


def _store(estimator: Any, arguments: Dict[str, Any]) -> None:
    """Store ``__init__``'s arguments as attributes of the same names, unchanged (scikit-learn's
    rule: ``__init__`` only records its parameters; they are checked in ``fit``)."""
    for name, value in arguments.items():
        if name not in ("self", "__class__"):
            setattr(estimator, name, value)


def _plain(value: Any) -> Any:
    """A parameter value as JSON can hold it (numpy scalars and arrays to Python ones)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


class _Estimator:
    """The common part: parameters (``get_params``/``set_params``), ``fit``, ``predict``,
    ``decision_function``, ``save``. Parameters are stored as given and checked in ``fit``."""

    _algorithm = ""

    # -- parameters ---------------------------------------------------------------------------
    @classmethod
    def _param_names(cls) -> list:
        sig = inspect.signature(cls.__init__)
        return [p.name for p in sig.parameters.values()
                if p.name != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]

    def get_params(self, deep: bool = True) -> Dict[str, Any]:
        """The estimator's parameters by name (with ``deep``, those of an estimator given as a
        parameter too, as ``name__param``)."""
        out = {}
        for name in self._param_names():
            value = getattr(self, name)
            if deep and hasattr(value, "get_params") and not isinstance(value, type):
                for k, v in value.get_params(deep=True).items():
                    out[f"{name}__{k}"] = v
            out[name] = value
        return out

    def set_params(self, **params: Any) -> "_Estimator":
        """Set parameters by name (``learner__max_depth=3`` sets the learner's); returns self."""
        names = self._param_names()
        nested: Dict[str, Dict[str, Any]] = {}
        for key, value in params.items():
            name, _, sub = key.partition("__")
            if name not in names:
                raise ValueError(
                    f"invalid parameter `{name}` for {type(self).__name__} "
                    f"(valid: {', '.join(names)})")
            if sub:
                nested.setdefault(name, {})[sub] = value
            else:
                setattr(self, name, value)
        for name, sub in nested.items():
            getattr(self, name).set_params(**sub)
        return self

    def _rust_parameters(self) -> Dict[str, Any]:
        """The parameters as rcal names them (a flat JSON object)."""
        return {_TO_RUST.get(k, k): _plain(getattr(self, k)) for k in self._param_names()}

    def __repr__(self) -> str:
        defaults = {p.name: p.default for p in inspect.signature(type(self).__init__)
                    .parameters.values() if p.name != "self"}
        shown = []
        for name in self._param_names():
            value = getattr(self, name)
            default = defaults.get(name, inspect.Parameter.empty)
            try:
                same = value is default or bool(value == default)
            except Exception:
                same = False
            if not same:
                shown.append(f"{name}={value!r}")
        return f"{type(self).__name__}({', '.join(shown)})"

    def __sklearn_is_fitted__(self) -> bool:
        return hasattr(self, "model_")

    # -- fitting ------------------------------------------------------------------------------
    def _fit_arguments(self) -> Dict[str, Any]:
        return {}

    def fit(self, mdp: "_rcal.TabularMDP", expert: TransitionsLike,
            dynamics: Optional[TransitionsLike] = None, seed: int = 0,
            callback: Optional[Callable[[dict], Any]] = None) -> "_Estimator":
        """Learn a policy of ``mdp`` from the expert's transitions ``expert`` (``D_E``) and the
        optional non-expert ``dynamics`` transitions (``D_P = D_E + dynamics``; without them
        ``D_P = D_E``). Transitions are :class:`rcal.Transitions` or triples / 4-tuples of integer
        arrays. ``seed`` seeds the algorithm's random stream (as ``rcal fit --seed``);
        ``callback`` (RCAL and boosted classification) is called with a dict of the objective
        before the first round and after each round. The GIL is released while fitting.

        Sets ``model_`` (an :class:`rcal.Model`), ``policy_`` (the greedy policy, one action per
        state), ``scores_`` (``q(s, a)``, shape ``(num_states, num_actions)``) and, for the
        boosters, ``n_rounds_``. Returns ``self``.
        """
        if not isinstance(mdp, _rcal.TabularMDP):
            raise ValueError(f"`mdp` must be an rcal.TabularMDP, got {type(mdp).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
            raise ValueError(f"`seed` must be an integer in [0, 2^64), got {seed!r}")
        expert_t = as_transitions(expert)
        extra = None if dynamics is None else as_transitions(dynamics)._arrays()
        kwargs = self._fit_arguments()
        try:
            parameters = json.dumps(self._rust_parameters(), allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ValueError(f"parameters of {type(self).__name__}: {e}") from None
        model, n_rounds = _rcal.fit(self._algorithm, parameters, mdp, expert_t._arrays(), extra,
                                    int(seed), callback=callback, **kwargs)
        self._set_fitted(model, mdp)
        if n_rounds is not None:
            self.n_rounds_ = n_rounds
        return self

    def _set_fitted(self, model: "_rcal.Model", mdp: Optional["_rcal.TabularMDP"]) -> None:
        self.model_ = model
        if mdp is not None:
            self.mdp_ = mdp
            self.scores_ = model.scores(mdp)
            # np.argmax takes the first maximum: rcal's tie rule (the lowest action)
            self.policy_ = np.argmax(self.scores_, axis=1).astype(np.int64)

    def _check_fitted(self) -> None:
        if not hasattr(self, "model_"):
            raise ValueError(f"this {type(self).__name__} is not fitted yet: call fit first")
        if not hasattr(self, "scores_"):
            raise ValueError(
                "this model was loaded without an MDP: pass mdp= to rcal.load, or use "
                "model_.scores(mdp) / model_.policy(mdp)")

    def _states(self, states: Any) -> np.ndarray:
        arr = np.asarray(states)
        if arr.size and arr.dtype.kind not in "iu":
            raise ValueError(f"states must be integers (got an array of dtype {arr.dtype})")
        arr = arr.astype(np.int64, copy=False)
        n = self.scores_.shape[0]
        bad = (arr < 0) | (arr >= n)
        if bad.any():
            s = int(arr[bad].flat[0])
            raise ValueError(f"state {s} is out of range (there are {n})")
        return arr

    def decision_function(self, states: Any) -> np.ndarray:
        """The scores ``q(s, a)`` of ``states`` (indices of the fitted MDP's states), shape
        ``states.shape + (num_actions,)``."""
        self._check_fitted()
        return self.scores_[self._states(states)]

    def predict(self, states: Any) -> np.ndarray:
        """The learned policy's actions at ``states`` (ties to the lowest action)."""
        self._check_fitted()
        return self.policy_[self._states(states)]

    def save(self, path: Any) -> None:
        """Write the fitted model as JSON, the format of ``rcal fit -o`` (``rcal evaluate`` reads
        it; :func:`rcal.load` too). A model with a Python weak learner cannot be saved."""
        if not hasattr(self, "model_"):
            raise ValueError(f"this {type(self).__name__} is not fitted yet: call fit first")
        self.model_.save(path)


class RCAL(_Estimator):
    """RCAL: reward-regularized classification for apprenticeship learning (Piot, Geist,
    Pietquin, AAMAS 2014), boosted over a weak learner.

    Parameters (rcal's, by the same names; ``lambda_`` is rcal's ``lambda``):

    - ``lambda_`` (0.1): weight of the reward-sparsity regulariser, ``>= 0``;
    - ``rounds`` (30): boosting rounds, ``>= 1``;
    - ``learner`` (``"tree"``): rcal's ``"tree"``, ``"stump"``, ``"regression-tree"``,
      ``"linear"``, ``"tabular"``, or a scikit-learn-style estimator (``fit(X, y,
      sample_weight=...)``, ``predict(X)``), cloned and fitted each round on ``X = [state
      features, encoded action]`` (a classifier gets targets ``-1, +1`` and must predict them;
      a regressor, by ``sklearn.base.is_regressor``, gets the subgradient's values; an
      estimator whose ``random_state`` is None gets one each round, drawn from the random
      stream of ``fit``'s seed that rcal hands the weak learner);
    - ``gamma`` (None: the MDP's): discount of the empirical rewards;
    - ``margin`` (``"unit"``), ``regularizer`` (``"reward-sparsity"`` or ``"none"``);
    - ``steps`` (``"power-decay"``): the step schedule, by its registry name; ``step_scale``,
      ``step_exponent`` (1, 1) are power-decay's options: steps ``step_scale / (i + 1) **
      step_exponent``;
    - ``max_depth``, ``min_samples_split``, ``min_samples_leaf``, ``min_weight_fraction_leaf``,
      ``criterion``, ``ridge`` (None: the learner's defaults): options of rcal's learners;
    - ``action_encoding``: how the weak learner sees the action. rcal's trees:
      ``"categorical"`` (the default: split by subsets of actions), ``"onehot"`` (one 0/1
      column per action) or ``"ordinal"`` (one column holding the index); a Python learner:
      ``"onehot"`` (the default) or ``"ordinal"``;
    - ``merge_points`` (None: False, the paper's literal training set, one row per point mass;
      True merges coincident point masses into one weighted row).
    """

    _algorithm = "rcal"

    def __init__(self, lambda_: float = 0.1, rounds: int = 30, learner: Any = "tree",
                 gamma: Optional[float] = None, margin: str = "unit",
                 regularizer: str = "reward-sparsity", steps: str = "power-decay",
                 step_scale: float = 1.0, step_exponent: float = 1.0,
                 max_depth: Optional[int] = None,
                 min_samples_split: Optional[int] = None, min_samples_leaf: Optional[int] = None,
                 min_weight_fraction_leaf: Optional[float] = None,
                 criterion: Optional[str] = None, action_encoding: Optional[str] = None,
                 merge_points: Optional[bool] = None, ridge: Optional[float] = None) -> None:
        _store(self, locals())

    def _rust_parameters(self) -> Dict[str, Any]:
        p = super()._rust_parameters()
        if not isinstance(self.learner, str):
            # a Python learner: its options are the estimator's, the encoding goes to the adapter
            p.pop("learner")
            p.pop("action_encoding")
        return p

    def _fit_arguments(self) -> Dict[str, Any]:
        if isinstance(self.learner, str):
            return {}
        encoding = "onehot" if self.action_encoding is None else self.action_encoding
        return {"learner": self.learner, "action_encoding": encoding}


class BoostedClassification(RCAL):
    """Boosted classification (Ratliff et al., NIPS 2007): RCAL with ``lambda = 0``. The
    parameters are RCAL's without ``lambda_``."""

    _algorithm = "boosted"

    def __init__(self, rounds: int = 30, learner: Any = "tree", gamma: Optional[float] = None,
                 margin: str = "unit", regularizer: str = "reward-sparsity",
                 steps: str = "power-decay", step_scale: float = 1.0,
                 step_exponent: float = 1.0,
                 max_depth: Optional[int] = None, min_samples_split: Optional[int] = None,
                 min_samples_leaf: Optional[int] = None,
                 min_weight_fraction_leaf: Optional[float] = None,
                 criterion: Optional[str] = None, action_encoding: Optional[str] = None,
                 merge_points: Optional[bool] = None, ridge: Optional[float] = None) -> None:
        _store(self, locals())


class ClassificationTree(_Estimator):
    """The classification-tree baseline: a multi-class CART tree from state features to the
    expert's action (rcal's ``tree``). ``max_depth`` (None: no cap), ``min_samples_split`` (10),
    ``min_samples_leaf`` (1), ``min_weight_fraction_leaf`` (0), ``criterion`` (``"gini"`` or
    ``"entropy"``), ``merge_points`` (False: one row per expert transition, repeated visits
    counted; True: one weighted row per distinct ``(state, action)``)."""

    _algorithm = "tree"

    def __init__(self, max_depth: Optional[int] = None, min_samples_split: int = 10,
                 min_samples_leaf: int = 1, min_weight_fraction_leaf: float = 0.0,
                 criterion: str = "gini", merge_points: bool = False) -> None:
        _store(self, locals())


class _IrlEstimator(_Estimator):
    pass


class SCIRL(_IrlEstimator):
    """SCIRL (Klein et al., NIPS 2012) followed by LSPI on its reward (rcal's ``scirl``).

    ``features`` (``"auto"``, ``"onehot"`` or ``"gaussian"``), ``nu`` (1e-3, the ALD threshold of
    Gaussian features), ``cutoff`` (1e-12), ``ridge`` (0.1, LSPI's), ``lspi_tolerance`` (0.01),
    ``lspi_iterations`` (50), ``iterations`` (40, SCIRL's), ``step`` (3.0). SCIRL follows
    trajectories: give transitions with their trajectory index (a 4-tuple or
    :class:`rcal.Transitions`), or chained triples.
    """

    _algorithm = "scirl"

    def __init__(self, features: str = "auto", nu: float = 1e-3, cutoff: float = 1e-12,
                 ridge: float = 0.1, lspi_tolerance: float = 0.01, lspi_iterations: int = 50,
                 iterations: int = 40, step: float = 3.0) -> None:
        _store(self, locals())


class RelativeEntropyIRL(_IrlEstimator):
    """Relative-entropy IRL (Boularias et al., AISTATS 2011) followed by LSPI (rcal's ``re``).

    ``features``, ``nu``, ``cutoff``, ``ridge``, ``lspi_tolerance``, ``lspi_iterations`` as for
    :class:`SCIRL`; ``iterations`` (50), ``step`` (1.0), ``eps`` (0.05, the l1 slack),
    ``gradient_tolerance`` (0.01).
    """

    _algorithm = "re"

    def __init__(self, features: str = "auto", nu: float = 1e-3, cutoff: float = 1e-12,
                 ridge: float = 0.1, lspi_tolerance: float = 0.01, lspi_iterations: int = 50,
                 iterations: int = 50, step: float = 1.0, eps: float = 0.05,
                 gradient_tolerance: float = 0.01) -> None:
        _store(self, locals())


class LSPI(_Estimator):
    """LSPI with the true reward (rcal's ``lspi``): a reference for what the LSPI step of the
    IRL baselines can do with the same data. ``features``, ``nu``, ``cutoff``, ``ridge`` (0.1),
    ``tolerance`` (0.01), ``iterations`` (50)."""

    _algorithm = "lspi"

    def __init__(self, features: str = "auto", nu: float = 1e-3, cutoff: float = 1e-12,
                 ridge: float = 0.1, tolerance: float = 0.01, iterations: int = 50) -> None:
        _store(self, locals())


_BY_ALGORITHM: Dict[str, Type[_Estimator]] = {
    "rcal": RCAL, "boosted": BoostedClassification, "tree": ClassificationTree, "scirl": SCIRL,
    "re": RelativeEntropyIRL, "lspi": LSPI,
}


def load(path: Any, mdp: Optional["_rcal.TabularMDP"] = None) -> _Estimator:
    """Read a model saved by ``estimator.save`` or ``rcal fit -o``: the fitted estimator of its
    algorithm, with its parameters. With ``mdp`` (an MDP of the sizes it was fitted on),
    ``policy_``, ``scores_``, ``predict`` and ``decision_function`` are ready; without, use
    ``model_.policy(mdp)``."""
    model = _rcal.Model.load(path)
    cls = _BY_ALGORITHM.get(model.algorithm)
    if cls is None:
        raise ValueError(f"{path}: unknown algorithm `{model.algorithm}` "
                         f"(known: {', '.join(_BY_ALGORITHM)})")
    names = set(cls._param_names())
    params = {}
    for k, v in json.loads(model.parameters_json).items():
        k = _TO_PYTHON.get(k, k)
        if k in names:
            params[k] = v
    est = cls(**params)
    est._set_fitted(model, mdp)
    return est
