//! [`Task`]: what an apprentice may see of an MDP.

use super::SparseMdp;

/// What an apprentice may see of the MDP: sizes, discount and state features.
///
/// The true reward is reachable through [`Task::true_rewards`] only for reference algorithms
/// (LSPI with the true reward); an apprentice that reads it, or the transition model, is
/// cheating.
#[derive(Debug, Clone, Copy)]
pub struct Task<'a> {
    mdp: &'a SparseMdp,
}

impl<'a> Task<'a> {
    /// The task of `mdp`.
    pub fn new(mdp: &'a SparseMdp) -> Self {
        Task { mdp }
    }
    /// The number of states.
    pub fn num_states(&self) -> usize {
        self.mdp.num_states()
    }
    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.mdp.num_actions()
    }
    /// The discount factor.
    pub fn gamma(&self) -> f64 {
        self.mdp.gamma()
    }
    /// The state features, one row per state.
    pub fn features(&self) -> &'a ndarray::Array2<f64> {
        self.mdp.features()
    }
    /// The length of a state's features.
    pub fn feature_dim(&self) -> usize {
        self.mdp.feature_dim()
    }
    /// The true reward, by pair. **For reference algorithms only.**
    pub fn true_rewards(&self) -> &'a [f64] {
        self.mdp.rewards()
    }
}
