//! The IRL baselines' results pinned across speed-ups: the criterion `T` of a few
//! `garnet-random --preset paper` runs of `scirl`, `re` and `lspi`, recomputed here from the
//! experiment's own datasets and compared with the values the code before the speed-ups wrote to
//! `runs.jsonl` (main at 5075c47, shard 2/400, `--threads 1`).
//!
//! The reference values come from a different build of the code, not from this test's run: a
//! change of the policy LSPI returns moves `T` by far more than the tolerance.

use rcal::algorithms::{Apprentice, Task};
use rcal::baselines::{FeatureKind, LspiParams, RelativeEntropyParams, ScirlParams};
use rcal::evaluation::Evaluator;
use rcal::experiments::{
    Environment, ExperimentConfig, ExperimentKind, Preset, StandardEnvironment, dataset,
};
use rcal::policy::DeterministicPolicy;
use rcal::rng::seeded;

/// `(algorithm, garnet, H_E, dataset, T)` as main's `runs.jsonl` recorded them.
const PINNED: &[(&str, usize, usize, usize, f64)] = &[
    ("scirl", 5, 25, 54, 0.7819285943997115),
    ("scirl", 5, 400, 80, 0.494736951180935),
    ("scirl", 54, 50, 43, 0.6612824951371278),
    ("scirl", 92, 50, 52, 0.35776263141195724),
    ("scirl", 44, 200, 5, 0.6108900965550638),
    ("re", 5, 25, 21, 0.6035378065054489),
    ("re", 5, 50, 36, 0.6221103330886419),
    ("re", 54, 50, 43, 0.6303751916116204),
    ("re", 54, 400, 48, 0.3734640690562395),
    ("re", 92, 200, 53, 0.4932297922435124),
    ("lspi", 5, 25, 44, 0.6181728515524474),
    ("lspi", 5, 50, 2, 0.6304229921116226),
    ("lspi", 54, 200, 27, 0.5154795335242132),
    ("lspi", 92, 200, 43, 0.29495667238551754),
    ("lspi", 44, 10, 29, 0.5622648029472579),
];

fn apprentice(name: &str) -> Box<dyn Apprentice> {
    // the Garnet experiments set `features = gaussian` on every Garnet
    let g = FeatureKind::Gaussian;
    match name {
        "scirl" => Box::new(ScirlParams {
            features: g,
            ..ScirlParams::default()
        }),
        "re" => Box::new(RelativeEntropyParams {
            features: g,
            ..RelativeEntropyParams::default()
        }),
        "lspi" => Box::new(LspiParams {
            features: g,
            ..LspiParams::default()
        }),
        _ => unreachable!("{name}"),
    }
}

#[test]
fn garnet_random_runs_give_the_pinned_criterion() {
    let config = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Paper);
    let env = StandardEnvironment::of(&config);
    let mut garnets: Vec<usize> = PINNED.iter().map(|p| p.1).collect();
    garnets.sort_unstable();
    garnets.dedup();
    let mut failures = Vec::new();
    for g in garnets {
        let mdp = env.mdp(g, config.seed).unwrap();
        let evaluator = Evaluator::new(&mdp).unwrap();
        let expert =
            DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
        let task = Task::new(&mdp);
        for &(name, _, h_e, d, pinned) in PINNED.iter().filter(|p| p.1 == g) {
            let demos = dataset(&config, &mdp, &expert, g, h_e, d).unwrap();
            let model = apprentice(name).fit(&task, &demos, &mut seeded(0)).unwrap();
            let policy = model.policy(&task).unwrap();
            let t = evaluator.criterion(policy.actions()).unwrap();
            if (t - pinned).abs() > 1e-9 {
                failures.push(format!(
                    "{name} garnet {g} H_E {h_e} dataset {d}: T = {t}, pinned {pinned}"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
