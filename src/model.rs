//! The vocabulary of learned models: [`Apprentice`], [`Scorer`], [`FittedModel`].
//!
//! An [`Apprentice`] turns an MDP's visible parts (a [`Task`]: sizes, discount, state features)
//! and [`Demonstrations`] (`D_E`, `D_P`) into a [`FittedModel`]: a score function `q(s, a)` whose
//! greedy policy (ties to the lowest action) is the learned policy. The experiments, the command
//! line and user code treat every algorithm alike through this trait; the
//! [`Registry`](crate::registry::Registry) makes one from its name and parameter overrides.
//!
//! This module sits low in the crate (it depends on [`mdp`](crate::mdp), [`data`](crate::data)
//! and [`policy`](crate::policy) only), so that the learners, the booster and the baselines can
//! all implement its traits without depending on each other.

use std::fmt::Debug;
use std::path::Path;

use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::base::argmax_lowest;
use crate::data::Demonstrations;
use crate::error::{Error, Result};
pub use crate::mdp::Task;
use crate::policy::DeterministicPolicy;

/// An algorithm that learns a policy from demonstrations.
pub trait Apprentice: Send + Sync + Debug {
    /// The algorithm's name, as the registry and the command line spell it.
    fn name(&self) -> &str;
    /// The parameters, as a flat JSON object (recorded in saved models and experiment runs).
    fn parameters(&self) -> serde_json::Value;
    /// Learn from `demos`. Parameters are checked here; `rng` is the run's random stream.
    fn fit(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
    ) -> Result<FittedModel>;

    /// The parameter whose values are prefix lengths of one fit (`"rounds"` for the boosters),
    /// when the apprentice can fit once and give the model of every prefix
    /// ([`fit_prefixes`](Apprentice::fit_prefixes)); `None` (the default) otherwise.
    ///
    /// Naming a key is a promise: the apprentice with the key set to `k` fits, from a given
    /// random stream, a model that scores bit for bit as the model of length `k` that
    /// [`fit_prefixes`](Apprentice::fit_prefixes) gives from the same stream (a booster's first
    /// `k` rounds draw what its `k`-round fit draws). The experiments then key the fit stream
    /// without the key's value and score a sweep of it from one fit per dataset.
    fn prefix_key(&self) -> Option<&str> {
        None
    }

    /// Fit once, at the largest of `lengths`, and give the model of each length, in the order
    /// of `lengths`: what this apprentice with its [`prefix_key`](Apprentice::prefix_key) set
    /// to that length fits from the same `rng` (`self`'s own value of the key is not used).
    ///
    /// The default refuses: the apprentice has no prefixes. An error is not final: the
    /// experiments then fit each length on its own (a fit that fails in round 40 still has a
    /// 30-round prefix).
    fn fit_prefixes(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
        lengths: &[usize],
    ) -> Result<Vec<FittedModel>> {
        let _ = (task, demos, rng, lengths);
        Err(Error::Other(format!(
            "algorithm `{}` does not fit prefixes",
            self.name()
        )))
    }
}

/// A learned score function `q(s, a)`, serialisable under a registered name (typetag).
///
/// `state` is the state's index, `features` its features; implementations write the score of
/// every action into `out` (`out.len() == num_actions`).
#[typetag::serde(tag = "type")]
pub trait Scorer: Send + Sync + Debug {
    /// Write `q(state, a)` for every action `a` into `out`.
    fn scores(&self, state: usize, features: &[f64], out: &mut [f64]);

    /// Write `q(s, a)` for every state `s` (row `s` of `features`) and action into `out`
    /// (`out[s * num_actions + a]`, `out.len() == features.nrows() * num_actions`).
    ///
    /// The default calls [`scores`](Scorer::scores) state by state; a scorer that is faster in
    /// another order (an ensemble, model by model) overrides it.
    fn scores_all(&self, features: ndarray::ArrayView2<'_, f64>, out: &mut [f64]) {
        let na = (out.len() / features.nrows().max(1)).max(1);
        let mut chunks = out.chunks_mut(na);
        crate::base::for_each_row(features, |s, x| {
            if let Some(chunk) = chunks.next() {
                self.scores(s, x, chunk);
            }
        });
    }

    /// `Ok(())` when the scorer can score a task of these sizes (a loaded model may not fit);
    /// else a message saying what disagrees. Called before any [`scores`](Scorer::scores).
    fn check(
        &self,
        num_states: usize,
        num_actions: usize,
        feature_dim: usize,
    ) -> Result<(), String> {
        let _ = (num_states, num_actions, feature_dim);
        Ok(())
    }
}

/// The parameter values whose spelling changed to kebab-case, as `(key, old, new)`: a saved
/// model's parameters are read in the new spelling ([`FittedModel::from_json`]).
pub const OLD_SPELLINGS: &[(&str, &str, &str)] = &[("criterion", "squared_error", "squared-error")];

/// A fitted model: a [`Scorer`] with what it was fitted on, saved as JSON.
#[derive(Debug, Serialize, Deserialize)]
pub struct FittedModel {
    /// The algorithm's name.
    pub algorithm: String,
    /// The algorithm's parameters.
    pub parameters: serde_json::Value,
    /// The number of states of the MDP it was fitted on.
    pub num_states: usize,
    /// The number of actions.
    pub num_actions: usize,
    /// The length of the state features it reads.
    pub feature_dim: usize,
    /// The score function.
    pub scorer: Box<dyn Scorer>,
}

impl FittedModel {
    /// A model from its parts (no fitting needed), for `task`'s sizes.
    pub fn new(
        algorithm: impl Into<String>,
        parameters: serde_json::Value,
        task: &Task<'_>,
        scorer: Box<dyn Scorer>,
    ) -> Self {
        FittedModel {
            algorithm: algorithm.into(),
            parameters,
            num_states: task.num_states(),
            num_actions: task.num_actions(),
            feature_dim: task.feature_dim(),
            scorer,
        }
    }

    fn check_task(&self, task: &Task<'_>) -> Result<()> {
        if task.num_states() != self.num_states
            || task.num_actions() != self.num_actions
            || task.feature_dim() != self.feature_dim
        {
            return Err(Error::Other(format!(
                "the model was fitted on an MDP with {} states, {} actions and {} features per state; \
                 this one has {}, {} and {}",
                self.num_states,
                self.num_actions,
                self.feature_dim,
                task.num_states(),
                task.num_actions(),
                task.feature_dim()
            )));
        }
        self.scorer
            .check(self.num_states, self.num_actions, self.feature_dim)
            .map_err(|m| Error::Other(format!("invalid {} model: {m}", self.algorithm)))
    }

    /// `q(s, a)` for every pair of `task` (`s * num_actions + a`).
    pub fn scores(&self, task: &Task<'_>) -> Result<Vec<f64>> {
        self.check_task(task)?;
        let na = self.num_actions;
        let mut q = vec![0.0; task.num_states() * na];
        self.scorer.scores_all(task.features().view(), &mut q);
        if let Some(p) = q.iter().position(|v| !v.is_finite()) {
            return Err(Error::Other(format!(
                "the model's score of state {}, action {} is {} (not finite)",
                p / na,
                p % na,
                q[p]
            )));
        }
        Ok(q)
    }

    /// The greedy policy `argmax_a q(s, a)` over every state, ties to the lowest action.
    pub fn policy(&self, task: &Task<'_>) -> Result<DeterministicPolicy> {
        let q = self.scores(task)?;
        let actions = q.chunks(self.num_actions).map(argmax_lowest).collect();
        Ok(DeterministicPolicy::new(actions, self.num_actions).expect("argmax is in range"))
    }

    /// The model as JSON.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(self).map_err(|source| Error::Json {
            context: "writing the model".into(),
            source,
        })
    }

    /// A model from JSON.
    ///
    /// A model saved before the names became kebab-case reports its parameters in the new
    /// spelling ([`OLD_SPELLINGS`]), so its parameters rebuild the same apprentice and it saves
    /// in the new spelling; nothing else changes.
    pub fn from_json(text: &str) -> Result<Self> {
        let mut model: FittedModel = serde_json::from_str(text).map_err(|source| Error::Json {
            context: "reading the model".into(),
            source,
        })?;
        if let Some(params) = model.parameters.as_object_mut() {
            for (key, old, new) in OLD_SPELLINGS {
                if params.get(*key).and_then(|v| v.as_str()) == Some(old) {
                    params.insert((*key).into(), (*new).into());
                }
            }
        }
        Ok(model)
    }

    /// Write the model to `path` as JSON, safely ([`crate::outfile`]).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        crate::outfile::write(path, self.to_json()?.as_bytes())?;
        Ok(())
    }

    /// Read a model saved by [`save`](Self::save).
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let text = crate::limits::read_text(path.as_ref(), crate::limits::MAX_FILE_BYTES)?;
        if let Some(message) = crate::limits::json_shape(&text, "an object") {
            return Err(Error::Other(format!(
                "{}: not a model: {message}",
                path.as_ref().display()
            )));
        }
        Self::from_json(&text).map_err(|e| match e {
            Error::Json { source, .. } => Error::Json {
                context: format!("{}", path.as_ref().display()),
                source,
            },
            e => e,
        })
    }
}

/// A score table `q(s, a)` over every pair, by pair index: the simplest [`Scorer`], and the way
/// to build a model from a policy or a `Q` function computed elsewhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TabularScorer {
    /// The number of actions.
    pub num_actions: usize,
    /// `q[s * num_actions + a]`.
    pub q: Vec<f64>,
}

#[typetag::serde(name = "tabular")]
impl Scorer for TabularScorer {
    fn scores(&self, state: usize, _features: &[f64], out: &mut [f64]) {
        let row = &self.q[state * self.num_actions..(state + 1) * self.num_actions];
        out.copy_from_slice(row);
    }

    fn check(&self, num_states: usize, num_actions: usize, _: usize) -> Result<(), String> {
        if self.num_actions != num_actions || self.q.len() != num_states * num_actions {
            return Err(format!(
                "a table of {} scores over {} actions does not fit {num_states} states x {num_actions} actions",
                self.q.len(),
                self.num_actions
            ));
        }
        Ok(())
    }
}

/// A parameter struct (`#[serde(default, deny_unknown_fields)]`) from the overrides of its
/// defaults, checked: an unknown name, a value of the wrong type or out of range is an error
/// naming it.
pub fn parse_params<P>(
    algorithm: &str,
    overrides: &serde_json::Map<String, serde_json::Value>,
) -> Result<P>
where
    P: serde::de::DeserializeOwned + crate::params::ParamGuard,
{
    let parse = |map: serde_json::Map<String, serde_json::Value>| {
        serde_json::from_value::<P>(serde_json::Value::Object(map))
    };
    let p = parse(overrides.clone()).map_err(|source| {
        // serde names an unknown field but not the field of a mistyped value: find it
        let culprit = overrides
            .iter()
            .find(|(k, v)| parse(std::iter::once(((*k).clone(), (*v).clone())).collect()).is_err())
            .map(|(k, v)| format!("algorithm `{algorithm}`: parameter `{k}` = {v}"));
        Error::Json {
            context: culprit.unwrap_or_else(|| format!("parameters of algorithm `{algorithm}`")),
            source,
        }
    })?;
    p.check()?;
    Ok(p)
}
