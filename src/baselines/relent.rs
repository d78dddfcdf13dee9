//! Relative-entropy IRL: the reward whose trajectory distribution is closest, in relative
//! entropy, to a baseline while matching the expert's feature counts.
//!
//! With features `phi(s, a)`, a trajectory's features are `f(tau) = sum_t gamma^t phi(s_t, a_t)`
//! (`t` from 0 along the trajectory) and `f_E` is their average over the expert trajectories.
//! The samples `tau_k` are the trajectories of `D_P` (expert and extra), treated as drawn from
//! the uniform policy, so every importance ratio is 1. The dual (Boularias et al., eq. 9, up to
//! the constant `ln K`)
//!
//! ```text
//! L(theta) = theta . f_E - ln sum_k exp(theta . f(tau_k)) - eps ||theta||_1
//! ```
//!
//! is maximised by normalised (sub)gradient ascent from `theta = 0` along
//! `f_E - sum_k w_k f(tau_k) / sum_k w_k - eps sign(theta)`, `w_k = exp(theta . f(tau_k))`
//! computed with log-sum-exp and `sign(0) = 0`: steps `1 / (t + 1)`, 50 iterations, `eps = 0.05`,
//! stopping when the gradient's norm is below 0.01. The reward is `R(s, a) = theta . phi(s, a)`.
//!
//! With `D_P = D_E` the samples are the expert's own trajectories: `f_E` is their mean, the
//! gradient at `theta = 0` is exactly 0 and the reward is 0 (LSPI then returns `w = 0`, action 0
//! everywhere). That is the algorithm, not a failure: it needs non-expert trajectories to
//! contrast with (the paper's `highway` experiment).
//!
//! ## References
//! - A. Boularias, J. Kober, J. Peters. Relative entropy inverse reinforcement learning. In
//!   *Proc. of AISTATS*, 2011.

use rand::RngCore;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::FeatureSpec;
use super::features::{Features, sparse_dots_into};
use super::irl::{Irl, PairReward, Reward, merge_sparse, trajectories};
use crate::base::sign;
use crate::data::{DataError, Demonstrations, Transition};
use crate::error::Result;
use crate::mdp::Task;
use crate::params::{self, ParamError, ParamGuard};

/// Relative-entropy IRL's reward learner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RelativeEntropy {
    /// The reward features `phi`. Default `auto` (one-hot pairs on the Highway).
    pub features: FeatureSpec,
    /// Ascent iterations, `>= 1`. Default 50.
    pub iterations: usize,
    /// Step scale: iteration `t` (from 0) moves by `step / (t + 1)`, `> 0`. Default 1.
    pub step: f64,
    /// The `l1` slack `eps`, `>= 0`. Default 0.05.
    pub eps: f64,
    /// Stop when the gradient's norm is below this, `>= 0`. Default 0.01.
    pub gradient_tolerance: f64,
}

impl Default for RelativeEntropy {
    fn default() -> Self {
        RelativeEntropy {
            features: FeatureSpec::default(),
            iterations: 50,
            step: 1.0,
            eps: 0.05,
            gradient_tolerance: 0.01,
        }
    }
}

impl ParamGuard for RelativeEntropy {
    fn check(&self) -> Result<(), ParamError> {
        self.features.check()?;
        params::count_at_most("iterations", self.iterations, crate::limits::MAX_ROUNDS)?;
        params::positive("step", self.step)?;
        params::non_negative("eps", self.eps)?;
        params::non_negative("gradient_tolerance", self.gradient_tolerance)
    }
}

/// The dual problem: expert feature counts and the sampled trajectories' features.
#[derive(Debug, Clone, PartialEq)]
pub struct RelativeEntropyProblem {
    expert: Vec<f64>,
    samples: Vec<Vec<(usize, f64)>>,
    eps: f64,
}

/// `f(tau) = sum_t gamma^t phi(s_t, a_t)` of one trajectory (sorted by step).
fn trajectory_features(
    phi: &dyn Features,
    task: &Task<'_>,
    traj: &[Transition],
) -> Result<Vec<(usize, f64)>> {
    let x = task.features();
    let dim = phi.dim();
    let mut entries = Vec::new();
    let mut buf = Vec::new();
    let mut discount = 1.0;
    for t in traj {
        buf.clear();
        phi.phi(t.state, &x.row(t.state).to_vec(), t.action, &mut buf);
        for &(i, v) in &buf {
            if i >= dim || !v.is_finite() {
                return Err(super::BaselineError::Features(format!(
                    "phi(state {}, action {}) has entry ({i}, {v})",
                    t.state, t.action
                ))
                .into());
            }
            entries.push((i, discount * v));
        }
        discount *= task.gamma();
    }
    Ok(merge_sparse(entries))
}

impl RelativeEntropyProblem {
    /// The problem of `demos` with features `phi` and slack `eps`.
    pub fn new(
        phi: &dyn Features,
        task: &Task<'_>,
        demos: &Demonstrations,
        eps: f64,
    ) -> Result<Self> {
        phi.check(task.num_states(), task.num_actions(), task.feature_dim())
            .map_err(super::BaselineError::Features)?;
        let expert_trajs = trajectories(demos.expert());
        if expert_trajs.is_empty() {
            return Err(DataError::Empty("the expert dataset D_E".into()).into());
        }
        let mut expert = vec![0.0; phi.dim()];
        let mut samples = Vec::new();
        for traj in &expert_trajs {
            let f = trajectory_features(phi, task, traj)?;
            for &(i, v) in &f {
                expert[i] += v / expert_trajs.len() as f64;
            }
            samples.push(f);
        }
        for traj in trajectories(demos.extra()) {
            samples.push(trajectory_features(phi, task, &traj)?);
        }
        Ok(RelativeEntropyProblem {
            expert,
            samples,
            eps,
        })
    }

    /// A problem from its parts: `f_E`, the samples' `f(tau_k)` (sparse) and `eps`.
    pub fn from_parts(expert: Vec<f64>, samples: Vec<Vec<(usize, f64)>>, eps: f64) -> Self {
        RelativeEntropyProblem {
            expert,
            samples,
            eps,
        }
    }

    /// The number of features.
    pub fn dim(&self) -> usize {
        self.expert.len()
    }

    /// The number of sampled trajectories.
    pub fn num_samples(&self) -> usize {
        self.samples.len()
    }

    /// `f_E`.
    pub fn expert_features(&self) -> &[f64] {
        &self.expert
    }

    fn log_partition(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        let mut scores = vec![0.0; self.samples.len()];
        sparse_dots_into(|k| &self.samples[k], theta, &mut scores);
        let max = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let total: f64 = scores.iter().map(|s| (s - max).exp()).sum();
        (max + total.ln(), scores)
    }

    /// The dual `L(theta) = theta . f_E - ln sum_k exp(theta . f_k) - eps ||theta||_1`.
    pub fn dual(&self, theta: &[f64]) -> f64 {
        let (log_z, _) = self.log_partition(theta);
        let lin: f64 = theta.iter().zip(&self.expert).map(|(a, b)| a * b).sum();
        let l1: f64 = theta.iter().map(|t| t.abs()).sum();
        lin - log_z - self.eps * l1
    }

    /// The ascent direction `f_E - sum_k w_k f_k / sum_k w_k - eps sign(theta)`, the gradient of
    /// the dual wherever no `theta_i` is 0.
    pub fn gradient(&self, theta: &[f64]) -> Vec<f64> {
        let (log_z, scores) = self.log_partition(theta);
        let mut g: Vec<f64> = self
            .expert
            .iter()
            .zip(theta)
            .map(|(f, t)| f - self.eps * sign(*t))
            .collect();
        for (f, s) in self.samples.iter().zip(&scores) {
            let p = (s - log_z).exp();
            for &(i, v) in f {
                g[i] -= p * v;
            }
        }
        g
    }

    /// Normalised gradient ascent from 0 with steps `step / (t + 1)`, at most `iterations`
    /// steps, stopping when the gradient's norm is below `tolerance`.
    pub fn maximise(&self, iterations: usize, step: f64, tolerance: f64) -> Vec<f64> {
        let mut theta = vec![0.0; self.dim()];
        for t in 0..iterations {
            let g = self.gradient(&theta);
            let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm < tolerance || norm == 0.0 {
                break;
            }
            let eta = step / (t as f64 + 1.0) / norm;
            for (th, gi) in theta.iter_mut().zip(&g) {
                *th += eta * gi;
            }
        }
        theta
    }
}

impl Irl for RelativeEntropy {
    fn name(&self) -> &str {
        "re"
    }

    fn parameters(&self) -> Value {
        serde_json::json!({
            "reward_features": self.features.kind,
            "nu": self.features.ald.nu,
            "cutoff": self.features.ald.cutoff,
            "iterations": self.iterations,
            "step": self.step,
            "eps": self.eps,
            "gradient_tolerance": self.gradient_tolerance,
        })
    }

    fn pair_feature_spec(&self) -> Option<FeatureSpec> {
        Some(self.features)
    }

    fn fit_reward(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        _rng: &mut dyn RngCore,
    ) -> Result<Box<dyn Reward>> {
        self.check()?;
        demos.validate(task.num_states(), task.num_actions())?;
        let phi = self.features.pair_features(task, demos)?;
        let problem = RelativeEntropyProblem::new(&*phi, task, demos, self.eps)?;
        let theta = problem.maximise(self.iterations, self.step, self.gradient_tolerance);
        Ok(Box::new(PairReward { phi, theta }))
    }
}
