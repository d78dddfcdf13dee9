//! The fingerprint the pinning tests (`merge_points.rs`, `speed_pinned.rs`) compare against
//! values computed with earlier code: a fit's scorer JSON hashed, and the bits of its `T`.

use rcal::algorithms::Task;
use rcal::evaluation::Evaluator;
use rcal::experiments::{Environment, ExperimentConfig, StandardEnvironment, dataset};
use rcal::policy::DeterministicPolicy;
use rcal::registry::build;
use serde_json::Value;

/// The 64-bit FNV-1a hash of `bytes`.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// `(hash of the scorer's JSON, bits of T)` of `algorithm` with `params` on dataset `k` at `h_e`
/// of `config` (MDP 0).
pub fn fingerprint(
    config: &ExperimentConfig,
    algorithm: &str,
    params: &Value,
    h_e: usize,
    k: usize,
) -> (u64, u64) {
    let mdp = StandardEnvironment::of(config).mdp(0, config.seed).unwrap();
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let demos = dataset(config, &mdp, &expert, 0, h_e, k).unwrap();
    let task = Task::new(&mdp);
    let a = build(algorithm, params.as_object().unwrap()).unwrap();
    let m = a.fit(&task, &demos, &mut rcal::rng::seeded(0)).unwrap();
    let t = evaluator
        .criterion(m.policy(&task).unwrap().actions())
        .unwrap();
    let scorer = serde_json::to_string(&m.scorer).unwrap();
    (fnv1a(scorer.as_bytes()), t.to_bits())
}
