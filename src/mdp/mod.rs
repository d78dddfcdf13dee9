//! Finite Markov decision processes.
//!
//! [`Mdp`] is the trait a new environment implements: a handful of methods giving the sizes, the
//! discount, the reward, the successors of a state-action pair and the features that learners see
//! of a state. Everything that needs speed (the solvers, the learners, the experiments) works on
//! [`SparseMdp`], a compressed sparse row (CSR) form that any `Mdp` converts into with
//! [`SparseMdp::from_mdp`], and that reads and writes the JSON file format `rcal-mdp/1`
//! ([`format`](mod@format)). [`random::random_sparse`] draws unstructured random MDPs for tests and
//! benchmarks.
//!
//! States are `0..num_states()` and actions `0..num_actions()`; the index of an action matters,
//! because every tie between actions breaks to the lowest index.
//!
//! ## References
//! - M. L. Puterman. *Markov Decision Processes: Discrete Stochastic Dynamic Programming*.
//!   Wiley, 1994.

pub mod format;
pub mod random;
mod sparse;
mod task;

pub use sparse::{Duplicates, PROBABILITY_TOLERANCE, SparseMdp, SparseMdpBuilder};
pub use task::{Memo, MemoKey, Task};

use rand::{Rng, RngCore};

/// A finite, discounted Markov decision process.
///
/// Implement the six required methods; the rest have defaults. Methods receive indices the caller
/// has already checked to be in range (`state < num_states()`, `action < num_actions()`); the
/// conversion [`SparseMdp::from_mdp`] checks what an implementation returns (probabilities,
/// successor indices, finiteness) and reports the first problem with its state and action.
pub trait Mdp {
    /// The number of states, `N_S >= 1`.
    fn num_states(&self) -> usize;
    /// The number of actions, `N_A >= 1`, the same in every state.
    fn num_actions(&self) -> usize;
    /// The discount factor, in `[0, 1)`.
    fn gamma(&self) -> f64;
    /// The reward `R(s, a)`.
    fn reward(&self, state: usize, action: usize) -> f64;
    /// Push the successors of `(state, action)` onto `out` as `(next_state, probability)` pairs.
    ///
    /// `out` arrives empty. Probabilities must be non-negative and sum to 1 (within `1e-9`).
    fn successors(&self, state: usize, action: usize, out: &mut Vec<(usize, f64)>);
    /// The features that learners see of `state` (the same length for every state).
    ///
    /// Defaults to the state index alone, as a one-element vector.
    fn state_features(&self, state: usize) -> Vec<f64> {
        vec![state as f64]
    }
    /// Sample one next state of `(state, action)` from `rng`.
    ///
    /// The default draws one uniform `f64` and walks the cumulative probabilities of
    /// [`successors`](Mdp::successors) in order.
    fn sample_next(&self, state: usize, action: usize, rng: &mut dyn RngCore) -> usize {
        let mut out = Vec::new();
        self.successors(state, action, &mut out);
        sample_categorical(&out, rng)
    }
}

/// Draw one item of a `(item, probability)` list: one uniform `f64`, cumulative walk.
///
/// Rounding can leave the cumulative sum just below 1; the last item with positive probability
/// then takes the remainder. Panics on an empty list (a validated MDP never has one).
pub(crate) fn sample_categorical(pairs: &[(usize, f64)], rng: &mut dyn RngCore) -> usize {
    let u: f64 = rng.random();
    let mut acc = 0.0;
    for &(s, p) in pairs {
        acc += p;
        if u < acc {
            return s;
        }
    }
    pairs
        .iter()
        .rev()
        .find(|&&(_, p)| p > 0.0)
        .unwrap_or(&pairs[pairs.len() - 1])
        .0
}

/// A validation error of an MDP, in memory or in a file. Every variant names where it was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MdpError {
    /// An MDP file that cannot be read or written.
    #[error(transparent)]
    Io(#[from] crate::base::IoError),
    /// An MDP file whose content is rejected, with the file's name.
    #[error("{path}: {source}")]
    InFile {
        /// The file.
        path: String,
        /// What is wrong with it.
        source: Box<MdpError>,
    },
    /// A size (states, actions) is zero or too large.
    #[error("`{field}` = {value}: {reason}")]
    Size {
        /// The field.
        field: String,
        /// Its value.
        value: usize,
        /// What it must be.
        reason: String,
    },
    /// `gamma` outside `[0, 1)`.
    #[error("`gamma` = {}: must be in [0, 1)", crate::limits::number(*.0))]
    Gamma(f64),
    /// A list whose length disagrees with the sizes.
    #[error("`{field}` has length {found}, expected {expected}")]
    Length {
        /// The field, with its position (`rewards[3]`).
        field: String,
        /// The length found.
        found: usize,
        /// The length expected.
        expected: usize,
    },
    /// A successor index out of range.
    #[error(
        "state {state}, action {action}: successor {next} is out of range (num_states = {num_states})"
    )]
    SuccessorOutOfRange {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// The successor index.
        next: i128,
        /// The number of states.
        num_states: usize,
    },
    /// A negative or non-finite probability.
    #[error(
        "state {state}, action {action}: probability {probability} of successor {next} is negative or not finite"
    )]
    BadProbability {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// The successor.
        next: usize,
        /// The probability.
        probability: f64,
    },
    /// Probabilities that do not sum to 1.
    #[error(
        "state {state}, action {action}: transition probabilities sum to {sum}, not 1 (tolerance 1e-9)"
    )]
    ProbabilitySum {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// The sum found.
        sum: f64,
    },
    /// No successor at all.
    #[error("state {state}, action {action}: no successors")]
    NoSuccessors {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
    },
    /// The same successor listed twice.
    #[error("state {state}, action {action}: successor {next} is listed more than once")]
    DuplicateSuccessor {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// The repeated successor.
        next: usize,
    },
    /// A non-finite reward.
    #[error("state {state}, action {action}: reward {} is not finite", crate::limits::number(*.value))]
    BadReward {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// The value.
        value: f64,
    },
    /// A non-finite state feature.
    #[error("state {state}: state_features[{state}][{index}] = {} is not finite", crate::limits::number(*.value))]
    BadFeature {
        /// The state.
        state: usize,
        /// The feature's position.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Feature vectors of unequal length.
    #[error(
        "state {state}: state_features[{state}] has length {found}, expected {expected} (the length of state 0's)"
    )]
    FeatureLength {
        /// The state.
        state: usize,
        /// Its length.
        found: usize,
        /// The length of the first state's features.
        expected: usize,
    },
    /// A structural problem not covered by a more specific variant.
    #[error("{0}")]
    Format(String),
    /// A list of a file whose length disagrees with `num_states` or `num_actions`.
    #[error("{}`{field}` has {found} entries, expected {size} = {expected}", state_prefix(*.state))]
    Shape {
        /// The state whose row it is, if it is one state's row.
        state: Option<usize>,
        /// The list (`rewards`, `rewards[2]`, `transitions[2]`, `state_features`).
        field: String,
        /// The number of entries found.
        found: usize,
        /// The number expected.
        expected: usize,
        /// Where the expected number comes from: `"num_states"` or `"num_actions"`.
        size: &'static str,
    },
    /// A required field of a file is absent.
    #[error("missing field `{0}`")]
    MissingField(&'static str),
    /// A file whose `format` is not one this version reads.
    #[error("`format` is {0:?}: this version of rcal reads only \"rcal-mdp/1\"")]
    UnknownFormat(String),
    /// A file that is not valid JSON, or holds a value of the wrong type, at `location`.
    #[error("{}{message}", location_prefix(location))]
    Parse {
        /// Where (`state 3, action 1 (transitions[3][1])`, `field gamma`); empty at the top level.
        location: String,
        /// What is wrong, with the JSON parser's line and column.
        message: String,
    },
    /// A state or action index passed to a method is out of range.
    #[error("{what} {index} is out of range (there are {count})")]
    Index {
        /// `"state"` or `"action"`.
        what: &'static str,
        /// The index.
        index: usize,
        /// The number of states or actions.
        count: usize,
    },
}

fn state_prefix(state: Option<usize>) -> String {
    state.map(|s| format!("state {s}: ")).unwrap_or_default()
}

fn location_prefix(location: &str) -> String {
    if location.is_empty() {
        String::new()
    } else {
        format!("{location}: ")
    }
}
