//! The baselines (`scirl`, `re`, `lspi`) built by name: fit, save and reload, and bad parameters
//! named (moved from `baselines::tests`, which does not name the registry).

use crate::baselines::tests::{chain3, quarter_mdp, t};
use crate::data::{Demonstrations, sample_trajectories};
use crate::mdp::{SparseMdp, Task};
use crate::model::FittedModel;
use crate::policy::UniformPolicy;
use crate::registry::build;
use crate::rng::seeded;
use crate::solve::{self, PolicyIterationOptions};

fn small_demos(mdp: &SparseMdp, seed: u64) -> Demonstrations {
    let star = solve::policy_iteration(mdp, &PolicyIterationOptions::default()).unwrap();
    let pi = crate::policy::DeterministicPolicy::new(star.policy, mdp.num_actions()).unwrap();
    let mut rng = seeded(seed);
    let expert = sample_trajectories(mdp, &pi, 3, 10, 0, &mut rng);
    let extra = sample_trajectories(
        mdp,
        &UniformPolicy {
            num_actions: mdp.num_actions(),
        },
        20,
        5,
        1000,
        &mut rng,
    );
    Demonstrations::new(expert, extra).unwrap()
}

#[test]
fn registered_baselines_fit_save_and_reload() {
    let mdp = quarter_mdp(36, 3, 0.9, 21);
    let task = Task::new(&mdp);
    let demos = small_demos(&mdp, 3);
    for name in ["scirl", "re", "lspi"] {
        for features in ["onehot", "gaussian"] {
            let mut o = serde_json::Map::new();
            o.insert("features".into(), features.into());
            let alg = build(name, &o).unwrap();
            assert_eq!(alg.name(), name);
            let model = alg.fit(&task, &demos, &mut seeded(0)).unwrap();
            let q = model.scores(&task).unwrap();
            let back = FittedModel::from_json(&model.to_json().unwrap()).unwrap();
            assert_eq!(back.scores(&task).unwrap(), q);
            assert_eq!(back.parameters["features"], features);
            // the recorded parameters rebuild the same algorithm
            let again = build(name, back.parameters.as_object().unwrap()).unwrap();
            assert_eq!(again.parameters(), alg.parameters());
            // the model refuses another MDP
            let other = quarter_mdp(35, 3, 0.9, 1);
            assert!(model.scores(&Task::new(&other)).is_err());
        }
    }
}

#[test]
fn bad_parameters_are_named() {
    let check = |name: &str, key: &str, value: serde_json::Value, needle: &str| {
        let mut o = serde_json::Map::new();
        o.insert(key.into(), value);
        let e = build(name, &o).unwrap_err().to_string();
        assert!(e.contains(needle), "{name} {key}: {e}");
    };
    check("scirl", "nu", 1.5.into(), "`nu`");
    check("scirl", "lspi_iterations", 0.into(), "`lspi_iterations`");
    check("scirl", "step", (-1.0).into(), "`step`");
    check("re", "eps", (-0.1).into(), "`eps`");
    check("re", "lspi_tolerance", 0.0.into(), "`lspi_tolerance`");
    check("lspi", "ridge", (-1.0).into(), "`ridge`");
    check("lspi", "iterations", 0.into(), "`iterations`");
    check("lspi", "features", "tabular".into(), "`features`");
    check("lspi", "lambda", 0.1.into(), "lambda");
    check("scirl", "iterations", "many".into(), "iterations");
}

#[test]
fn fit_rejects_out_of_range_data() {
    let mdp = chain3(0.9);
    let task = Task::new(&mdp);
    let demos = Demonstrations::new(vec![t(0, 0, 0, 5, 1)], vec![]).unwrap();
    for name in ["scirl", "re", "lspi"] {
        let alg = build(name, &serde_json::Map::new()).unwrap();
        let e = alg.fit(&task, &demos, &mut seeded(0)).unwrap_err();
        assert!(e.to_string().contains("action 5"), "{name}: {e}");
    }
}
