//! The boosters (`rcal`, `boosted`) built by name: their parameters, defaults and errors, and
//! every built-in learner boosted and saved (moved from `algorithms::rcal`, whose own module
//! does not name the registry).

use crate::boosting::Ensemble;
use crate::data::Demonstrations;
use crate::data::Transition;
use crate::learners::{ClassificationTree, LinearLeastSquares, TabularLearner, WeakLearner};
use crate::mdp::Task;
use crate::mdp::{Duplicates, SparseMdp, SparseMdpBuilder};
use crate::model::FittedModel;
use crate::registry::build;
use approx::abs_diff_eq;
use serde_json::json;

fn obj(v: serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
    v.as_object().unwrap().clone()
}

/// A 5-state ring: action 0 moves on, action 1 stays; reward 1 in state 4.
fn ring() -> SparseMdp {
    let mut b = SparseMdpBuilder::new(5, 2, 0.9, Duplicates::Reject).unwrap();
    for s in 0..5 {
        let r = if s == 4 { 1.0 } else { 0.0 };
        b.push(r, &[((s + 1) % 5, 1.0)]).unwrap();
        b.push(r, &[(s, 1.0)]).unwrap();
    }
    b.finish(None).unwrap()
}

fn ring_demos() -> Demonstrations {
    let tr = |step, state, action, next_state| Transition {
        trajectory: 0,
        step,
        state,
        action,
        next_state,
    };
    Demonstrations::new(
        vec![
            tr(0, 0, 0, 1),
            tr(1, 1, 0, 2),
            tr(2, 2, 0, 3),
            tr(3, 3, 0, 4),
            tr(4, 4, 1, 4),
        ],
        vec![tr(0, 2, 1, 2)],
    )
    .unwrap()
}

#[test]
fn parameters_have_their_defaults_and_round_trip() {
    let a = build("rcal", &obj(json!({}))).unwrap();
    assert_eq!(a.name(), "rcal");
    let p = a.parameters();
    assert_eq!(p["lambda"], json!(0.1));
    assert_eq!(p["rounds"], json!(30));
    assert_eq!(p["gamma"], json!(null));
    assert_eq!(p["margin"], json!("unit"));
    assert_eq!(p["regularizer"], json!("reward-sparsity"));
    let again = build("rcal", p.as_object().unwrap()).unwrap();
    assert_eq!(again.parameters(), p);
    let b = build("boosted", &obj(json!({"rounds": 7}))).unwrap();
    assert_eq!(b.parameters()["lambda"], json!(0.0));
    assert_eq!(
        build("boosted", b.parameters().as_object().unwrap())
            .unwrap()
            .parameters(),
        b.parameters()
    );
}

#[test]
fn bad_parameters_are_refused_by_name() {
    let err = |name: &str, v: serde_json::Value| build(name, &obj(v)).unwrap_err().to_string();
    assert_eq!(
        err("rcal", json!({"lambda": -1.0})),
        "invalid parameter `lambda` = -1: must be a finite number >= 0"
    );
    assert_eq!(
        err("rcal", json!({"rounds": 0})),
        "invalid parameter `rounds` = 0: must be at least 1"
    );
    let e = err("rcal", json!({"lambdaa": 1.0}));
    assert!(
        e.contains("parameter `lambdaa`") && e.contains("unknown field"),
        "{e}"
    );
    let e = err("rcal", json!({"rounds": -3}));
    assert!(e.contains("parameter `rounds` = -3"), "{e}");
    let e = err("rcal", json!({"margin": "huge"}));
    assert!(e.contains("parameter `margin` = \"huge\""), "{e}");
    let e = err("boosted", json!({"lambda": 0.3}));
    assert!(
        e.contains("`lambda` = 0.3: boosted classification is RCAL with lambda = 0"),
        "{e}"
    );
    let e = err("nope", json!({}));
    assert!(
        e.starts_with("unknown algorithm `nope` (known: rcal, boosted"),
        "{e}"
    );
    let e = err("rcal", json!({"step_scale": 0.0}));
    assert!(e.contains("`step_scale` = 0"), "{e}");
}

#[test]
fn zero_lambda_rcal_is_boosted_and_models_reproduce_and_round_trip() {
    let mdp = ring();
    let task = Task::new(&mdp);
    let demos = ring_demos();
    let mut rng = crate::rng::seeded(0);
    let params = json!({"learner": "tabular", "rounds": 12});
    let boosted = build("boosted", &obj(params.clone())).unwrap();
    let mut p0 = obj(params.clone());
    p0.insert("lambda".into(), json!(0.0));
    let rcal0 = build("rcal", &p0).unwrap();
    let mb = boosted.fit(&task, &demos, &mut rng).unwrap();
    let m0 = rcal0.fit(&task, &demos, &mut rng).unwrap();
    assert_eq!(
        serde_json::to_string(&mb.scorer).unwrap(),
        serde_json::to_string(&m0.scorer).unwrap()
    );
    // same inputs (and any seed: RCAL draws nothing): byte-identical model JSON
    let rcal = build("rcal", &obj(params)).unwrap();
    let m1 = rcal.fit(&task, &demos, &mut crate::rng::seeded(1)).unwrap();
    let m2 = rcal.fit(&task, &demos, &mut crate::rng::seeded(2)).unwrap();
    let j1 = m1.to_json().unwrap();
    assert_eq!(j1, m2.to_json().unwrap());
    assert_ne!(j1, m0.to_json().unwrap());
    // save / load gives the same policy, and the policy imitates the expert on its states
    let back = FittedModel::from_json(&j1).unwrap();
    assert_eq!(back.to_json().unwrap(), j1);
    let policy = m1.policy(&task).unwrap();
    assert_eq!(back.policy(&task).unwrap(), policy);
    assert_eq!(policy.actions(), &[0, 0, 0, 0, 1]);
    assert_eq!(m1.algorithm, "rcal");
    assert_eq!(m1.parameters["rounds"], json!(12));
}

#[test]
fn learner_options_apply_only_where_they_exist() {
    let err = |v: serde_json::Value| build("rcal", &obj(v)).unwrap_err().to_string();
    assert_eq!(
        err(json!({"learner": "linear", "max_depth": 3})),
        "invalid parameter `max_depth` = 3: does not apply to learner `linear`"
    );
    assert_eq!(
        err(json!({"ridge": 0.5})),
        "invalid parameter `ridge` = 0.5: does not apply to learner `tree`"
    );
    assert!(err(json!({"criterion": "squared-error"})).contains("`criterion`"));
    // the old snake_case spelling is refused, naming the new one
    let e = err(json!({"learner": "regression-tree", "criterion": "squared_error"}));
    assert!(e.contains("is now spelt `squared-error`"), "{e}");
    assert!(err(json!({"learner": "stump", "min_samples_split": 4})).contains("stump"));
    assert!(err(json!({"max_depth": 0})).contains("`max_depth` = 0"));
    assert!(err(json!({"learner": "forest"})).contains("parameter `learner` = \"forest\""));
    // resolved values are reported, and rebuild the same apprentice
    let p = build("rcal", &obj(json!({"max_depth": 3})))
        .unwrap()
        .parameters();
    assert_eq!(p["learner"], json!("tree"));
    assert_eq!(p["max_depth"], json!(3));
    assert_eq!(p["min_samples_split"], json!(10));
    assert_eq!(p["min_samples_leaf"], json!(1));
    assert_eq!(p["criterion"], json!("gini"));
    assert_eq!(p["ridge"], json!(null));
    assert_eq!(p["min_weight_fraction_leaf"], json!(0.0));
    assert_eq!(p["action_encoding"], json!("categorical"));
    assert_eq!(p["merge_points"], json!(false));
    // merge_points applies to classifiers only; the tree options to trees only
    assert!(
        err(json!({"learner": "regression-tree", "merge_points": true}))
            .contains("`merge_points` = true: applies to classifiers only")
    );
    assert!(err(json!({"learner": "linear", "action_encoding": "onehot"})).contains("linear"));
    assert!(err(json!({"min_weight_fraction_leaf": 0.7})).contains("[0, 0.5]"));
    assert!(err(json!({"action_encoding": "binary"})).contains("`action_encoding`"));
    let p = build(
        "rcal",
        &obj(json!({"learner": "stump", "action_encoding": "ordinal"})),
    )
    .unwrap()
    .parameters();
    assert_eq!(
        (&p["action_encoding"], &p["merge_points"], &p["max_depth"]),
        (&json!("ordinal"), &json!(false), &json!(null))
    );
    let p = build("rcal", &obj(json!({"learner": "regression-tree"})))
        .unwrap()
        .parameters();
    assert_eq!(p["merge_points"], json!(null));
    assert_eq!(p["criterion"], json!("squared-error"));
    let p = build("rcal", &obj(json!({"learner": "linear"})))
        .unwrap()
        .parameters();
    assert_eq!(p["ridge"], json!(1e-3));
    assert_eq!(
        build("rcal", p.as_object().unwrap()).unwrap().parameters(),
        p
    );
}

#[test]
fn every_learner_boosts_and_its_model_round_trips() {
    let mdp = ring();
    let task = Task::new(&mdp);
    let demos = ring_demos();
    for learner in ["tree", "stump", "regression-tree", "linear", "tabular"] {
        let a = build("rcal", &obj(json!({"learner": learner, "rounds": 5}))).unwrap();
        let m = a.fit(&task, &demos, &mut crate::rng::seeded(0)).unwrap();
        let json = m.to_json().unwrap();
        let back = FittedModel::from_json(&json).unwrap();
        assert_eq!(back.to_json().unwrap(), json, "{learner}");
        assert_eq!(
            back.scores(&task).unwrap(),
            m.scores(&task).unwrap(),
            "{learner}"
        );
        assert!(json.contains("\"type\":\"ensemble\""), "{learner}");
    }
}

#[test]
fn a_mixed_ensemble_built_from_parts_saves_and_loads() {
    use crate::learners::{Rows, WeakModel};
    let mdp = ring();
    let task = Task::new(&mdp);
    // rows: state features x = s, action 0 good (+1) on states 0..3, bad on 4
    let features = ndarray::Array2::from_shape_fn((10, 1), |(i, _)| (i % 5) as f64);
    let actions: Vec<usize> = (0..10).map(|i| i / 5).collect();
    let targets: Vec<f64> = (0..10)
        .map(|i| {
            if (i % 5 == 4) == (i / 5 == 0) {
                -1.0
            } else {
                1.0
            }
        })
        .collect();
    let rows = Rows {
        features: features.view(),
        actions: &actions,
        num_actions: 2,
        targets: &targets,
        weights: &[1.0; 10],
    };
    let tree = ClassificationTree::default()
        .with_min_samples_split(2)
        .fit(&rows, &mut crate::rng::seeded(0))
        .unwrap();
    let linear = LinearLeastSquares::default()
        .fit(&rows, &mut crate::rng::seeded(0))
        .unwrap();
    let table = TabularLearner::regressor()
        .fit(&rows, &mut crate::rng::seeded(0))
        .unwrap();
    // q(s, a) = -(1 k_tree + 0.5 k_linear + 0.25 k_table)
    let expected: Vec<f64> = (0..10)
        .map(|p| {
            let (x, a) = ([(p / 2) as f64], p % 2);
            -(tree.predict(&x, a) + 0.5 * linear.predict(&x, a) + 0.25 * table.predict(&x, a))
        })
        .collect();
    let terms: Vec<(f64, Box<dyn WeakModel>)> = vec![
        (1.0, Box::new(tree)),
        (0.5, Box::new(linear)),
        (0.25, Box::new(table)),
    ];
    let ensemble = Ensemble::new(2, 1, terms);
    let model = FittedModel::new("custom", json!({}), &task, Box::new(ensemble));
    let json = model.to_json().unwrap();
    for name in ["classification_tree", "linear", "tabular_cells"] {
        assert!(json.contains(&format!("\"type\":\"{name}\"")), "{name}");
    }
    let back = FittedModel::from_json(&json).unwrap();
    for (got, want) in model.scores(&task).unwrap().iter().zip(&expected) {
        assert!(
            abs_diff_eq!(*got, *want, epsilon = 1e-12),
            "{got} vs {want}"
        );
    }
    assert_eq!(back.scores(&task).unwrap(), model.scores(&task).unwrap());
}
