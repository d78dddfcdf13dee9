//! The IRL baselines' results pinned across speed-ups: the criterion `T` of a few
//! `garnet-random --preset paper` runs of `scirl`, `re` and `lspi`, and of a few
//! `garnet --preset paper` runs of `scirl` and `re`, recomputed here from the experiments' own
//! datasets and compared with the values the code before the speed-ups wrote to `runs.jsonl`
//! (`garnet-random`: main at 5075c47, shard 2/400, `--threads 1`; `garnet`: main at 03e3d8d,
//! before the Woodbury update counted its rank by next state, shard 2/400, the three slowest
//! runs of each algorithm, which are the ones whose LSPI runs on a dense system of more than 200
//! features).
//!
//! The reference values come from a different build of the code, not from this test's run: a
//! change of the policy LSPI returns moves `T` by far more than the tolerance. The tolerance
//! `1e-9` is on `T` only; the weights may differ in their last bits (the Woodbury update of a
//! different rank, or a fresh factorisation where there was an update, round differently), and
//! every pinned `T` is in fact identical.

use rcal::algorithms::{Apprentice, Task};
use rcal::baselines::{FeatureKind, LspiParams, RelativeEntropyParams, ScirlParams};
use rcal::evaluation::Evaluator;
use rcal::experiments::{
    Environment, ExperimentConfig, ExperimentKind, Preset, StandardEnvironment, dataset,
};
use rcal::mdp::Memo;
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
    // main at 938f39d, before the next-state systems (`--datasets 1 --garnets 10 --algorithms
    // lspi`): Garnets of more states than samples, whose LSPI solves the full system
    ("lspi", 0, 400, 0, 0.6918584069090139),
    ("lspi", 1, 400, 0, 0.6524685477574872),
];

/// `(algorithm, garnet, H_E, dataset, T)` of `garnet --preset paper` runs, as main's
/// `runs.jsonl` recorded them.
const PINNED_GARNET: &[(&str, usize, usize, usize, f64)] = &[
    ("scirl", 1, 400, 17, 0.6572349037943639),
    ("scirl", 0, 400, 87, 0.6920882090397537),
    ("scirl", 66, 200, 43, 0.7299100084373262),
    ("re", 45, 100, 89, 0.8641766537270589),
    ("re", 45, 100, 38, 0.8641766537270589),
    ("re", 66, 100, 42, 0.738668400349353),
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

/// The runs of `pinned` of the experiment `kind`, recomputed: the disagreements with the
/// pinned `T`.
fn check_pinned(kind: ExperimentKind, pinned: &[(&str, usize, usize, usize, f64)]) -> Vec<String> {
    let config = ExperimentConfig::preset(kind, Preset::Paper);
    let env = StandardEnvironment::of(&config);
    let mut garnets: Vec<usize> = pinned.iter().map(|p| p.1).collect();
    garnets.sort_unstable();
    garnets.dedup();
    let mut failures = Vec::new();
    for g in garnets {
        let mdp = env.mdp(g, config.seed).unwrap();
        let evaluator = Evaluator::new(&mdp).unwrap();
        let expert =
            DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
        let task = Task::new(&mdp);
        for &(name, _, h_e, d, pinned) in pinned.iter().filter(|p| p.1 == g) {
            let demos = dataset(&config, &mdp, &expert, g, h_e, d).unwrap();
            let model = apprentice(name).fit(&task, &demos, &mut seeded(0)).unwrap();
            let policy = model.policy(&task).unwrap();
            let t = evaluator.criterion(policy.actions()).unwrap();
            if (t - pinned).abs() > 1e-9 {
                failures.push(format!(
                    "{kind:?} {name} garnet {g} H_E {h_e} dataset {d}: T = {t}, pinned {pinned}"
                ));
            }
        }
    }
    failures
}

#[test]
fn garnet_random_runs_give_the_pinned_criterion() {
    let failures = check_pinned(ExperimentKind::GarnetRandom, PINNED);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn garnet_runs_give_the_pinned_criterion() {
    let failures = check_pinned(ExperimentKind::Garnet, PINNED_GARNET);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The MDP of Garnet `g` and its dataset `(h_e, d)`, as the experiment `config` draws them.
fn run_data(
    config: &ExperimentConfig,
    env: &StandardEnvironment,
    (g, h_e, d): (usize, usize, usize),
) -> (rcal::mdp::SparseMdp, rcal::data::Demonstrations) {
    let mdp = env.mdp(g, config.seed).unwrap();
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let demos = dataset(config, &mdp, &expert, g, h_e, d).unwrap();
    (mdp, demos)
}

/// The samples of a `garnet-random` dataset with the true reward (what LSPI with the true reward
/// fits on).
fn true_reward_samples(
    mdp: &rcal::mdp::SparseMdp,
    demos: &rcal::data::Demonstrations,
) -> Vec<rcal::baselines::Sample> {
    demos
        .dynamics()
        .map(|t| rcal::baselines::Sample {
            state: t.state,
            action: t.action,
            next_state: t.next_state,
            reward: mdp.rewards()[mdp.pair(t.state, t.action)],
        })
        .collect()
}

/// The pinned LSPI runs go through both of the default solver's dense systems: the next-state
/// system on some (so the pinned `T` above checks it), the full `A` on others.
#[test]
fn the_pinned_lspi_runs_cover_both_dense_systems() {
    use rcal::baselines::{AldParams, Lspi, ald_pairs};
    let config = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Paper);
    let env = StandardEnvironment::of(&config);
    let mut kinds = Vec::new();
    for &(_, g, h_e, d, _) in PINNED.iter().filter(|p| p.0 == "lspi") {
        let (mdp, demos) = run_data(&config, &env, (g, h_e, d));
        let x = mdp.features().view();
        let phi = ald_pairs(x, mdp.num_actions(), &demos, &AldParams::default()).unwrap();
        let samples = true_reward_samples(&mdp, &demos);
        let sol = Lspi::default()
            .solve(&phi, x, mdp.num_actions(), config.gamma, &samples)
            .unwrap();
        kinds.push(sol.next_states);
    }
    assert!(kinds.iter().any(Option::is_some), "{kinds:?}");
    assert!(kinds.iter().any(Option::is_none), "{kinds:?}");
}

/// Where a run's time goes: for each pinned run, the sizes and LSPI's work (LSPI with the true
/// reward on the run's ALD features) and the wall time of each step. Run with
/// `cargo test --release --test baselines_pinned -- --ignored --nocapture`.
#[test]
#[ignore]
fn cost_of_the_pinned_runs() {
    use rcal::baselines::{AldParams, Features, Lspi, ald_pairs};
    use std::time::Instant;
    let config = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Paper);
    let env = StandardEnvironment::of(&config);
    println!(
        "garnet states actions H_E samples nnz features iterations factorisations ald_ms lspi_ms policy_ms lu_gflop"
    );
    for &(_, g, h_e, d, _) in PINNED.iter().filter(|p| p.0 == "lspi") {
        let (mdp, demos) = run_data(&config, &env, (g, h_e, d));
        let x = mdp.features().view();
        let na = mdp.num_actions();
        let t0 = Instant::now();
        let phi = ald_pairs(x, na, &demos, &AldParams::default()).unwrap();
        let t1 = Instant::now();
        let samples = true_reward_samples(&mdp, &demos);
        let sol = Lspi::default()
            .solve(&phi, x, na, config.gamma, &samples)
            .unwrap();
        let t2 = Instant::now();
        let mut buf = Vec::new();
        let mut acc = 0.0;
        for s in 0..mdp.num_states() {
            let row = x.row(s).to_vec();
            for a in 0..na {
                buf.clear();
                phi.phi(s, &row, a, &mut buf);
                acc += buf.iter().map(|&(i, v)| v * sol.weights[i]).sum::<f64>();
            }
        }
        let t3 = Instant::now();
        assert!(acc.is_finite());
        let nnz: usize = samples
            .iter()
            .map(|t| {
                buf.clear();
                phi.phi(t.state, &x.row(t.state).to_vec(), t.action, &mut buf);
                buf.len()
            })
            .sum();
        let nnz = nnz as f64 / samples.len() as f64;
        let m = phi.dim() as f64;
        println!(
            "{g} {} {na} {h_e} {} {nnz:.0} {} {} {} {:.1} {:.1} {:.1} {:.2}",
            mdp.num_states(),
            samples.len(),
            phi.dim(),
            sol.iterations,
            sol.factorisations,
            (t1 - t0).as_secs_f64() * 1e3,
            (t2 - t1).as_secs_f64() * 1e3,
            (t3 - t2).as_secs_f64() * 1e3,
            2.0 / 3.0 * m * m * m * sol.factorisations as f64 / 1e9,
        );
    }
}

/// The fits of one dataset sharing a memo (as the experiment runner gives them) score every
/// pair exactly as fits on their own: SCIRL computes the Gaussian features, LSPI's transitions
/// and its first factorisation, RE and LSPI with the true reward read them.
#[test]
fn fits_sharing_a_memo_give_the_same_scores_bit_for_bit() {
    let config = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Paper);
    let env = StandardEnvironment::of(&config);
    let (g, h_e, d) = (92, 50, 52);
    let mdp = env.mdp(g, config.seed).unwrap();
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let demos = dataset(&config, &mdp, &expert, g, h_e, d).unwrap();
    let alone = Task::new(&mdp);
    let memo = Memo::new();
    let shared = Task::new(&mdp).with_memo(&memo);
    for (i, name) in ["scirl", "re", "lspi"].into_iter().enumerate() {
        let a = apprentice(name);
        let own = a.fit(&alone, &demos, &mut seeded(0)).unwrap();
        let with = a.fit(&shared, &demos, &mut seeded(0)).unwrap();
        let (own, with) = (own.scores(&alone).unwrap(), with.scores(&alone).unwrap());
        assert!(
            own.iter()
                .zip(&with)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{name}"
        );
        // the features, LSPI's transitions and its first factorisation, computed by SCIRL,
        // read by the others
        assert_eq!(memo.len(), 3, "{name}");
        assert_eq!(memo.hits(), 3 * i, "{name}");
    }
}
