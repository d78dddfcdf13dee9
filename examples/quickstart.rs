//! Fit RCAL on the Highway from five expert trajectories and score it by the paper's criterion.
//!
//! `cargo run --release --example quickstart`

use rcal::algorithms::Task;
use rcal::data::{Demonstrations, sample_trajectories};
use rcal::env::Highway;
use rcal::evaluation::Evaluator;
use rcal::policy::DeterministicPolicy;
use rcal::registry::build;
use serde_json::{Map, json};

fn main() -> rcal::Result<()> {
    let mdp = Highway::new(0.99)?.sparse(); // 729 states, 5 actions
    let evaluator = Evaluator::new(&mdp)?; // the expert, by policy iteration
    let expert = DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions())
        .expect("the expert's actions exist");
    let mut rng = rcal::rng::seeded(7);
    // D_E: K_E = 5 expert trajectories of H_E = 30 steps from uniform start states; D_P = D_E.
    let demos = Demonstrations::new(
        sample_trajectories(&mdp, &expert, 5, 30, 0, &mut rng),
        vec![],
    )?;
    let task = Task::new(&mdp);
    for (name, overrides) in [
        ("rcal", json!({"lambda": 0.1, "rounds": 30})),
        ("boosted", json!({})),
    ] {
        let overrides: Map<_, _> = overrides.as_object().cloned().unwrap_or_default();
        let model = build(name, &overrides)?.fit(&task, &demos, &mut rng)?;
        let policy = model.policy(&task)?;
        // T = (E[V_expert] - E[V_learned]) / E[V_expert]: 0 is the expert, lower is better.
        println!("{name:8} T = {:.4}", evaluator.criterion(policy.actions())?);
    }
    Ok(())
}
