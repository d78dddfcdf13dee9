//! The refactorings change no number: `T` and saved-model bytes of a few fits, pinned from the
//! main branch before the open registry (commit 5075c47), and a model saved then still loads and
//! saves to the same bytes.
//!
//! Two later changes are accounted for explicitly, not by re-pinning:
//! - the boosters now train their classifiers on the paper's literal `D_C` by default
//!   (`merge_points = false`); the old booster is `merge_points = true`, so the classifier cases
//!   (`tree` and `stump` learners) set it and must give the old `T` and trees bit for bit
//!   (`tests/merge_points.rs` pins the same on the experiments' datasets). The tree baseline and
//!   the regressors are unchanged at their defaults;
//! - the parameters reported in a saved model gained the keys of the new options
//!   ([`NEW_KEYS`]), so the model bytes are compared with those keys removed from `parameters`,
//!   after checking that each holds the value that reproduces the old behaviour. Everything else
//!   (the scorer, the sizes, every other parameter) is byte-identical;
//! - the parameter values became kebab-case (`squared_error` is now `squared-error`), so the
//!   model bytes are compared with the old spelling put back ([`rcal::model::OLD_SPELLINGS`]).

use rcal::data::{Demonstrations, sample_trajectories};
use rcal::env::{Garnet, GarnetParams, Highway};
use rcal::evaluation::Evaluator;
use rcal::mdp::Task;
use rcal::model::FittedModel;
use rcal::policy::{DeterministicPolicy, UniformPolicy};
use rcal::registry::build;
use serde_json::{Map, Value};

/// FNV-1a, 64 bits.
fn fnv(s: &str) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// The parameter keys added after the pins, with the values that give the old behaviour (`null`
/// where the learner has no such option; for `merge_points`: `true` where the case sets it, `false` for the tree baseline, whose default
/// one row per transition is the old one, `null` for the regressors).
const NEW_KEYS: &[&str] = &[
    "min_weight_fraction_leaf",
    "action_encoding",
    "merge_points",
];

/// `model` as it was saved before the keys of [`NEW_KEYS`] existed, after checking their values.
fn without_new_keys(mut model: FittedModel, label: &str) -> String {
    let params = model.parameters.as_object_mut().unwrap();
    let set_merge = params.get("merge_points").cloned();
    for key in NEW_KEYS {
        if let Some(v) = params.remove(*key) {
            let old = match *key {
                "min_weight_fraction_leaf" => v.is_null() || v.as_f64() == Some(0.0),
                "action_encoding" => v == "categorical" || v.is_null(),
                _ => v.is_boolean() || v.is_null(),
            };
            assert!(old, "{label}: `{key}` = {v} is not the old behaviour");
        }
    }
    if model.algorithm != "tree" {
        // the booster's classifiers must have been asked for the old, merged rows
        let learner = params["learner"].as_str().unwrap();
        let classifier = learner == "tree" || learner == "stump";
        let want = if classifier {
            Value::Bool(true)
        } else {
            Value::Null
        };
        assert_eq!(set_merge, Some(want), "{label}: merge_points");
    } else {
        assert_eq!(set_merge, Some(Value::Bool(false)), "{label}: merge_points");
    }
    for (key, old, new) in rcal::model::OLD_SPELLINGS {
        if params.get(*key).and_then(Value::as_str) == Some(new) {
            params.insert((*key).into(), (*old).into());
        }
    }
    model.to_json().unwrap()
}

/// (environment, algorithm, overrides, T, model JSON length, FNV-1a of the model JSON)
const PINNED: &[(&str, &str, &str, f64, usize, u64)] = &[
    (
        "highway",
        "rcal",
        r#"{"rounds":8,"merge_points":true}"#,
        0.6979193529901341,
        9731,
        0x9a872b0f6d53ee7c,
    ),
    (
        "highway",
        "boosted",
        r#"{"rounds":8,"merge_points":true}"#,
        1.0640739357008155,
        5228,
        0x6f14b35dad294712,
    ),
    (
        "highway",
        "rcal",
        r#"{"learner":"regression-tree","max_depth":3,"rounds":6}"#,
        0.9758721686413994,
        4931,
        0x085d930a40fb2af9,
    ),
    (
        "highway",
        "rcal",
        r#"{"learner":"linear","margin":"zero","rounds":6}"#,
        0.8021673648843354,
        3178,
        0x1baf4caaa35231ef,
    ),
    (
        "highway",
        "rcal",
        r#"{"learner":"stump","regularizer":"none","rounds":6,"merge_points":true}"#,
        1.2025154385708237,
        1611,
        0x4f1be9801ee2c8e7,
    ),
    (
        "highway",
        "tree",
        r#"{}"#,
        0.5720656636569118,
        928,
        0x247ed05bb810be41,
    ),
    (
        "garnet",
        "rcal",
        r#"{"rounds":8,"merge_points":true}"#,
        0.5460351887578176,
        7814,
        0xa5180c481a0c5511,
    ),
    (
        "garnet",
        "boosted",
        r#"{"rounds":8,"merge_points":true}"#,
        0.7902221395606741,
        3502,
        0x6edb8c072d69e008,
    ),
    (
        "garnet",
        "rcal",
        r#"{"learner":"regression-tree","max_depth":3,"rounds":6}"#,
        0.4764351357963886,
        4642,
        0x7742363cbb3afc24,
    ),
    (
        "garnet",
        "rcal",
        r#"{"learner":"linear","margin":"zero","rounds":6}"#,
        0.7554546176385588,
        2281,
        0x962c4b40d98996fa,
    ),
    (
        "garnet",
        "rcal",
        r#"{"learner":"stump","regularizer":"none","rounds":6,"merge_points":true}"#,
        0.9144625275691319,
        1578,
        0xbb7ab98944d4ddde,
    ),
    (
        "garnet",
        "tree",
        r#"{}"#,
        0.7526950674392642,
        896,
        0x6038e758a847edbb,
    ),
];

#[test]
fn fits_give_the_pinned_t_and_model_bytes() {
    let hw = Highway::new(0.9).unwrap().sparse();
    let g = Garnet::new(&GarnetParams::default(), 5)
        .unwrap()
        .into_sparse();
    for (label, mdp) in [("highway", &hw), ("garnet", &g)] {
        let evaluator = Evaluator::new(mdp).unwrap();
        let expert =
            DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
        let mut rng = rcal::rng::seeded(3);
        let de = sample_trajectories(mdp, &expert, 3, 10, 0, &mut rng);
        let uniform = UniformPolicy {
            num_actions: mdp.num_actions(),
        };
        let dp = sample_trajectories(mdp, &uniform, 2, 10, 3, &mut rng);
        let demos = Demonstrations::new(de, dp).unwrap();
        let task = Task::new(mdp);
        for &(env, name, overrides, t, len, hash) in PINNED.iter().filter(|p| p.0 == label) {
            let o: Map<String, Value> = serde_json::from_str(overrides).unwrap();
            let m = build(name, &o)
                .unwrap()
                .fit(&task, &demos, &mut rcal::rng::seeded(1))
                .unwrap();
            let got = evaluator
                .criterion(m.policy(&task).unwrap().actions())
                .unwrap();
            assert_eq!(got, t, "{env} {name} {overrides}: T");
            let json = without_new_keys(m, &format!("{env} {name} {overrides}"));
            assert_eq!(
                (json.len(), fnv(&json)),
                (len, hash),
                "{env} {name} {overrides}: bytes"
            );
        }
    }
}

#[test]
fn a_model_saved_before_loads_and_saves_to_the_same_bytes() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/model-v0.1-garnet-rcal.json"
    );
    let text = std::fs::read_to_string(path).unwrap();
    assert_eq!((text.len(), fnv(&text)), (7814, 0xa5180c481a0c5511));
    let model = FittedModel::load(path).unwrap();
    assert_eq!(model.to_json().unwrap(), text);
    let g = Garnet::new(&GarnetParams::default(), 5)
        .unwrap()
        .into_sparse();
    let evaluator = Evaluator::new(&g).unwrap();
    let t = evaluator
        .criterion(model.policy(&Task::new(&g)).unwrap().actions())
        .unwrap();
    assert_eq!(t, 0.5460351887578176);
}

#[test]
fn a_model_saved_by_main_with_the_old_spelling_loads_and_saves_in_the_new() {
    // Saved by main's `rcal fit` (before the names became kebab-case) with `--env garnet
    // --env-seed 3 --garnet-dims 2 --garnet-sizes 3,3 --garnet-actions 2 --set
    // learner=regression-tree --set rounds=2 --set max_depth=2` on the demos file beside it.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/");
    let text = std::fs::read_to_string(format!("{dir}model-main-regression-tree.json")).unwrap();
    let (old, new) = (
        "\"criterion\":\"squared_error\"",
        "\"criterion\":\"squared-error\"",
    );
    assert_eq!(text.matches(old).count(), 1);
    let model = FittedModel::from_json(&text).unwrap();
    assert_eq!(model.parameters["criterion"], "squared-error");
    let resaved = model.to_json().unwrap();
    assert_eq!(resaved, text.replace(old, new));
    // today's code fits the same model from those (new-spelling) parameters: the same bytes
    let g = Garnet::new(
        &GarnetParams {
            dims: Some(2),
            sizes: Some(vec![3, 3]),
            actions: Some(2),
            ..GarnetParams::default()
        },
        3,
    )
    .unwrap()
    .into_sparse();
    let expert = rcal::data::read_demos(format!("{dir}demos-garnet3-small.jsonl"), 9, 2).unwrap();
    let demos = Demonstrations::new(expert, vec![]).unwrap();
    let again = build("rcal", model.parameters.as_object().unwrap())
        .unwrap()
        .fit(&Task::new(&g), &demos, &mut rcal::rng::seeded(0))
        .unwrap();
    assert_eq!(again.to_json().unwrap(), resaved);
}
