"""Estimators: the command's numbers and bytes, scikit-learn's conventions, Python learners,
bad inputs."""

import json
import pickle

import numpy as np
import pytest

import rcal
from conftest import read_jsonl

sklearn = pytest.importorskip("sklearn")
from sklearn.base import clone  # noqa: E402
from sklearn.model_selection import ParameterGrid  # noqa: E402
from sklearn.tree import DecisionTreeClassifier, DecisionTreeRegressor  # noqa: E402

ESTIMATORS = [rcal.RCAL, rcal.BoostedClassification, rcal.ClassificationTree, rcal.SCIRL,
              rcal.RelativeEntropyIRL, rcal.LSPI]


@pytest.fixture(scope="module")
def demos(highway):
    expert = rcal.sample(highway, "expert", 5, 20, seed=1)
    extra = rcal.sample(highway, "uniform", 20, 10, seed=2)
    return expert, extra


@pytest.mark.parametrize("algorithm, estimator, params, cli", [
    ("rcal", rcal.RCAL, {"lambda_": 0.3, "rounds": 12}, ["--lambda", "0.3", "--rounds", "12"]),
    ("boosted", rcal.BoostedClassification, {"max_depth": 3}, ["--max-depth", "3"]),
    ("tree", rcal.ClassificationTree, {}, []),
    ("scirl", rcal.SCIRL, {"iterations": 10}, ["--iterations", "10"]),
    ("re", rcal.RelativeEntropyIRL, {}, []),
    ("lspi", rcal.LSPI, {"ridge": 0.5}, ["--ridge", "0.5"]),
])
def test_same_seed_same_t_and_bytes_as_rcal_fit(highway, run_rcal, tmp_path, algorithm,
                                                estimator, params, cli):
    run_rcal("demos", "--env", "highway", "--policy", "expert", "--trajectories", 5, "--length",
             20, "--seed", 1, "-o", tmp_path / "de.jsonl")
    run_rcal("demos", "--env", "highway", "--policy", "random", "--trajectories", 20, "--length",
             10, "--seed", 2, "-o", tmp_path / "dp.jsonl")
    run_rcal("fit", "--env", "highway", "--demos", tmp_path / "de.jsonl", "--dynamics",
             tmp_path / "dp.jsonl", "--algorithm", algorithm, "--seed", 5, *cli, "-o",
             tmp_path / "cli.json")
    expert, extra = read_jsonl(tmp_path / "de.jsonl"), read_jsonl(tmp_path / "dp.jsonl")
    est = estimator(**params).fit(highway, expert, dynamics=extra, seed=5)
    est.save(tmp_path / "py.json")
    assert (tmp_path / "py.json").read_bytes() == (tmp_path / "cli.json").read_bytes()
    evaluated = json.loads(run_rcal("evaluate", tmp_path / "py.json", "--env", "highway"))
    assert rcal.criterion(highway, est.policy_) == evaluated["t"]
    loaded = rcal.load(tmp_path / "cli.json", mdp=highway)
    assert type(loaded) is estimator
    np.testing.assert_array_equal(loaded.policy_, est.policy_)
    np.testing.assert_array_equal(loaded.decision_function(np.arange(729)), est.scores_)


def test_defaults_are_rcals(highway):
    for cls in ESTIMATORS:
        est = cls()
        theirs = json.loads(rcal._rcal.default_parameters(cls._algorithm))
        mine = est._rust_parameters()
        assert set(mine) <= set(theirs), cls
        for k, v in mine.items():
            # rcal reports the learner options it resolves (None: the learner's default)
            assert v == theirs[k] or v is None, (cls, k, v, theirs[k])


def test_clone_and_parameter_grid(highway, demos):
    expert, _ = demos
    est = rcal.RCAL(lambda_=0.3, learner=DecisionTreeClassifier(max_depth=4))
    twin = clone(est)
    assert twin is not est and twin.get_params(deep=False)["lambda_"] == 0.3
    assert twin.learner is not est.learner and twin.learner.max_depth == 4
    assert est.get_params()["learner__max_depth"] == 4
    twin.set_params(learner__max_depth=2, rounds=7)
    assert twin.learner.max_depth == 2 and est.learner.max_depth == 4 and twin.rounds == 7
    grid = ParameterGrid({"lambda_": [0.0, 0.1, 1.0], "rounds": [5, 10]})
    ts = {}
    for params in grid:
        model = clone(rcal.RCAL()).set_params(**params).fit(highway, expert)
        assert model.n_rounds_ <= params["rounds"]
        ts[(params["lambda_"], params["rounds"])] = rcal.criterion(highway, model.policy_)
    assert len(ts) == 6
    # lambda = 0 is boosted classification
    boosted = rcal.BoostedClassification(rounds=10).fit(highway, expert)
    assert rcal.criterion(highway, boosted.policy_) == ts[(0.0, 10)]
    for cls in ESTIMATORS:
        assert repr(clone(cls())) == f"{cls.__name__}()"
    with pytest.raises(ValueError, match="invalid parameter `lambd`"):
        rcal.RCAL().set_params(lambd=1)


def test_predict_and_decision_function(highway, demos):
    expert, extra = demos
    est = rcal.RCAL().fit(highway, expert, extra)
    q = est.decision_function(np.arange(729))
    assert q.shape == (729, 5)
    np.testing.assert_array_equal(est.predict(np.arange(729)), np.argmax(q, axis=1))
    np.testing.assert_array_equal(est.predict([3, 5]), est.policy_[[3, 5]])
    np.testing.assert_array_equal(est.model_.policy(highway), est.policy_)
    # it imitates the expert where it saw it
    assert (est.predict(expert.states) == expert.actions).mean() > 0.9
    rounds = []
    rcal.RCAL(rounds=4).fit(highway, expert, callback=rounds.append)
    assert [r["round"] for r in rounds] == [None, 0, 1, 2, 3]
    assert rounds[-1]["j_w"] < rounds[0]["j_w"]
    assert pickle.loads(pickle.dumps(est.model_)).to_json() == est.model_.to_json()


def test_bad_inputs_raise(highway, demos, tmp_path):
    expert, _ = demos
    with pytest.raises(ValueError, match=r"invalid parameter `lambda` = -1: must be a finite number >= 0"):
        rcal.RCAL(lambda_=-1).fit(highway, expert)
    with pytest.raises(ValueError, match="invalid parameter `rounds` = 0: must be at least 1"):
        rcal.RCAL(rounds=0).fit(highway, expert)
    with pytest.raises(ValueError, match="parameter `margin` = \"huge\""):
        rcal.RCAL(margin="huge").fit(highway, expert)
    with pytest.raises(ValueError, match="does not apply to learner `linear`"):
        rcal.RCAL(learner="linear", max_depth=3).fit(highway, expert)
    with pytest.raises(ValueError, match=r"transition 0: state 800 is out of range \(there are 729\)"):
        rcal.RCAL().fit(highway, ([800], [0], [1]))
    with pytest.raises(ValueError, match="the expert dataset D_E is empty"):
        rcal.RCAL().fit(highway, ([], [], []))
    with pytest.raises(ValueError, match="negative"):
        rcal.RCAL().fit(highway, ([-1], [0], [1]))
    with pytest.raises(ValueError, match="not fitted yet"):
        rcal.RCAL().predict([0])
    with pytest.raises(ValueError, match="state 729 is out of range"):
        rcal.RCAL().fit(highway, expert).predict([729])
    with pytest.raises(ValueError, match="rcal.TabularMDP"):
        rcal.RCAL().fit("highway", expert)
    with pytest.raises(OSError, match="No such file"):
        rcal.load(tmp_path / "none.json")
    with pytest.raises(ValueError, match="`seed`"):
        rcal.RCAL().fit(highway, expert, seed=-1)


def test_a_scikit_learn_classifier_is_the_weak_learner(highway, demos, tmp_path):
    expert, extra = demos
    seen = []

    class Spy(DecisionTreeClassifier):
        def fit(self, X, y, sample_weight=None):
            seen.append((X.shape, set(np.unique(y)), float(sample_weight.sum())))
            return super().fit(X, y, sample_weight=sample_weight)

    est = rcal.RCAL(rounds=5, learner=Spy(min_samples_split=10, random_state=0))
    est.fit(highway, expert, extra)
    assert est.n_rounds_ == 5 and len(seen) == 5
    # X = 4 state features + one-hot action; classifier targets -1, +1
    assert all(shape[1] == 4 + 5 and labels <= {-1.0, 1.0} for shape, labels, _ in seen)
    assert est.model_.python_learner
    # the booster got the estimator through rcal's registry, as its learner "python"
    params = json.loads(est.model_.parameters_json)
    assert params["learner"] == "python" and params["estimator"].startswith("Spy(")
    assert params["max_depth"] is None and params["rounds"] == 5
    assert set(np.unique(est.policy_)) <= set(range(5))
    with pytest.raises(ValueError, match="cannot be saved as JSON"):
        est.save(tmp_path / "m.json")
    # the same fit with rcal's model-table look-up and with a fresh predict per state agree
    fresh = est.model_.scores(rcal.TabularMDP(highway.to_scipy(), highway.rewards, 0.99,
                                              highway.state_features + 0.0))
    np.testing.assert_allclose(fresh, est.scores_)
    # regressors get the subgradient's values
    reg = rcal.RCAL(rounds=3, learner=DecisionTreeRegressor(max_depth=3)).fit(highway, expert)
    assert reg.n_rounds_ == 3
    idx = rcal.RCAL(rounds=3, learner=DecisionTreeClassifier(), action_encoding="ordinal")
    idx.fit(highway, expert)


def test_a_random_python_learner_is_seeded_by_fit(highway, demos):
    expert, _ = demos
    fit = lambda seed: rcal.RCAL(rounds=8, learner=DecisionTreeClassifier(max_features=2)).fit(
        highway, expert, seed=seed).scores_
    np.testing.assert_array_equal(fit(3), fit(3))
    assert not np.array_equal(fit(3), fit(4))
    # a random_state set by the user is left alone: the seed then changes nothing
    fixed = lambda seed: rcal.RCAL(rounds=8, learner=DecisionTreeClassifier(
        max_features=2, random_state=0)).fit(highway, expert, seed=seed).scores_
    np.testing.assert_array_equal(fixed(3), fixed(4))


def test_python_learner_errors(highway, demos):
    expert, _ = demos

    class Broken(DecisionTreeClassifier):
        def fit(self, X, y, sample_weight=None):
            raise RuntimeError("broken on purpose")

    class ZeroOne(DecisionTreeClassifier):
        def predict(self, X):
            return (super().predict(X) > 0).astype(float)

    with pytest.raises(RuntimeError, match="broken on purpose"):
        rcal.RCAL(learner=Broken()).fit(highway, expert)
    with pytest.raises(ValueError, match="must predict -1 or \\+1"):
        rcal.RCAL(learner=ZeroOne()).fit(highway, expert)
    with pytest.raises(ValueError, match="no `fit` method"):
        rcal.RCAL(learner=object()).fit(highway, expert)
    with pytest.raises(ValueError, match="pass the estimator itself as `learner=`"):
        rcal.RCAL(learner="python").fit(highway, expert)
    with pytest.raises(ValueError, match="does not apply to a Python learner"):
        rcal.RCAL(learner=DecisionTreeClassifier(), max_depth=3).fit(highway, expert)
    with pytest.raises(ValueError, match="action_encoding"):
        rcal.RCAL(action_encoding="index").fit(highway, expert)
    with pytest.raises(ValueError, match="action_encoding"):
        rcal.RCAL(learner=DecisionTreeClassifier(), action_encoding="binary").fit(highway, expert)
    with pytest.raises(ValueError, match="applies to rcal's own trees only"):
        rcal.RCAL(learner=DecisionTreeClassifier(), action_encoding="categorical").fit(
            highway, expert)


def test_rcal_tree_options_reach_rust(highway, demos):
    """The tree options of the Rust booster are keywords: they change the fit, and the saved
    model records them (the reproduction study's options among them)."""
    expert, extra = demos
    base = rcal.RCAL(rounds=5).fit(highway, expert, extra)
    for key, value in [("action_encoding", "onehot"), ("merge_points", True),
                       ("min_weight_fraction_leaf", 0.05)]:
        est = rcal.RCAL(rounds=5, **{key: value}).fit(highway, expert, extra)
        assert json.loads(est.model_.parameters_json)[key] == value
        assert not np.array_equal(est.scores_, base.scores_), key
    tree = rcal.ClassificationTree(merge_points=True, min_weight_fraction_leaf=0.1)
    params = json.loads(tree.fit(highway, expert).model_.parameters_json)
    assert params["merge_points"] is True and params["min_weight_fraction_leaf"] == 0.1


def test_sklearn_tree_matches_rcals_onehot_tree(highway):
    """DecisionTreeClassifier(min_samples_split=10) as the weak learner against rcal's own tree
    with the same input (``action_encoding="onehot"``: the state's features and one 0/1 column
    per action, the input the Python learner gets), over 20 Highway datasets of 5 expert
    trajectories of length 30: the two are the same CART algorithm (Gini, binary splits at
    midpoints, MATLAB's ``MinParentSize = 10``), so they may differ only where sklearn breaks a
    tie between equally good splits (it visits the features in a random order; on the Highway's
    integer features ties are common, and over 30 rounds they compound, so single datasets
    differ). The mean T agree within three standard errors of their paired difference."""
    ours, theirs = [], []
    for k in range(20):
        expert = rcal.sample(highway, "expert", 5, 30, seed=100 + k)
        mine = rcal.RCAL(action_encoding="onehot").fit(highway, expert)
        ours.append(rcal.criterion(highway, mine.policy_))
        sk = rcal.RCAL(learner=DecisionTreeClassifier(min_samples_split=10, random_state=k))
        theirs.append(rcal.criterion(highway, sk.fit(highway, expert).policy_))
    ours, theirs = np.array(ours), np.array(theirs)
    diff = theirs - ours
    se = diff.std(ddof=1) / np.sqrt(len(diff))
    assert abs(diff.mean()) <= 3 * se + 1e-12, (ours.mean(), theirs.mean(), se)
    # both learn: far better than the uniform random policy (T = 1.16 on the Highway)
    assert ours.mean() < 0.4 and theirs.mean() < 0.4


def test_every_public_function_and_method_has_a_docstring():
    missing = []
    for name in rcal.__all__:
        obj = getattr(rcal, name)
        if callable(obj):
            if not (obj.__doc__ or "").strip():
                missing.append(name)
            if isinstance(obj, type):
                for attr, member in vars(obj).items():
                    if not attr.startswith("_") and callable(member) and not (
                            getattr(member, "__doc__", "") or "").strip():
                        missing.append(f"{name}.{attr}")
    assert missing == []
