//! # rcal: learning from demonstrations with reward-regularized classification
//!
//! A trait-generic framework for apprenticeship learning in finite Markov decision processes,
//! built around RCAL (Piot, Geist, Pietquin, AAMAS 2014): a large-margin classifier of the expert's
//! actions, regularised by the sparsity of the reward its score function implies, minimised by
//! functional-gradient boosting over any weak learner.
//!
//! The crate is laid out by concept:
//!
//! | module | what it holds |
//! |---|---|
//! | [`registry`] | the open [`Registry`](registry::Registry): apprentices, weak learners, margins, regularisers, step schedules by name, built-ins and yours |
//! | [`algorithms`] | the registry-driven booster [`Rcal`](algorithms::Rcal) and the classification-tree baseline |
//! | [`model`] | the [`Apprentice`](model::Apprentice) trait every algorithm implements, [`Scorer`](model::Scorer), fitted models |
//! | [`base`] | the tie rule, the sign, file errors: the vocabulary every layer shares |
//! | [`baselines`] | the IRL baselines (SCIRL, relative entropy), LSPI, linear and Gaussian ALD features |
//! | [`boosting`] | the functional-gradient booster of RCAL: margins, regularisers, step sizes, observers, the fitted ensemble |
//! | [`learners`] | the [`WeakLearner`](learners::WeakLearner) trait and the built-in weak learners |
//! | [`env`](mod@env) | the paper's benchmarks: the [`Highway`](env::Highway) and structured [`Garnet`](env::Garnet)s |
//! | [`environment`] | the [`Environment`](environment::Environment) trait: where an experiment's MDPs come from |
//! | [`mdp`] | the [`Mdp`](mdp::Mdp) trait, the sparse tabular form every MDP converts into, the JSON file format ([`mdp::format`]), random sparse MDPs |
//! | [`solve`] | exact solvers: policy evaluation, value and policy iteration, `Q` from `V`, greedy policies |
//! | [`policy`] | deterministic and uniform policies |
//! | [`data`] | transitions, trajectories, the expert and dynamics datasets `D_E`, `D_P` |
//! | [`evaluation`] | the paper's criterion `T` |
//! | [`experiments`] | the paper's experiments and sweeps: parallel, resumable, sharded runs; summary, table, plots |
//! | [`rng`] | seeded, portable random streams (ChaCha) |
//! | [`limits`] | the documented limits on sizes, checked products, bounded reads, the spelling of numbers in errors |
//! | [`outfile`] | safe output files: temporary file and rename, regular files only, never an input |
//! | [`lock`] | the advisory lock of an experiment folder |
//! | [`params`] | checked hyper-parameters |
//! | `cli` | (feature `cli`) the command line as a library entry point, `rcal::cli::main(registry)` |
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014.
//! - M. L. Puterman. *Markov Decision Processes: Discrete Stochastic Dynamic Programming*.
//!   Wiley, 1994.

extern crate self as rcal;

pub mod algorithms;
pub mod base;
pub mod baselines;
pub mod boosting;
#[cfg(feature = "cli")]
pub mod cli;
pub mod data;
pub mod env;
pub mod environment;
pub mod error;
pub mod evaluation;
pub mod experiments;
pub(crate) mod grid;
pub mod learners;
pub mod limits;
pub mod lock;
pub mod mdp;
pub mod model;
pub mod outfile;
pub mod params;
pub mod policy;
pub mod registry;
pub mod rng;
pub mod solve;

pub use error::{Error, Result};
pub use ndarray;

/// The README's Rust snippets, compiled and run as doctests so that they cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
