//! Tests of the exact solvers against closed forms, a dense direct solve and each other.

use approx::{abs_diff_eq, assert_abs_diff_eq, relative_eq};

use super::*;
use crate::mdp::{Duplicates, SparseMdpBuilder};

/// Two states, two actions: action 0 stays (reward 1 in state 1, 0 in state 0), action 1
/// switches (reward 0). Optimal: go to state 1 and stay. V(1) = 1 / (1 - g), V(0) = g V(1).
fn two_state(g: f64) -> SparseMdp {
    let mut b = SparseMdpBuilder::new(2, 2, g, Duplicates::Reject).unwrap();
    b.push(0.0, &[(0, 1.0)]).unwrap();
    b.push(0.0, &[(1, 1.0)]).unwrap();
    b.push(1.0, &[(1, 1.0)]).unwrap();
    b.push(0.0, &[(0, 1.0)]).unwrap();
    b.finish(None).unwrap()
}

#[test]
fn policy_iteration_matches_the_closed_form() {
    let g = 0.99;
    let sol = policy_iteration(&two_state(g), &PolicyIterationOptions::default()).unwrap();
    assert_eq!(sol.policy, vec![1, 0]);
    assert_abs_diff_eq!(sol.values[1], 100.0, epsilon = 1e-8);
    assert_abs_diff_eq!(sol.values[0], 99.0, epsilon = 1e-8);
    let vi = value_iteration(&two_state(g), &ValueIterationOptions::default()).unwrap();
    assert_eq!(vi.policy, sol.policy);
    assert_abs_diff_eq!(vi.values[1], 100.0, epsilon = 1e-8);
}

#[test]
fn stochastic_evaluation_matches_the_closed_form() {
    // two_state(g) under the uniform policy: from 0, stay (r 0) or switch (r 0); from 1,
    // stay (r 1) or switch (r 0). The chain is P = [[1/2, 1/2], [1/2, 1/2]], r = (0, 1/2).
    // v = r + g P v: v0 = g m, v1 = 1/2 + g m with m = (v0 + v1) / 2 = 1/4 + g m, so
    // m = 1 / (4 (1 - g)), v0 = g m, v1 = 1/2 + g m.
    let g = 0.9;
    let m = two_state(g);
    let v = evaluate_stochastic_policy(&m, &uniform_weights(&m), &Default::default()).unwrap();
    let mean = 1.0 / (4.0 * (1.0 - g));
    assert_abs_diff_eq!(v[0], g * mean, epsilon = 1e-9);
    assert_abs_diff_eq!(v[1], 0.5 + g * mean, epsilon = 1e-9);
    // a deterministic policy as weights gives evaluate_policy's values
    let w = vec![0.0, 1.0, 1.0, 0.0];
    let vs = evaluate_stochastic_policy(&m, &w, &Default::default()).unwrap();
    let vd = evaluate_policy(&m, &[1, 0], &Default::default()).unwrap();
    assert_abs_diff_eq!(vs.as_slice(), vd.as_slice(), epsilon = 1e-9);
    // bad weights are named
    let e = evaluate_stochastic_policy(&m, &[0.5, 0.5, 0.7, 0.3 + 0.1], &Default::default());
    assert!(e.unwrap_err().to_string().contains("state 1"));
    let e = evaluate_stochastic_policy(&m, &[1.5, -0.5, 1.0, 0.0], &Default::default());
    assert!(e.unwrap_err().to_string().contains("state 0, action 1"));
    assert!(evaluate_stochastic_policy(&m, &[1.0], &Default::default()).is_err());
}

#[test]
fn ties_break_low() {
    assert_eq!(argmax_lowest(&[1.0, 3.0, 3.0 + 1e-12, 2.0]), 1);
    assert_eq!(argmax_lowest(&[f64::NAN, 0.0, 0.0]), 1);
    // every action equal: action 0 everywhere, and policy iteration stops
    let mut b = SparseMdpBuilder::new(3, 4, 0.9, Duplicates::Reject).unwrap();
    for s in 0..3 {
        for _ in 0..4 {
            b.push(1.0, &[((s + 1) % 3, 1.0)]).unwrap();
        }
    }
    let sol = policy_iteration(&b.finish(None).unwrap(), &Default::default()).unwrap();
    assert_eq!(sol.policy, vec![0, 0, 0]);
    assert_abs_diff_eq!(sol.values.as_slice(), [10.0; 3].as_slice(), epsilon = 1e-8);
}

/// An MDP from `(reward, successors)` per pair, in pair order.
fn build(ns: usize, na: usize, g: f64, pairs: &[(f64, Vec<(usize, f64)>)]) -> SparseMdp {
    let mut b = SparseMdpBuilder::new(ns, na, g, Duplicates::Reject).unwrap();
    for (r, row) in pairs {
        b.push(*r, row).unwrap();
    }
    b.finish(None).unwrap()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

fn both_solvers(mdp: &SparseMdp) -> [Solution; 2] {
    [
        policy_iteration(mdp, &Default::default()).unwrap(),
        value_iteration(mdp, &Default::default()).unwrap(),
    ]
}

#[test]
fn chain_closed_form() {
    // States 0..n-1; action 0 stays, action 1 moves right (the last state stays); reward 1 in
    // the last state only, under either action. Moving right is optimal: V(s) =
    // g^(n-1-s) / (1 - g). In the last state both actions tie: action 0 by the tie rule.
    let (n, g) = (12, 0.9);
    let mut pairs = Vec::new();
    for s in 0..n {
        let r = if s == n - 1 { 1.0 } else { 0.0 };
        pairs.push((r, vec![(s, 1.0)]));
        pairs.push((r, vec![((s + 1).min(n - 1), 1.0)]));
    }
    let mdp = build(n, 2, g, &pairs);
    let mut expected_policy = vec![1; n];
    expected_policy[n - 1] = 0;
    for sol in both_solvers(&mdp) {
        assert_eq!(sol.policy, expected_policy);
        for (s, v) in sol.values.iter().enumerate() {
            let exact = g.powi((n - 1 - s) as i32) / (1.0 - g);
            assert!(
                abs_diff_eq!(*v, exact, epsilon = 1e-8),
                "state {s}: {v} vs {exact}"
            );
        }
    }
}

#[test]
fn two_state_loop_closed_form() {
    // 0 -> 1 -> 0 deterministically, one action. V(0) = (r0 + g r1) / (1 - g^2) and
    // symmetrically; with r0 = r1 = r, V = r / (1 - g).
    let g = 0.95;
    for (r0, r1) in [(2.0, 2.0), (1.0, -3.0)] {
        let mdp = build(2, 1, g, &[(r0, vec![(1, 1.0)]), (r1, vec![(0, 1.0)])]);
        let v = evaluate_policy(&mdp, &[0, 0], &Default::default()).unwrap();
        let v0 = (r0 + g * r1) / (1.0 - g * g);
        let v1 = (r1 + g * r0) / (1.0 - g * g);
        assert!(
            abs_diff_eq!(v[0], v0, epsilon = 1e-9) && abs_diff_eq!(v[1], v1, epsilon = 1e-9),
            "{v:?}"
        );
        if r0 == r1 {
            assert_abs_diff_eq!(v0, r0 / (1.0 - g), epsilon = 1e-12);
        }
    }
}

#[test]
fn stochastic_case_by_hand() {
    // State 1 is absorbing with reward 0: V(1) = 0. In state 0, action 0 earns 1 and stays with
    // probability 1/2 (else falls into state 1): Q(0, 0) = 1 / (1 - g/2) = 20/11 at g = 0.9;
    // action 1 earns 1.5 and falls: Q(0, 1) = 1.5 < 20/11. So policy (0, 0), V = (20/11, 0).
    // Raising action 1's reward to 2 > 20/11 flips the choice.
    let g = 0.9;
    for (r1, policy, v0) in [(1.5, 0, 20.0 / 11.0), (2.0, 1, 2.0)] {
        let mdp = build(
            2,
            2,
            g,
            &[
                (1.0, vec![(0, 0.5), (1, 0.5)]),
                (r1, vec![(1, 1.0)]),
                (0.0, vec![(1, 1.0)]),
                (0.0, vec![(1, 1.0)]),
            ],
        );
        for sol in both_solvers(&mdp) {
            assert_eq!(sol.policy, vec![policy, 0]);
            assert_abs_diff_eq!(sol.values.as_slice(), [v0, 0.0].as_slice(), epsilon = 1e-8);
        }
    }
}

#[test]
fn spec_example_by_hand() {
    // The example of mdp-format.md. V(2) = 1 / 0.01 = 100 (both actions tie: 0);
    // V(1) = max(0.99 V(2), 1 + 0.99 V(0)) = 99 with action 0;
    // V(0) = max(0.99 (V(0) + V(1)) / 2, 0.99 V(1)) = 98.01 with action 1
    // (check: 1 + 0.99 * 98.01 = 98.0299 < 99 and 0.99 * 98.505 = 97.51995 < 98.01).
    let mdp = build(
        3,
        2,
        0.99,
        &[
            (0.0, vec![(0, 0.5), (1, 0.5)]),
            (0.0, vec![(1, 1.0)]),
            (0.0, vec![(2, 1.0)]),
            (1.0, vec![(0, 1.0)]),
            (1.0, vec![(2, 1.0)]),
            (1.0, vec![(2, 1.0)]),
        ],
    );
    for sol in both_solvers(&mdp) {
        assert_eq!(sol.policy, vec![1, 0, 0]);
        assert!(
            max_diff(&sol.values, &[98.01, 99.0, 100.0]) < 1e-7,
            "{:?}",
            sol.values
        );
    }
}

#[test]
fn cycle_closed_form() {
    // A deterministic n-cycle s -> s+1 (eigenvalues of P on the unit circle, the hard case for
    // Krylov methods), reward r(s) = s: V(s) = sum_k g^k r(s + k mod n) / (1 - g^n).
    let (n, g) = (50, 0.99);
    let pairs: Vec<_> = (0..n)
        .map(|s| (s as f64, vec![((s + 1) % n, 1.0)]))
        .collect();
    let mdp = build(n, 1, g, &pairs);
    let v = evaluate_policy(&mdp, &vec![0; n], &Default::default()).unwrap();
    for (s, vs) in v.iter().enumerate() {
        let exact: f64 = (0..n)
            .map(|k| g.powi(k as i32) * ((s + k) % n) as f64)
            .sum::<f64>()
            / (1.0 - g.powi(n as i32));
        // tolerance 1e-10 relative to max |r| / (1 - g) = 4900
        assert!(
            abs_diff_eq!(*vs, exact, epsilon = 1e-10 * 4900.0),
            "state {s}: {vs} vs {exact}"
        );
    }
}

/// Solve the dense system `(I - g P_pi) v = r_pi` by Gaussian elimination with partial pivoting.
fn dense_values(mdp: &SparseMdp, policy: &[usize]) -> Vec<f64> {
    let n = mdp.num_states();
    let mut a = vec![vec![0.0; n + 1]; n];
    for s in 0..n {
        let (next, prob) = mdp.row(s, policy[s]);
        a[s][s] += 1.0;
        for (&t, &p) in next.iter().zip(prob) {
            a[s][t as usize] -= mdp.gamma() * p;
        }
        a[s][n] = mdp.reward(s, policy[s]);
    }
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap();
        a.swap(col, pivot);
        let pivot_row = a[col].clone();
        for row in a.iter_mut().skip(col + 1) {
            let f = row[col] / pivot_row[col];
            for (x, p) in row.iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
        }
    }
    let mut v = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * v[k]).sum();
        v[row] = (a[row][n] - s) / a[row][row];
    }
    v
}

use crate::mdp::Mdp;
use crate::mdp::random::random_sparse;

#[test]
fn gmres_matches_a_dense_direct_solve() {
    for (seed, g) in [(1, 0.5), (2, 0.99), (3, 0.999)] {
        let mdp = random_sparse(80, 3, 4, g, seed).unwrap();
        let policy: Vec<usize> = (0..80).map(|s| s % 3).collect();
        let dense = dense_values(&mdp, &policy);
        let v = evaluate_policy(&mdp, &policy, &Default::default()).unwrap();
        // rewards in [0, 1): the accuracy guarantee is 1e-10 * max(1, 1 / (1 - g)).
        let bound = 1e-10 / (1.0 - g);
        assert!(
            max_diff(&v, &dense) <= bound,
            "gamma {g}: {}",
            max_diff(&v, &dense)
        );
        // the warm start from the answer converges at once
        let mut warm = v.clone();
        let it = evaluate_policy_from(&mdp, &policy, &Default::default(), &mut warm).unwrap();
        assert_eq!(it, 0);
    }
}

#[test]
fn values_satisfy_the_bellman_equation_on_a_large_mdp() {
    // 20,000 states: the parallel product path. Residual checked independently with expect().
    let mdp = random_sparse(20_000, 3, 5, 0.99, 8).unwrap();
    let sol = policy_iteration(&mdp, &Default::default()).unwrap();
    let g = mdp.gamma();
    let mut worst_pi = 0.0f64;
    let mut worst_opt = 0.0f64;
    for s in 0..mdp.num_states() {
        let q = |a: usize| mdp.reward(s, a) + g * mdp.expect(mdp.pair(s, a), &sol.values);
        worst_pi = worst_pi.max((q(sol.policy[s]) - sol.values[s]).abs());
        let best = (0..3).map(q).fold(f64::NEG_INFINITY, f64::max);
        worst_opt = worst_opt.max((best - sol.values[s]).abs());
    }
    // evaluation residual <= 1e-10 * (1 / (1 - g)) * (1 - g) = 1e-10
    assert!(worst_pi <= 1e-10, "{worst_pi}");
    assert!(worst_opt <= 1e-10, "{worst_opt}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let mdp = random_sparse(20_000, 2, 3, 0.99, 3).unwrap();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| policy_iteration(&mdp, &Default::default()).unwrap())
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one.policy, three.policy);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&one.values), bits(&three.values));
}

#[test]
fn value_iteration_agrees_with_policy_iteration_on_random_mdps() {
    for seed in 0..6 {
        let g = [0.5, 0.9, 0.99][seed as usize % 3];
        let mdp = random_sparse(150, 4, 3, g, seed).unwrap();
        let [pi, vi] = both_solvers(&mdp);
        assert_eq!(pi.policy, vi.policy, "seed {seed}");
        // VI stops within 1e-9 of V*; PI's values are exact to 1e-10 * 1 / (1 - g)
        assert!(
            max_diff(&pi.values, &vi.values) < 1e-9 + 1e-10 / (1.0 - g),
            "seed {seed}"
        );
    }
}

#[test]
fn many_tied_actions_terminate_with_the_lowest() {
    // Every action a copy of the same random dynamics and reward: all Q(s, .) tie exactly, so
    // the policy is action 0 everywhere and policy iteration stops after one round.
    let base = random_sparse(300, 1, 4, 0.99, 5).unwrap();
    let na = 8;
    let mut b = SparseMdpBuilder::new(300, na, 0.99, Duplicates::Reject).unwrap();
    for s in 0..300 {
        let (next, prob) = base.row(s, 0);
        let row: Vec<(usize, f64)> = next
            .iter()
            .map(|&n| n as usize)
            .zip(prob.to_vec())
            .collect();
        for _ in 0..na {
            b.push(base.reward(s, 0), &row).unwrap();
        }
    }
    let mdp = b.finish(None).unwrap();
    let [pi, vi] = both_solvers(&mdp);
    assert_eq!(pi.policy, vec![0; 300]);
    assert_eq!(vi.policy, vec![0; 300]);
    assert!(pi.iterations <= 2, "{}", pi.iterations);
    // ties within 1e-9 relative also go low: shift action 5's reward up by 1e-12
    let mut rewards = mdp.rewards().to_vec();
    rewards
        .iter_mut()
        .skip(5)
        .step_by(na)
        .for_each(|r| *r += 1e-12);
    let sol = policy_iteration(&mdp.with_rewards(rewards).unwrap(), &Default::default()).unwrap();
    assert_eq!(sol.policy, vec![0; 300]);
}

#[test]
fn bad_policies_and_options_are_errors() {
    let mdp = two_state(0.9);
    let o = EvaluationOptions::default();
    let e = evaluate_policy(&mdp, &[0], &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid policy: 1 actions given for 2 states"
    );
    let e = evaluate_policy(&mdp, &[0, 2], &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid policy: state 1: action 2 is out of range (num_actions = 2)"
    );
    let e = evaluate_policy_from(&mdp, &[0, 0], &o, &mut [0.0; 3]).unwrap_err();
    assert!(matches!(e, SolveError::Param(_)), "{e}");
    for bad in [
        EvaluationOptions {
            tolerance: f64::NAN,
            ..o
        },
        EvaluationOptions { restart: 0, ..o },
        EvaluationOptions { restart: 1001, ..o },
        EvaluationOptions {
            max_iterations: 0,
            ..o
        },
    ] {
        assert!(matches!(
            evaluate_policy(&mdp, &[0, 0], &bad),
            Err(SolveError::Param(_))
        ));
    }
    let e = value_iteration(
        &mdp,
        &ValueIterationOptions {
            tolerance: -1.0,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("tolerance"), "{e}");
}

#[test]
fn iteration_caps_are_errors_not_wrong_answers() {
    let mdp = random_sparse(200, 3, 3, 0.99, 2).unwrap();
    let tight = EvaluationOptions {
        max_iterations: 2,
        ..Default::default()
    };
    assert!(matches!(
        evaluate_policy(&mdp, &[0; 200], &tight),
        Err(SolveError::Evaluation { .. })
    ));
    let vi = ValueIterationOptions {
        max_iterations: 3,
        ..Default::default()
    };
    // The contraction bound knows 3 sweeps cannot reach 1e-9: refused before sweeping.
    assert!(matches!(
        value_iteration(&mdp, &vi),
        Err(SolveError::TooSlow { cap: 3, .. })
    ));
    let pi = PolicyIterationOptions {
        max_iterations: 1,
        ..Default::default()
    };
    assert!(matches!(
        policy_iteration(&mdp, &pi),
        Err(SolveError::NotConverged { .. })
    ));
}

#[test]
fn q_and_greedy_from_values() {
    // Q(s, a) = R(s, a) + g sum P V: for the two-state MDP with V = (1, 2) and g = 0.9:
    // Q(0, 0) = 0 + 0.9 * 1, Q(0, 1) = 0 + 0.9 * 2, Q(1, 0) = 1 + 0.9 * 2, Q(1, 1) = 0.9 * 1.
    let mdp = two_state(0.9);
    let q = q_from_v(&mdp, &[1.0, 2.0]);
    assert!(max_diff(&q, &[0.9, 1.8, 2.8, 0.9]) < 1e-15);
    assert_eq!(greedy(&mdp, &[1.0, 2.0]), vec![1, 0]);
}

/// The scale the issue asks for: 10^5 states x 10 actions x 10 successors at gamma 0.99, by
/// policy iteration, with no dense matrix. `cargo test --release -- --ignored large`.
#[test]
#[ignore = "heavy: 10^7 transitions"]
fn large_garnet_solves() {
    let mdp = random_sparse(100_000, 10, 10, 0.99, 1).unwrap();
    let sol = policy_iteration(&mdp, &Default::default()).unwrap();
    let q = q_from_v(&mdp, &sol.values);
    let worst = q
        .chunks(10)
        .zip(&sol.values)
        .map(|(row, v)| (row.iter().copied().fold(f64::NEG_INFINITY, f64::max) - v).abs())
        .fold(0.0f64, f64::max);
    assert!(worst <= 1e-10, "Bellman residual {worst}");
}

#[test]
fn rewards_too_large_for_f64_are_errors() {
    // |V| <= 1e306 / (1 - 0.99) = 1e308: too close to f64::MAX for sums of values.
    let mdp = build(
        2,
        1,
        0.99,
        &[(1e306, vec![(1, 1.0)]), (0.0, vec![(0, 1.0)])],
    );
    for e in [
        policy_iteration(&mdp, &Default::default()).unwrap_err(),
        value_iteration(&mdp, &Default::default()).unwrap_err(),
        evaluate_policy(&mdp, &[0, 0], &Default::default()).unwrap_err(),
    ] {
        assert!(matches!(e, SolveError::Overflow { .. }), "{e}");
    }
    // 1e290 is fine
    let mdp = build(
        2,
        1,
        0.99,
        &[(1e290, vec![(1, 1.0)]), (0.0, vec![(0, 1.0)])],
    );
    let v = evaluate_policy(&mdp, &[0, 0], &Default::default()).unwrap();
    // V(0) = r / (1 - g^2), V(1) = g r / (1 - g^2)
    assert!(
        relative_eq!(v[0], 1e290 / (1.0 - 0.99f64 * 0.99), max_relative = 1e-9),
        "{v:?}"
    );
}

#[test]
fn value_iteration_sweep_bound_is_the_contraction_bound() {
    // One state, reward 1, gamma 0.5: threshold = tol (1 - g) / (2 g) = tol / 2, and
    // 0.5^k <= tol / 2 at k = ceil(log2(2 / tol)); tol = 1e-3: ceil(10.97) = 11, plus 1.
    let mut b =
        crate::mdp::SparseMdpBuilder::new(1, 1, 0.5, crate::mdp::Duplicates::Reject).unwrap();
    b.push(1.0, &[(0, 1.0)]).unwrap();
    let mdp = b.finish(None).unwrap();
    assert_eq!(value_iteration_sweeps(&mdp, 1e-3), 12.0);
    // And it is enough: value iteration converges within it.
    let vi = ValueIterationOptions {
        tolerance: 1e-3,
        max_iterations: 12,
    };
    let s = value_iteration(&mdp, &vi).unwrap();
    assert!(s.iterations <= 12, "{} iterations", s.iterations);
    assert_abs_diff_eq!(s.values[0], 2.0, epsilon = 1e-3);
}

#[test]
fn a_common_offset_never_ties_a_suboptimal_action() {
    // algorithms.md: R = [[1e9, 1e9 + 1]] must give action 1, whatever gamma.
    for gamma in [0.0, 0.5, 0.9, 0.99] {
        let mut b =
            crate::mdp::SparseMdpBuilder::new(1, 2, gamma, crate::mdp::Duplicates::Reject).unwrap();
        b.push(1e9, &[(0, 1.0)]).unwrap();
        b.push(1e9 + 1.0, &[(0, 1.0)]).unwrap();
        let mdp = b.finish(None).unwrap();
        let pi = policy_iteration(&mdp, &PolicyIterationOptions::default()).unwrap();
        assert_eq!(pi.policy, vec![1], "gamma {gamma}");
        assert_eq!(greedy(&mdp, &pi.values), vec![1], "gamma {gamma}");
        // The spread of the values is 1 / (1 - gamma), far below their size.
        assert_abs_diff_eq!(tie_scale(&mdp), 1.0 / (1.0 - gamma), epsilon = 1e-6);
    }
    // Where the rewards include 0 (the paper's MDPs), the rule is the Highway spec's exactly.
    let row = [100.0, 100.0 - 5e-8, 90.0];
    assert_eq!(argmax_lowest_scaled(&row, 1000.0), argmax_lowest(&row));
    assert_eq!(argmax_lowest(&row), 0);
    assert_eq!(argmax_lowest_scaled(&row, 1.0), 0);
    assert_eq!(argmax_lowest_scaled(&[100.0 - 5e-8, 100.0], 1.0), 1);
}
