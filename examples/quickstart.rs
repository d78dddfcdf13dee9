//! Fit RCAL on the Highway from five expert trajectories and score it by the paper's criterion.
//!
//! The typed booster first (`Booster<L, M, R, S>`, every part a type you can swap for your own),
//! then the same algorithms by name through the registry (what the command line and the
//! experiments use).
//!
//! `cargo run --release --example quickstart`

use rcal::boosting::Booster;
use rcal::data::{Demonstrations, sample_trajectories};
use rcal::env::Highway;
use rcal::evaluation::Evaluator;
use rcal::learners::ClassificationTree;
use rcal::mdp::Task;
use rcal::policy::DeterministicPolicy;
use rcal::registry::Registry;
use serde_json::{Map, json};

fn main() -> rcal::Result<()> {
    let mdp = Highway::new(0.99)?.sparse(); // 729 states, 5 actions
    let evaluator = Evaluator::new(&mdp)?; // the expert, by policy iteration
    let expert = DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions())?;
    let mut rng = rcal::rng::seeded(7);
    // D_E: K_E = 5 expert trajectories of H_E = 30 steps from uniform start states; D_P = D_E.
    let demos = Demonstrations::new(
        sample_trajectories(&mdp, &expert, 5, 30, 0, &mut rng),
        vec![],
    )?;
    let task = Task::new(&mdp);

    // The typed path: the paper's RCAL (unit margin, reward sparsity, xi_i = 1/(i+1)).
    let rcal = Booster::new(ClassificationTree::default())
        .lambda(0.1)
        .rounds(30);
    let boosted = rcal.clone().lambda(0.0);
    for (name, booster) in [("rcal", &rcal), ("boosted", &boosted)] {
        let ensemble = booster.fit(&task, &demos, &mut rcal::rng::seeded(0))?;
        // T = (E[V_expert] - E[V_learned]) / E[V_expert]: 0 is the expert, lower is better.
        let t = evaluator.criterion(ensemble.policy(&task).actions())?;
        println!("typed   {name:8} T = {t:.4}");
    }

    // By name: the same algorithms, as `rcal fit --algorithm NAME --set KEY=VALUE` builds them.
    let registry = Registry::builtin();
    for (name, overrides) in [
        ("rcal", json!({"lambda": 0.1, "rounds": 30})),
        ("boosted", json!({})),
    ] {
        let overrides: Map<_, _> = overrides.as_object().cloned().unwrap_or_default();
        let model =
            registry
                .build(name, &overrides)?
                .fit(&task, &demos, &mut rcal::rng::seeded(0))?;
        let t = evaluator.criterion(model.policy(&task)?.actions())?;
        println!("by name {name:8} T = {t:.4}");
    }
    Ok(())
}
