//! Fitting the built-in weak learners on Highway-like rows.
//!
//! `fit/*`: 1,500 rows of four integer state features on the Highway's grids (`v` in 0..3, `xb`
//! and `yr` in 0..9, `xr` in 0..3), five actions, random `±1` targets and weights in `(0, 1]`,
//! all from a fixed seed: the shape of one boosting round's training set, with labels that
//! carry no structure (so the trees grow to their full size: the worst case). The booster fits
//! 30 such sets per RCAL run, so a tree fit must stay well under 0.3 ms.
//!
//! `highway_round/*`: an RCAL-like training set on the real Highway: 5 expert trajectories of
//! 50 steps and 1,000 random transitions, the paper's point masses (`(s_i, a_E)` at `-1/N_E`,
//! `(s_i, a*_i)` at `+1/N_E`, `(s_j, a_j)` at `lambda/N_P sgn R_j`, `(s'_j, b*_j)` at
//! `-gamma lambda/N_P sgn R_j`, with random signs and `b*` standing in for a mid-run `q`),
//! coincident points merged.
//!
//! Run briefly with `cargo bench --bench learners -- --warm-up-time 1 --measurement-time 3`.

use std::collections::BTreeMap;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use ndarray::Array2;
use rand::Rng;
use rcal::data::sample_trajectories;
use rcal::env::Highway;
use rcal::learners::{
    ClassificationTree, LinearLeastSquares, MultiClassTree, RegressionTree, Rows, Stump,
    WeakLearner, WeakModel,
};
use rcal::policy::{DeterministicPolicy, UniformPolicy};

struct Data {
    features: Array2<f64>,
    actions: Vec<usize>,
    targets: Vec<f64>,
    weights: Vec<f64>,
}

fn highway_like(n: usize, seed: u64) -> Data {
    let mut rng = rcal::rng::seeded(seed);
    let grids = [3u32, 9, 9, 3];
    let features = Array2::from_shape_fn((n, 4), |(_, f)| rng.random_range(0..grids[f]) as f64);
    let actions = (0..n).map(|_| rng.random_range(0..5usize)).collect();
    let targets = (0..n)
        .map(|_| if rng.random::<bool>() { 1.0 } else { -1.0 })
        .collect();
    let weights = (0..n).map(|_| 1.0 - rng.random::<f64>()).collect();
    Data {
        features,
        actions,
        targets,
        weights,
    }
}

fn rows(d: &Data) -> Rows<'_> {
    Rows {
        features: d.features.view(),
        actions: &d.actions,
        num_actions: 5,
        targets: &d.targets,
        weights: &d.weights,
    }
}

fn bench_fit<L: WeakLearner>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    learner: &L,
    d: &Data,
) {
    c.bench_with_input(BenchmarkId::new(name, d.actions.len()), d, |b, d| {
        b.iter(|| {
            learner
                .fit(&rows(d), &mut rcal::rng::seeded(0))
                .expect("fit")
        })
    });
}

fn learners(c: &mut Criterion) {
    let mut group = c.benchmark_group("fit");
    {
        let n = 1500;
        let d = highway_like(n, 7);
        bench_fit(
            &mut group,
            "classification_tree",
            &ClassificationTree::default(),
            &d,
        );
        bench_fit(
            &mut group,
            "classification_tree_entropy",
            &ClassificationTree::default().with_criterion(rcal::learners::Criterion::Entropy),
            &d,
        );
        bench_fit(
            &mut group,
            "regression_tree",
            &RegressionTree::default(),
            &d,
        );
        bench_fit(&mut group, "stump", &Stump::default(), &d);
        bench_fit(&mut group, "linear", &LinearLeastSquares::default(), &d);
        let tree = MultiClassTree::default();
        group.bench_with_input(BenchmarkId::new("multiclass_tree", n), &d, |b, d| {
            b.iter(|| {
                tree.fit(d.features.view(), &d.actions, 5, Some(&d.weights))
                    .expect("fit")
            })
        });
    }
    // Scaling of the paper's tree with the number of rows.
    for n in [300, 6000] {
        let d = highway_like(n, 7);
        bench_fit(
            &mut group,
            "classification_tree",
            &ClassificationTree::default(),
            &d,
        );
    }
    group.finish();
}

/// The RCAL-like training set described in the module docs.
fn highway_round(seed: u64) -> Data {
    let highway = Highway::default();
    let mdp = highway.sparse();
    let expert = DeterministicPolicy::new(highway.expert().expect("expert").policy, 5).unwrap();
    let mut rng = rcal::rng::seeded(seed);
    let d_e = sample_trajectories(&mdp, &expert, 5, 50, 0, &mut rng);
    let random = sample_trajectories(&mdp, &UniformPolicy { num_actions: 5 }, 20, 50, 5, &mut rng);
    let (lambda, gamma) = (0.1, mdp.gamma());
    let (n_e, n_p) = (d_e.len() as f64, (d_e.len() + random.len()) as f64);
    let mut mass: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    for t in &d_e {
        let a_star = if t.action == 0 { 1 } else { 0 };
        *mass.entry((t.state, t.action)).or_default() -= 1.0 / n_e;
        *mass.entry((t.state, a_star)).or_default() += 1.0 / n_e;
    }
    for t in d_e.iter().chain(&random) {
        let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
        let b_star = rng.random_range(0..5usize);
        *mass.entry((t.state, t.action)).or_default() += lambda / n_p * sign;
        *mass.entry((t.next_state, b_star)).or_default() -= gamma * lambda / n_p * sign;
    }
    mass.retain(|_, w| *w != 0.0);
    let points: Vec<((usize, usize), f64)> = mass.into_iter().collect();
    let features = Array2::from_shape_fn((points.len(), 4), |(i, f)| {
        mdp.features()[[points[i].0.0, f]]
    });
    Data {
        features,
        actions: points.iter().map(|p| p.0.1).collect(),
        targets: points.iter().map(|p| p.1.signum()).collect(),
        weights: points.iter().map(|p| p.1.abs()).collect(),
    }
}

fn rcal_like(c: &mut Criterion) {
    let d = highway_round(3);
    let mut group = c.benchmark_group("highway_round");
    bench_fit(
        &mut group,
        "classification_tree",
        &ClassificationTree::default(),
        &d,
    );
    bench_fit(
        &mut group,
        "regression_tree",
        &RegressionTree::default(),
        &d,
    );
    bench_fit(&mut group, "stump", &Stump::default(), &d);
    bench_fit(&mut group, "linear", &LinearLeastSquares::default(), &d);
    // Scoring all 729 states x 5 actions with one fitted tree, state by state and as one batch
    // (the booster scores each new tree at its data points, and the final policy at every
    // state).
    let tree = ClassificationTree::default()
        .fit(&rows(&d), &mut rcal::rng::seeded(0))
        .expect("fit");
    let states = Highway::default().sparse().features().clone();
    group.bench_function("classification_tree/predict_729x5", |b| {
        let mut out = [0.0; 5];
        b.iter(|| {
            let mut sum = 0.0;
            for s in states.rows() {
                tree.predict_actions(s.as_slice().expect("contiguous"), &mut out);
                sum += out[0];
            }
            sum
        })
    });
    group.bench_function("classification_tree/predict_rows_729x5", |b| {
        let mut out = vec![0.0; states.nrows() * 5];
        b.iter(|| {
            tree.predict_rows(states.view(), &mut out);
            out[0]
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = learners, rcal_like
}
criterion_main!(benches);
