//! The paper's benchmarks: the Highway and structured Garnets.
//!
//! Both are finite MDPs that implement [`Mdp`](crate::mdp::Mdp) and hand out their
//! [`SparseMdp`](crate::mdp::SparseMdp) for the solvers and the experiments:
//!
//! | environment | constructor | sparse form | states x actions |
//! |---|---|---|---|
//! | [`Highway`] | [`Highway::new`]`(gamma)`, [`Highway::default`] (`gamma = 0.99`) | [`Highway::sparse`] (built) | 729 x 5 |
//! | [`Garnet`] | [`Garnet::new`]`(&GarnetParams, seed)` | [`Garnet::sparse`] (owned) | up to `10^5` x 10 |
//!
//! Each has an `expert()`: policy iteration with the lowest-index tie rule.
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. Section 5.

pub mod garnet;
pub mod highway;

pub use garnet::{Garnet, GarnetParams, GarnetShape};

/// A built-in environment could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// A generator parameter out of range.
    #[error(transparent)]
    Param(#[from] crate::params::ParamError),
    /// The MDP built is invalid.
    #[error(transparent)]
    Mdp(#[from] crate::mdp::MdpError),
    /// Solving it failed.
    #[error(transparent)]
    Solve(#[from] crate::solve::SolveError),
}
pub use highway::{Action, Highway, HighwayState};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn public_types_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Highway>();
        check::<HighwayState>();
        check::<Action>();
        check::<Garnet>();
        check::<GarnetParams>();
        check::<GarnetShape>();
        check::<crate::rng::PortableNormal>();
    }
}
