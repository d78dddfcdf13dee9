//! Policies: deterministic tables, the uniform random policy, greedy policies of a score.

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use crate::base::argmax_lowest;

/// A (possibly stochastic) stationary policy over a finite MDP.
pub trait Policy {
    /// The number of actions it chooses among.
    fn num_actions(&self) -> usize;
    /// The action taken in `state`, drawing from `rng` if the policy is stochastic.
    fn act(&self, state: usize, rng: &mut dyn RngCore) -> usize;
}

/// A deterministic policy: one action per state.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeterministicPolicy {
    actions: Vec<usize>,
    num_actions: usize,
}

/// A policy table that does not fit its MDP.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("state {state}: action {action} is out of range (num_actions = {num_actions})")]
pub struct PolicyError {
    /// The state.
    pub state: usize,
    /// Its action.
    pub action: usize,
    /// The number of actions.
    pub num_actions: usize,
}

impl DeterministicPolicy {
    /// A policy from its table; every action must be `< num_actions`.
    pub fn new(actions: Vec<usize>, num_actions: usize) -> Result<Self, PolicyError> {
        if let Some((state, &action)) = actions.iter().enumerate().find(|&(_, &a)| a >= num_actions)
        {
            return Err(PolicyError {
                state,
                action,
                num_actions,
            });
        }
        Ok(DeterministicPolicy {
            actions,
            num_actions,
        })
    }

    /// The greedy policy of a pair-indexed score `scores[s * num_actions + a]`, ties to the
    /// lowest action index (see [`argmax_lowest`]).
    pub fn greedy(scores: &[f64], num_actions: usize) -> Self {
        assert!(
            num_actions > 0 && scores.len().is_multiple_of(num_actions),
            "scores are pair-indexed"
        );
        DeterministicPolicy {
            actions: scores.chunks(num_actions).map(argmax_lowest).collect(),
            num_actions,
        }
    }

    /// The action of `state`.
    pub fn action(&self, state: usize) -> usize {
        self.actions[state]
    }

    /// The whole table.
    pub fn actions(&self) -> &[usize] {
        &self.actions
    }

    /// The number of states it covers.
    pub fn num_states(&self) -> usize {
        self.actions.len()
    }
}

impl Policy for DeterministicPolicy {
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    fn act(&self, state: usize, _rng: &mut dyn RngCore) -> usize {
        self.actions[state]
    }
}

/// The uniform random policy: every action with probability `1 / num_actions`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct UniformPolicy {
    /// The number of actions.
    pub num_actions: usize,
}

impl Policy for UniformPolicy {
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    fn act(&self, _state: usize, rng: &mut dyn RngCore) -> usize {
        rng.random_range(0..self.num_actions)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_breaks_ties_low() {
        let p = DeterministicPolicy::greedy(&[1.0, 2.0, 2.0, 0.0, 0.0, 0.0], 3);
        assert_eq!(p.actions(), &[1, 0]);
    }

    #[test]
    fn out_of_range_action_is_named() {
        let e = DeterministicPolicy::new(vec![0, 3], 3).unwrap_err();
        assert_eq!(
            e.to_string(),
            "state 1: action 3 is out of range (num_actions = 3)"
        );
    }
}
