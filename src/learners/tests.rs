//! Tests of the built-in weak learners and the CART core.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use ndarray::Array2;
use rand::Rng;

use super::cart::{Criterion, Node, Tree};
use super::*;
use crate::model::Scorer;
use crate::params::ParamGuard;

/// Owned training rows.
#[derive(Debug, Clone)]
struct Data {
    features: Array2<f64>,
    actions: Vec<usize>,
    num_actions: usize,
    targets: Vec<f64>,
    weights: Vec<f64>,
}

impl Data {
    fn new(
        features: Vec<Vec<f64>>,
        actions: Vec<usize>,
        num_actions: usize,
        targets: Vec<f64>,
        weights: Vec<f64>,
    ) -> Self {
        let d = features.first().map_or(0, Vec::len);
        let flat: Vec<f64> = features.iter().flatten().copied().collect();
        Data {
            features: Array2::from_shape_vec((features.len(), d), flat).unwrap(),
            actions,
            num_actions,
            targets,
            weights,
        }
    }

    /// One feature, unit weights.
    fn simple(x: &[f64], actions: &[usize], num_actions: usize, targets: &[f64]) -> Self {
        Data::new(
            x.iter().map(|&v| vec![v]).collect(),
            actions.to_vec(),
            num_actions,
            targets.to_vec(),
            vec![1.0; x.len()],
        )
    }

    fn rows(&self) -> Rows<'_> {
        Rows {
            features: self.features.view(),
            actions: &self.actions,
            num_actions: self.num_actions,
            targets: &self.targets,
            weights: &self.weights,
        }
    }

    /// Random rows on integer grids (`grids[f]` values per feature), random actions, targets
    /// (`±1` when `signs`, else uniform in `[-2, 2)`) and weights in `(0, 1]`.
    fn random(n: usize, grids: &[u32], num_actions: usize, signs: bool, seed: u64) -> Self {
        let mut rng = crate::rng::seeded(seed);
        let features = (0..n)
            .map(|_| {
                grids
                    .iter()
                    .map(|&g| rng.random_range(0..g) as f64)
                    .collect()
            })
            .collect();
        let actions = (0..n).map(|_| rng.random_range(0..num_actions)).collect();
        let targets = (0..n)
            .map(|_| {
                if signs {
                    if rng.random::<bool>() { 1.0 } else { -1.0 }
                } else {
                    rng.random_range(-2.0..2.0)
                }
            })
            .collect();
        let weights = (0..n).map(|_| 1.0 - rng.random::<f64>()).collect();
        Data::new(features, actions, num_actions, targets, weights)
    }

    /// Every integer grid point (per `grids`) with every action.
    fn grid_inputs(grids: &[u32], num_actions: usize) -> Vec<(Vec<f64>, usize)> {
        let mut points = vec![vec![]];
        for &g in grids {
            points = points
                .into_iter()
                .flat_map(|p: Vec<f64>| {
                    (0..g).map(move |v| {
                        let mut q = p.clone();
                        q.push(v as f64);
                        q
                    })
                })
                .collect();
        }
        points
            .into_iter()
            .flat_map(|p| (0..num_actions).map(move |a| (p.clone(), a)))
            .collect()
    }
}

/// The number of training rows (positive weight; and a non-zero target for classifiers) that
/// pass through each node.
fn node_counts(tree: &Tree<f64>, data: &Data, classifier: bool) -> Vec<usize> {
    let mut counts = vec![0; tree.nodes().len()];
    for i in 0..data.actions.len() {
        if data.weights[i] <= 0.0 || (classifier && data.targets[i] == 0.0) {
            continue;
        }
        let x = data.features.row(i).to_vec();
        let mut n = 0;
        counts[0] += 1;
        while let Some(child) = tree.nodes()[n].child(&x, data.actions[i]) {
            n = child;
            counts[n] += 1;
        }
    }
    counts
}

fn leaf(value: f64) -> Node<f64> {
    Node::Leaf { value }
}

// ---------------------------------------------------------------------------------------------
// Hand-worked splits.

/// Regression, one feature, weights (1, 1, 1, 3) on x = (1, 2, 3, 4), y = (1, 1, 5, 7).
/// With `gain = W_L W_R / W (mean_L - mean_R)^2`:
/// - t = 1.5: L {1} (W 1, mean 1), R (W 5, mean (1 + 5 + 21)/5 = 5.4): 5/6 * 4.4^2 = 16.13;
/// - t = 2.5: L {1, 1} (W 2, mean 1), R (W 4, mean (5 + 21)/4 = 6.5): 8/6 * 5.5^2 = 40.33;
/// - t = 3.5: L (W 3, mean 7/3), R {7} (W 3, mean 7): 9/6 * (14/3)^2 = 32.67.
///
/// The root splits at 2.5; its left child is pure (leaf 1); its right child {5 (w 1), 7 (w 3)}
/// splits at 3.5 into leaves 5 and 7. With `max_depth = 1` the right leaf is 6.5.
#[test]
fn regression_tree_hand_worked() {
    let mut data = Data::simple(
        &[1.0, 2.0, 3.0, 4.0],
        &[0, 0, 0, 0],
        1,
        &[1.0, 1.0, 5.0, 7.0],
    );
    data.weights = vec![1.0, 1.0, 1.0, 3.0];
    let learner = RegressionTree::default().with_min_samples_split(2);
    let model = learner
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    let expected = [
        Node::Split {
            feature: 0,
            threshold: 2.5,
            left: 1,
            right: 2,
        },
        leaf(1.0),
        Node::Split {
            feature: 0,
            threshold: 3.5,
            left: 3,
            right: 4,
        },
        leaf(5.0),
        leaf(7.0),
    ];
    assert_eq!(model.tree().nodes(), &expected[..]);
    assert_eq!(model.predict(&[0.0], 0), 1.0);
    assert_eq!(model.predict(&[3.0], 0), 5.0);
    assert_eq!(model.predict(&[10.0], 0), 7.0);

    let stump = learner
        .with_max_depth(Some(1))
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(
        stump.tree().nodes(),
        &[
            Node::Split {
                feature: 0,
                threshold: 2.5,
                left: 1,
                right: 2
            },
            leaf(1.0),
            leaf(6.5),
        ]
    );
    // The regression stump is the same depth-1 tree.
    let s = Stump::regressor()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(s.tree().nodes(), stump.tree().nodes());
}

/// Two-class gini with an action input. Rows (x, a, label, weight):
/// (0,0,+,1) (1,0,+,1) (2,0,-,1) (0,1,-,2) (1,1,-,1) (2,1,-,1); W = 7, W+ = 2.
/// With `gain = 2 W_L W_R / W (p_L - p_R)^2` (p = share of +1):
/// - x <= 0.5: L (W 3, p 1/3), R (W 4, p 1/4): 24/7 (1/12)^2 = 0.024;
/// - x <= 1.5: L (W 5, p 2/5), R (W 2, p 0): 20/7 0.16 = 0.457;
/// - action: a = 1 has p 0, a = 0 has p 2/3, so the one subset split is {1} | {0}:
///   24/7 (2/3)^2 = 1.524, the best.
///
/// Left ({1}) is pure -1. Right (a = 0: +, +, -): x <= 0.5 gives 2 (1 x 2/3)(1/2)^2 = 0.33,
/// x <= 1.5 gives 2 (2/3)(1)^2 = 1.33, so it splits at 1.5 into +1 and -1.
#[test]
fn classification_tree_hand_worked() {
    let data = Data::new(
        vec![
            vec![0.0],
            vec![1.0],
            vec![2.0],
            vec![0.0],
            vec![1.0],
            vec![2.0],
        ],
        vec![0, 0, 0, 1, 1, 1],
        2,
        vec![1.0, 1.0, -1.0, -1.0, -1.0, -1.0],
        vec![1.0, 1.0, 1.0, 2.0, 1.0, 1.0],
    );
    let learner = ClassificationTree::default().with_min_samples_split(2);
    assert!(learner.is_classifier());
    let model = learner
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(
        model.tree().nodes(),
        &[
            Node::ActionSplit {
                left_actions: vec![1],
                left: 1,
                right: 2
            },
            leaf(-1.0),
            Node::Split {
                feature: 0,
                threshold: 1.5,
                left: 3,
                right: 4
            },
            leaf(1.0),
            leaf(-1.0),
        ]
    );
    assert_eq!(model.predict(&[0.0], 0), 1.0);
    assert_eq!(model.predict(&[2.0], 0), -1.0);
    assert_eq!(model.predict(&[0.0], 1), -1.0);

    // With the default min_samples_split = 10, 6 rows are not split: the leaf is the weighted
    // majority, -1 (weight 5 against 2).
    let constant = ClassificationTree::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(constant.tree().nodes(), &[leaf(-1.0)]);
}

/// Targets depending on the action only, with a regression tree: four rows per action with
/// means (3, -1, 3, -1, 10). Breiman's order is a1, a3 (-1), a0, a2 (3), a4 (10); with n rows per
/// action, the prefix splits give
/// - {1, 3} | {0, 2, 4}: (2n 3n / 5n) (-1 - 16/3)^2 = 48.1 n;
/// - {0, 1, 2, 3} | {4}: (4n n / 5n) (1 - 10)^2 = 64.8 n, the best.
#[test]
fn action_subset_split_regression() {
    let means = [3.0, -1.0, 3.0, -1.0, 10.0];
    let mut rng = crate::rng::seeded(3);
    let (mut x, mut a, mut y) = (vec![], vec![], vec![]);
    for (act, &m) in means.iter().enumerate() {
        for _ in 0..4 {
            x.push(vec![rng.random_range(0..3) as f64]);
            a.push(act);
            y.push(m);
        }
    }
    let data = Data::new(x, a, 5, y, vec![1.0; 20]);
    let model = RegressionTree::default()
        .with_max_depth(Some(1))
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(
        model.tree().nodes(),
        &[
            Node::ActionSplit {
                left_actions: vec![0, 1, 2, 3],
                left: 1,
                right: 2
            },
            leaf(1.0),
            leaf(10.0),
        ]
    );
    // Unrestricted, the tree separates every action mean exactly.
    let full = RegressionTree::default()
        .with_min_samples_split(2)
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    for (act, &m) in means.iter().enumerate() {
        for v in 0..3 {
            assert_eq!(full.predict(&[v as f64], act), m);
        }
    }
}

/// Labels set by the action alone ({0, 2, 4} -> +1, {1, 3} -> -1) with noise features: the root
/// is the action split, {1, 3} on the left (share of +1 = 0), and the tree is exact.
#[test]
fn action_subset_split_classification() {
    let mut data = Data::random(200, &[3, 9, 9], 5, true, 11);
    for i in 0..200 {
        data.targets[i] = if data.actions[i].is_multiple_of(2) {
            1.0
        } else {
            -1.0
        };
    }
    let model = ClassificationTree::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(
        model.tree().nodes(),
        &[
            Node::ActionSplit {
                left_actions: vec![1, 3],
                left: 1,
                right: 2
            },
            leaf(-1.0),
            leaf(1.0),
        ]
    );
}

/// An action absent from a node goes to the heavier child. Action 0: 3 rows of +1 (weight 1
/// each); action 1: one row of -1; action 2 is never seen. The split is {1} (share 0) | {0}; the
/// right side is heavier (3 > 1), so action 2 goes right and gets +1.
#[test]
fn absent_actions_follow_the_heavier_side() {
    let data = Data::simple(
        &[0.0, 1.0, 2.0, 0.0],
        &[0, 0, 0, 1],
        3,
        &[1.0, 1.0, 1.0, -1.0],
    );
    let model = ClassificationTree::default()
        .with_min_samples_split(2)
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(
        model.tree().nodes(),
        &[
            Node::ActionSplit {
                left_actions: vec![1],
                left: 1,
                right: 2
            },
            leaf(-1.0),
            leaf(1.0),
        ]
    );
    assert_eq!(model.predict(&[0.0], 2), 1.0);
    // Heavier on the left: action 1 now weighs 5, and action 2 joins it.
    let mut heavy = data.clone();
    heavy.weights[3] = 5.0;
    let model = ClassificationTree::default()
        .with_min_samples_split(2)
        .fit(&heavy.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(
        model.tree().nodes()[0],
        Node::ActionSplit {
            left_actions: vec![1, 2],
            left: 1,
            right: 2
        }
    );
    assert_eq!(model.predict(&[0.0], 2), -1.0);
}

/// Three classes, one feature: x = (0, 0, 1, 1, 2, 2), labels = x. Gini gains
/// `W_L W_R / W sum_c (p_Lc - p_Rc)^2`: x <= 0.5 gives (2 * 4 / 6)(1 + 1/4 + 1/4) = 2 and
/// x <= 1.5 gives the same 2 by symmetry: a tie, so the lower threshold 0.5 wins; the right
/// child then splits at 1.5. A weighted leaf holds the weighted class shares.
#[test]
fn multiclass_tree_hand_worked() {
    let x = Array2::from_shape_vec((6, 1), vec![0.0, 0.0, 1.0, 1.0, 2.0, 2.0]).unwrap();
    let labels = [0, 0, 1, 1, 2, 2];
    let model = MultiClassTree::default()
        .with_min_samples_split(2)
        .fit(x.view(), &labels, 3, None)
        .unwrap();
    assert_eq!(
        model.tree().nodes(),
        &[
            Node::Split {
                feature: 0,
                threshold: 0.5,
                left: 1,
                right: 2
            },
            Node::Leaf {
                value: vec![1.0, 0.0, 0.0]
            },
            Node::Split {
                feature: 0,
                threshold: 1.5,
                left: 3,
                right: 4
            },
            Node::Leaf {
                value: vec![0.0, 1.0, 0.0]
            },
            Node::Leaf {
                value: vec![0.0, 0.0, 1.0]
            },
        ]
    );
    for v in 0..3 {
        assert_eq!(model.predict(&[v as f64]), Some(v));
    }
    // Weights: one state, labels (0, 1, 1) weighted (3, 1, 1): shares (0.6, 0.4, 0), class 0.
    let x = Array2::zeros((3, 1));
    let model = MultiClassTree::default()
        .fit(x.view(), &[0, 1, 1], 3, Some(&[3.0, 1.0, 1.0]))
        .unwrap();
    assert_eq!(model.probabilities(&[0.0]), Some(&[0.6, 0.4, 0.0][..]));
    assert_eq!(model.predict(&[0.0]), Some(0));
    // As a scorer: the shares, so the greedy action is the majority (ties to the lowest).
    let mut out = [0.0; 3];
    model.scores(0, &[0.0], &mut out);
    assert_eq!(out, [0.6, 0.4, 0.0]);
    assert!(model.check(1, 3, 1).is_ok());
    assert!(model.check(1, 4, 1).is_err());
    assert!(model.check(1, 3, 2).is_err());
    let tie = MultiClassTree::default()
        .fit(x.view(), &[2, 1, 0], 3, None)
        .unwrap();
    assert_eq!(tie.predict(&[0.0]), Some(0));
}

/// Entropy on the gini example of `classification_tree_hand_worked`: the decrease
/// `sum_c w_Lc ln(p_Lc / p_c) + w_Rc ln(p_Rc / p_c)` of the action split is, with p+ = 2/7,
/// `4 ln(1 / (5/7)) + 2 ln((2/3) / (2/7)) + 1 ln((1/3) / (5/7)) = 1.3459 + 1.6946 - 0.7621
/// = 2.2784` nats; x <= 1.5 gives `2 ln((2/5)/(2/7)) + 3 ln((3/5)/(5/7)) + 2 ln(1/(5/7))
/// = 0.6730 - 0.5232 + 0.6730 = 0.8228`: the action split again, and the same tree.
#[test]
fn entropy_hand_worked() {
    let data = Data::new(
        vec![
            vec![0.0],
            vec![1.0],
            vec![2.0],
            vec![0.0],
            vec![1.0],
            vec![2.0],
        ],
        vec![0, 0, 0, 1, 1, 1],
        2,
        vec![1.0, 1.0, -1.0, -1.0, -1.0, -1.0],
        vec![1.0, 1.0, 1.0, 2.0, 1.0, 1.0],
    );
    let gini = ClassificationTree::default().with_min_samples_split(2);
    let entropy = gini.with_criterion(Criterion::Entropy);
    let a = gini.fit(&data.rows(), &mut crate::rng::seeded(0)).unwrap();
    let b = entropy
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(a.tree().nodes(), b.tree().nodes());
    // The decreases quoted above, from the oracle of `best_root_split_matches_brute_force`.
    let all: Vec<usize> = (0..6).collect();
    let action = |i: usize| data.actions[i] == 1;
    let x15 = |i: usize| data.features[[i, 0]] <= 1.5;
    let g = |f: &dyn Fn(usize) -> bool| oracle_gain(&data, &all, Criterion::Entropy, f);
    assert_abs_diff_eq!(g(&action), 2.2784, epsilon = 1e-4);
    assert_abs_diff_eq!(g(&x15), 0.8228, epsilon = 1e-4);
}

// ---------------------------------------------------------------------------------------------
// An independent oracle for the best root split: every threshold of every feature and every
// subset of the actions, scored by impurities computed from scratch.

fn oracle_impurity(data: &Data, rows: &[usize], criterion: Criterion) -> f64 {
    let w: f64 = rows.iter().map(|&i| data.weights[i]).sum();
    if rows.is_empty() {
        return 0.0;
    }
    match criterion {
        Criterion::SquaredError => {
            let mean = rows
                .iter()
                .map(|&i| data.weights[i] * data.targets[i])
                .sum::<f64>()
                / w;
            rows.iter()
                .map(|&i| data.weights[i] * (data.targets[i] - mean).powi(2))
                .sum()
        }
        _ => {
            let pos: f64 = rows
                .iter()
                .filter(|&&i| data.targets[i] > 0.0)
                .map(|&i| data.weights[i])
                .sum();
            let shares = [pos / w, 1.0 - pos / w];
            if criterion == Criterion::Gini {
                w * (1.0 - shares.iter().map(|p| p * p).sum::<f64>())
            } else {
                -w * shares
                    .iter()
                    .filter(|&&p| p > 0.0)
                    .map(|p| p * p.ln())
                    .sum::<f64>()
            }
        }
    }
}

fn oracle_gain(
    data: &Data,
    rows: &[usize],
    criterion: Criterion,
    left: &dyn Fn(usize) -> bool,
) -> f64 {
    let (l, r): (Vec<usize>, Vec<usize>) = rows.iter().partition(|&&i| left(i));
    oracle_impurity(data, rows, criterion)
        - oracle_impurity(data, &l, criterion)
        - oracle_impurity(data, &r, criterion)
}

/// The best root split by brute force (every feature threshold, every action subset) with at
/// least `min_leaf` rows a side, and the gain of the root split the tree chose.
fn brute_force_root(
    data: &Data,
    tree: &Tree<f64>,
    criterion: Criterion,
    min_leaf: usize,
) -> (f64, f64) {
    let rows: Vec<usize> = (0..data.actions.len()).collect();
    let mut best = f64::NEG_INFINITY;
    let mut consider = |left: &dyn Fn(usize) -> bool| {
        let n_left = rows.iter().filter(|&&i| left(i)).count();
        if n_left >= min_leaf && rows.len() - n_left >= min_leaf {
            best = best.max(oracle_gain(data, &rows, criterion, left));
        }
    };
    for f in 0..data.features.ncols() {
        let mut values: Vec<f64> = data.features.column(f).to_vec();
        values.sort_by(f64::total_cmp);
        values.dedup();
        for t in values.windows(2) {
            let t = (t[0] + t[1]) / 2.0;
            consider(&|i| data.features[[i, f]] <= t);
        }
    }
    let k = data.num_actions;
    for mask in 1..(1u32 << k) - 1 {
        consider(&|i| mask & (1 << data.actions[i]) != 0);
    }
    let chosen = match &tree.nodes()[0] {
        Node::Leaf { .. } => f64::NAN,
        Node::Split {
            feature, threshold, ..
        } => oracle_gain(data, &rows, criterion, &|i| {
            data.features[[i, *feature]] <= *threshold
        }),
        Node::ActionSplit { left_actions, .. } => oracle_gain(data, &rows, criterion, &|i| {
            left_actions.contains(&data.actions[i])
        }),
    };
    (best, chosen)
}

/// The root split is the best over every feature threshold and every action subset (so
/// Breiman's ordering finds the best subset), for gini, entropy and squared error.
#[test]
fn best_root_split_matches_brute_force() {
    for seed in 0..12 {
        for criterion in [Criterion::Gini, Criterion::Entropy, Criterion::SquaredError] {
            let regression = criterion == Criterion::SquaredError;
            let mut data = Data::random(60, &[3, 5], 5, !regression, seed);
            // Make the action informative, so action splits compete.
            for i in 0..60 {
                if data.actions[i] == (seed as usize % 5) {
                    data.targets[i] = if regression {
                        data.targets[i] + 3.0
                    } else {
                        1.0
                    };
                }
            }
            let min_leaf = 1 + (seed as usize % 3) * 4;
            let tree = if regression {
                RegressionTree::default()
                    .with_max_depth(Some(1))
                    .with_min_samples_leaf(min_leaf)
                    .fit(&data.rows(), &mut crate::rng::seeded(0))
                    .unwrap()
                    .tree()
                    .clone()
            } else {
                ClassificationTree::default()
                    .with_criterion(criterion)
                    .with_max_depth(Some(1))
                    .with_min_samples_leaf(min_leaf)
                    .fit(&data.rows(), &mut crate::rng::seeded(0))
                    .unwrap()
                    .tree()
                    .clone()
            };
            let (best, chosen) = brute_force_root(&data, &tree, criterion, min_leaf);
            assert_relative_eq!(chosen, best, epsilon = 1e-9, max_relative = 1e-9);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Weights, sizes, ties.

/// A row of integer weight `k` is `k` copies of the row. Integer weights and dyadic targets
/// keep every sum exact, so the trees are identical (with `min_samples_split = 2` the count
/// rules cannot tell the two apart: a node of copies of one input cannot be split anyway).
#[test]
fn integer_weights_equal_duplicated_rows() {
    let mut rng = crate::rng::seeded(5);
    for signs in [true, false] {
        let mut data = Data::random(120, &[3, 9, 3], 4, signs, 21);
        if !signs {
            for t in &mut data.targets {
                *t = (*t * 8.0).round() / 8.0;
            }
        }
        data.weights = (0..120).map(|_| rng.random_range(1..4) as f64).collect();
        let mut dup = Data {
            weights: vec![],
            targets: vec![],
            actions: vec![],
            ..data.clone()
        };
        let mut rows = vec![];
        for i in 0..120 {
            for _ in 0..data.weights[i] as usize {
                rows.push(data.features.row(i).to_vec());
                dup.actions.push(data.actions[i]);
                dup.targets.push(data.targets[i]);
                dup.weights.push(1.0);
            }
        }
        dup.features = Array2::from_shape_vec((rows.len(), 3), rows.concat()).unwrap();
        let (a, b) = if signs {
            let l = ClassificationTree::default().with_min_samples_split(2);
            (
                l.fit(&data.rows(), &mut crate::rng::seeded(0))
                    .unwrap()
                    .tree()
                    .clone(),
                l.fit(&dup.rows(), &mut crate::rng::seeded(0))
                    .unwrap()
                    .tree()
                    .clone(),
            )
        } else {
            let l = RegressionTree::default().with_min_samples_split(2);
            (
                l.fit(&data.rows(), &mut crate::rng::seeded(0))
                    .unwrap()
                    .tree()
                    .clone(),
                l.fit(&dup.rows(), &mut crate::rng::seeded(0))
                    .unwrap()
                    .tree()
                    .clone(),
            )
        };
        assert!(a.nodes().len() > 5);
        assert_eq!(a, b);
    }
}

/// Rows of weight 0 are ignored entirely, as if absent.
#[test]
fn zero_weight_rows_are_absent() {
    let data = Data::random(150, &[3, 9, 9], 5, true, 8);
    let mut padded = data.clone();
    let extra = Data::random(40, &[3, 9, 9], 5, true, 9);
    padded.features = ndarray::concatenate![ndarray::Axis(0), data.features, extra.features];
    padded.actions.extend(&extra.actions);
    padded.targets.extend(&extra.targets);
    padded.weights.extend(std::iter::repeat_n(0.0, 40));
    let l = ClassificationTree::default();
    assert_eq!(
        l.fit(&data.rows(), &mut crate::rng::seeded(0)).unwrap(),
        l.fit(&padded.rows(), &mut crate::rng::seeded(0)).unwrap()
    );
}

/// Every internal node has at least `min_samples_split` rows, every leaf at least
/// `min_samples_leaf`, the depth is at most `max_depth`, and each constraint binds.
#[test]
fn size_and_depth_limits_hold() {
    let data = Data::random(600, &[3, 9, 9, 3], 5, true, 4);
    for (split, leaf, depth) in [
        (10, 1, None),
        (30, 1, None),
        (2, 7, None),
        (10, 1, Some(3)),
        (25, 10, Some(6)),
    ] {
        let model = ClassificationTree::default()
            .with_min_samples_split(split)
            .with_min_samples_leaf(leaf)
            .with_max_depth(depth)
            .fit(&data.rows(), &mut crate::rng::seeded(0))
            .unwrap();
        let tree = model.tree();
        let counts = node_counts(tree, &data, true);
        let mut smallest_leaf = usize::MAX;
        for (node, &n) in tree.nodes().iter().zip(&counts) {
            match node {
                Node::Leaf { .. } => smallest_leaf = smallest_leaf.min(n),
                _ => assert!(n >= split, "an internal node of {n} rows < {split}"),
            }
        }
        assert!(
            smallest_leaf >= leaf,
            "a leaf of {smallest_leaf} rows < {leaf}"
        );
        if leaf > 1 && split <= 2 * leaf {
            assert_eq!(
                smallest_leaf, leaf,
                "min_samples_leaf binds on random labels"
            );
        }
        if let Some(d) = depth {
            assert_eq!(tree.depth(), d, "random labels use the whole depth");
        }
        if leaf == 1 && depth.is_none() {
            // Growth stops only for size or purity: a leaf of at least `split` rows is pure or
            // holds copies of one input.
            let mut members: Vec<Vec<usize>> = vec![vec![]; tree.nodes().len()];
            for i in 0..data.actions.len() {
                let x = data.features.row(i).to_vec();
                members[tree.leaf_index(&x, data.actions[i]).unwrap()].push(i);
            }
            for rows in members.iter().filter(|r| r.len() >= split) {
                let pure = rows
                    .iter()
                    .all(|&i| data.targets[i] == data.targets[rows[0]]);
                let same = rows.iter().all(|&i| {
                    data.actions[i] == data.actions[rows[0]]
                        && data.features.row(i) == data.features.row(rows[0])
                });
                assert!(pure || same, "an impure leaf of {} rows", rows.len());
            }
        }
    }
    // A larger min_samples_split gives a smaller tree.
    let size = |split| {
        ClassificationTree::default()
            .with_min_samples_split(split)
            .fit(&data.rows(), &mut crate::rng::seeded(0))
            .unwrap()
            .tree()
            .nodes()
            .len()
    };
    assert!(size(40) < size(10));
}

/// Ties: identical feature columns split on the lowest feature; equal thresholds on the
/// lowest threshold; a feature split and an equal action split on the feature.
#[test]
fn ties_are_deterministic() {
    // x = (0, 1, 2, 3), labels (+, -, -, +): x <= 0.5 and x <= 2.5 both give
    // 2 (1 x 3 / 4)(1 - 1/3)^2 = 2/3 (x <= 1.5 gives 0), so 0.5 wins. Two copies of x: feature 0.
    let data = Data::new(
        (0..4).map(|v| vec![v as f64, v as f64]).collect(),
        vec![0; 4],
        1,
        vec![1.0, -1.0, -1.0, 1.0],
        vec![1.0; 4],
    );
    let stump = Stump::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(
        stump.tree().nodes()[0],
        Node::Split {
            feature: 0,
            threshold: 0.5,
            left: 1,
            right: 2
        }
    );
    // The feature equals the action: identical partitions, the feature wins.
    let data = Data::simple(
        &[0.0, 0.0, 1.0, 1.0],
        &[0, 0, 1, 1],
        2,
        &[1.0, 1.0, -1.0, -1.0],
    );
    let stump = Stump::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(
        stump.tree().nodes()[0],
        Node::Split {
            feature: 0,
            threshold: 0.5,
            left: 1,
            right: 2
        }
    );
    // Same input, same tree, byte for byte.
    let data = Data::random(500, &[3, 9, 9, 3], 5, true, 6);
    let a = serde_json::to_string(
        &ClassificationTree::default()
            .fit(&data.rows(), &mut crate::rng::seeded(0))
            .unwrap(),
    )
    .unwrap();
    let b = serde_json::to_string(
        &ClassificationTree::default()
            .fit(&data.rows(), &mut crate::rng::seeded(0))
            .unwrap(),
    )
    .unwrap();
    assert_eq!(a, b);
}

/// Leaf ties: equal weights of +1 and -1 give -1 (the lower class).
#[test]
fn leaf_ties_go_to_minus_one() {
    let data = Data::simple(&[0.0, 0.0], &[0, 0], 1, &[1.0, -1.0]);
    let model = ClassificationTree::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(model.tree().nodes(), &[leaf(-1.0)]);
}

/// Real-valued features (many distinct values: the sorting path at small nodes) give the same
/// tree as their ranks (integer codes: the counting path), up to the thresholds.
#[test]
fn real_and_integer_features_agree() {
    let mut data = Data::random(400, &[50, 7], 3, false, 12);
    let ranks = data.clone();
    // A strictly increasing map of each feature.
    data.features.mapv_inplace(|v| (v * 0.37 + 0.011).exp());
    let a = RegressionTree::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    let b = RegressionTree::default()
        .fit(&ranks.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(a.tree().nodes().len(), b.tree().nodes().len());
    for (p, q) in a.tree().nodes().iter().zip(b.tree().nodes()) {
        match (p, q) {
            (
                Node::Split {
                    feature: f,
                    left: l,
                    right: r,
                    ..
                },
                Node::Split {
                    feature: g,
                    left: m,
                    right: s,
                    ..
                },
            ) => {
                assert_eq!((f, l, r), (g, m, s));
            }
            _ => assert_eq!(p, q),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Bad input.

#[test]
fn bad_rows_are_rejected() {
    let good = Data::random(20, &[3, 3], 3, true, 1);
    type Fit = Box<dyn Fn(&Rows<'_>) -> Result<(), LearnerError>>;
    let learners: Vec<(&str, Fit)> = vec![
        (
            "tree",
            Box::new(|r| {
                ClassificationTree::default()
                    .fit(r, &mut crate::rng::seeded(0))
                    .map(|_| ())
            }),
        ),
        (
            "regression",
            Box::new(|r| {
                RegressionTree::default()
                    .fit(r, &mut crate::rng::seeded(0))
                    .map(|_| ())
            }),
        ),
        (
            "stump",
            Box::new(|r| {
                Stump::default()
                    .fit(r, &mut crate::rng::seeded(0))
                    .map(|_| ())
            }),
        ),
        (
            "linear",
            Box::new(|r| {
                LinearLeastSquares::default()
                    .fit(r, &mut crate::rng::seeded(0))
                    .map(|_| ())
            }),
        ),
    ];
    for (name, fit) in &learners {
        assert!(fit(&good.rows()).is_ok(), "{name}");
        let mut d = good.clone();
        d.features[[4, 1]] = f64::NAN;
        assert!(
            matches!(
                fit(&d.rows()),
                Err(LearnerError::BadValue {
                    row: 4,
                    field: "feature",
                    ..
                })
            ),
            "{name}"
        );
        let mut d = good.clone();
        d.weights[7] = -0.5;
        assert!(
            matches!(
                fit(&d.rows()),
                Err(LearnerError::BadValue {
                    row: 7,
                    field: "weight",
                    ..
                })
            ),
            "{name}"
        );
        let mut d = good.clone();
        d.targets[2] = f64::INFINITY;
        assert!(
            matches!(
                fit(&d.rows()),
                Err(LearnerError::BadValue {
                    row: 2,
                    field: "target",
                    ..
                })
            ),
            "{name}"
        );
        let mut d = good.clone();
        d.actions[9] = 3;
        assert_eq!(
            fit(&d.rows()),
            Err(LearnerError::Action {
                row: 9,
                action: 3,
                num_actions: 3
            }),
            "{name}"
        );
        let mut d = good.clone();
        d.weights = vec![0.0; 20];
        assert_eq!(fit(&d.rows()), Err(LearnerError::Empty), "{name}");
        let mut d = good.clone();
        d.weights.pop();
        assert!(
            matches!(
                fit(&d.rows()),
                Err(LearnerError::Length {
                    field: "weights",
                    ..
                })
            ),
            "{name}"
        );
        let empty = Data::new(vec![], vec![], 3, vec![], vec![]);
        assert_eq!(fit(&empty.rows()), Err(LearnerError::Empty), "{name}");
    }
    // A classifier with only zero targets has nothing to fit.
    let mut d = good.clone();
    d.targets = vec![0.0; 20];
    assert_eq!(
        ClassificationTree::default().fit(&d.rows(), &mut crate::rng::seeded(0)),
        Err(LearnerError::Empty)
    );
}

#[test]
fn bad_parameters_are_rejected() {
    let data = Data::random(20, &[3, 3], 3, true, 1);
    let name = |e: LearnerError| match e {
        LearnerError::Param(p) => p.name,
        e => panic!("not a parameter error: {e}"),
    };
    let tree = ClassificationTree::default();
    assert_eq!(
        name(
            tree.with_min_samples_split(1)
                .fit(&data.rows(), &mut crate::rng::seeded(0))
                .unwrap_err()
        ),
        "min_samples_split"
    );
    assert_eq!(
        name(
            tree.with_min_samples_leaf(0)
                .fit(&data.rows(), &mut crate::rng::seeded(0))
                .unwrap_err()
        ),
        "min_samples_leaf"
    );
    assert_eq!(
        name(
            tree.with_max_depth(Some(0))
                .fit(&data.rows(), &mut crate::rng::seeded(0))
                .unwrap_err()
        ),
        "max_depth"
    );
    assert_eq!(
        name(
            tree.with_criterion(Criterion::SquaredError)
                .fit(&data.rows(), &mut crate::rng::seeded(0))
                .unwrap_err()
        ),
        "criterion"
    );
    assert_eq!(
        name(
            RegressionTree::default()
                .with_min_samples_split(0)
                .fit(&data.rows(), &mut crate::rng::seeded(0))
                .unwrap_err()
        ),
        "min_samples_split"
    );
    assert_eq!(
        name(
            Stump::default()
                .with_min_samples_leaf(0)
                .fit(&data.rows(), &mut crate::rng::seeded(0))
                .unwrap_err()
        ),
        "min_samples_leaf"
    );
    for ridge in [0.0, -1.0, f64::NAN] {
        assert_eq!(
            name(
                LinearLeastSquares::default()
                    .with_ridge(ridge)
                    .fit(&data.rows(), &mut crate::rng::seeded(0))
                    .unwrap_err()
            ),
            "ridge"
        );
    }
    let mc = MultiClassTree::default().with_criterion(Criterion::SquaredError);
    let x = Array2::zeros((2, 1));
    assert_eq!(
        name(mc.fit(x.view(), &[0, 1], 2, None).unwrap_err()),
        "criterion"
    );
    assert_eq!(
        MultiClassTree::default()
            .fit(x.view(), &[0, 2], 2, None)
            .unwrap_err(),
        LearnerError::Action {
            row: 1,
            action: 2,
            num_actions: 2
        }
    );
    assert_eq!(
        MultiClassTree::default()
            .fit(x.view(), &[0, 1], 2, Some(&[0.0, 0.0]))
            .unwrap_err(),
        LearnerError::Empty
    );
    assert!(matches!(
        MultiClassTree::default()
            .fit(x.view(), &[0, 1], 2, Some(&[1.0, f64::NAN]))
            .unwrap_err(),
        LearnerError::BadValue {
            row: 1,
            field: "weight",
            ..
        }
    ));
    assert_eq!("entropy".parse::<Criterion>().unwrap(), Criterion::Entropy);
    assert!("gain".parse::<Criterion>().is_err());
}

// ---------------------------------------------------------------------------------------------
// The regression tree against smartcore's weighted regression tree.

/// smartcore's `DecisionTreeRegressor::fit_with_weights` (weighted CART, midpoint thresholds,
/// the same size rules; its `max_depth` counts the root as level 1, so ours + 1) gives the same
/// predictions on the same weighted data, on the training inputs and on new ones. Real-valued
/// and integer features; no action input (smartcore has no categorical splits).
#[test]
fn regression_tree_matches_smartcore() {
    use smartcore::linalg::basic::matrix::DenseMatrix;
    use smartcore::tree::decision_tree_regressor::{
        DecisionTreeRegressor, DecisionTreeRegressorParameters,
    };

    let mut rng = crate::rng::seeded(17);
    let n = 300;
    let sample = |rng: &mut crate::rng::Rng| {
        vec![
            rng.random::<f64>() * 4.0,
            rng.random_range(0..6) as f64,
            rng.random::<f64>(),
        ]
    };
    let x: Vec<Vec<f64>> = (0..n).map(|_| sample(&mut rng)).collect();
    let y: Vec<f64> = x
        .iter()
        .map(|r| (r[0] * 2.0).sin() + 0.3 * r[1] + rng.random::<f64>())
        .collect();
    let w: Vec<f64> = (0..n).map(|_| 0.2 + rng.random::<f64>() * 2.0).collect();
    let data = Data::new(x.clone(), vec![0; n], 1, y.clone(), w.clone());
    let test: Vec<Vec<f64>> = (0..500)
        .map(|_| sample(&mut rng))
        .chain(x.iter().cloned())
        .collect();
    let sm_x = DenseMatrix::from_2d_vec(&x).unwrap();
    let sm_test = DenseMatrix::from_2d_vec(&test).unwrap();
    for (split, leaf, depth) in [
        (10, 1, None),
        (2, 1, None),
        (10, 3, Some(3)),
        (5, 2, Some(6)),
        (40, 15, None),
    ] {
        let ours = RegressionTree::default()
            .with_min_samples_split(split)
            .with_min_samples_leaf(leaf)
            .with_max_depth(depth)
            .fit(&data.rows(), &mut crate::rng::seeded(0))
            .unwrap();
        let mut params = DecisionTreeRegressorParameters::default()
            .with_min_samples_split(split)
            .with_min_samples_leaf(leaf);
        if let Some(d) = depth {
            params = params.with_max_depth(d as u16 + 1);
        }
        let theirs = DecisionTreeRegressor::fit_with_weights(&sm_x, &y, &w, params).unwrap();
        let expected: Vec<f64> = theirs.predict(&sm_test).unwrap();
        // Small nodes often have several features that split their rows identically; the
        // trees then agree on the training rows but pick different features (we take the
        // lowest, smartcore a seeded shuffle), so new inputs are compared only when nodes are
        // large (min_samples_split >= 10).
        let from = if split >= 10 { 0 } else { 500 };
        for (p, e) in test.iter().zip(&expected).skip(from) {
            let got = ours.predict(p, 0);
            assert_relative_eq!(got, *e, epsilon = 1e-9, max_relative = 1e-9);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The linear learner.

/// One feature, three actions, ridge 1/7 (W = 7 in total).
/// - action 0: x = (0, 1, 2), y = (1, 3, 5), unit weights: xbar = 1, ybar = 3,
///   sum w (x - xbar)^2 = 2, sum w (x - xbar)(y - ybar) = 4, so
///   (2/7 + 1/7) theta = 4/7, theta = 4/3, b = 3 - 4/3 = 5/3;
/// - action 1: x = (0, 2), y = (4, 0), weights (1, 3): W_1 = 4, xbar = 1.5, ybar = 1,
///   sum w (x - xbar)^2 = 2.25 + 0.75 = 3, sum w (x - xbar)(y - ybar) = -4.5 - 1.5 = -6, so
///   (3/7 + 1/7) theta = -6/7, theta = -1.5, b = 1 + 1.5 * 1.5 = 3.25;
/// - action 2: no rows, k = 0.
#[test]
fn linear_hand_worked() {
    let data = Data::new(
        vec![vec![0.0], vec![1.0], vec![2.0], vec![0.0], vec![2.0]],
        vec![0, 0, 0, 1, 1],
        3,
        vec![1.0, 3.0, 5.0, 4.0, 0.0],
        vec![1.0, 1.0, 1.0, 1.0, 3.0],
    );
    let learner = LinearLeastSquares::default().with_ridge(1.0 / 7.0);
    assert!(!learner.is_classifier());
    let model = learner
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_abs_diff_eq!(model.predict(&[0.0], 0), 5.0 / 3.0, epsilon = 1e-12);
    assert_abs_diff_eq!(model.predict(&[3.0], 0), 5.0 / 3.0 + 4.0, epsilon = 1e-12);
    assert_abs_diff_eq!(model.predict(&[0.0], 1), 3.25, epsilon = 1e-12);
    assert_abs_diff_eq!(model.predict(&[2.0], 1), 0.25, epsilon = 1e-12);
    assert_eq!(model.predict(&[1.0], 2), 0.0);
    assert!(model.predict(&[1.0], 3).is_nan());
    assert!(model.predict(&[1.0, 2.0], 0).is_nan());
    // A tiny ridge recovers an exact line.
    let exact = LinearLeastSquares::default()
        .with_ridge(1e-12)
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_abs_diff_eq!(exact.slopes(0).unwrap()[0], 2.0, epsilon = 1e-9);
    assert_abs_diff_eq!(exact.intercepts()[0], 1.0, epsilon = 1e-9);
}

/// A singular design is handled by the ridge: with two identical feature columns the ridge
/// solution splits the slope evenly, `theta_1 = theta_2 = s / 2`, where `s` is the one-column
/// ridge solution with half the penalty (substitute `s = theta_1 + theta_2`); the predictions
/// agree. Fewer rows than features for an action is also fine.
#[test]
fn linear_singular_designs() {
    let one = Data::random(50, &[9], 2, false, 3);
    let mut two = one.clone();
    two.features = ndarray::concatenate![ndarray::Axis(1), one.features, one.features];
    let a = LinearLeastSquares::default()
        .with_ridge(0.02)
        .fit(&two.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    let b = LinearLeastSquares::default()
        .with_ridge(0.01)
        .fit(&one.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    for v in 0..9 {
        for act in 0..2 {
            let (p, q) = (
                a.predict(&[v as f64, v as f64], act),
                b.predict(&[v as f64], act),
            );
            assert_abs_diff_eq!(p, q, epsilon = 1e-10);
        }
    }
    let s = a.slopes(0).unwrap();
    assert_abs_diff_eq!(s[0], s[1], epsilon = 1e-12);
    // One row, three features.
    let tiny = Data::new(vec![vec![1.0, 2.0, 3.0]], vec![0], 1, vec![2.0], vec![1.0]);
    let m = LinearLeastSquares::default()
        .fit(&tiny.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_abs_diff_eq!(m.predict(&[1.0, 2.0, 3.0], 0), 2.0, epsilon = 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Saving and loading.

/// Every registered model type survives JSON through `Box<dyn WeakModel>` with identical
/// predictions, and its JSON names its type.
#[test]
fn weak_models_round_trip_through_json() {
    let data = Data::random(300, &[3, 9, 9, 3], 5, true, 2);
    let reg = Data::random(300, &[3, 9, 9, 3], 5, false, 2);
    fn fitted<L: WeakLearner>(learner: L, rows: &Rows<'_>) -> Box<dyn WeakModel> {
        Box::new(learner.fit(rows, &mut crate::rng::seeded(0)).unwrap())
    }
    let models: Vec<(&str, Box<dyn WeakModel>)> = vec![
        (
            "classification_tree",
            fitted(ClassificationTree::default(), &data.rows()),
        ),
        (
            "regression_tree",
            fitted(RegressionTree::default(), &reg.rows()),
        ),
        ("stump", fitted(Stump::default(), &data.rows())),
        ("stump", fitted(Stump::regressor(), &reg.rows())),
        ("linear", fitted(LinearLeastSquares::default(), &reg.rows())),
    ];
    let inputs = Data::grid_inputs(&[3, 9, 9, 3], 5);
    for (name, model) in &models {
        let json = serde_json::to_string(model).unwrap();
        assert!(
            json.starts_with(&format!("{{\"type\":\"{name}\"")),
            "{json:.60}"
        );
        let back: Box<dyn WeakModel> = serde_json::from_str(&json).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), json);
        assert!(back.check(5, 4).is_ok(), "{name}");
        assert!(back.check(5, 3).is_err(), "{name}");
        let mut out_a = [0.0; 5];
        let mut out_b = [0.0; 5];
        for (x, a) in &inputs {
            let p = model.predict(x, *a);
            assert!(p.is_finite());
            assert_eq!(p.to_bits(), back.predict(x, *a).to_bits(), "{name}");
            if *a == 0 {
                model.predict_actions(x, &mut out_a);
                back.predict_actions(x, &mut out_b);
                assert_eq!(out_a, out_b);
            }
        }
    }
    // The multi-class tree, through `Box<dyn Scorer>`.
    let labels: Vec<usize> = data.actions.clone();
    let mc: Box<dyn Scorer> = Box::new(
        MultiClassTree::default()
            .fit(data.features.view(), &labels, 5, None)
            .unwrap(),
    );
    let json = serde_json::to_string(&mc).unwrap();
    assert!(json.starts_with("{\"type\":\"multiclass_tree\""));
    let back: Box<dyn Scorer> = serde_json::from_str(&json).unwrap();
    let (mut a, mut b) = ([0.0; 5], [0.0; 5]);
    for (x, _) in Data::grid_inputs(&[3, 9, 9, 3], 1) {
        mc.scores(0, &x, &mut a);
        back.scores(0, &x, &mut b);
        assert_eq!(a, b);
    }
}

/// Models built from parts are checked, and so are models loaded from JSON.
#[test]
fn invalid_models_are_rejected() {
    let split = |left, right| Node::Split {
        feature: 0,
        threshold: 0.5,
        left,
        right,
    };
    let ok = Tree::new(1, Some(2), vec![split(1, 2), leaf(1.0), leaf(-1.0)]).unwrap();
    assert!(ClassificationTreeModel::new(ok.clone()).is_ok());
    assert!(StumpModel::new(ok.clone()).is_ok());
    for (nodes, what) in [
        (vec![], "at least one node"),
        (vec![split(1, 3), leaf(1.0), leaf(-1.0)], "child 3"),
        (vec![split(1, 1), leaf(1.0)], "two parents"),
        (
            vec![split(1, 2), leaf(1.0), leaf(-1.0), leaf(0.0)],
            "no parent",
        ),
        (
            vec![
                Node::Split {
                    feature: 1,
                    threshold: 0.5,
                    left: 1,
                    right: 2,
                },
                leaf(1.0),
                leaf(1.0),
            ],
            "feature 1",
        ),
        (
            vec![
                Node::Split {
                    feature: 0,
                    threshold: f64::NAN,
                    left: 1,
                    right: 2,
                },
                leaf(1.0),
                leaf(1.0),
            ],
            "threshold",
        ),
        (vec![leaf(f64::INFINITY)], "not finite"),
        (
            vec![
                Node::ActionSplit {
                    left_actions: vec![2],
                    left: 1,
                    right: 2,
                },
                leaf(1.0),
                leaf(1.0),
            ],
            "action 2",
        ),
        (
            vec![
                Node::ActionSplit {
                    left_actions: vec![1, 0],
                    left: 1,
                    right: 2,
                },
                leaf(1.0),
                leaf(1.0),
            ],
            "increasing",
        ),
    ] {
        let e = Tree::new(1, Some(2), nodes).unwrap_err().to_string();
        assert!(e.contains(what), "{e} lacks {what}");
    }
    assert!(
        Tree::new(
            1,
            None,
            vec![
                Node::ActionSplit {
                    left_actions: vec![0],
                    left: 1,
                    right: 2
                },
                leaf(1.0),
                leaf(1.0)
            ]
        )
        .is_err()
    );
    let half = Tree::new(1, Some(2), vec![split(1, 2), leaf(0.5), leaf(-1.0)]).unwrap();
    assert!(ClassificationTreeModel::new(half.clone()).is_err());
    assert!(RegressionTreeModel::new(half).is_ok());
    let deep = Tree::new(
        1,
        Some(2),
        vec![split(1, 2), leaf(1.0), split(3, 4), leaf(1.0), leaf(-1.0)],
    )
    .unwrap();
    assert!(StumpModel::new(deep).is_err());
    assert!(RegressionTreeModel::new(Tree::new(1, None, vec![leaf(1.0)]).unwrap()).is_err());
    assert!(LinearModel::new(2, vec![0.0, 1.0], vec![1.0; 3]).is_err());
    assert!(LinearModel::new(1, vec![f64::NAN], vec![1.0]).is_err());
    assert!(
        MultiClassTreeModel::new(
            3,
            Tree::new(
                1,
                None,
                vec![Node::Leaf {
                    value: vec![0.5, 0.5]
                }]
            )
            .unwrap()
        )
        .is_err()
    );
    // The same checks on load.
    let bad = r#"{"type":"classification_tree","tree":{"num_features":1,"num_actions":2,"nodes":[{"kind":"split","feature":0,"threshold":0.5,"left":1,"right":5},{"kind":"leaf","value":1.0},{"kind":"leaf","value":-1.0}]}}"#;
    let e = serde_json::from_str::<Box<dyn WeakModel>>(bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("child 5"), "{e}");
    let good = bad.replace("\"right\":5", "\"right\":2");
    let m: Box<dyn WeakModel> = serde_json::from_str(&good).unwrap();
    assert_eq!(m.predict(&[0.0], 0), 1.0);
    assert!(m.predict(&[], 0).is_nan());
    let half = good.replace("\"value\":1.0", "\"value\":0.5");
    assert!(serde_json::from_str::<Box<dyn WeakModel>>(&half).is_err());
}

#[test]
fn public_types_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<ClassificationTree>();
    check::<ClassificationTreeModel>();
    check::<RegressionTree>();
    check::<RegressionTreeModel>();
    check::<Stump>();
    check::<StumpModel>();
    check::<LinearLeastSquares>();
    check::<LinearModel>();
    check::<MultiClassTree>();
    check::<MultiClassTreeModel>();
    check::<Tree<f64>>();
    check::<LearnerError>();
}

/// Without state features the trees split on the action alone, and the linear learner is the
/// weighted mean of each action's targets.
#[test]
fn action_only_inputs() {
    let data = Data {
        features: Array2::zeros((6, 0)),
        actions: vec![0, 0, 1, 1, 2, 2],
        num_actions: 3,
        targets: vec![1.0, 1.0, -1.0, -1.0, 1.0, 3.0],
        weights: vec![1.0, 1.0, 1.0, 1.0, 1.0, 3.0],
    };
    let tree = ClassificationTree::default()
        .with_min_samples_split(2)
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(tree.predict(&[], 0), 1.0);
    assert_eq!(tree.predict(&[], 1), -1.0);
    let linear = LinearLeastSquares::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    // Action 2: (1 x 1 + 3 x 3) / 4 = 2.5.
    assert_eq!(linear.predict(&[], 2), 2.5);
    assert_eq!(linear.predict(&[], 1), -1.0);
    let reg = RegressionTree::default()
        .with_min_samples_split(2)
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(reg.predict(&[], 2), 2.5);
}

/// A walk of a tree's nodes one by one (independent of the compact copy and of the batch walk).
fn walk(tree: &Tree<f64>, x: &[f64], a: usize) -> f64 {
    let mut n = 0;
    while let Some(child) = tree.nodes()[n].child(x, a) {
        n = child;
    }
    match &tree.nodes()[n] {
        Node::Leaf { value } => *value,
        _ => unreachable!("the walk ends at a leaf"),
    }
}

/// Scoring every action at once (one walk, splitting the action set at action splits) and
/// scoring one action (the compact node copy) both equal a plain walk of the nodes, also for
/// more actions than the tree was fitted on.
#[test]
fn predictions_match_a_plain_walk() {
    let data = Data::random(800, &[3, 9, 9, 3], 5, true, 31);
    let c = ClassificationTree::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    let r = RegressionTree::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    let s = Stump::default()
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    let models: Vec<(&Tree<f64>, &dyn WeakModel)> =
        vec![(c.tree(), &c), (r.tree(), &r), (s.tree(), &s)];
    for (tree, model) in &models {
        for (x, _) in Data::grid_inputs(&[3, 9, 9, 3], 1) {
            for n in [5, 7] {
                let mut out = vec![0.0; n];
                model.predict_actions(&x, &mut out);
                for (b, &o) in out.iter().enumerate() {
                    assert_eq!(o, walk(tree, &x, b));
                    assert_eq!(model.predict(&x, b), o);
                }
            }
        }
        let mut out = [0.0; 5];
        model.predict_actions(&[1.0, 2.0], &mut out);
        assert!(out.iter().all(|v| v.is_nan()));
    }
    let splits = c
        .tree()
        .nodes()
        .iter()
        .filter(|n| matches!(n, Node::ActionSplit { .. }))
        .count();
    assert!(splits > 3, "the test needs action splits");
    // A tree with actions beyond 64 has no compact copy and walks the nodes.
    let wide = Tree::new(
        1,
        Some(70),
        vec![
            Node::ActionSplit {
                left_actions: vec![3, 65],
                left: 1,
                right: 2,
            },
            leaf(1.0),
            leaf(2.0),
        ],
    )
    .unwrap();
    let model = RegressionTreeModel::new(wide).unwrap();
    let mut out = vec![0.0; 70];
    model.predict_actions(&[0.0], &mut out);
    assert_eq!((out[3], out[65], out[4]), (1.0, 1.0, 2.0));
    assert_eq!(model.predict(&[0.0], 65), 1.0);
}

/// Batch prediction equals row-by-row prediction for every model, with contiguous and strided
/// feature views, extra feature columns ignored, and a NaN fill for inconsistent sizes.
#[test]
fn batch_predictions_match_rows() {
    let data = Data::random(800, &[3, 9, 9, 3], 5, true, 32);
    let reg = Data::random(800, &[3, 9, 9, 3], 5, false, 33);
    let models: Vec<Box<dyn WeakModel>> = vec![
        Box::new(
            ClassificationTree::default()
                .fit(&data.rows(), &mut crate::rng::seeded(0))
                .unwrap(),
        ),
        Box::new(
            RegressionTree::default()
                .fit(&reg.rows(), &mut crate::rng::seeded(0))
                .unwrap(),
        ),
        Box::new(
            Stump::default()
                .fit(&data.rows(), &mut crate::rng::seeded(0))
                .unwrap(),
        ),
        Box::new(
            LinearLeastSquares::default()
                .fit(&reg.rows(), &mut crate::rng::seeded(0))
                .unwrap(),
        ),
    ];
    let inputs: Vec<Vec<f64>> = Data::grid_inputs(&[3, 9, 9, 3], 1)
        .into_iter()
        .map(|(x, _)| x)
        .collect();
    let n = inputs.len();
    let x = Array2::from_shape_vec((n, 4), inputs.concat()).unwrap();
    // The same rows, column-major (a strided view), and with a fifth column the models ignore.
    let column_major = x.t().to_owned().reversed_axes();
    let wide = ndarray::concatenate![ndarray::Axis(1), x, Array2::from_elem((n, 1), 7.0)];
    for (i, model) in models.iter().enumerate() {
        let mut expected = vec![0.0; n * 5];
        for (r, row) in inputs.iter().enumerate() {
            model.predict_actions(row, &mut expected[r * 5..(r + 1) * 5]);
        }
        for view in [x.view(), column_major.view()] {
            let mut out = vec![0.0; n * 5];
            model.predict_rows(view, &mut out);
            assert_eq!(out, expected);
        }
        // The grid's rows reversed are no grid: the trees partition rows instead of boxes.
        let reversed = x.slice(ndarray::s![..;-1, ..]).to_owned();
        let mut out = vec![0.0; n * 5];
        model.predict_rows(reversed.view(), &mut out);
        let back: Vec<f64> = out.chunks(5).rev().flatten().copied().collect();
        assert_eq!(back, expected);
        // Adding scaled values equals predicting, then adding, bit for bit (grid or not).
        for view in [x.view(), reversed.view(), wide.view()] {
            let start: Vec<f64> = (0..n * 5).map(|i| (i as f64 * 0.37).sin()).collect();
            let mut predicted = vec![0.0; n * 5];
            model.predict_rows(view, &mut predicted);
            let by_hand: Vec<u64> = start
                .iter()
                .zip(&predicted)
                .map(|(o, p)| (o + -0.7 * p).to_bits())
                .collect();
            let mut added = start.clone();
            model.add_rows(view, -0.7, &mut added);
            let added: Vec<u64> = added.iter().map(|v| v.to_bits()).collect();
            assert_eq!(added, by_hand, "model {i}");
        }
        let mut bad_sum = vec![0.0; n * 5 - 1];
        model.add_rows(x.view(), 1.0, &mut bad_sum);
        assert!(bad_sum.iter().all(|v| v.is_nan()));
        // Trees read the first four columns of wider rows; the linear model needs exactly four.
        let mut out = vec![0.0; n * 5];
        model.predict_rows(wide.view(), &mut out);
        if i < 3 {
            assert_eq!(out, expected);
        } else {
            assert!(out.iter().all(|v| v.is_nan()));
        }
        let mut bad = vec![0.0; n * 5 - 1];
        model.predict_rows(x.view(), &mut bad);
        assert!(bad.iter().all(|v| v.is_nan()));
        let mut short = vec![0.0; n * 5];
        model.predict_rows(x.slice(ndarray::s![.., ..2]), &mut short);
        assert!(short.iter().all(|v| v.is_nan()));
        model.predict_rows(x.slice(ndarray::s![..0, ..]), &mut []);
    }
}

/// The root of a tree: `Some((feature, threshold))` for a feature split, `None` for a leaf.
fn root_split(tree: &Tree<f64>) -> Option<(usize, f64)> {
    match &tree.nodes()[0] {
        Node::Split {
            feature, threshold, ..
        } => Some((*feature, *threshold)),
        _ => None,
    }
}

#[test]
fn min_weight_fraction_leaf_keeps_light_rows_out_of_their_own_leaves() {
    // x = 0, 1, 2, 3 with classes -, -, +, + and weights 1, 1, 1, 7 (total 10). Unconstrained,
    // the pure split x <= 1.5 wins. With f = 0.25 (a leaf needs weight 2.5) its left side
    // (weight 2) is too light: the best allowed split is x <= 2.5 (3 | 7). With f = 0.4 (4) no
    // split keeps 4 on both sides, and the root (weight 10 >= 2 x 4) stays a leaf anyway.
    let mut data = Data::simple(&[0.0, 1.0, 2.0, 3.0], &[0; 4], 2, &[-1.0, -1.0, 1.0, 1.0]);
    data.weights = vec![1.0, 1.0, 1.0, 7.0];
    let fit = |f: f64| {
        ClassificationTree::default()
            .with_min_samples_split(2)
            .with_min_weight_fraction_leaf(f)
            .fit(&data.rows(), &mut crate::rng::seeded(0))
            .unwrap()
            .tree()
            .clone()
    };
    assert_eq!(root_split(&fit(0.0)), Some((0, 1.5)));
    let t = fit(0.25);
    assert_eq!(root_split(&t), Some((0, 2.5)));
    assert_eq!(
        t.num_leaves(),
        2,
        "the 3-weight side cannot split into 1.5-weight leaves"
    );
    assert_eq!(fit(0.4).num_leaves(), 1);
    // the same rule in the regression tree
    let r = RegressionTree::default()
        .with_min_samples_split(2)
        .with_min_weight_fraction_leaf(0.25)
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap();
    assert_eq!(root_split(r.tree()), Some((0, 2.5)));
    let e = ClassificationTree::default()
        .with_min_weight_fraction_leaf(0.6)
        .fit(&data.rows(), &mut crate::rng::seeded(0))
        .unwrap_err();
    assert!(e.to_string().contains("min_weight_fraction_leaf"), "{e}");
}

#[test]
fn action_encodings_give_the_same_function_with_different_trees() {
    // One constant state feature, 3 actions: action 1 is good (+1), actions 0 and 2 bad.
    let data = Data::simple(
        &[0.0; 6],
        &[0, 1, 2, 0, 1, 2],
        3,
        &[-1.0, 1.0, -1.0, -1.0, 1.0, -1.0],
    );
    let fit = |e: ActionEncoding| {
        ClassificationTree::default()
            .with_min_samples_split(2)
            .with_action_encoding(e)
            .fit(&data.rows(), &mut crate::rng::seeded(0))
            .unwrap()
    };
    let cat = fit(ActionEncoding::Categorical);
    let onehot = fit(ActionEncoding::Onehot);
    let ordinal = fit(ActionEncoding::Ordinal);
    // categorical: one subset split {1} | {0, 2}; one-hot: one split on column 1 + 1 (action 1's
    // indicator); ordinal: two thresholds on the action column (a <= 0.5, then a <= 1.5).
    assert!(matches!(cat.tree().nodes()[0], Node::ActionSplit { .. }));
    assert_eq!(cat.tree().num_leaves(), 2);
    assert_eq!(root_split(onehot.tree()), Some((2, 0.5)));
    assert_eq!(onehot.tree().num_leaves(), 2);
    assert_eq!(ordinal.tree().num_features(), 2);
    assert_eq!(ordinal.tree().num_leaves(), 3);
    let models: [&dyn WeakModel; 3] = [&cat, &onehot, &ordinal];
    for m in models {
        m.check(3, 1).unwrap();
        assert!(m.check(4, 1).is_err());
        let mut all = [0.0; 3];
        m.predict_actions(&[0.0], &mut all);
        assert_eq!(all, [-1.0, 1.0, -1.0]);
        for (a, want) in all.iter().enumerate() {
            assert_eq!(m.predict(&[0.0], a), *want);
        }
        let x = Array2::from_shape_vec((2, 1), vec![0.0, 5.0]).unwrap();
        let mut rows = [0.0; 6];
        m.predict_rows(x.view(), &mut rows);
        assert_eq!(&rows[..3], &all);
    }
    // saved: categorical models as before (no `encoded`), encoded ones with it; both load back
    let cat_json = serde_json::to_string(&cat).unwrap();
    assert!(!cat_json.contains("encoded"), "{cat_json}");
    let json = serde_json::to_string(&onehot).unwrap();
    assert!(
        json.contains(r#""encoded":{"encoding":"onehot","num_actions":3}"#),
        "{json}"
    );
    let back: ClassificationTreeModel = serde_json::from_str(&json).unwrap();
    assert_eq!(back, onehot);
    // an encoded tree that reads the action as well is refused
    let bad = json.replace(r#""num_actions":null"#, r#""num_actions":3"#);
    assert!(serde_json::from_str::<ClassificationTreeModel>(&bad).is_err());
    // the multi-class tree has no action input
    let e = MultiClassTree::default()
        .with_action_encoding(ActionEncoding::Onehot)
        .check()
        .unwrap_err();
    assert!(e.to_string().contains("action_encoding"), "{e}");
}

#[test]
fn a_stump_fixes_its_depth_and_split_size() {
    assert_eq!(Stump::default().params.max_depth, Some(1));
    assert!(Stump::default().with_max_depth(Some(2)).check().is_err());
    assert!(Stump::default().with_min_samples_split(3).check().is_err());
    assert!(
        RegressionTree::default()
            .with_criterion(Criterion::Gini)
            .check()
            .is_err()
    );
}

#[test]
fn round_fitters_refuse_bad_rows_as_fit_does() {
    // The trees' round fitters take their fast path on valid rows only; on anything else they
    // fit the gathered rows, so the error is the one `fit` gives. Zero-weight and zero-target
    // rows are dropped the same way.
    let points = Array2::from_shape_vec((3, 2), vec![0.0, 1.0, 2.0, -0.0, 1.5, 4.0]).unwrap();
    let mut bad_points = points.clone();
    bad_points[[1, 0]] = f64::NAN;
    let point = [0, 1, 2, 1, 0, 2, 2];
    let actions = [0, 1, 1, 0, 2, 1, 0];
    let targets = [1.0, -1.0, 0.5, 0.0, -2.0, 1.0, -1.0];
    let weights = [1.0, 0.5, 0.0, 1.0, 2.0, 1.0, 1.0];
    let rows = PointRows {
        point: &point,
        actions: &actions,
        num_actions: 3,
        targets: &targets,
        weights: &weights,
    };
    let nan = [1.0, f64::NAN, 0.5, 0.0, -2.0, 1.0, -1.0];
    let negative = [1.0, 0.5, 0.0, -1.0, 2.0, 1.0, 1.0];
    let zero = [0.0; 7];
    let far = [0, 1, 2, 1, 3, 2, 2];
    let cases = [
        ("valid", rows),
        (
            "nan target",
            PointRows {
                targets: &nan,
                ..rows
            },
        ),
        (
            "negative weight",
            PointRows {
                weights: &negative,
                ..rows
            },
        ),
        (
            "no weight",
            PointRows {
                weights: &zero,
                ..rows
            },
        ),
        (
            "action",
            PointRows {
                num_actions: 2,
                ..rows
            },
        ),
        (
            "short",
            PointRows {
                targets: &targets[1..],
                ..rows
            },
        ),
        (
            "point",
            PointRows {
                point: &far,
                ..rows
            },
        ),
    ];
    let tree = ClassificationTree::default().with_min_samples_split(2);
    let regression = RegressionTree::default().with_min_samples_split(2);
    for (name, rows) in cases {
        let valid = rows.is_valid(points.nrows());
        assert_eq!(valid, name == "valid", "{name}");
        for (x, finite) in [(&points, true), (&bad_points, false)] {
            let what = format!("{name}, finite points {finite}");
            let mut buf = Vec::new();
            if name == "point" {
                // a point out of range: gathering refuses it by name, and so does every fitter
                let e = rows.gather(x.view(), &mut buf).unwrap_err();
                assert!(matches!(e, LearnerError::Point { .. }), "{e}");
                assert!(e.to_string().contains("out of range"), "{e}");
                for got in [
                    tree.round_fitter(x.view())
                        .fit(&rows, &mut crate::rng::seeded(0))
                        .map(|_| ()),
                    regression
                        .round_fitter(x.view())
                        .fit(&rows, &mut crate::rng::seeded(0))
                        .map(|_| ()),
                    EachRound::new(&tree, x.view())
                        .fit(&rows, &mut crate::rng::seeded(0))
                        .map(|_| ()),
                ] {
                    assert_eq!(got.unwrap_err().to_string(), e.to_string(), "{what}");
                }
                continue;
            }
            let gathered = rows.gather(x.view(), &mut buf).unwrap();
            let expected = tree.fit(&gathered, &mut crate::rng::seeded(0));
            let got = tree
                .round_fitter(x.view())
                .fit(&rows, &mut crate::rng::seeded(0));
            // (Debug: a NaN in the error is not equal to itself.)
            assert_eq!(format!("{got:?}"), format!("{expected:?}"), "{what}");
            let expected = regression.fit(&gathered, &mut crate::rng::seeded(0));
            let got = regression
                .round_fitter(x.view())
                .fit(&rows, &mut crate::rng::seeded(0));
            assert_eq!(format!("{got:?}"), format!("{expected:?}"), "{what}");
            if name == "valid" {
                assert_eq!(got.is_ok(), finite, "{what}");
            }
        }
    }
}
