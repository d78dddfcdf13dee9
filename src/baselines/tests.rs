//! Tests of the baselines against independent values: closed forms, exact solvers, finite
//! differences.

use approx::{abs_diff_eq, assert_abs_diff_eq, assert_relative_eq};
use ndarray::Array2;
use rand::Rng;

use super::*;
use crate::data::{Demonstrations, Transition, sample_trajectories};
use crate::mdp::Task;
use crate::mdp::{Duplicates, SparseMdp, SparseMdpBuilder};
use crate::model::Apprentice;
use crate::policy::UniformPolicy;
use crate::rng::seeded;
use crate::solve::{self, EvaluationOptions, PolicyIterationOptions};

/// Two states, two actions: action 0 stays, action 1 switches; `R(1, .) = 1`, `R(0, .) = 0`.
fn two_state(gamma: f64) -> SparseMdp {
    let mut b = SparseMdpBuilder::new(2, 2, gamma, Duplicates::Reject).unwrap();
    b.push(0.0, &[(0, 1.0)]).unwrap();
    b.push(0.0, &[(1, 1.0)]).unwrap();
    b.push(1.0, &[(1, 1.0)]).unwrap();
    b.push(1.0, &[(0, 1.0)]).unwrap();
    b.finish(None).unwrap()
}

/// A random MDP whose probabilities are multiples of 1/4 (so data can hold exact frequencies),
/// with 2-d grid coordinates as state features.
pub(crate) fn quarter_mdp(
    num_states: usize,
    num_actions: usize,
    gamma: f64,
    seed: u64,
) -> SparseMdp {
    let mut rng = seeded(seed);
    let mut b = SparseMdpBuilder::new(num_states, num_actions, gamma, Duplicates::Merge).unwrap();
    for _ in 0..num_states * num_actions {
        let r: f64 = rng.random_range(-1.0..1.0);
        let succ: Vec<(usize, f64)> = (0..4)
            .map(|_| (rng.random_range(0..num_states), 0.25))
            .collect();
        b.push(r, &succ).unwrap();
    }
    let side = (num_states as f64).sqrt().ceil() as usize;
    let f = Array2::from_shape_fn((num_states, 2), |(s, k)| {
        if k == 0 {
            (s % side) as f64
        } else {
            (s / side) as f64
        }
    });
    b.finish(Some(f)).unwrap()
}

/// Every `(s, a)` with each successor listed in proportion to its probability (in quarters).
fn exact_samples(mdp: &SparseMdp, reward: &[f64]) -> Vec<Sample> {
    let mut out = Vec::new();
    for s in 0..mdp.num_states() {
        for a in 0..mdp.num_actions() {
            let (next, prob) = mdp.row(s, a);
            for (&n, &p) in next.iter().zip(prob) {
                for _ in 0..(p * 4.0).round() as usize {
                    out.push(Sample {
                        state: s,
                        action: a,
                        next_state: n as usize,
                        reward: reward[mdp.pair(s, a)],
                    });
                }
            }
        }
    }
    out
}

fn one_hot(mdp: &SparseMdp) -> OneHotPairs {
    OneHotPairs {
        num_states: mdp.num_states(),
        num_actions: mdp.num_actions(),
    }
}

fn exact_lspi(iterations: usize, solver: LinearSolver) -> Lspi {
    Lspi {
        ridge: 1e-10,
        tolerance: 1e-9,
        max_iterations: iterations,
        solver,
    }
}

/// `Q^pi` by exact (GMRES) policy evaluation.
fn q_of(mdp: &SparseMdp, policy: &[usize]) -> Vec<f64> {
    let v = solve::evaluate_policy(mdp, policy, &EvaluationOptions::default()).unwrap();
    solve::q_from_v(mdp, &v)
}

#[test]
fn lstdq_matches_the_closed_form_of_a_two_state_chain() {
    // One LSPI iteration from w = 0 evaluates "action 0 everywhere" (the tie rule): stay.
    // Q(1, 0) = 1 / (1 - g); Q(0, 0) = 0; Q(0, 1) = g Q(1, 0); Q(1, 1) = 1 + g Q(0, 0) = 1.
    let g = 0.9;
    let mdp = two_state(g);
    let samples = exact_samples(&mdp, mdp.rewards());
    let sol = exact_lspi(1, LinearSolver::Auto)
        .solve(&one_hot(&mdp), mdp.features().view(), 2, g, &samples)
        .unwrap();
    let expected = [0.0, g / (1.0 - g), 1.0 / (1.0 - g), 1.0];
    assert_abs_diff_eq!(sol.weights.as_slice(), expected.as_slice(), epsilon = 1e-6);
    // LSPI then improves to the optimal policy (switch in 0, stay in 1):
    // Q*(1, 0) = 1 / (1 - g) = 10, Q*(0, 1) = g * 10 = 9, Q*(0, 0) = g * 9, Q*(1, 1) = 1 + g * 9.
    let sol = exact_lspi(50, LinearSolver::Auto)
        .solve(&one_hot(&mdp), mdp.features().view(), 2, g, &samples)
        .unwrap();
    assert!(sol.converged);
    let expected = [8.1, 9.0, 10.0, 9.1];
    assert_abs_diff_eq!(sol.weights.as_slice(), expected.as_slice(), epsilon = 1e-6);
}

#[test]
fn lstdq_equals_q_pi_on_exact_data_dense_and_sparse() {
    // 70 states x 4 actions = 280 one-hot features: above the dense threshold, so `Auto` goes
    // sparse; both must give Q of "action 0 everywhere" from exact data.
    let mdp = quarter_mdp(70, 4, 0.9, 3);
    let samples = exact_samples(&mdp, mdp.rewards());
    let q = q_of(&mdp, &vec![0; 70]);
    for solver in [
        LinearSolver::Dense,
        LinearSolver::Sparse,
        LinearSolver::Auto,
    ] {
        let sol = exact_lspi(1, solver)
            .solve(&one_hot(&mdp), mdp.features().view(), 4, 0.9, &samples)
            .unwrap();
        let err = sol
            .weights
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-6, "{solver:?}: {err}");
    }
}

#[test]
fn lspi_on_exact_data_is_policy_iteration() {
    // With exact data and one-hot features each LSTDQ solve is an exact policy evaluation, so
    // LSPI follows policy iteration to the optimal policy and Q*.
    let mdp = quarter_mdp(30, 3, 0.9, 11);
    let samples = exact_samples(&mdp, mdp.rewards());
    let sol = exact_lspi(50, LinearSolver::Auto)
        .solve(&one_hot(&mdp), mdp.features().view(), 3, 0.9, &samples)
        .unwrap();
    assert!(sol.converged);
    let star = solve::policy_iteration(&mdp, &PolicyIterationOptions::default()).unwrap();
    let q_star = solve::q_from_v(&mdp, &star.values);
    let err = sol
        .weights
        .iter()
        .zip(&q_star)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-6, "{err}");
    assert_eq!(solve::greedy_from_q(&sol.weights, 3), star.policy);
}

#[test]
fn ridge_shrinks_and_a_failed_solve_is_an_error() {
    let g = 0.9;
    let mdp = two_state(g);
    // only pairs (0, 0) and (1, 0) sampled
    let samples: Vec<Sample> = exact_samples(&mdp, mdp.rewards())
        .into_iter()
        .filter(|s| s.action == 0)
        .collect();
    // ridge 0: the unsampled features make A singular
    let singular = Lspi {
        ridge: 0.0,
        ..Lspi::default()
    };
    let e = singular
        .solve(&one_hot(&mdp), mdp.features().view(), 2, g, &samples)
        .unwrap_err();
    assert!(e.to_string().contains("singular"), "{e}");
    // ridge 0.1: unsampled weights are exactly 0; (1, 0), sampled 4 times with reward 1 and
    // next pair (1, 0), solves (4 (1 - g) + 0.1) w = 4
    let sol = Lspi::default()
        .solve(&one_hot(&mdp), mdp.features().view(), 2, g, &samples)
        .unwrap();
    assert_eq!(sol.weights[1], 0.0);
    assert_eq!(sol.weights[3], 0.0);
    assert_abs_diff_eq!(
        sol.weights[2],
        4.0 / (4.0 * (1.0 - g) + 0.1),
        epsilon = 1e-12
    );
    // bad inputs are errors
    let bad = vec![Sample {
        reward: f64::NAN,
        ..samples[0]
    }];
    assert!(
        Lspi::default()
            .solve(&one_hot(&mdp), mdp.features().view(), 2, g, &bad)
            .is_err()
    );
    let bad = vec![Sample {
        action: 2,
        ..samples[0]
    }];
    assert!(
        Lspi::default()
            .solve(&one_hot(&mdp), mdp.features().view(), 2, g, &bad)
            .is_err()
    );
    assert!(
        Lspi::default()
            .solve(&one_hot(&mdp), mdp.features().view(), 2, g, &[])
            .is_err()
    );
}

#[test]
fn gaussian_lspi_agrees_dense_and_sparse() {
    let mdp = quarter_mdp(144, 2, 0.9, 5);
    let samples = exact_samples(&mdp, mdp.rewards());
    let transitions: Vec<Transition> = samples
        .iter()
        .enumerate()
        .map(|(i, s)| Transition {
            trajectory: i,
            step: 0,
            state: s.state,
            action: s.action,
            next_state: s.next_state,
        })
        .collect();
    let demos = Demonstrations::new(transitions, vec![]).unwrap();
    let phi = ald_pairs(mdp.features().view(), 2, &demos, &AldParams::default()).unwrap();
    assert!(phi.dim() > DENSE_MAX_SMALL_FOR_TEST, "{}", phi.dim());
    let run = |solver| {
        Lspi {
            solver,
            ..Lspi::default()
        }
        .solve(&phi, mdp.features().view(), 2, 0.9, &samples)
        .unwrap()
    };
    let (d, s) = (run(LinearSolver::Dense), run(LinearSolver::Sparse));
    assert_eq!(d.iterations, s.iterations);
    let err = d
        .weights
        .iter()
        .zip(&s.weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-8, "{err}");
}

const DENSE_MAX_SMALL_FOR_TEST: usize = lspi::DENSE_MAX_SMALL;

/// A 3-state chain 0 -> 1 -> 2 -> 0 (action 0) or stay (action 1), one-hot states.
pub(crate) fn chain3(gamma: f64) -> SparseMdp {
    let mut b = SparseMdpBuilder::new(3, 2, gamma, Duplicates::Reject).unwrap();
    for s in 0..3 {
        b.push(0.0, &[((s + 1) % 3, 1.0)]).unwrap();
        b.push(0.0, &[(s, 1.0)]).unwrap();
    }
    b.finish(None).unwrap()
}

pub(crate) fn t(
    trajectory: usize,
    step: usize,
    state: usize,
    action: usize,
    next: usize,
) -> Transition {
    Transition {
        trajectory,
        step,
        state,
        action,
        next_state: next,
    }
}

#[test]
fn scirl_feature_expectations_by_monte_carlo() {
    let g = 0.5;
    let mdp = chain3(g);
    let task = Task::new(&mdp);
    // trajectory 0: 0 -> 1 -> 2 (action 0); trajectory 1 (given out of order): 1 -> 2
    let expert = vec![
        t(0, 0, 0, 0, 1),
        t(0, 1, 1, 0, 2),
        t(1, 1, 2, 0, 0),
        t(0, 2, 2, 0, 0),
        t(1, 0, 1, 0, 2),
    ];
    let p = ScirlProblem::new(&OneHotStates { num_states: 3 }, &task, &expert).unwrap();
    let mu: Vec<_> = p
        .expectations()
        .map(|(s, a, m)| (s, a, m.to_vec()))
        .collect();
    // mu(0, 0) = e0 + g e1 + g^2 e2
    // mu(1, 0) = average of (e1 + g e2) [traj 0] and (e1 + g e2) [traj 1]
    // mu(2, 0) = average of e2 [traj 0, last] and e2 [traj 1, last]
    let find = |s: usize| mu.iter().find(|r| r.0 == s).unwrap().2.clone();
    assert_eq!(find(0), vec![(0, 1.0), (1, 0.5), (2, 0.25)]);
    assert_eq!(find(1), vec![(1, 1.0), (2, 0.5)]);
    assert_eq!(find(2), vec![(2, 1.0)]);
    // at theta = 0 every row pays the unit margin: J = 1
    assert_eq!(p.objective(&[0.0; 3]), 1.0);
    // J(theta) = 1/5 sum_i max(0, 1 - (1 - g) theta . mu_i): with theta = (4, 0, 0) row
    // (0, 0) pays max(0, 1 - 0.5 * 4) = 0, the others 1 each: J = 4/5
    assert_abs_diff_eq!(p.objective(&[4.0, 0.0, 0.0]), 0.8, epsilon = 1e-12);
}

#[test]
fn scirl_subgradient_matches_finite_differences() {
    let mdp = quarter_mdp(25, 3, 0.9, 8);
    let task = Task::new(&mdp);
    let expert = sample_trajectories(
        &mdp,
        &UniformPolicy { num_actions: 3 },
        4,
        12,
        0,
        &mut seeded(2),
    );
    let p = ScirlProblem::new(&OneHotStates { num_states: 25 }, &task, &expert).unwrap();
    let mut rng = seeded(6);
    let theta: Vec<f64> = (0..25).map(|_| rng.random_range(-3.0..3.0)).collect();
    let (_, g) = p.subgradient(&theta);
    let h = 1e-6;
    for i in 0..25 {
        let mut up = theta.clone();
        up[i] += h;
        let mut down = theta.clone();
        down[i] -= h;
        let fd = (p.objective(&up) - p.objective(&down)) / (2.0 * h);
        assert!(
            abs_diff_eq!(fd, g[i], epsilon = 1e-6),
            "{i}: {fd} vs {}",
            g[i]
        );
    }
    // the returned iterate is never worse than theta = 0
    let (theta, j) = p.minimise(40, 3.0);
    assert!(j <= 1.0, "{j}");
    assert_abs_diff_eq!(p.objective(&theta), j, epsilon = 1e-12);
}

#[test]
fn relative_entropy_gradient_matches_finite_differences_of_the_dual() {
    let mdp = quarter_mdp(20, 3, 0.9, 4);
    let task = Task::new(&mdp);
    let mut rng = seeded(10);
    let expert = sample_trajectories(&mdp, &UniformPolicy { num_actions: 3 }, 3, 8, 0, &mut rng);
    let extra = sample_trajectories(
        &mdp,
        &UniformPolicy { num_actions: 3 },
        10,
        6,
        100,
        &mut rng,
    );
    let demos = Demonstrations::new(expert, extra).unwrap();
    let phi = ald_pairs(mdp.features().view(), 3, &demos, &AldParams::default()).unwrap();
    let p = RelativeEntropyProblem::new(&phi, &task, &demos, 0.05).unwrap();
    assert_eq!(p.num_samples(), 13);
    let d = p.dim();
    // theta with no zero coordinate: the dual is differentiable there
    let theta: Vec<f64> = (0..d)
        .map(|_| {
            let v: f64 = rng.random_range(0.1..1.0);
            if rng.random_bool(0.5) { v } else { -v }
        })
        .collect();
    let g = p.gradient(&theta);
    let h = 1e-6;
    for i in 0..d {
        let mut up = theta.clone();
        up[i] += h;
        let mut down = theta.clone();
        down[i] -= h;
        let fd = (p.dual(&up) - p.dual(&down)) / (2.0 * h);
        assert!(
            abs_diff_eq!(fd, g[i], epsilon = 1e-6),
            "{i}: {fd} vs {}",
            g[i]
        );
    }
    // ascent improves the dual over theta = 0 (L(0) = -ln K)
    let theta = p.maximise(50, 1.0, 0.01);
    assert!(p.dual(&theta) > p.dual(&vec![0.0; d]));
    assert_abs_diff_eq!(p.dual(&vec![0.0; d]), -(13f64).ln(), epsilon = 1e-12);
}

#[test]
fn relative_entropy_log_sum_exp_survives_large_scores() {
    // scores of 1000 and 999: exp overflows without the shift
    let p = RelativeEntropyProblem::from_parts(
        vec![1.0],
        vec![vec![(0, 1000.0)], vec![(0, 999.0)]],
        0.0,
    );
    let g = p.gradient(&[1.0]);
    // softmax weights e / (1 + e) and 1 / (1 + e): g = 1 - (1000 e + 999) / (1 + e)
    let e = std::f64::consts::E;
    assert!(
        abs_diff_eq!(g[0], 1.0 - (1000.0 * e + 999.0) / (1.0 + e), epsilon = 1e-9),
        "{g:?}"
    );
    assert!(p.dual(&[1.0]).is_finite());
}

#[test]
fn auto_features_follow_the_task_size() {
    let small = chain3(0.9);
    let large = quarter_mdp(2100, 2, 0.9, 1);
    let spec = FeatureSpec::default();
    assert_eq!(spec.resolve(&Task::new(&small)), FeatureKind::OneHot);
    assert_eq!(spec.resolve(&Task::new(&large)), FeatureKind::Gaussian);
    assert_eq!(
        "gaussian".parse::<FeatureKind>().unwrap(),
        FeatureKind::Gaussian
    );
    assert_eq!(
        "one-hot".parse::<FeatureKind>().unwrap(),
        FeatureKind::OneHot
    );
    assert!("tabular".parse::<FeatureKind>().is_err());
}

#[test]
fn lspi_with_true_reward_on_exact_coverage_is_near_expert() {
    // Plenty of data: every (s, a) with its exact successor frequencies; LSPI with the true
    // reward and one-hot features then follows policy iteration (ridge 0.1 barely biases it).
    let mdp = quarter_mdp(30, 3, 0.9, 17);
    let task = Task::new(&mdp);
    let samples = exact_samples(&mdp, mdp.rewards());
    let transitions: Vec<Transition> = samples
        .iter()
        .enumerate()
        .map(|(i, s)| t(i, 0, s.state, s.action, s.next_state))
        .collect();
    let demos = Demonstrations::new(transitions, vec![]).unwrap();
    let model = LspiParams {
        features: FeatureKind::OneHot,
        ..LspiParams::default()
    }
    .fit(&task, &demos, &mut seeded(0))
    .unwrap();
    let policy = model.policy(&task).unwrap();
    let eval = crate::evaluation::Evaluator::new(&mdp).unwrap();
    let v_star = eval.expert_value();
    let v = eval.mean_value(policy.actions()).unwrap();
    assert_relative_eq!(v, v_star, epsilon = 1e-3, max_relative = 1e-3);
}

mod highway {
    use super::*;
    use crate::env::Highway;
    use crate::evaluation::Evaluator;
    use crate::policy::DeterministicPolicy;

    /// `K` expert trajectories of length `h` and `R` random ones of length 10.
    fn highway_demos(
        mdp: &SparseMdp,
        expert: &[usize],
        k: usize,
        h: usize,
        r: usize,
        seed: u64,
    ) -> Demonstrations {
        let pi = DeterministicPolicy::new(expert.to_vec(), 5).unwrap();
        let mut rng = seeded(seed);
        let e = sample_trajectories(mdp, &pi, k, h, 0, &mut rng);
        let x = sample_trajectories(mdp, &UniformPolicy { num_actions: 5 }, r, 10, k, &mut rng);
        Demonstrations::new(e, x).unwrap()
    }

    #[test]
    fn lspi_with_the_true_reward_on_plenty_of_random_data_is_near_expert() {
        let mdp = Highway::default().sparse();
        let eval = Evaluator::new(&mdp).unwrap();
        let task = Task::new(&mdp);
        // 1 expert trajectory (D_E must not be empty) and 2,000 random trajectories of 10 steps:
        // about 5 visits per (s, a)
        let demos = highway_demos(&mdp, &eval.expert().policy, 1, 10, 2000, 1);
        let model = LspiParams::default()
            .fit(&task, &demos, &mut seeded(0))
            .unwrap();
        let t = eval
            .criterion(model.policy(&task).unwrap().actions())
            .unwrap();
        eprintln!("lspi true reward T = {t}");
        assert!(t < 0.1, "T = {t}");
    }

    #[test]
    fn scirl_reward_optimised_exactly_is_near_expert() {
        let mdp = Highway::default().sparse();
        let eval = Evaluator::new(&mdp).unwrap();
        let task = Task::new(&mdp);
        let demos = highway_demos(&mdp, &eval.expert().policy, 100, 50, 0, 2);
        let reward = Scirl::default()
            .fit_reward(&task, &demos, &mut seeded(0))
            .unwrap();
        let learned = mdp.with_rewards(reward.table(&task)).unwrap();
        let sol = solve::policy_iteration(&learned, &PolicyIterationOptions::default()).unwrap();
        let t = eval.criterion(&sol.policy).unwrap();
        eprintln!("scirl exact T = {t}");
        assert!(t < 0.1, "T = {t}");
    }
}

/// LSPI written out naively: the full system rebuilt and solved by a fresh dense LU at every
/// iteration, every iteration run (no active-set reduction, no batching, no cycle detection).
fn naive_lspi(
    phi: &dyn Features,
    x: ndarray::ArrayView2<'_, f64>,
    na: usize,
    gamma: f64,
    samples: &[Sample],
    lspi: &Lspi,
) -> (Vec<f64>, usize, bool) {
    use faer::Mat;
    use faer::prelude::Solve;
    let d = phi.dim();
    let feat = |s: usize, a: usize| {
        let mut v = vec![0.0; d];
        let mut buf = Vec::new();
        phi.phi(s, &x.row(s).to_vec(), a, &mut buf);
        for (i, val) in buf {
            v[i] = val;
        }
        v
    };
    let mut w = vec![0.0; d];
    for it in 1..=lspi.max_iterations {
        let mut a = Mat::<f64>::zeros(d, d);
        let mut b = Mat::<f64>::zeros(d, 1);
        for s in samples {
            let f = feat(s.state, s.action);
            let q: Vec<f64> = (0..na)
                .map(|a| {
                    feat(s.next_state, a)
                        .iter()
                        .zip(&w)
                        .map(|(u, v)| u * v)
                        .sum()
                })
                .collect();
            let g = feat(s.next_state, crate::solve::argmax_lowest(&q));
            for i in 0..d {
                b[(i, 0)] += f[i] * s.reward;
                for j in 0..d {
                    a[(i, j)] += f[i] * (f[j] - gamma * g[j]);
                }
            }
        }
        for i in 0..d {
            a[(i, i)] += lspi.ridge;
        }
        let sol = a.partial_piv_lu().solve(&b);
        let w_new: Vec<f64> = (0..d).map(|i| sol[(i, 0)]).collect();
        let change = w_new
            .iter()
            .zip(&w)
            .map(|(u, v)| (u - v) * (u - v))
            .sum::<f64>()
            .sqrt();
        w = w_new;
        if change < lspi.tolerance {
            return (w, it, true);
        }
    }
    (w, lspi.max_iterations, false)
}

#[test]
fn lspi_matches_a_naive_implementation_even_when_it_cycles() {
    use crate::env::{Garnet, GarnetParams};
    // seeds 0 and 1 cycle without converging within 50 iterations; seed 2 converges
    for (seed, cap) in [(0u64, 50usize), (1, 50), (1, 23), (2, 50)] {
        let params = GarnetParams::default().dims(2).sizes(vec![6, 6]).actions(4);
        let g = Garnet::new(&params, seed).unwrap();
        let mdp = g.sparse();
        let mut rng = seeded(seed);
        let pi = UniformPolicy { num_actions: 4 };
        let e = sample_trajectories(mdp, &pi, 1, 60, 0, &mut rng);
        let x = sample_trajectories(mdp, &pi, 10, 10, 1, &mut rng);
        let demos = Demonstrations::new(e, x).unwrap();
        let phi = ald_pairs(mdp.features().view(), 4, &demos, &AldParams::default()).unwrap();
        let samples: Vec<Sample> = demos
            .dynamics()
            .map(|t| Sample {
                state: t.state,
                action: t.action,
                next_state: t.next_state,
                reward: mdp.rewards()[mdp.pair(t.state, t.action)],
            })
            .collect();
        let lspi = Lspi {
            max_iterations: cap,
            ..Lspi::default()
        };
        let fast = lspi
            .solve(&phi, mdp.features().view(), 4, 0.99, &samples)
            .unwrap();
        let (w, iterations, converged) =
            naive_lspi(&phi, mdp.features().view(), 4, 0.99, &samples, &lspi);
        assert_eq!(
            (fast.iterations, fast.converged),
            (iterations, converged),
            "seed {seed}"
        );
        assert_eq!(converged, seed == 2, "seed {seed}");
        // the low-rank updates (and the cycle detection) replaced some factorisations
        assert!(
            fast.factorisations < fast.iterations,
            "seed {seed}: {} factorisations in {} iterations",
            fast.factorisations,
            fast.iterations
        );
        let scale = w.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let err = fast
            .weights
            .iter()
            .zip(&w)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-8 * scale, "seed {seed}: {err} (scale {scale})");
    }
}

#[test]
fn public_types_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<ScirlParams>();
    check::<RelativeEntropyParams>();
    check::<LspiParams>();
    check::<Lspi>();
    check::<LinearScorer>();
    check::<GaussianPairs>();
    check::<GaussianStates>();
    check::<OneHotPairs>();
    check::<PerAction>();
    check::<Ald>();
    check::<ScirlProblem>();
    check::<RelativeEntropyProblem>();
    check::<IrlApprentice<Scirl>>();
    check::<StateReward>();
    check::<PairReward>();
}

#[test]
fn relative_entropy_without_extra_trajectories_learns_a_zero_reward() {
    // D_P = D_E: the samples are the expert trajectories, so f_E equals their softmax mean at
    // theta = 0 and the ascent direction there is exactly 0.
    let mdp = quarter_mdp(20, 3, 0.9, 4);
    let task = Task::new(&mdp);
    let expert = sample_trajectories(
        &mdp,
        &UniformPolicy { num_actions: 3 },
        4,
        8,
        0,
        &mut seeded(3),
    );
    let demos = Demonstrations::new(expert, vec![]).unwrap();
    let phi = OneHotPairs {
        num_states: 20,
        num_actions: 3,
    };
    let p = RelativeEntropyProblem::new(&phi, &task, &demos, 0.05).unwrap();
    let g = p.gradient(&vec![0.0; p.dim()]);
    assert_abs_diff_eq!(g.as_slice(), vec![0.0; g.len()].as_slice(), epsilon = 1e-15);
    assert!(p.maximise(50, 1.0, 0.01).iter().all(|&t| t == 0.0));
}
