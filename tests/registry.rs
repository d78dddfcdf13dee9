//! A user-defined weak learner, regulariser and step schedule through the registry and
//! `Experiment`, with a sweep, checked run by run against fitting the same typed boosters by
//! hand.

use rcal::boosting::{Booster, StepSize};
use rcal::env::Highway;
use rcal::evaluation::Evaluator;
use rcal::experiments::{
    self, Experiment, ExperimentConfig, ExperimentKind, Preset, RunOptions, RunRecord, Sweep,
};
use rcal::learners::{
    ClassificationTree, LearnerError, Rows, TabularLearner, TabularModel, WeakLearner,
};
use rcal::mdp::Task;
use rcal::policy::DeterministicPolicy;
use rcal::registry::Registry;
use serde::{Deserialize, Serialize};
use serde_json::json;

/// The tabular regressor, scaled by `gain` (an option, set by name).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct ScaledTable {
    gain: f64,
}

impl Default for ScaledTable {
    fn default() -> Self {
        ScaledTable { gain: 1.0 }
    }
}

impl WeakLearner for ScaledTable {
    type Model = TabularModel;
    fn is_classifier(&self) -> bool {
        false
    }
    fn fit(
        &self,
        rows: &Rows<'_>,
        rng: &mut dyn rand::RngCore,
    ) -> Result<TabularModel, LearnerError> {
        let targets: Vec<f64> = rows.targets.iter().map(|t| t * self.gain).collect();
        let scaled = Rows {
            targets: &targets,
            ..*rows
        };
        TabularLearner::regressor().fit(&scaled, rng)
    }
}

/// Constant steps `xi_i = step` (an option, set by name).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct ConstantSteps {
    step: f64,
}

impl Default for ConstantSteps {
    fn default() -> Self {
        ConstantSteps { step: 0.5 }
    }
}

impl StepSize for ConstantSteps {
    fn step(&self, _round: usize) -> f64 {
        self.step
    }
}

// The components of `examples/custom_regularizer.rs` and `examples/custom_learner.rs`, shared.
#[path = "../examples/components/squared_reward.rs"]
mod squared_reward;
use squared_reward::SquaredReward;
#[path = "../examples/components/nearest_centroid.rs"]
mod nearest_centroid;
use nearest_centroid::NearestCentroid;

fn registry() -> Registry {
    let mut r = Registry::builtin();
    r.learner::<ScaledTable>("scaled-table")
        .learner::<NearestCentroid>("nearest-centroid")
        .regularizer::<SquaredReward>("squared")
        .steps::<ConstantSteps>("constant");
    r
}

#[test]
fn user_components_are_built_by_name_and_report_their_options() {
    let r = registry();
    let o = json!({"learner": "scaled-table", "gain": 0.5, "regularizer": "squared"});
    let a = r.build("rcal", o.as_object().unwrap()).unwrap();
    let p = a.parameters();
    assert_eq!(p["learner"], json!("scaled-table"));
    assert_eq!(p["gain"], json!(0.5));
    assert_eq!(p["regularizer"], json!("squared"));
    // an option of no part, and a built-in learner's option on the user learner, are refused
    let bad = json!({"learner": "scaled-table", "gian": 0.5});
    let e = r.build("rcal", bad.as_object().unwrap()).unwrap_err();
    assert!(e.to_string().contains("parameter `gian`"), "{e}");
    let bad = json!({"learner": "scaled-table", "max_depth": 3});
    let e = r.build("rcal", bad.as_object().unwrap()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid parameter `max_depth` = 3: does not apply to learner `scaled-table`"
    );
    let bad = json!({"learner": "scaled-table", "gain": "big"});
    assert!(r.build("rcal", bad.as_object().unwrap()).is_err());
}

#[test]
fn an_experiment_sweeps_user_components_like_built_ins() {
    let registry = registry();
    let mut config = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    config.datasets = 2;
    config.horizons = vec![10];
    config.algorithms = vec!["rcal".into()];
    config.seed = 5;
    config.overrides = json!({"learner": "scaled-table", "regularizer": "squared", "rounds": 6})
        .as_object()
        .unwrap()
        .clone();
    config.sweeps = vec![
        Sweep::new("gain", vec![json!(0.5), json!(2.0)]),
        Sweep::new("lambda", vec![json!(0.1), json!(1.0)]),
    ];
    let dir = std::env::temp_dir().join(format!("rcal-registry-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    Experiment::new(config.clone())
        .with_registry(&registry)
        .run(&RunOptions::new(&dir), &())
        .unwrap();
    let records: Vec<RunRecord> = std::fs::read_to_string(dir.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 2 * 2 * 2);

    let mdp = Highway::new(config.gamma).unwrap().sparse();
    let task = Task::new(&mdp);
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    for r in &records {
        assert_eq!(r.error, None);
        let (gain, lambda) = (
            r.sweep["gain"].as_f64().unwrap(),
            r.sweep["lambda"].as_f64().unwrap(),
        );
        assert_eq!(r.parameters["gain"], json!(gain));
        let demos = experiments::dataset(&config, &mdp, &expert, 0, r.h_e, r.dataset).unwrap();
        let ensemble = Booster::new(ScaledTable { gain })
            .with_regularizer(SquaredReward)
            .lambda(lambda)
            .rounds(6)
            .fit(&task, &demos, &mut rcal::rng::seeded(0))
            .unwrap();
        let t = evaluator
            .criterion(ensemble.policy(&task).actions())
            .unwrap();
        assert_eq!(
            r.t,
            Some(t),
            "gain {gain}, lambda {lambda}, dataset {}",
            r.dataset
        );
    }
    // the swept values change the result (the sweep is not ignored)
    let ts: std::collections::BTreeSet<String> =
        records.iter().map(|r| format!("{:?}", r.t)).collect();
    assert!(ts.len() > 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_user_learners_option_is_swept_once_the_learner_is_chosen_as_for_built_ins() {
    let registry = registry();
    let mut config = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    config.datasets = 1;
    config.horizons = vec![10];
    config.algorithms = vec!["rcal".into(), "tree".into()];
    let plan = |config: &ExperimentConfig| {
        Experiment::new(config.clone())
            .with_registry(&registry)
            .plan()
    };
    // a built-in learner's option on the default learner (`tree`) is refused, naming the learner
    config.sweeps = vec![Sweep::new("ridge", vec![json!(0.1), json!(1.0)])];
    let e = plan(&config).unwrap_err().to_string();
    assert!(e.contains("does not apply to learner `tree`"), "{e}");
    // so is a user learner's option, with the learner to choose
    config.sweeps = vec![Sweep::new("p", vec![json!(1.0), json!(2.0)])];
    let e = plan(&config).unwrap_err().to_string();
    assert_eq!(
        e,
        "`p` is not a parameter of the selected algorithms as configured; it is an option of \
         learner `nearest-centroid`: choose it with `learner=nearest-centroid` (--set \
         learner=nearest-centroid)"
    );
    // chosen, it is swept on the algorithm that has it (not on the tree baseline)
    config.overrides = json!({"learner": "nearest-centroid"})
        .as_object()
        .unwrap()
        .clone();
    let plan = plan(&config).unwrap();
    let p = plan.applies.iter().find(|a| a.key == "p").unwrap();
    assert_eq!(p.algorithms, ["rcal"]);
    let series: Vec<String> = plan.series().iter().map(|s| s.label()).collect();
    assert_eq!(series, ["rcal p=1.0", "rcal p=2.0", "tree"]);
}

#[test]
fn a_user_schedule_is_built_by_name_and_fits_as_the_typed_booster() {
    let r = registry();
    assert_eq!(r.schedules(), ["constant", "power-decay"]);
    let mdp = Highway::new(0.9).unwrap().sparse();
    let task = Task::new(&mdp);
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let config = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    let demos = experiments::dataset(&config, &mdp, &expert, 0, 10, 0).unwrap();
    let o = json!({"steps": "constant", "step": 0.3, "rounds": 5});
    let a = r.build("rcal", o.as_object().unwrap()).unwrap();
    let p = a.parameters();
    assert_eq!((&p["steps"], &p["step"]), (&json!("constant"), &json!(0.3)));
    // `power-decay`'s options are not reported for another schedule
    assert!(p.get("step_scale").is_none() && p.get("step_exponent").is_none());
    let m = a.fit(&task, &demos, &mut rcal::rng::seeded(0)).unwrap();
    assert_eq!(m.parameters["steps"], json!("constant"));
    let typed = Booster::new(ClassificationTree::default())
        .with_steps(ConstantSteps { step: 0.3 })
        .rounds(5)
        .fit(&task, &demos, &mut rcal::rng::seeded(0))
        .unwrap();
    let (by_name, by_hand) = (
        m.policy(&task).unwrap().actions().to_vec(),
        typed.policy(&task).actions().to_vec(),
    );
    assert_eq!(by_name, by_hand);
    assert_eq!(
        evaluator.criterion(&by_name).unwrap(),
        evaluator.criterion(&by_hand).unwrap()
    );
    // the constant steps are not the default harmonic ones (the schedule is not ignored)
    let harmonic = r
        .build("rcal", json!({"rounds": 5}).as_object().unwrap())
        .unwrap()
        .fit(&task, &demos, &mut rcal::rng::seeded(0))
        .unwrap();
    assert_ne!(
        serde_json::to_string(&harmonic.scorer).unwrap(),
        serde_json::to_string(&m.scorer).unwrap()
    );
    // the default schedule is reported, but not saved (models keep their bytes)
    let d = r.build("rcal", &serde_json::Map::new()).unwrap();
    assert_eq!(d.parameters()["steps"], json!("power-decay"));
    assert!(harmonic.parameters.get("steps").is_none());
    // a saved user-schedule model's parameters rebuild the same model
    let again = r
        .build("rcal", m.parameters.as_object().unwrap())
        .unwrap()
        .fit(&task, &demos, &mut rcal::rng::seeded(0))
        .unwrap();
    assert_eq!(again.to_json().unwrap(), m.to_json().unwrap());
    // `power-decay`'s options on another schedule, and a schedule's bad option, are refused
    let bad = json!({"steps": "constant", "step_scale": 2.0});
    let e = r.build("rcal", bad.as_object().unwrap()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid parameter `step_scale` = 2.0: does not apply to steps `constant`"
    );
    let bad = json!({"step": 0.3});
    let e = r.build("rcal", bad.as_object().unwrap()).unwrap_err();
    assert!(
        e.to_string()
            .ends_with("choose it with `steps=constant` (--set steps=constant)"),
        "{e}"
    );
}

#[test]
fn an_experiment_sweeps_a_user_schedule_like_a_built_in_part() {
    let registry = registry();
    let mut config = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    config.datasets = 2;
    config.horizons = vec![10];
    config.algorithms = vec!["rcal".into()];
    config.seed = 7;
    config.overrides = json!({"steps": "constant", "rounds": 4})
        .as_object()
        .unwrap()
        .clone();
    config.sweeps = vec![Sweep::new("step", vec![json!(0.2), json!(0.7)])];
    let dir = std::env::temp_dir().join(format!("rcal-registry-steps-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    Experiment::new(config.clone())
        .with_registry(&registry)
        .run(&RunOptions::new(&dir), &())
        .unwrap();
    let records: Vec<RunRecord> = std::fs::read_to_string(dir.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 2 * 2);

    let mdp = Highway::new(config.gamma).unwrap().sparse();
    let task = Task::new(&mdp);
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    for r in &records {
        assert_eq!(r.error, None);
        let step = r.sweep["step"].as_f64().unwrap();
        assert_eq!(r.parameters["steps"], json!("constant"));
        assert_eq!(r.parameters["step"], json!(step));
        let demos = experiments::dataset(&config, &mdp, &expert, 0, r.h_e, r.dataset).unwrap();
        let ensemble = Booster::new(ClassificationTree::default())
            .with_steps(ConstantSteps { step })
            .rounds(4)
            .fit(&task, &demos, &mut rcal::rng::seeded(0))
            .unwrap();
        let t = evaluator
            .criterion(ensemble.policy(&task).actions())
            .unwrap();
        assert_eq!(r.t, Some(t), "step {step}, dataset {}", r.dataset);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
