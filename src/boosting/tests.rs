//! Tests of the objective, its subgradient and the booster, on small hand-made MDPs with the
//! tabular learner (which makes the projection exact).

use std::sync::Mutex;

use approx::{assert_abs_diff_eq, assert_relative_eq};
use rand::Rng;

use super::*;
use crate::data::Transition;
use crate::learners::{ClassificationTree, Rows, TabularLearner, TabularModel};
use crate::mdp::{Duplicates, SparseMdp, SparseMdpBuilder};
use crate::rng::seeded;

fn t(trajectory: usize, step: usize, state: usize, action: usize, next_state: usize) -> Transition {
    Transition {
        trajectory,
        step,
        state,
        action,
        next_state,
    }
}

/// `ns` states, `na` actions, random successors (1 to 3 of them), zero reward, index features.
fn random_mdp(ns: usize, na: usize, gamma: f64, seed: u64) -> SparseMdp {
    random_mdp_with(ns, na, gamma, seed, None)
}

/// [`random_mdp`] with these features (`None`: index features).
fn random_mdp_with(
    ns: usize,
    na: usize,
    gamma: f64,
    seed: u64,
    features: Option<ndarray::Array2<f64>>,
) -> SparseMdp {
    let mut rng = seeded(seed);
    let mut b = SparseMdpBuilder::new(ns, na, gamma, Duplicates::Merge).unwrap();
    for _ in 0..ns * na {
        let k = rng.random_range(1..=3);
        let succ: Vec<(usize, f64)> = (0..k)
            .map(|_| (rng.random_range(0..ns), 1.0 / k as f64))
            .collect();
        b.push(0.0, &succ).unwrap();
    }
    b.finish(features).unwrap()
}

/// Cells `(state, action, weight)` of a subgradient, in state order.
fn cells(obj_points: &DataPoints, g: &Subgradient) -> Vec<(usize, usize, f64)> {
    let mut v: Vec<_> = g
        .rows()
        .map(|(p, a, w)| (obj_points.state(p), a, w))
        .collect();
    v.sort_by_key(|x| (x.0, x.1));
    v
}

#[test]
fn round_zero_has_no_reward_term_and_ties_go_low() {
    let mdp = random_mdp(4, 3, 0.9, 1);
    let task = Task::new(&mdp);
    // s0 appears twice in D_E with its expert action 1; s3 only in the extra part.
    let expert = vec![
        t(0, 0, 0, 1, 1),
        t(0, 1, 1, 0, 2),
        t(0, 2, 2, 2, 0),
        t(1, 0, 0, 1, 3),
    ];
    let demos = Demonstrations::new(expert, vec![t(2, 0, 3, 0, 1)]).unwrap();
    let obj = Objective::new(&task, &demos, &UnitMargin, &RewardSparsity, 0.1, 0.9).unwrap();
    let q = vec![0.0; obj.points().len() * 3];
    let mut g = Subgradient::new(obj.points().len(), 3);
    let stats = obj.evaluate(&q, Some(&mut g)).unwrap();
    // q = 0: every max_a (q + l) = 1 and q(s_i, a_i) = 0, so J = 1; every R_hat = 0, so W = 0.
    assert_eq!(stats.objective, 1.0);
    assert_eq!(stats.regularization, 0.0);
    assert_eq!(stats.regularized_objective, 1.0);
    // greedy at q = 0 is action 0: only the expert transition (s1, 0) is right
    assert_eq!(stats.expert_accuracy, 0.25);
    // a*_i is the lowest non-expert action (all tie at 1): 0 for a_E = 1 or 2, 1 for a_E = 0.
    // s0 twice: +-2/4; s1, s2 once: +-1/4; sgn(0) = 0, so nothing from the regulariser.
    assert_eq!(
        cells(obj.points(), &g),
        vec![
            (0, 0, 0.5),
            (0, 1, -0.5),
            (1, 0, -0.25),
            (1, 1, 0.25),
            (2, 0, 0.25),
            (2, 2, -0.25)
        ]
    );
}

#[test]
fn coincident_masses_merge_and_cancelled_cells_drop() {
    // Two states, two actions, gamma 0.5; D_P = D_E = {(s0, 0, s1)}, lambda = 1 = N_P / N_E.
    let mdp = random_mdp(2, 2, 0.5, 2);
    let task = Task::new(&mdp);
    let demos = Demonstrations::new(vec![t(0, 0, 0, 0, 1)], vec![]).unwrap();
    let obj = Objective::new(&task, &demos, &UnitMargin, &RewardSparsity, 1.0, 0.5).unwrap();
    let (p0, p1) = (
        obj.points().point(0).unwrap(),
        obj.points().point(1).unwrap(),
    );
    let mut q = vec![0.0; 4];
    q[p0 * 2] = 0.5; // q(s0) = [0.5, 0]
    q[p1 * 2] = 0.6; // q(s1) = [0.6, 0]
    let mut g = Subgradient::new(2, 2);
    let stats = obj.evaluate(&q, Some(&mut g)).unwrap();
    // q(s0) + l = [0.5, 1]: a* = 1, J = 1 - 0.5 = 0.5; R_hat = 0.5 - 0.5 * 0.6 = 0.2 > 0, W = 0.2.
    assert_abs_diff_eq!(stats.objective, 0.5, epsilon = 1e-15);
    assert_abs_diff_eq!(stats.regularization, 0.2, epsilon = 1e-15);
    assert_abs_diff_eq!(stats.regularized_objective, 0.7, epsilon = 1e-15);
    // masses: +1 (s0,1), -1 (s0,0) [J]; +1 (s0,0), -0.5 (s1, b* = 0) [W]: (s0,0) cancels.
    assert_eq!(cells(obj.points(), &g), vec![(0, 1, 1.0), (1, 0, -0.5)]);
    assert_eq!(g.weight(p0, 0), 0.0);

    // cancellation up to rounding: 0.1 + 0.2 - 0.3 != 0 in floating point, but is no row
    let mut h = Subgradient::new(1, 1);
    for w in [0.1, 0.2, -0.3] {
        h.add_cell(0, w);
    }
    assert_ne!(0.1 + 0.2 - 0.3, 0.0);
    assert_eq!(h.rows().count(), 0);
}

#[test]
fn subgradient_matches_finite_differences() {
    // A random MDP, 8 states x 3 actions; D_E from a fixed "expert", D_P adds random transitions.
    let mdp = random_mdp(8, 3, 0.9, 3);
    let task = Task::new(&mdp);
    let mut rng = seeded(4);
    let expert_action = |s: usize| (s * 7 + 1) % 3;
    let mut expert = Vec::new();
    let mut s = 0;
    for step in 0..12 {
        let a = expert_action(s);
        let n = crate::mdp::Mdp::sample_next(&mdp, s, a, &mut rng);
        expert.push(t(0, step, s, a, n));
        s = n;
    }
    let extra: Vec<_> = (0..10)
        .map(|k| {
            let (s, a) = (rng.random_range(0..8), rng.random_range(0..3));
            t(
                1,
                k,
                s,
                a,
                crate::mdp::Mdp::sample_next(&mdp, s, a, &mut rng),
            )
        })
        .collect();
    let demos = Demonstrations::new(expert, extra).unwrap();
    for (lambda, margin) in [(0.7, &UnitMargin as &dyn Margin), (2.0, &ZeroMargin)] {
        let obj = Objective::new(&task, &demos, &margin, &RewardSparsity, lambda, 0.9).unwrap();
        let n = obj.points().len() * 3;
        for _ in 0..5 {
            // a generic q (no ties, no zero empirical reward, almost surely)
            let q: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let mut g = Subgradient::new(obj.points().len(), 3);
            obj.evaluate(&q, Some(&mut g)).unwrap();
            for _ in 0..8 {
                let d: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let eps = 1e-7;
                let at = |sgn: f64| {
                    let x: Vec<f64> = q.iter().zip(&d).map(|(q, d)| q + sgn * eps * d).collect();
                    obj.evaluate(&x, None).unwrap().regularized_objective
                };
                // J_W is piecewise linear: the central difference is its directional derivative
                let fd = (at(1.0) - at(-1.0)) / (2.0 * eps);
                let an = g.dot(&d);
                // (within 1e-6, absolute or relative)
                assert_relative_eq!(fd, an, epsilon = 1e-6, max_relative = 1e-6);
            }
        }
    }
}

/// `(features, action, target, weight)`.
type RecordedRow = (Vec<f64>, usize, f64, f64);

/// A learner that records the rows it is given and delegates to the tabular learner.
#[derive(Debug, Default)]
struct Recorder {
    inner: TabularLearner,
    rows: Mutex<Vec<Vec<RecordedRow>>>,
}

impl WeakLearner for Recorder {
    type Model = TabularModel;
    fn is_classifier(&self) -> bool {
        self.inner.classifier
    }
    fn fit(
        &self,
        rows: &Rows<'_>,
        rng: &mut dyn rand::RngCore,
    ) -> Result<TabularModel, LearnerError> {
        let r = (0..rows.len())
            .map(|i| {
                (
                    rows.features.row(i).to_vec(),
                    rows.actions[i],
                    rows.targets[i],
                    rows.weights[i],
                )
            })
            .collect();
        self.rows.lock().unwrap().push(r);
        self.inner.fit(rows, rng)
    }
}

fn small_problem() -> (SparseMdp, Demonstrations) {
    let mdp = random_mdp(4, 3, 0.9, 1);
    let expert = vec![
        t(0, 0, 0, 1, 1),
        t(0, 1, 1, 0, 2),
        t(0, 2, 2, 2, 0),
        t(1, 0, 0, 1, 3),
    ];
    let demos = Demonstrations::new(expert, vec![t(2, 0, 3, 0, 1)]).unwrap();
    (mdp, demos)
}

#[test]
fn rows_carry_the_papers_weights_for_classifiers_and_regressors() {
    let (mdp, demos) = small_problem();
    let task = Task::new(&mdp);
    // N_E = 4: the masses +-1/2 (s0, visited twice) and +-1/4 (s1, s2) of round 0 scale to +-2
    // and +-1 when merged; the literal D_C has one row of weight 1 per mass instead.
    for (classifier, merge) in [(true, false), (true, true), (false, false)] {
        let booster = Booster::new(Recorder {
            inner: TabularLearner { classifier },
            ..Default::default()
        })
        .rounds(1)
        .merge_points(merge);
        booster
            .fit(&task, &demos, &mut crate::rng::seeded(0))
            .unwrap();
        let rows = booster.learner.rows.lock().unwrap()[0].clone();
        let mut got: Vec<_> = rows.iter().map(|(f, a, t, w)| (f[0], *a, *t, *w)).collect();
        got.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let merged: Vec<(f64, usize, f64)> = vec![
            (0.0, 0, 2.0),
            (0.0, 1, -2.0),
            (1.0, 0, -1.0),
            (1.0, 1, 1.0),
            (2.0, 0, 1.0),
            (2.0, 2, -1.0),
        ];
        let expected: Vec<_> = if classifier && !merge {
            // each merged cell of weight g is |g| rows of weight 1 (one per expert transition)
            let mut rows: Vec<_> = merged
                .into_iter()
                .flat_map(|(f, a, g)| {
                    std::iter::repeat_n((f, a, g.signum(), 1.0), g.abs() as usize)
                })
                .collect();
            rows.sort_by(|x, y| x.partial_cmp(y).unwrap());
            rows
        } else {
            merged
                .into_iter()
                .map(|(f, a, g)| {
                    if classifier {
                        (f, a, g.signum(), g.abs())
                    } else {
                        (f, a, g, 1.0)
                    }
                })
                .collect()
        };
        assert_eq!(got, expected, "classifier = {classifier}, merge = {merge}");
    }
}

/// Keeps the scores at the data points after the last round.
#[derive(Default)]
struct LastScores(Vec<(usize, Vec<f64>)>, Vec<Stats>);

impl RoundObserver for LastScores {
    fn round(&mut self, r: &Round<'_>) {
        let pts = r.scores.points();
        self.0 = (0..pts.len())
            .map(|p| (pts.state(p), r.scores.point(p).to_vec()))
            .collect();
        self.1.push(r.stats);
    }
}

#[test]
fn a_tabular_regressor_round_is_an_exact_subgradient_step() {
    let (mdp, demos) = small_problem();
    let task = Task::new(&mdp);
    let obj = Objective::new(&task, &demos, &UnitMargin, &RewardSparsity, 0.1, 0.9).unwrap();
    let mut g = Subgradient::new(obj.points().len(), 3);
    obj.evaluate(&vec![0.0; obj.points().len() * 3], Some(&mut g))
        .unwrap();
    let mut seen = LastScores::default();
    Booster::new(TabularLearner::regressor())
        .rounds(1)
        .fit_observed(&task, &demos, &mut crate::rng::seeded(0), &mut seen)
        .unwrap();
    // q_1 = q_0 - xi_0 * N_E * g with xi_0 = 1, N_E = 4, at every cell of every data point
    for (s, row) in &seen.0 {
        let p = obj.points().point(*s).unwrap();
        for (a, &v) in row.iter().enumerate() {
            assert_eq!(v, -4.0 * g.weight(p, a), "state {s}, action {a}");
        }
    }
}

#[test]
fn the_cache_equals_the_ensemble_bit_for_bit_and_the_model_round_trips() {
    let mdp = random_mdp(8, 3, 0.9, 5);
    let task = Task::new(&mdp);
    let mut rng = seeded(6);
    let transitions: Vec<_> = (0..20)
        .map(|k| {
            let s = rng.random_range(0..8);
            let a = s % 3;
            t(
                0,
                k,
                s,
                a,
                crate::mdp::Mdp::sample_next(&mdp, s, a, &mut rng),
            )
        })
        .collect();
    let demos = Demonstrations::new(transitions, vec![]).unwrap();
    let mut seen = LastScores::default();
    let ens = Booster::new(TabularLearner::classifier())
        .rounds(7)
        .fit_observed(&task, &demos, &mut crate::rng::seeded(0), &mut seen)
        .unwrap();
    assert_eq!(ens.len(), 7);
    let json = serde_json::to_string(&ens).unwrap();
    let back: Ensemble = serde_json::from_str(&json).unwrap();
    assert_eq!(serde_json::to_string(&back).unwrap(), json);
    let mut out = vec![0.0; 3];
    for (s, row) in &seen.0 {
        for e in [&ens, &back] {
            e.scores_into(&[*s as f64], &mut out);
            assert_eq!(&out, row, "state {s}");
        }
    }
    // subgradient descent on a tabular q with the unit margin fits the expert's labels
    assert_eq!(seen.1.last().unwrap().expert_accuracy, 1.0);
}

#[test]
fn tree_ensembles_score_in_batches_exactly_as_state_by_state() {
    // The booster's cache and `scores_all` walk all rows through each tree at once; both must
    // equal the one-state-at-a-time sums of `scores_into` bit for bit.
    use crate::learners::ClassificationTree;
    use crate::model::Scorer;
    let (ns, na) = (40, 4);
    let mdp = random_mdp(ns, na, 0.9, 11);
    let task = Task::new(&mdp);
    let mut rng = seeded(12);
    let transitions: Vec<_> = (0..150)
        .map(|k| {
            let s = rng.random_range(0..ns);
            let a = rng.random_range(0..na);
            t(
                0,
                k,
                s,
                a,
                crate::mdp::Mdp::sample_next(&mdp, s, a, &mut rng),
            )
        })
        .collect();
    let (de, rest) = transitions.split_at(50);
    let demos = Demonstrations::new(de.to_vec(), rest.to_vec()).unwrap();
    let mut seen = LastScores::default();
    let ens = Booster::new(ClassificationTree::default())
        .rounds(12)
        .fit_observed(&task, &demos, &mut crate::rng::seeded(0), &mut seen)
        .unwrap();
    let features = task.features();
    let mut all = vec![0.0; ns * na];
    ens.scores_all(features.view(), &mut all);
    let mut out = vec![0.0; na];
    for s in 0..ns {
        ens.scores_into(features.row(s).as_slice().unwrap(), &mut out);
        assert_eq!(out, all[s * na..(s + 1) * na], "state {s}");
    }
    assert!(!seen.0.is_empty());
    for (s, row) in &seen.0 {
        ens.scores_into(features.row(*s).as_slice().unwrap(), &mut out);
        assert_eq!(&out, row, "state {s}");
    }
    // `scores_all` copies the booster's cache at the data states (row s = state s) and walks
    // the rest: on a fit that leaves states out, it equals `scores_into` state by state, the
    // loaded ensemble (no cache) walks every row, the reversed rows miss the cache, and all
    // give the same bits.
    let few = Demonstrations::new(de[..10].to_vec(), vec![]).unwrap();
    let fitted: std::collections::BTreeSet<usize> = few
        .dynamics()
        .flat_map(|t| [t.state, t.next_state])
        .collect();
    assert!(fitted.len() < ns, "some states are not data points");
    let ens = Booster::new(ClassificationTree::default())
        .rounds(12)
        .fit(&task, &few, &mut crate::rng::seeded(0))
        .unwrap();
    ens.scores_all(features.view(), &mut all);
    for s in 0..ns {
        ens.scores_into(features.row(s).as_slice().unwrap(), &mut out);
        assert_eq!(out, all[s * na..(s + 1) * na], "state {s}");
    }
    let back: Ensemble = serde_json::from_str(&serde_json::to_string(&ens).unwrap()).unwrap();
    let mut walked = vec![0.0; ns * na];
    back.scores_all(features.view(), &mut walked);
    assert_eq!(walked, all);
    let reversed =
        ndarray::Array2::from_shape_fn((ns, features.ncols()), |(r, k)| features[[ns - 1 - r, k]]);
    ens.scores_all(reversed.view(), &mut walked);
    for s in 0..ns {
        let r = ns - 1 - s;
        assert_eq!(
            walked[r * na..(r + 1) * na],
            all[s * na..(s + 1) * na],
            "state {s}"
        );
    }
}

#[test]
fn zero_lambda_is_boosted_classification() {
    let (mdp, demos) = small_problem();
    let task = Task::new(&mdp);
    let a = Booster::new(TabularLearner::classifier())
        .lambda(0.0)
        .rounds(6);
    let b = a.clone().with_regularizer(NoRegularizer);
    let ja =
        serde_json::to_string(&a.fit(&task, &demos, &mut crate::rng::seeded(0)).unwrap()).unwrap();
    let jb =
        serde_json::to_string(&b.fit(&task, &demos, &mut crate::rng::seeded(0)).unwrap()).unwrap();
    assert_eq!(ja, jb);
    // and lambda > 0 changes the model here (the reward term has mass from round 1)
    let c = a.clone().lambda(1.0);
    assert_ne!(
        serde_json::to_string(&c.fit(&task, &demos, &mut crate::rng::seeded(0)).unwrap()).unwrap(),
        ja
    );
}

#[test]
fn bad_parameters_and_data_are_refused() {
    let (mdp, demos) = small_problem();
    let task = Task::new(&mdp);
    let b = Booster::new(TabularLearner::classifier());
    let e = b
        .clone()
        .lambda(-1.0)
        .fit(&task, &demos, &mut crate::rng::seeded(0))
        .unwrap_err();
    assert!(e.to_string().contains("`lambda` = -1"), "{e}");
    let e = b
        .clone()
        .rounds(0)
        .fit(&task, &demos, &mut crate::rng::seeded(0))
        .unwrap_err();
    assert!(e.to_string().contains("`rounds` = 0"), "{e}");
    let e = b
        .clone()
        .gamma(Some(1.0))
        .fit(&task, &demos, &mut crate::rng::seeded(0))
        .unwrap_err();
    assert!(e.to_string().contains("`gamma` = 1"), "{e}");
    let e = b
        .clone()
        .with_steps(Constant(f64::NAN))
        .fit(&task, &demos, &mut crate::rng::seeded(0))
        .unwrap_err();
    assert!(matches!(e, BoostError::Step { round: 0, .. }), "{e}");
    let bad = Demonstrations::new(vec![t(0, 0, 0, 5, 1)], vec![]).unwrap();
    let e = b.fit(&task, &bad, &mut crate::rng::seeded(0)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "transition 0: action 5 is out of range (there are 3)"
    );
}

#[test]
fn a_stationary_point_stops_early() {
    // Zero margin, one expert transition whose action is 0 and D_P = D_E with lambda = 0: at
    // q = 0 the tie goes to action 0 = a_E, so the subgradient is zero and no round runs.
    let (mdp, _) = small_problem();
    let task = Task::new(&mdp);
    let demos = Demonstrations::new(vec![t(0, 0, 1, 0, 2)], vec![]).unwrap();
    let mut h = History::default();
    let ens = Booster::new(TabularLearner::classifier())
        .with_margin(ZeroMargin)
        .lambda(0.0)
        .fit_observed(&task, &demos, &mut crate::rng::seeded(0), &mut h)
        .unwrap();
    assert!(ens.is_empty());
    assert_eq!(h.stationary, Some(0));
    assert_eq!(h.stats.len(), 1);
    assert_eq!(h.stats[0].objective, 0.0);
}

/// A regulariser that puts a mass on a state outside the data.
#[derive(Debug)]
struct Stray;

impl Regularizer for Stray {
    fn value(&self, _: &RegularizerContext<'_>) -> f64 {
        0.0
    }
    fn subgradient(&self, _: &RegularizerContext<'_>, m: &mut PointMasses<'_>) {
        m.add(2, 0, 1.0);
    }
}

#[test]
fn a_mass_outside_the_data_is_an_error() {
    let (mdp, _) = small_problem();
    let task = Task::new(&mdp);
    let demos = Demonstrations::new(vec![t(0, 0, 0, 1, 1)], vec![]).unwrap();
    let e = Booster::new(TabularLearner::classifier())
        .with_regularizer(Stray)
        .fit(&task, &demos, &mut crate::rng::seeded(0))
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("state 2, which is not a state of the data"),
        "{e}"
    );
}

#[test]
fn public_types_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Ensemble>();
    check::<Booster<TabularLearner>>();
    check::<BoostError>();
    check::<Subgradient>();
    check::<DataPoints>();
}

#[test]
fn tree_models_score_all_actions_in_one_descent_like_one_by_one() {
    // The booster and the ensemble call `predict_actions` (the trees override it with one walk
    // for every action), which must agree with `predict` action by action.
    use crate::learners::{ClassificationTree, RegressionTree, Stump};
    let mut rng = seeded(9);
    let n = 300;
    let features = ndarray::Array2::from_shape_fn((n, 3), |_| rng.random_range(0..6) as f64);
    let actions: Vec<usize> = (0..n).map(|_| rng.random_range(0..7)).collect();
    let targets: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.1..2.0)).collect();
    let rows = Rows {
        features: features.view(),
        actions: &actions,
        num_actions: 7,
        targets: &targets,
        weights: &weights,
    };
    let models: Vec<Box<dyn WeakModel>> = vec![
        Box::new(
            ClassificationTree::default()
                .fit(&rows, &mut crate::rng::seeded(0))
                .unwrap(),
        ),
        Box::new(
            RegressionTree::default()
                .fit(&rows, &mut crate::rng::seeded(0))
                .unwrap(),
        ),
        Box::new(
            Stump::default()
                .fit(&rows, &mut crate::rng::seeded(0))
                .unwrap(),
        ),
    ];
    let mut out = [0.0; 7];
    for m in &models {
        for _ in 0..200 {
            let x: Vec<f64> = (0..3).map(|_| rng.random_range(-1..7) as f64).collect();
            m.predict_actions(&x, &mut out);
            for (a, &o) in out.iter().enumerate() {
                assert_eq!(o, m.predict(&x, a), "{m:?} at {x:?}, action {a}");
            }
        }
    }
}

/// Records the rows of each round and the number of leaves of the tree fitted on them.
#[derive(Debug, Default)]
struct TreeRecorder {
    inner: ClassificationTree,
    rounds: Mutex<Vec<(Vec<RecordedRow>, usize)>>,
}

impl WeakLearner for TreeRecorder {
    type Model = crate::learners::ClassificationTreeModel;
    fn is_classifier(&self) -> bool {
        true
    }
    fn fit(
        &self,
        rows: &Rows<'_>,
        rng: &mut dyn rand::RngCore,
    ) -> Result<Self::Model, LearnerError> {
        let r = (0..rows.len())
            .map(|i| {
                (
                    rows.features.row(i).to_vec(),
                    rows.actions[i],
                    rows.targets[i],
                    rows.weights[i],
                )
            })
            .collect();
        let model = self.inner.fit(rows, rng)?;
        self.rounds
            .lock()
            .unwrap()
            .push((r, model.tree().num_leaves()));
        Ok(model)
    }
}

/// Keeps `q` at the data points after each round.
#[derive(Default)]
struct AllScores(Vec<Vec<(usize, Vec<f64>)>>);

impl RoundObserver for AllScores {
    fn round(&mut self, r: &Round<'_>) {
        let pts = r.scores.points();
        self.0.push(
            (0..pts.len())
                .map(|p| (pts.state(p), r.scores.point(p).to_vec()))
                .collect(),
        );
    }
}

#[test]
fn the_literal_training_set_has_one_row_per_point_mass() {
    // A chain of 4 states (features = index), 2 actions; the expert visits state 0 five times
    // (action 1) and state 1 five times (action 0): N_E = 10, D_P = D_E.
    let mut b = SparseMdpBuilder::new(4, 2, 0.9, Duplicates::Reject).unwrap();
    for s in 0..4usize {
        b.push(0.0, &[(s.saturating_sub(1), 1.0)]).unwrap();
        b.push(0.0, &[((s + 1).min(3), 1.0)]).unwrap();
    }
    let mdp = b.finish(None).unwrap();
    let task = Task::new(&mdp);
    let mut expert = Vec::new();
    for k in 0..5 {
        expert.push(t(k, 0, 0, 1, 1));
        expert.push(t(k, 1, 1, 0, 0));
    }
    let demos = Demonstrations::new(expert.clone(), vec![]).unwrap();
    let fit = |merge: bool| {
        let booster = Booster::new(TreeRecorder::default())
            .rounds(2)
            .merge_points(merge);
        let mut scores = AllScores::default();
        booster
            .fit_observed(&task, &demos, &mut crate::rng::seeded(0), &mut scores)
            .unwrap();
        let rounds = booster.learner.rounds.into_inner().unwrap();
        (rounds, scores.0)
    };

    // Round 0 (q_0 = 0, the regulariser adds nothing): two masses per expert transition,
    // +1/N_E at (s, a*) and -1/N_E at (s, a_E), a* the lowest other action; scaled by N_E, each
    // is one row of weight 1.
    let (literal, scores) = fit(false);
    let mut rows0: Vec<_> = literal[0]
        .0
        .iter()
        .map(|(f, a, t, w)| (f[0], *a, *t, *w))
        .collect();
    rows0.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let mut want = Vec::new();
    for _ in 0..5 {
        want.extend([(0.0, 0, 1.0, 1.0), (0.0, 1, -1.0, 1.0)]);
        want.extend([(1.0, 0, -1.0, 1.0), (1.0, 1, 1.0, 1.0)]);
    }
    want.sort_by(|x, y| x.partial_cmp(y).unwrap());
    assert_eq!(rows0, want);
    // 20 rows >= min_samples_split = 10: the paper's tree splits.
    assert!(literal[0].1 > 1, "{} leaves", literal[0].1);

    // Round 1: the expert masses again, plus two masses per transition with sgn(R_hat_j) != 0,
    // R_hat_j = q(s_j, a_j) - gamma max_b q(s'_j, b) at q_1 (computed here from the scores).
    let q1 = &scores[0];
    let q = |s: usize| &q1.iter().find(|(st, _)| *st == s).unwrap().1;
    let nonzero = expert
        .iter()
        .filter(|tr| {
            let next = q(tr.next_state).iter().copied().fold(f64::MIN, f64::max);
            q(tr.state)[tr.action] - 0.9 * next != 0.0
        })
        .count();
    assert!(nonzero > 0);
    assert_eq!(literal[1].0.len(), 20 + 2 * nonzero);
    let (w_p, w_gp) = (0.1 * 10.0 / 10.0, 0.9 * 0.1 * 10.0 / 10.0);
    let reg: Vec<f64> = literal[1].0[20..].iter().map(|r| r.3).collect();
    for pair in reg.chunks(2) {
        assert_abs_diff_eq!(pair[0], w_p, epsilon = 1e-12);
        assert_abs_diff_eq!(pair[1], w_gp, epsilon = 1e-12);
    }

    // Merged: one row per (state, action) cell, weight 5 each: 4 rows < 10, a single leaf.
    let (merged, _) = fit(true);
    let mut rows0: Vec<_> = merged[0]
        .0
        .iter()
        .map(|(f, a, t, w)| (f[0], *a, *t, *w))
        .collect();
    rows0.sort_by(|x, y| x.partial_cmp(y).unwrap());
    assert_eq!(
        rows0,
        vec![
            (0.0, 0, 1.0, 5.0),
            (0.0, 1, -1.0, 5.0),
            (1.0, 0, -1.0, 5.0),
            (1.0, 1, 1.0, 5.0)
        ]
    );
    assert_eq!(merged[0].1, 1);
}

/// `L` with the default [`WeakLearner::round_fitter`]: every round's features gathered and
/// passed to `fit`, the path a learner that implements `fit` alone takes.
#[derive(Debug)]
struct GatherEachRound<L>(L);

impl<L: WeakLearner> WeakLearner for GatherEachRound<L> {
    type Model = L::Model;
    fn is_classifier(&self) -> bool {
        self.0.is_classifier()
    }
    fn fit(&self, rows: &Rows<'_>, rng: &mut dyn rand::RngCore) -> Result<L::Model, LearnerError> {
        self.0.fit(rows, rng)
    }
}

/// Fits of `learner` through its own round fitter and through [`GatherEachRound`] on one
/// dataset: the same ensembles (every tree, saved byte for byte), the same objective after
/// every round and the same scores over every state, bit for bit.
fn assert_rounds_fit_as_gathered<L: WeakLearner + Clone>(
    learner: &L,
    task: &Task<'_>,
    demos: &Demonstrations,
    merge: bool,
    what: &str,
) {
    let fit = |booster: &Booster<_>| {
        let mut history = History::default();
        let ens = booster
            .clone()
            .merge_points(merge)
            .rounds(15)
            .fit_observed(task, demos, &mut seeded(0), &mut history)
            .unwrap();
        (ens, history)
    };
    let (fast, fast_history) = fit(&Booster::new(learner.clone()));
    let (slow, slow_history) = {
        let booster = Booster::new(GatherEachRound(learner.clone())).merge_points(merge);
        let mut history = History::default();
        let ens = booster
            .rounds(15)
            .fit_observed(task, demos, &mut seeded(0), &mut history)
            .unwrap();
        (ens, history)
    };
    assert_eq!(fast.len(), slow.len(), "{what}");
    for (i, ((s1, m1), (s2, m2))) in fast.terms().iter().zip(slow.terms()).enumerate() {
        assert_eq!(s1.to_bits(), s2.to_bits(), "{what}: step {i}");
        assert_eq!(
            serde_json::to_string(m1).unwrap(),
            serde_json::to_string(m2).unwrap(),
            "{what}: tree {i}"
        );
    }
    assert_eq!(
        serde_json::to_string(&fast).unwrap(),
        serde_json::to_string(&slow).unwrap(),
        "{what}"
    );
    assert_eq!(fast_history, slow_history, "{what}");
    let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<_>>();
    assert_eq!(bits(fast.scores(task)), bits(slow.scores(task)), "{what}");
}

#[test]
fn tree_round_fitters_fit_the_gathered_rows_bit_for_bit() {
    use crate::learners::{ActionEncoding, Criterion, RegressionTree, Stump};
    // The Highway (small integer features), a random MDP whose features mix both zeros, reals,
    // a wide integer range and a constant, and random data: every tree learner, both training
    // sets, with and without the reward term.
    let highway = crate::env::Highway::new(0.9).unwrap().sparse();
    let (ns, na) = (60, 4);
    let mut rng = seeded(21);
    let features = ndarray::Array2::from_shape_fn((ns, 4), |(_, f)| match f {
        0 => [-0.0, 0.0, 0.5, -1.25, 2.0][rng.random_range(0..5)],
        1 => (rng.random_range(-200i64..200) * 3) as f64,
        2 => rng.random_range(-1.0..1.0),
        _ => 1.0,
    });
    let mixed = random_mdp_with(ns, na, 0.9, 22, Some(features));
    for (name, mdp) in [("highway", &highway), ("mixed", &mixed)] {
        let task = Task::new(mdp);
        let (ns, na) = (task.num_states(), task.num_actions());
        let mut rng = seeded(23);
        let transitions: Vec<_> = (0..400)
            .map(|k| {
                let s = rng.random_range(0..ns);
                let a = rng.random_range(0..na);
                t(
                    k / 10,
                    k % 10,
                    s,
                    a,
                    crate::mdp::Mdp::sample_next(mdp, s, a, &mut rng),
                )
            })
            .collect();
        let (de, rest) = transitions.split_at(80);
        let demos = Demonstrations::new(de.to_vec(), rest.to_vec()).unwrap();
        let expert_only = Demonstrations::new(de.to_vec(), vec![]).unwrap();
        for merge in [false, true] {
            let what = |l: &str| format!("{name}, {l}, merge {merge}");
            let tree = ClassificationTree::default();
            assert_rounds_fit_as_gathered(&tree, &task, &demos, merge, &what("tree"));
            assert_rounds_fit_as_gathered(&tree, &task, &expert_only, merge, &what("D_E"));
            let small = tree
                .with_min_samples_split(2)
                .with_criterion(Criterion::Entropy);
            assert_rounds_fit_as_gathered(&small, &task, &demos, merge, &what("entropy"));
            let onehot = tree.with_action_encoding(ActionEncoding::Onehot);
            assert_rounds_fit_as_gathered(&onehot, &task, &demos, merge, &what("one-hot"));
            let regression = RegressionTree::default().with_max_depth(Some(6));
            assert_rounds_fit_as_gathered(&regression, &task, &demos, merge, &what("regression"));
            for stump in [Stump::default(), Stump::regressor()] {
                assert_rounds_fit_as_gathered(&stump, &task, &demos, merge, &what("stump"));
            }
        }
    }
}
