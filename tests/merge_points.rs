//! `merge_points = true` is the booster of rcal before the paper's literal `D_C` became the
//! default, bit for bit: the scorers' JSON hashes and the criterion `T` pinned below were computed
//! with that code (commit 5075c47, without the option) on the experiments' own datasets. The tree
//! baseline and the regression learners, which the change does not touch, are pinned at their
//! defaults.

use rcal::env::GarnetParams;
use rcal::experiments::{ExperimentConfig, ExperimentKind, Preset};
use serde_json::{Value, json};

mod pins;
use pins::fingerprint;

type Case = (
    ExperimentConfig,
    &'static str,
    Value,
    usize,
    usize,
    (u64, u64),
);

fn cases() -> Vec<Case> {
    let highway = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    let random = ExperimentConfig::preset(ExperimentKind::HighwayRandom, Preset::Quick);
    let mut garnet = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Quick);
    garnet.garnet = GarnetParams::default().sizes(vec![6, 5]).actions(3);
    let merged = json!({"merge_points": true});
    let with = |extra: Value| {
        let mut m = merged.as_object().unwrap().clone();
        m.extend(extra.as_object().unwrap().clone());
        Value::Object(m)
    };
    vec![
        (
            highway.clone(),
            "rcal",
            with(json!({})),
            20,
            0,
            (0x870ea4825079cda2, 0x3fcb1f9e18cc8377),
        ),
        (
            highway.clone(),
            "boosted",
            with(json!({})),
            50,
            1,
            (0x9df3f7ed2cfde339, 0x3fe3418e19a80622),
        ),
        (
            random.clone(),
            "rcal",
            with(json!({})),
            20,
            0,
            (0xda1a8af581c09dad, 0x3fe235c384814155),
        ),
        (
            random.clone(),
            "rcal",
            with(json!({"max_depth": 3, "lambda": 1.0})),
            5,
            2,
            (0xcd52d4a324520dd5, 0x3fddfc92f33998dd),
        ),
        (
            random,
            "rcal",
            with(json!({"learner": "stump", "rounds": 10})),
            20,
            3,
            (0x4096308084401972, 0x3ff290a32dcb3018),
        ),
        (
            garnet.clone(),
            "rcal",
            with(json!({"min_samples_split": 2})),
            50,
            0,
            (0x2e25c4d0cf1bc019, 0x3f96f1d390cc5679),
        ),
        (
            garnet.clone(),
            "boosted",
            with(json!({"criterion": "entropy"})),
            10,
            1,
            (0xc75ac1364b8e19e2, 0x3fe53072541c9ccf),
        ),
        (
            garnet.clone(),
            "rcal",
            json!({"learner": "regression-tree"}),
            50,
            2,
            (0xce0efdd7daff2dec, 0x3fc2e6be27ad0993),
        ),
        (
            garnet,
            "tree",
            json!({}),
            50,
            0,
            (0xae3197f45d475b0b, 0x3fcf4ec577462bb2),
        ),
        (
            highway,
            "tree",
            json!({"max_depth": 4}),
            20,
            0,
            (0x21a5bb2a61337f25, 0x3fe13195ca97a443),
        ),
    ]
}

#[test]
fn merged_points_reproduce_the_previous_booster_bit_for_bit() {
    for (config, algorithm, params, h_e, k, want) in cases() {
        let got = fingerprint(&config, algorithm, &params, h_e, k);
        assert_eq!(
            got,
            want,
            "{} {algorithm} {params} H_E={h_e} dataset {k}: T = {} (pinned {})",
            config.experiment,
            f64::from_bits(got.1),
            f64::from_bits(want.1)
        );
    }
}

#[test]
fn the_literal_training_set_is_the_default_and_changes_the_fit() {
    // Without `merge_points`, the booster trains on one row per point mass: a different model
    // from the merged one on the same data (the weak trees stop at 10 rows by count).
    let highway = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    let literal = fingerprint(&highway, "rcal", &json!({}), 20, 0);
    let merged = fingerprint(&highway, "rcal", &json!({"merge_points": true}), 20, 0);
    assert_ne!(literal.0, merged.0);
    let explicit = fingerprint(&highway, "rcal", &json!({"merge_points": false}), 20, 0);
    assert_eq!(literal, explicit);
}
