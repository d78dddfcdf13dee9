//! The paper's baselines: LSPI, Gaussian ALD features, SCIRL and relative-entropy IRL.
//!
//! The IRL baselines learn a reward from the demonstrations ([`Irl`]), label the dynamics
//! transitions `D_P` with it, and turn it into a policy with LSPI ([`Lspi`]) on linear features
//! ([`Features`]); [`IrlApprentice`] composes any [`Irl`] with LSPI into an
//! [`Apprentice`](crate::model::Apprentice). Three algorithms are registered in
//! [`build`](crate::registry::build), each with a flat parameter struct:
//!
//! | name | struct | what |
//! |---|---|---|
//! | `scirl` | [`ScirlParams`] | SCIRL (reward `theta . psi(s)`) then LSPI |
//! | `re` | [`RelativeEntropyParams`] | relative-entropy IRL (reward `theta . phi(s, a)`) then LSPI |
//! | `lspi` | [`LspiParams`] | LSPI with the **true** reward: a reference, the best the LSPI step can do with the same data |
//!
//! The fitted model of each is LSPI's `q(s, a) = w . phi(s, a)` ([`LinearScorer`]), defined on
//! every state.
//!
//! ## Features
//! `features = "onehot"` uses one-hot `(s, a)` features for LSPI and relative entropy
//! ([`OneHotPairs`]) and one-hot states for SCIRL's reward ([`OneHotStates`]), the paper's choice on
//! the Highway (3,645 and 729). `features = "gaussian"` uses the ALD dictionaries of Gaussian
//! features over `D_P` ([`ald_pairs`], [`ald_states`]), the paper's choice on Garnets.
//! `features = "auto"` (the default) picks one-hot when the task has at most
//! [`AUTO_ONE_HOT_MAX_PAIRS`] state-action pairs (the Highway has 3,645) and Gaussian otherwise;
//! the paper's Garnet protocol uses Gaussian features on every Garnet, however small, so the
//! Garnet experiments pass `features = "gaussian"` explicitly.
//!
//! ## References
//! - M. G. Lagoudakis, R. Parr. Least-squares policy iteration. *Journal of Machine Learning
//!   Research* 4, 2003.
//! - Y. Engel, S. Mannor, R. Meir. The kernel recursive least-squares algorithm.
//!   *IEEE Transactions on Signal Processing* 52(8), 2004.
//! - E. Klein, M. Geist, B. Piot, O. Pietquin. Inverse reinforcement learning through structured
//!   classification. In *Advances in Neural Information Processing Systems (NIPS)*, 2012.
//! - A. Boularias, J. Kober, J. Peters. Relative entropy inverse reinforcement learning. In
//!   *Proc. of AISTATS*, 2011.
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014.

pub mod ald;
mod apprentices;
pub mod features;
pub mod irl;
pub mod lspi;
pub mod relent;
pub mod scirl;

use serde::{Deserialize, Serialize};

pub use ald::{Ald, AldParams, ald_pairs, ald_states};
pub use apprentices::{LspiParams, RelativeEntropyParams, ScirlParams};
pub use features::{
    DEFAULT_CUTOFF, Dictionary, Features, GaussianPairs, GaussianStates, OneHotPairs, OneHotStates,
    PerAction, StateFeatures,
};
pub use irl::{Irl, IrlApprentice, PairReward, Reward, StateReward};
pub use lspi::{LinearSolver, Lspi, LspiSolution, Sample};
pub use relent::{RelativeEntropy, RelativeEntropyProblem};
pub use scirl::{Scirl, ScirlProblem};

use crate::data::Demonstrations;
use crate::error::Result;
use crate::mdp::Task;
use crate::model::Scorer;
use crate::params::{ParamError, ParamGuard};

/// An error of a baseline: bad features, a failed LSTDQ solve, unusable data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BaselineError {
    /// A feature map or dictionary that is malformed or does not fit the task.
    #[error("features: {0}")]
    Features(String),
    /// An LSTDQ linear solve failed.
    #[error("LSPI iteration {iteration}: the LSTDQ solve failed: {reason}")]
    Solve {
        /// The LSPI iteration (1-based).
        iteration: usize,
        /// What went wrong.
        reason: String,
    },
    /// A value that must be finite is not (the message names it).
    #[error("{0} (not finite)")]
    NonFinite(String),
}

/// `features = "auto"` picks one-hot features when the task has at most this many
/// state-action pairs.
pub const AUTO_ONE_HOT_MAX_PAIRS: usize = 4096;

/// Which linear features the baselines use; spelled `auto`, `onehot` (or `one-hot`, `one_hot`)
/// and `gaussian`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum FeatureKind {
    /// One-hot for at most [`AUTO_ONE_HOT_MAX_PAIRS`] pairs, Gaussian otherwise. The default.
    #[default]
    Auto,
    /// One-hot `(s, a)` (LSPI, relative entropy) and one-hot states (SCIRL's reward).
    OneHot,
    /// Gaussian ALD dictionaries over `D_P`.
    Gaussian,
}

impl FeatureKind {
    /// The canonical spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            FeatureKind::Auto => "auto",
            FeatureKind::OneHot => "onehot",
            FeatureKind::Gaussian => "gaussian",
        }
    }
}

impl std::str::FromStr for FeatureKind {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        match s {
            "auto" => Ok(FeatureKind::Auto),
            "onehot" | "one-hot" | "one_hot" => Ok(FeatureKind::OneHot),
            "gaussian" => Ok(FeatureKind::Gaussian),
            _ => Err(ParamError::new(
                "features",
                s,
                "must be auto, onehot or gaussian",
            )),
        }
    }
}

impl TryFrom<String> for FeatureKind {
    type Error = ParamError;
    fn try_from(s: String) -> Result<Self, ParamError> {
        s.parse()
    }
}

impl From<FeatureKind> for String {
    fn from(k: FeatureKind) -> String {
        k.as_str().into()
    }
}

impl std::fmt::Display for FeatureKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How to build the features of a task: the kind and the ALD parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureSpec {
    /// The kind. Default [`FeatureKind::Auto`].
    pub kind: FeatureKind,
    /// The ALD threshold and kernel cutoff (Gaussian features only). Default
    /// [`AldParams::default`].
    pub ald: AldParams,
}

impl ParamGuard for FeatureSpec {
    fn check(&self) -> Result<(), ParamError> {
        self.ald.check()
    }
}

impl FeatureSpec {
    /// The kind used on `task`: `Auto` resolved.
    pub fn resolve(&self, task: &Task<'_>) -> FeatureKind {
        match self.kind {
            FeatureKind::Auto
                if task.num_states() * task.num_actions() <= AUTO_ONE_HOT_MAX_PAIRS =>
            {
                FeatureKind::OneHot
            }
            FeatureKind::Auto => FeatureKind::Gaussian,
            k => k,
        }
    }

    /// The state-action features `phi(s, a)` for `task`, built from `demos` when Gaussian.
    pub fn pair_features(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
    ) -> Result<Box<dyn Features>> {
        self.check()?;
        Ok(match self.resolve(task) {
            FeatureKind::Gaussian => {
                let make =
                    || ald_pairs(task.features().view(), task.num_actions(), demos, &self.ald);
                match task.memo() {
                    // the same dictionary for every fit of the dataset (SCIRL's LSPI, RE's
                    // reward and LSPI): computed once
                    Some(memo) => Box::new(
                        (*memo.get_or_try_insert(self.features_key(task, demos), make)?).clone(),
                    ),
                    None => Box::new(make()?),
                }
            }
            _ => Box::new(OneHotPairs {
                num_states: task.num_states(),
                num_actions: task.num_actions(),
            }),
        })
    }

    /// The [`MemoKey`](crate::mdp::MemoKey) of the pair features this spec builds for `task`
    /// from `demos` (and of what is computed from them alone): the resolved kind, the ALD
    /// parameters, the task and every transition of `demos`.
    pub fn features_key(&self, task: &Task<'_>, demos: &Demonstrations) -> crate::mdp::MemoKey {
        crate::mdp::MemoKey {
            what: format!("pair features {:?} {:?}", self.resolve(task), self.ald),
            data: transitions_data(task, demos),
        }
    }

    /// The state features `psi(s)` for `task`, built from `demos` when Gaussian.
    pub fn state_features(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
    ) -> Result<Box<dyn StateFeatures>> {
        self.check()?;
        Ok(match self.resolve(task) {
            FeatureKind::Gaussian => {
                Box::new(ald_states(task.features().view(), demos, &self.ald)?)
            }
            _ => Box::new(OneHotStates {
                num_states: task.num_states(),
            }),
        })
    }
}

/// The task's [`memo_data`](Task::memo_data), then the number of expert transitions and each
/// transition of `demos` (expert then extra) as trajectory, step, state, action, next state.
pub(crate) fn transitions_data(task: &Task<'_>, demos: &Demonstrations) -> Vec<u64> {
    let mut data = task.memo_data();
    data.push(demos.expert().len() as u64);
    for t in demos.expert().iter().chain(demos.extra()) {
        data.extend([t.trajectory, t.step, t.state, t.action, t.next_state].map(|v| v as u64));
    }
    data
}

/// A linear score `q(s, a) = w . phi(s, a)`: the fitted model of LSPI.
#[derive(Debug, Serialize, Deserialize)]
pub struct LinearScorer {
    /// The features `phi`.
    pub features: Box<dyn Features>,
    /// The weights `w`, one per feature.
    pub weights: Vec<f64>,
}

#[typetag::serde(name = "linear")]
impl Scorer for LinearScorer {
    fn scores(&self, state: usize, features: &[f64], out: &mut [f64]) {
        self.features.dots(state, features, &self.weights, out);
    }

    fn scores_all(&self, features: ndarray::ArrayView2<'_, f64>, out: &mut [f64]) {
        self.features.dots_all(features, &self.weights, out);
    }

    fn check(
        &self,
        num_states: usize,
        num_actions: usize,
        feature_dim: usize,
    ) -> Result<(), String> {
        if self.weights.len() != self.features.dim() {
            return Err(format!(
                "{} weights for {} features",
                self.weights.len(),
                self.features.dim()
            ));
        }
        if let Some(w) = self.weights.iter().find(|w| !w.is_finite()) {
            return Err(format!("a weight is {w} (not finite)"));
        }
        self.features.check(num_states, num_actions, feature_dim)
    }
}

#[cfg(test)]
pub(crate) mod tests;
