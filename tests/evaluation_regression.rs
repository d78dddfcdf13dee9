//! A run of `garnet --preset paper` whose policy evaluation once failed: GMRES met its tolerance
//! on the preconditioned iterate, and the values mapped back from it had a residual of
//! 1.00002e-10 against the tolerance 1e-10 (tree, Garnet 17, `H_E` = 400, dataset 34, seed 0).
//! The evaluation now resumes GMRES from those values with a tighter target; this run must
//! give a finite `T`, and the criterion must agree with an independent evaluation of the same
//! policy by value iteration (Gauss-Seidel, to 1e-12).

use rcal::evaluation::Evaluator;
use rcal::experiments::{
    Environment, ExperimentConfig, ExperimentKind, Preset, StandardEnvironment, dataset,
};
use rcal::mdp::{Mdp, Task};
use rcal::policy::DeterministicPolicy;

#[test]
fn the_garnet_run_whose_evaluation_once_failed_now_evaluates() {
    let config = ExperimentConfig::preset(ExperimentKind::Garnet, Preset::Paper);
    let env = StandardEnvironment::of(&config);
    let mdp = env.mdp(17, config.seed).unwrap();
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let demos = dataset(&config, &mdp, &expert, 17, 400, 34).unwrap();
    let tree = rcal::registry::build("tree", &serde_json::Map::new()).unwrap();
    let task = Task::new(&mdp);
    let model = tree.fit(&task, &demos, &mut rcal::rng::seeded(0)).unwrap();
    let policy = model.policy(&task).unwrap();
    let t = evaluator.criterion(policy.actions()).unwrap();
    assert!(t.is_finite(), "T = {t}");

    // The same criterion from values computed another way: iterate v <- r + gamma P v.
    let n = mdp.num_states();
    let mut v = vec![0.0; n];
    let mut successors = Vec::new();
    for _ in 0..20_000 {
        let mut change = 0.0f64;
        for s in 0..n {
            let a = policy.actions()[s];
            let mut x = mdp.reward(s, a);
            successors.clear();
            mdp.successors(s, a, &mut successors);
            for &(next, p) in &successors {
                x += mdp.gamma() * p * v[next];
            }
            change = change.max((x - v[s]).abs());
            v[s] = x;
        }
        if change < 1e-12 {
            break;
        }
    }
    let learned = v.iter().sum::<f64>() / n as f64;
    let expert_value = evaluator.expert_value();
    let independent = (expert_value - learned) / expert_value.abs();
    approx::assert_abs_diff_eq!(t, independent, epsilon = 1e-8);
}
