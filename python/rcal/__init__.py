"""rcal from Python: RCAL (reward-regularized classification for apprenticeship learning, Piot,
Geist and Pietquin, AAMAS 2014), boosted classification, a classification tree, SCIRL and
relative-entropy IRL on finite MDPs, with exact tabular evaluation, behind scikit-learn's
conventions. The computations are rcal's (Rust); every solve, fit and experiment releases the
GIL.

>>> import rcal
>>> mdp = rcal.Highway()
>>> values, policy = mdp.solve()
>>> expert = rcal.sample(mdp, "expert", n_trajectories=5, length=20, seed=1)
>>> model = rcal.RCAL(lambda_=0.1, rounds=30).fit(mdp, expert)
>>> t = rcal.criterion(mdp, model.policy_)   # 0 is the expert; lower is better
"""

from ._rcal import (  # noqa: F401
    ALGORITHMS,
    Garnet,
    Highway,
    Model,
    TabularMDP,
    __version__,
    criterion,
)
from ._data import Transitions, sample
from ._estimators import (
    LSPI,
    RCAL,
    SCIRL,
    BoostedClassification,
    ClassificationTree,
    RelativeEntropyIRL,
    load,
)
from ._experiment import experiment


__all__ = [
    "ALGORITHMS", "TabularMDP", "Highway", "Garnet", "Model", "Transitions", "sample",
    "criterion", "RCAL", "BoostedClassification", "ClassificationTree", "SCIRL",
    "RelativeEntropyIRL", "LSPI", "load", "experiment", "__version__",
]
