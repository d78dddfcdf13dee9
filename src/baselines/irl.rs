//! Inverse reinforcement learning: demonstrations to a reward, and a reward to a policy by LSPI.
//!
//! An [`Irl`] algorithm turns a task and its demonstrations into a [`Reward`] `R(s, a)`.
//! [`IrlApprentice`] composes it with LSPI: it labels every transition of `D_P` with the learned
//! reward, runs LSPI on features of the task, and returns LSPI's `q(s, a) = w . phi(s, a)` as the
//! fitted model, like any other [`Apprentice`].

use std::collections::HashMap;
use std::fmt::Debug;

use rand::RngCore;
use serde_json::Value;

use super::features::{Features, StateFeatures};
use super::lspi::{Lspi, Sample};
use super::{FeatureSpec, LinearScorer};
use crate::data::{Demonstrations, Transition};
use crate::error::Result;
use crate::mdp::{MemoKey, Task};
use crate::model::{Apprentice, FittedModel};
use crate::params::ParamGuard;

/// A reward function `R(s, a)`.
pub trait Reward: Send + Sync + Debug {
    /// `R(state, action)`; `features` are the state's features.
    fn reward(&self, state: usize, features: &[f64], action: usize) -> f64;

    /// `R(s, a)` over every pair of `task`, indexed `s * num_actions + a` (the layout of
    /// [`SparseMdp::with_rewards`](crate::mdp::SparseMdp::with_rewards)).
    fn table(&self, task: &Task<'_>) -> Vec<f64> {
        let f = task.features();
        let na = task.num_actions();
        let mut out = Vec::with_capacity(task.num_states() * na);
        for s in 0..task.num_states() {
            let x = f.row(s).to_vec();
            for a in 0..na {
                out.push(self.reward(s, &x, a));
            }
        }
        out
    }

    /// The state-action features the reward is linear in, if it is (given up with the reward).
    fn into_pair_features(self: Box<Self>) -> Option<Box<dyn Features>> {
        None
    }
}

/// A state-only linear reward `R(s) = theta . psi(s)` (SCIRL's).
#[derive(Debug)]
pub struct StateReward {
    /// `psi`.
    pub psi: Box<dyn StateFeatures>,
    /// `theta`, one weight per feature of `psi`.
    pub theta: Vec<f64>,
}

impl Reward for StateReward {
    fn reward(&self, state: usize, features: &[f64], _action: usize) -> f64 {
        self.psi.dot(state, features, &self.theta)
    }
}

/// A state-action linear reward `R(s, a) = theta . phi(s, a)` (relative entropy's).
#[derive(Debug)]
pub struct PairReward {
    /// `phi`.
    pub phi: Box<dyn Features>,
    /// `theta`, one weight per feature of `phi`.
    pub theta: Vec<f64>,
}

impl Reward for PairReward {
    fn reward(&self, state: usize, features: &[f64], action: usize) -> f64 {
        self.phi.dot(state, features, action, &self.theta)
    }
    fn into_pair_features(self: Box<Self>) -> Option<Box<dyn Features>> {
        Some(self.phi)
    }
}

/// The true reward of the task (for the reference algorithm only).
#[derive(Debug, Clone, Copy)]
pub struct TrueReward<'a> {
    rewards: &'a [f64],
    num_actions: usize,
}

impl<'a> TrueReward<'a> {
    /// The reward of `task`, read through [`Task::true_rewards`].
    pub fn of(task: &Task<'a>) -> Self {
        TrueReward {
            rewards: task.true_rewards(),
            num_actions: task.num_actions(),
        }
    }
}

impl Reward for TrueReward<'_> {
    fn reward(&self, state: usize, _: &[f64], action: usize) -> f64 {
        self.rewards[state * self.num_actions + action]
    }
}

/// An inverse reinforcement learning algorithm: demonstrations to a reward.
pub trait Irl: Send + Sync + Debug {
    /// The algorithm's name.
    fn name(&self) -> &str;
    /// Its parameters, as a flat JSON object.
    fn parameters(&self) -> Value;
    /// Learn a reward from `demos`. Parameters are checked here.
    fn fit_reward(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
    ) -> Result<Box<dyn Reward>>;

    /// The spec of the state-action features its rewards are linear in, if any. When it equals
    /// LSPI's, [`IrlApprentice`] reuses the reward's features instead of building them again.
    /// Defaults to `None`.
    fn pair_feature_spec(&self) -> Option<FeatureSpec> {
        None
    }
}

/// An [`Irl`] algorithm followed by LSPI on `D_P` labelled with its reward.
#[derive(Debug, Clone)]
pub struct IrlApprentice<I> {
    /// The IRL algorithm.
    pub irl: I,
    /// LSPI's features. Default [`FeatureSpec::default`] (`auto`).
    pub features: FeatureSpec,
    /// LSPI's parameters. Default [`Lspi::default`].
    pub lspi: Lspi,
}

impl<I: Irl> IrlApprentice<I> {
    /// `irl` followed by LSPI with the default features and parameters.
    pub fn new(irl: I) -> Self {
        IrlApprentice {
            irl,
            features: FeatureSpec::default(),
            lspi: Lspi::default(),
        }
    }
}

impl<I: Irl> Apprentice for IrlApprentice<I> {
    fn name(&self) -> &str {
        self.irl.name()
    }

    /// The IRL parameters, with LSPI's under `lspi_*` and the features under `features`, `nu`
    /// and `cutoff`.
    fn parameters(&self) -> Value {
        let mut map = match self.irl.parameters() {
            Value::Object(m) => m,
            v => {
                let mut m = serde_json::Map::new();
                m.insert("irl".into(), v);
                m
            }
        };
        let kind = serde_json::to_value(self.features.kind).unwrap_or(Value::Null);
        for (k, v) in [
            ("features", kind),
            ("nu", self.features.ald.nu.into()),
            ("cutoff", self.features.ald.cutoff.into()),
            ("ridge", self.lspi.ridge.into()),
            ("lspi_tolerance", self.lspi.tolerance.into()),
            ("lspi_iterations", self.lspi.max_iterations.into()),
        ] {
            map.entry(k).or_insert(v);
        }
        Value::Object(map)
    }

    fn fit(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
    ) -> Result<FittedModel> {
        self.lspi.check()?;
        self.features.check()?;
        demos.validate(task.num_states(), task.num_actions())?;
        let reward = self.irl.fit_reward(task, demos, rng)?;
        let samples = label(task, demos, &*reward);
        // the reward's own features, when they are the ones LSPI would build
        let reused = if self.irl.pair_feature_spec() == Some(self.features) {
            reward.into_pair_features()
        } else {
            None
        };
        let features = match reused {
            Some(f) => f,
            None => self.features.pair_features(task, demos)?,
        };
        let key = self.features.features_key(task, demos);
        let scorer = lspi_scorer_keyed(task, features, &samples, &self.lspi, key)?;
        Ok(FittedModel::new(
            self.name(),
            self.parameters(),
            task,
            Box::new(scorer),
        ))
    }
}

/// LSPI on `D_P` labelled with `reward`, on the features `spec` builds for `task`.
pub fn lspi_on_reward(
    task: &Task<'_>,
    demos: &Demonstrations,
    reward: &dyn Reward,
    spec: &FeatureSpec,
    lspi: &Lspi,
) -> Result<LinearScorer> {
    let samples = label(task, demos, reward);
    let key = spec.features_key(task, demos);
    lspi_scorer_keyed(task, spec.pair_features(task, demos)?, &samples, lspi, key)
}

/// The transitions of `D_P` with their reward `R(s, a)`.
pub fn label(task: &Task<'_>, demos: &Demonstrations, reward: &dyn Reward) -> Vec<Sample> {
    let x = task.features();
    let mut cache: HashMap<usize, Vec<f64>> = HashMap::new();
    demos
        .dynamics()
        .map(|t| {
            let row = cache
                .entry(t.state)
                .or_insert_with(|| x.row(t.state).to_vec());
            Sample {
                state: t.state,
                action: t.action,
                next_state: t.next_state,
                reward: reward.reward(t.state, row, t.action),
            }
        })
        .collect()
}

/// LSPI on `samples` with `features`, as a fitted score.
pub fn lspi_scorer(
    task: &Task<'_>,
    features: Box<dyn Features>,
    samples: &[Sample],
    lspi: &Lspi,
) -> Result<LinearScorer> {
    let solution = lspi.solve(
        &*features,
        task.features().view(),
        task.num_actions(),
        task.gamma(),
        samples,
    )?;
    Ok(LinearScorer {
        features,
        weights: solution.weights,
    })
}

/// [`lspi_scorer`] on the samples of `D_P` ([`label`]) with the features `key` names
/// ([`FeatureSpec::features_key`]): with the task's memo, the first factorisation is shared
/// with the other fits of the dataset ([`Lspi::solve_shared`]); the weights are the same.
fn lspi_scorer_keyed(
    task: &Task<'_>,
    features: Box<dyn Features>,
    samples: &[Sample],
    lspi: &Lspi,
    key: MemoKey,
) -> Result<LinearScorer> {
    let Some(memo) = task.memo() else {
        return lspi_scorer(task, features, samples, lspi);
    };
    let (x, na, gamma) = (task.features().view(), task.num_actions(), task.gamma());
    let solution = lspi.solve_shared(&*features, x, na, gamma, samples, memo, key)?;
    Ok(LinearScorer {
        features,
        weights: solution.weights,
    })
}

/// The trajectories of `transitions`: grouped by trajectory id in order of first appearance,
/// each sorted by step.
pub fn trajectories(transitions: &[Transition]) -> Vec<Vec<Transition>> {
    let mut index: HashMap<usize, usize> = HashMap::new();
    let mut out: Vec<Vec<Transition>> = Vec::new();
    for t in transitions {
        let k = *index.entry(t.trajectory).or_insert_with(|| {
            out.push(Vec::new());
            out.len() - 1
        });
        out[k].push(*t);
    }
    for traj in &mut out {
        traj.sort_by_key(|t| t.step);
    }
    out
}

/// Accumulate sparse entries into a sorted, merged list (zero sums dropped).
pub(crate) fn merge_sparse(mut entries: Vec<(usize, f64)>) -> Vec<(usize, f64)> {
    entries.sort_by_key(|e| e.0);
    let mut out: Vec<(usize, f64)> = Vec::with_capacity(entries.len());
    for (i, v) in entries {
        match out.last_mut() {
            Some(last) if last.0 == i => last.1 += v,
            _ => out.push((i, v)),
        }
    }
    out.retain(|e| e.1 != 0.0);
    out
}
