"""MDPs: construction and validation, files, solving, sampling, the criterion."""

import pickle

import numpy as np
import pytest
import scipy.sparse as sp

import rcal
from conftest import read_jsonl


def two_state():
    """State 1 is absorbing with reward 1; in state 0, action 0 goes to 1, action 1 stays."""
    t = np.zeros((2, 2, 2))
    t[0, 0, 1] = 1.0
    t[0, 1, 0] = 1.0
    t[1, :, 1] = 1.0
    r = np.array([[0.0, 0.0], [1.0, 1.0]])
    return t, r


def test_two_state_mdp_solves_to_its_closed_form():
    t, r = two_state()
    mdp = rcal.TabularMDP(t, r, 0.9)
    values, policy = mdp.solve()
    # V(1) = 1 / (1 - 0.9) = 10, V(0) = 0.9 * V(1) = 9 (action 0)
    np.testing.assert_allclose(values, [9.0, 10.0], rtol=1e-9)
    assert policy.tolist() == [0, 0] and policy.dtype == np.int64
    vi_values, vi_policy = mdp.solve(method="vi")
    np.testing.assert_allclose(vi_values, values, atol=1e-6)
    assert vi_policy.tolist() == [0, 0]
    # staying in state 0 forever is worth 0 there
    np.testing.assert_allclose(mdp.evaluate([1, 0]), [0.0, 10.0], atol=1e-9)
    # T = (mean V* - mean V^pi) / mean V* = (9.5 - 5) / 9.5
    assert rcal.criterion(mdp, [1, 0]) == pytest.approx(4.5 / 9.5, rel=1e-12)
    assert rcal.criterion(mdp, policy) == 0.0


def test_dense_and_sparse_inputs_give_the_same_mdp():
    t, r = two_state()
    dense = rcal.TabularMDP(t, r, 0.9, state_features=[[0.5, 1.0], [2.0, 3.0]])
    csr = rcal.TabularMDP(sp.csr_matrix(t.reshape(4, 2)), r, 0.9,
                          state_features=[[0.5, 1.0], [2.0, 3.0]])
    coo = rcal.TabularMDP(sp.coo_matrix(t.reshape(4, 2)), r, 0.9,
                          state_features=[[0.5, 1.0], [2.0, 3.0]])
    assert dense == csr == coo
    np.testing.assert_array_equal(dense.to_dense(), t)
    np.testing.assert_array_equal(dense.to_scipy().toarray(), t.reshape(4, 2))
    np.testing.assert_array_equal(dense.rewards, r)
    np.testing.assert_array_equal(dense.state_features, [[0.5, 1.0], [2.0, 3.0]])
    assert (dense.num_states, dense.num_actions, dense.gamma, dense.num_transitions) == (2, 2, 0.9, 4)
    # the default features are the state index
    np.testing.assert_array_equal(rcal.TabularMDP(t, r, 0.9).state_features, [[0.0], [1.0]])


def test_highway_round_trips_through_scipy_and_matches_the_command(highway, run_rcal, tmp_path):
    again = rcal.TabularMDP(highway.to_scipy(), highway.rewards, highway.gamma,
                            highway.state_features)
    assert again == highway
    run_rcal("env", "export", "highway", "-o", tmp_path / "h.json")
    assert (tmp_path / "h.json").read_text() == highway.to_json()
    highway.save(tmp_path / "mine.json")
    assert (tmp_path / "mine.json").read_bytes() == (tmp_path / "h.json").read_bytes()
    assert rcal.TabularMDP.load(tmp_path / "h.json") == highway
    assert pickle.loads(pickle.dumps(highway)) == highway


def test_garnet_is_the_commands_garnet(run_rcal, tmp_path):
    run_rcal("env", "export", "garnet", "--seed", 7, "--actions", 3, "-o", tmp_path / "g.json")
    g = rcal.Garnet(7, actions=3)
    assert g.to_json() == (tmp_path / "g.json").read_text()
    assert g.num_actions == 3
    assert rcal.Garnet(7, actions=3) == g and rcal.Garnet(8, actions=3) != g
    fixed = rcal.Garnet(3, dims=2, sizes=[4, 5], actions=3, branching=2, gamma=0.9)
    assert (fixed.num_states, fixed.num_actions, fixed.gamma) == (20, 3, 0.9)
    assert fixed.num_transitions <= 20 * 3 * 2
    with pytest.raises(ValueError, match="`actions` = 1"):
        rcal.Garnet(3, actions=1)


def write_mdp_file(path, t, r, gamma):
    s, a, _ = t.shape
    trans = [[[[int(n), float(t[i, j, n])] for n in np.flatnonzero(t[i, j])] for j in range(a)]
             for i in range(s)]
    import json
    path.write_text(json.dumps({"format": "rcal-mdp/1", "num_states": s, "num_actions": a,
                                "gamma": gamma, "rewards": r.tolist(), "transitions": trans}))


@pytest.mark.parametrize("case", ["sum", "negative", "reward", "gamma", "rewards-rows",
                                  "rewards-cols"])
def test_invalid_arrays_are_refused_with_the_file_formats_message(case, tmp_path):
    t, r = two_state()
    gamma = 0.9
    if case == "sum":
        t[1, 1, 1] = 0.5
    elif case == "negative":
        t[0, 1, 0] = -1.0
        t[0, 1, 1] = 2.0
    elif case == "reward":
        r[1, 0] = np.inf
    elif case == "gamma":
        gamma = 1.0
    elif case == "rewards-rows":
        r = r[:1]
    elif case == "rewards-cols":
        r = r[:, :1]
    with pytest.raises(ValueError) as from_arrays:
        rcal.TabularMDP(t, r, gamma)
    if case == "reward":
        r = r.astype(object)
        r[1, 0] = 1e400  # JSON's overflow to infinity
    if case not in ("reward",):
        write_mdp_file(tmp_path / "m.json", t, r, gamma)
        with pytest.raises(ValueError) as from_file:
            rcal.TabularMDP.load(tmp_path / "m.json")
        assert str(from_file.value) == f"{tmp_path / 'm.json'}: {from_arrays.value}"
    assert "\n" not in str(from_arrays.value)


def test_messages_name_what_is_wrong():
    t, r = two_state()
    cases = [
        ((t * 0.5, r, 0.9), "state 0, action 0: transition probabilities sum to 0.5, not 1"),
        ((t, r[:1], 0.9), "`rewards` has 1 entries, expected num_states = 2"),
        ((t, r, 1.0), "`gamma` = 1: must be in [0, 1)"),
        ((t[:, :, :1], r, 0.9), "state 0: `transitions[0][0]` has 1 entries, expected num_states = 2"),
    ]
    for args, message in cases:
        with pytest.raises(ValueError, match=None) as e:
            rcal.TabularMDP(*args)
        assert message in str(e.value)
    dup = sp.csr_matrix((np.array([0.5, 0.5, 1, 1, 1]), np.array([1, 1, 0, 1, 1]),
                         np.array([0, 2, 3, 4, 5])), shape=(4, 2))
    with pytest.raises(ValueError, match="state 0, action 0: successor 1 is listed more than once"):
        rcal.TabularMDP(dup, r, 0.9)
    with pytest.raises(ValueError, match="must have shape"):
        rcal.TabularMDP(sp.csr_matrix(np.full((5, 2), 0.5)), r, 0.9)
    with pytest.raises(ValueError, match="`state_features` has 3 entries, expected num_states = 2"):
        rcal.TabularMDP(t, r, 0.9, state_features=np.zeros((3, 1)))
    with pytest.raises(ValueError, match=r"state_features\[1\]\[0\] = NaN is not finite"):
        rcal.TabularMDP(t, r, 0.9, state_features=[[0.0], [np.nan]])
    with pytest.raises(OSError, match="No such file"):
        rcal.TabularMDP.load("/nonexistent/m.json")
    with pytest.raises(ValueError, match="out of range"):
        rcal.criterion(rcal.TabularMDP(t, r, 0.9), [0, 2])
    with pytest.raises(ValueError, match="one action per state"):
        rcal.criterion(rcal.TabularMDP(t, r, 0.9), [0])


@pytest.mark.parametrize("policy", ["expert", "uniform"])
def test_sampling_draws_what_rcal_demos_draws(highway, run_rcal, tmp_path, policy):
    run_rcal("demos", "--env", "highway", "--policy", "random" if policy == "uniform" else policy,
             "--trajectories", 4, "--length", 7, "--seed", 11, "-o", tmp_path / "d.jsonl")
    theirs = read_jsonl(tmp_path / "d.jsonl")
    mine = rcal.sample(highway, policy, n_trajectories=4, length=7, seed=11)
    for name in ("states", "actions", "next_states", "trajectory", "step"):
        np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name), err_msg=name)
    states, actions, next_states = mine
    assert len(mine) == 28 and mine.num_trajectories == 4
    np.testing.assert_array_equal(states[1:7], next_states[:6])  # trajectories chain


def test_sampled_transitions_follow_the_policy_and_the_dynamics(highway):
    _, expert = highway.solve()
    tr = rcal.sample(highway, expert, 20, 10, seed=3)
    np.testing.assert_array_equal(tr.actions, expert[tr.states])
    dense = highway.to_scipy()
    probs = np.asarray(dense[tr.states * highway.num_actions + tr.actions,
                             tr.next_states]).ravel()
    assert (probs > 0).all()
    # a different seed draws different trajectories
    assert not np.array_equal(rcal.sample(highway, expert, 20, 10, seed=4).states, tr.states)


def test_a_triple_chains_into_trajectories():
    states = np.array([0, 1, 2, 5, 6, 9])
    next_states = np.array([1, 2, 3, 6, 7, 9])
    t = rcal.Transitions(states, np.zeros(6, dtype=np.int64), next_states)
    assert t.trajectory.tolist() == [0, 0, 0, 1, 1, 2]
    assert t.step.tolist() == [0, 1, 2, 0, 1, 0]
    t4 = rcal.Transitions(states, np.zeros(6, dtype=np.int64), next_states, [4, 4, 4, 4, 4, 4])
    assert t4.step.tolist() == [0, 1, 2, 3, 4, 5]
    with pytest.raises(ValueError, match="integers"):
        rcal.Transitions([0.5], [0], [1])
