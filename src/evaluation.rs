//! The paper's criterion `T`: the relative loss of value of a learned policy.
//!
//! `T = E_rho[V^{pi_E} - V^{pi_A}] / |E_rho[V^{pi_E}]|` with `rho` uniform over states and exact
//! values under the true reward: 0 is the expert, larger is worse (it can exceed 1), on every MDP
//! (the absolute value is the paper's denominator on its MDPs, whose values are positive, and
//! keeps the sign right on a user's MDP with negative values). `T` is refused when
//! `|E_rho[V^{pi_E}]| < 1e-12 * max(1, max |R|)` (algorithms.md).

use std::collections::VecDeque;
use std::sync::Mutex;

use crate::mdp::SparseMdp;
use crate::solve::{self, EvaluationOptions, PolicyIterationOptions, Solution, SolveError};

/// `T` is refused when `|E_rho[V^{pi_E}]|` is below this times `max(1, max |R|)`.
pub const CRITERION_FLOOR: f64 = 1e-12;

/// The number of recently evaluated policies an [`Evaluator`] remembers with their mean values.
pub const REMEMBERED_POLICIES: usize = 16;

/// An MDP with its expert, solved once, that scores learned policies by `T`.
///
/// The evaluation of a policy is a pure function of the MDP and the policy (GMRES from zero, its
/// products in fixed blocks), so the evaluator remembers the mean values of the last
/// [`REMEMBERED_POLICIES`] distinct policies it evaluated and answers a policy it has seen again
/// without solving: bit for bit the same value, in less time. (On the paper's Garnets, the
/// relative-entropy baseline returns the same constant policy at every run of a Garnet.) The
/// memory is shared by the threads that score through one evaluator.
#[derive(Debug)]
pub struct Evaluator<'a> {
    mdp: &'a SparseMdp,
    expert: Solution,
    expert_mean: f64,
    options: EvaluationOptions,
    recent: Mutex<VecDeque<Remembered>>,
}

/// A policy evaluated by an [`Evaluator`], with its mean value.
#[derive(Debug, Clone)]
struct Remembered {
    hash: u64,
    policy: Vec<usize>,
    mean: f64,
}

impl Clone for Evaluator<'_> {
    fn clone(&self) -> Self {
        Evaluator {
            mdp: self.mdp,
            expert: self.expert.clone(),
            expert_mean: self.expert_mean,
            options: self.options,
            recent: Mutex::new(self.lock_recent().clone()),
        }
    }
}

/// A hash of a policy (FNV-1a over its actions), to skip most comparisons.
fn policy_hash(policy: &[usize]) -> u64 {
    policy.iter().fold(0xcbf2_9ce4_8422_2325, |h, &a| {
        (h ^ a as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

impl<'a> Evaluator<'a> {
    /// Solve `mdp` for its expert (policy iteration with the tie rule).
    pub fn new(mdp: &'a SparseMdp) -> Result<Self, SolveError> {
        let expert = solve::policy_iteration(mdp, &PolicyIterationOptions::default())?;
        Ok(Self::with_expert(mdp, expert))
    }

    /// An evaluator for an expert already solved.
    pub fn with_expert(mdp: &'a SparseMdp, expert: Solution) -> Self {
        let expert_mean = mean(&expert.values);
        Evaluator {
            mdp,
            expert,
            expert_mean,
            options: EvaluationOptions::default(),
            recent: Mutex::new(VecDeque::with_capacity(REMEMBERED_POLICIES)),
        }
    }

    /// The remembered policies (a panic elsewhere while the lock was held leaves them whole:
    /// each entry is pushed complete).
    fn lock_recent(&self) -> std::sync::MutexGuard<'_, VecDeque<Remembered>> {
        self.recent.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The MDP.
    pub fn mdp(&self) -> &'a SparseMdp {
        self.mdp
    }

    /// The expert's policy and values.
    pub fn expert(&self) -> &Solution {
        &self.expert
    }

    /// `E_rho[V^{pi_E}]`.
    pub fn expert_value(&self) -> f64 {
        self.expert_mean
    }

    /// `E_rho[V^{pi}]`, the value of `policy` averaged uniformly over states.
    pub fn mean_value(&self, policy: &[usize]) -> Result<f64, SolveError> {
        if policy == self.expert.policy.as_slice() {
            return Ok(self.expert_mean);
        }
        let hash = policy_hash(policy);
        {
            let mut recent = self.lock_recent();
            if let Some(i) = recent
                .iter()
                .position(|r| r.hash == hash && r.policy == policy)
            {
                // the most recently used go to the back; the front is forgotten first
                let r = recent.remove(i).expect("a position found in the deque");
                let value = r.mean;
                recent.push_back(r);
                return Ok(value);
            }
        }
        // solved outside the lock: other threads score their own policies meanwhile
        let value = mean(&solve::evaluate_policy(self.mdp, policy, &self.options)?);
        let mut recent = self.lock_recent();
        if !recent.iter().any(|r| r.hash == hash && r.policy == policy) {
            if recent.len() == REMEMBERED_POLICIES {
                recent.pop_front();
            }
            recent.push_back(Remembered {
                hash,
                policy: policy.to_vec(),
                mean: value,
            });
        }
        Ok(value)
    }

    /// The criterion `T` of `policy`.
    ///
    /// Errors when the expert's mean value is 0 (`T` is then undefined) or the evaluation fails.
    pub fn criterion(&self, policy: &[usize]) -> Result<f64, SolveError> {
        self.check_defined()?;
        Ok((self.expert_mean - self.mean_value(policy)?) / self.expert_mean.abs())
    }

    /// `E_rho[V^{pi}]` of a stochastic policy given by pair-indexed weights
    /// `weights[s * N_A + a] = pi(a | s)` (see [`solve::evaluate_stochastic_policy`]);
    /// [`solve::uniform_weights`] gives the uniform random policy.
    pub fn stochastic_mean_value(&self, weights: &[f64]) -> Result<f64, SolveError> {
        Ok(mean(&solve::evaluate_stochastic_policy(
            self.mdp,
            weights,
            &self.options,
        )?))
    }

    /// The criterion `T` of a stochastic policy given by pair-indexed weights.
    pub fn stochastic_criterion(&self, weights: &[f64]) -> Result<f64, SolveError> {
        self.check_defined()?;
        Ok((self.expert_mean - self.stochastic_mean_value(weights)?) / self.expert_mean.abs())
    }

    /// `true` when `T` is defined: `|E_rho[V^{pi_E}]| >= 1e-12 * max(1, max |R|)`.
    pub fn criterion_defined(&self) -> bool {
        self.check_defined().is_ok()
    }

    fn check_defined(&self) -> Result<(), SolveError> {
        let rmax = self
            .mdp
            .rewards()
            .iter()
            .fold(0.0f64, |m, r| m.max(r.abs()));
        let floor = CRITERION_FLOOR * rmax.max(1.0);
        if self.expert_mean.is_nan() || self.expert_mean.abs() < floor {
            return Err(SolveError::Policy(format!(
                "the criterion T is undefined: the expert's mean value {} is below {} in absolute value (1e-12 * max(1, max |R|))",
                crate::limits::number(self.expert_mean),
                crate::limits::number(floor)
            )));
        }
        Ok(())
    }
}

/// The arithmetic mean (0 for an empty slice).
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        0.0
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two states, two actions, `gamma = 0.9`: action 0 stays, action 1 switches; the reward
    /// is 1 for (0, switch) and (1, stay). The expert's values are `1 / (1 - 0.9) = 10`.
    fn switch() -> SparseMdp {
        crate::mdp::format::from_str(
            r#"{"format": "rcal-mdp/1", "num_states": 2, "num_actions": 2, "gamma": 0.9,
                "rewards": [[0, 1], [1, 0]],
                "transitions": [[[[0, 1]], [[1, 1]]], [[[1, 1]], [[0, 1]]]]}"#,
        )
        .unwrap()
    }

    /// A ring of `n` states: action 0 stays, action 1 moves on; reward 1 for moving on from
    /// state 0 only.
    fn ring(n: usize) -> SparseMdp {
        let rewards: Vec<String> = (0..n)
            .map(|s| if s == 0 { "[0, 1]" } else { "[0, 0]" }.to_string())
            .collect();
        let transitions: Vec<String> = (0..n)
            .map(|s| format!("[[[{s}, 1]], [[{}, 1]]]", (s + 1) % n))
            .collect();
        crate::mdp::format::from_str(&format!(
            r#"{{"format": "rcal-mdp/1", "num_states": {n}, "num_actions": 2, "gamma": 0.9,
                "rewards": [{}], "transitions": [{}]}}"#,
            rewards.join(", "),
            transitions.join(", ")
        ))
        .unwrap()
    }

    #[test]
    fn criterion_matches_closed_forms_and_a_remembered_policy_gives_the_same_bits() {
        let mdp = switch();
        let ev = Evaluator::new(&mdp).unwrap();
        assert_eq!(ev.expert().policy, vec![1, 0]);
        assert!((ev.expert_value() - 10.0).abs() < 1e-9);
        // [0, 0]: V = (0, 10); [0, 1]: V = (0, 0); [1, 1]: V0 = 1 / 0.19, V1 = 0.9 V0, mean 5
        for (policy, t) in [(vec![0, 0], 0.5), (vec![0, 1], 1.0), (vec![1, 1], 0.5)] {
            let first = ev.criterion(&policy).unwrap();
            assert!((first - t).abs() < 1e-9, "{policy:?}: {first} against {t}");
            let again = ev.criterion(&policy).unwrap();
            assert_eq!(first.to_bits(), again.to_bits(), "{policy:?}");
            // the same as a fresh evaluator that never saw the policy
            let fresh = Evaluator::new(&mdp).unwrap().criterion(&policy).unwrap();
            assert_eq!(first.to_bits(), fresh.to_bits(), "{policy:?}");
        }
        // the expert is answered from its own solution, not remembered
        assert_eq!(ev.criterion(&[1, 0]).unwrap(), 0.0);
        assert_eq!(ev.lock_recent().len(), 3);
    }

    #[test]
    fn the_memory_is_bounded_and_forgets_the_least_recently_used() {
        let n = 6;
        let mdp = ring(n);
        let ev = Evaluator::new(&mdp).unwrap();
        let policy = |k: usize| -> Vec<usize> { (0..n).map(|s| (k >> s) & 1).collect() };
        let expert = ev.expert().policy.clone();
        let ks: Vec<usize> = (0..1 << n).filter(|&k| policy(k) != expert).collect();
        let direct: Vec<f64> = ks
            .iter()
            .map(|&k| {
                Evaluator::new(&mdp)
                    .unwrap()
                    .mean_value(&policy(k))
                    .unwrap()
            })
            .collect();
        // every policy once, then the first again after more than the memory's size
        for (i, &k) in ks.iter().enumerate() {
            let v = ev.mean_value(&policy(k)).unwrap();
            assert_eq!(v.to_bits(), direct[i].to_bits(), "policy {k}");
            assert!(ev.lock_recent().len() <= REMEMBERED_POLICIES);
        }
        assert_eq!(ev.lock_recent().len(), REMEMBERED_POLICIES);
        let first = policy(ks[0]);
        assert!(!ev.lock_recent().iter().any(|r| r.policy == first));
        assert_eq!(
            ev.mean_value(&first).unwrap().to_bits(),
            direct[0].to_bits()
        );
        // a policy used again moves to the back: it outlives the ones evaluated before it
        let last = policy(*ks.last().unwrap());
        let keep = policy(ks[ks.len() - REMEMBERED_POLICIES + 1]);
        ev.mean_value(&keep).unwrap();
        for &k in &ks[1..REMEMBERED_POLICIES - 1] {
            ev.mean_value(&policy(k)).unwrap();
        }
        let recent = ev.lock_recent();
        assert!(recent.iter().any(|r| r.policy == keep));
        assert!(!recent.iter().any(|r| r.policy == last));
        // a clone remembers what the original did
        drop(recent);
        assert_eq!(ev.clone().lock_recent().len(), REMEMBERED_POLICIES);
    }
}
