//! The speed-ups of the tree grower and the booster (issue 11, item 2) change no number: the
//! scorers' JSON hashes and the criterion `T` of the boosters at their defaults (the paper's
//! literal `D_C`, `merge_points = false`), and the JSON of single trees grown on synthetic rows
//! with real-valued features (the grower's sorting path), pinned from the code before them
//! (main at 03e3d8d).
//!
//! `tests/merge_points.rs` and `tests/pinned.rs` pin the merged rows and the older defaults; this
//! file pins what they do not: the literal training sets of highway-random at `H_E = 50` (the
//! benchmark's fit), each tree option the booster passes on, and every tree type on data whose
//! features are neither small integer grids nor shared between rows.

use ndarray::Array2;
use rand::Rng;
use rcal::env::GarnetParams;
use rcal::experiments::{ExperimentConfig, ExperimentKind, Preset};
use rcal::learners::{
    ClassificationTree, Criterion, MultiClassTree, RegressionTree, Rows, Stump, WeakLearner,
};
use serde_json::{Value, json};

mod pins;
use pins::{fingerprint, fnv1a};

/// A configuration, an algorithm, its parameters, `H_E`, the dataset, and the pinned fingerprint.
type Case<'a> = (
    &'a ExperimentConfig,
    &'static str,
    Value,
    usize,
    usize,
    (u64, u64),
);

#[test]
fn literal_boosters_give_the_pinned_scorers_and_t() {
    let highway = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    let random = ExperimentConfig::preset(ExperimentKind::HighwayRandom, Preset::Quick);
    let mut garnet = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Quick);
    garnet.garnet = GarnetParams::default().sizes(vec![6, 5]).actions(3);
    let cases: Vec<Case<'_>> = vec![
        (
            &random,
            "rcal",
            json!({}),
            50,
            0,
            (0xdb2ececacf743978, 0x3fb19c95c228d2a5),
        ),
        (
            &random,
            "rcal",
            json!({}),
            50,
            1,
            (0x12a7547d28f29a62, 0x3fb5cbeeb8f2c221),
        ),
        (
            &random,
            "boosted",
            json!({}),
            50,
            2,
            (0x29ac64a4a0d98848, 0x3faf7f9607302485),
        ),
        (
            &random,
            "rcal",
            json!({"criterion": "entropy"}),
            20,
            0,
            (0x2093819fc56e3ac3, 0x3fdd4762132c9beb),
        ),
        (
            &random,
            "rcal",
            json!({"learner": "stump"}),
            50,
            0,
            (0xc4ba224dc8b26ca6, 0x3ff290a32dcb3018),
        ),
        (
            &random,
            "rcal",
            json!({"learner": "regression-tree"}),
            50,
            0,
            (0x182a8658adac1e2c, 0x3fd3c7ba1c272f3c),
        ),
        (
            &random,
            "rcal",
            json!({"min_samples_leaf": 3, "min_weight_fraction_leaf": 0.002, "max_depth": 9}),
            50,
            0,
            (0x52d2cfa73625282b, 0x3fc433e769ee6820),
        ),
        (
            &random,
            "rcal",
            json!({"action_encoding": "onehot"}),
            20,
            1,
            (0x8178824f9a6182b4, 0x3fb1e881ab776df2),
        ),
        (
            &random,
            "rcal",
            json!({"action_encoding": "ordinal"}),
            20,
            1,
            (0x00e2c9a09a1781b0, 0x3fda432123cfe5a9),
        ),
        (
            &highway,
            "rcal",
            json!({}),
            50,
            0,
            (0xb0bb6cd6e73384bc, 0x3f990aeeaf66be2e),
        ),
        (
            &garnet,
            "rcal",
            json!({}),
            50,
            0,
            (0x9fec5d376ab3fede, 0x3fb26017d5236dfc),
        ),
        (
            &garnet,
            "tree",
            json!({"criterion": "entropy"}),
            50,
            1,
            (0xc32f31f156e1245e, 0x3fca66de47e1c793),
        ),
    ];
    let mut bad = Vec::new();
    for (config, algorithm, params, h_e, k, want) in cases {
        let got = fingerprint(config, algorithm, &params, h_e, k);
        if got != want {
            bad.push(format!(
                "{} {algorithm} {params} H_E={h_e} dataset {k}: got ({:#x}, {:#x}), pinned ({:#x}, {:#x})",
                config.experiment, got.0, got.1, want.0, want.1
            ));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Synthetic rows: `n` rows of `d` features, the first real-valued (a few repeated values
/// among uniform draws), the others small integer grids, 4 actions, signed targets and
/// positive weights spanning two orders of magnitude.
struct Synthetic {
    features: Array2<f64>,
    actions: Vec<usize>,
    targets: Vec<f64>,
    weights: Vec<f64>,
}

impl Synthetic {
    fn new(n: usize, d: usize, seed: u64) -> Self {
        let mut rng = rcal::rng::seeded(seed);
        let features = Array2::from_shape_fn((n, d), |(_, j)| match j {
            0 if rng.random_bool(0.2) => 0.5,
            0 => rng.random::<f64>() * 10.0 - 5.0,
            1 => rng.random_range(0..50) as f64 * 0.25,
            _ => rng.random_range(0..(3 + j as u32)) as f64,
        });
        let actions = (0..n).map(|_| rng.random_range(0..4)).collect();
        let targets = features
            .rows()
            .into_iter()
            .map(|x| x[0].sin() + 0.3 * x[1] - 1.5 + rng.random::<f64>() - 0.5)
            .collect();
        let weights = (0..n)
            .map(|_| 10f64.powf(rng.random::<f64>() * 2.0 - 1.0))
            .collect();
        Synthetic {
            features,
            actions,
            targets,
            weights,
        }
    }

    fn rows(&self) -> Rows<'_> {
        Rows {
            features: self.features.view(),
            actions: &self.actions,
            num_actions: 4,
            targets: &self.targets,
            weights: &self.weights,
        }
    }
}

fn hash_json<T: serde::Serialize>(value: &T) -> u64 {
    fnv1a(serde_json::to_string(value).unwrap().as_bytes())
}

#[test]
fn trees_on_real_valued_rows_give_the_pinned_models() {
    let rng = &mut rcal::rng::seeded(0);
    let mut got = Vec::new();
    for (seed, n) in [(1, 300), (2, 1500)] {
        let s = Synthetic::new(n, 3, seed);
        let rows = s.rows();
        let tree = ClassificationTree::default();
        got.push(hash_json(&tree.fit(&rows, rng).unwrap()));
        let entropy = tree
            .with_criterion(Criterion::Entropy)
            .with_min_samples_leaf(2);
        got.push(hash_json(&entropy.fit(&rows, rng).unwrap()));
        let light = tree
            .with_min_weight_fraction_leaf(0.01)
            .with_max_depth(Some(6));
        got.push(hash_json(&light.fit(&rows, rng).unwrap()));
        got.push(hash_json(
            &RegressionTree::default().fit(&rows, rng).unwrap(),
        ));
        let shallow = RegressionTree::default()
            .with_min_samples_split(4)
            .with_max_depth(Some(5));
        got.push(hash_json(&shallow.fit(&rows, rng).unwrap()));
        got.push(hash_json(&Stump::default().fit(&rows, rng).unwrap()));
        got.push(hash_json(&Stump::regressor().fit(&rows, rng).unwrap()));
        let multi = MultiClassTree::default()
            .fit(s.features.view(), &s.actions, 4, Some(&s.weights))
            .unwrap();
        got.push(hash_json(&multi));
    }
    let want: [u64; 16] = [
        0x16d1a00f7ed3832e,
        0x3015315e0d92d79b,
        0xe81e238e1d895726,
        0x4923762c947689be,
        0x7f98ee0eca46b01b,
        0x05922a0752c76ab9,
        0x888ab29ed18de9ce,
        0x4440ba80368d15d9,
        0xe94d6552e429c437,
        0xcfb153a5b1a762b9,
        0x6ef5447b61250409,
        0xa448cdd5efe17983,
        0x38459350dd0b374a,
        0xd4cdec00ba42b2e7,
        0xf1e43ac8efc557c6,
        0xc68abf8d46b686a2,
    ];
    assert_eq!(
        got,
        want,
        "got {:#x?}",
        got.iter().map(|h| format!("{h:#x}")).collect::<Vec<_>>()
    );
}
