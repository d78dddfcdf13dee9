//! Where an experiment's MDPs come from: the [`Environment`] trait.
//!
//! It sits low in the crate (it names [`mdp`](crate::mdp) and [`solve`](crate::solve) only), so
//! that every layer above, the [`Registry`](crate::registry::Registry) as well as the
//! [`experiments`](crate::experiments), can name it. The experiments re-export it, with the
//! built-in environments ([`StandardEnvironment`](crate::experiments::StandardEnvironment)).

use crate::error::Result;
use crate::mdp::SparseMdp;
use crate::solve::Solution;

/// Where an experiment's MDPs come from: MDP `index` (`0..num_mdps`) under the experiment's
/// `seed`, a pure function of both.
///
/// [`StandardEnvironment`](crate::experiments::StandardEnvironment) gives the paper's (the Highway, structured Garnets); implement this
/// (any `Fn(usize, u64) -> Result<SparseMdp> + Sync` does) to run the protocols on MDPs of your
/// own with [`Experiment::with_environment`](crate::experiments::Experiment::with_environment).
pub trait Environment: Sync {
    /// MDP `index` under `seed`.
    fn mdp(&self, index: usize, seed: u64) -> Result<SparseMdp>;

    /// The expert of MDP `index` under `seed` when it is already solved (policy iteration with
    /// the tie rule on that very MDP), so the runner need not solve it again; `None` (the
    /// default): the runner solves it.
    fn solved_expert(&self, index: usize, seed: u64) -> Option<Solution> {
        let _ = (index, seed);
        None
    }
}

impl<F> Environment for F
where
    F: Fn(usize, u64) -> Result<SparseMdp> + Sync,
{
    fn mdp(&self, index: usize, seed: u64) -> Result<SparseMdp> {
        self(index, seed)
    }
}

/// One MDP of your own is an environment of one MDP (the `mdp` experiment): MDP 0 under every
/// seed.
impl Environment for SparseMdp {
    fn mdp(&self, _index: usize, _seed: u64) -> Result<SparseMdp> {
        Ok(self.clone())
    }
}

/// A shared environment is an environment (what a [`Registry`](crate::registry::Registry)
/// makes).
impl<E: Environment + Send + ?Sized> Environment for std::sync::Arc<E> {
    fn mdp(&self, index: usize, seed: u64) -> Result<SparseMdp> {
        (**self).mdp(index, seed)
    }

    fn solved_expert(&self, index: usize, seed: u64) -> Option<Solution> {
        (**self).solved_expert(index, seed)
    }
}
