//! The paper's criterion `T`: the relative loss of value of a learned policy.
//!
//! `T = E_rho[V^{pi_E} - V^{pi_A}] / |E_rho[V^{pi_E}]|` with `rho` uniform over states and exact
//! values under the true reward: 0 is the expert, larger is worse (it can exceed 1), on every MDP
//! (the absolute value is the paper's denominator on its MDPs, whose values are positive, and
//! keeps the sign right on a user's MDP with negative values). `T` is refused when
//! `|E_rho[V^{pi_E}]| < 1e-12 * max(1, max |R|)` (algorithms.md).

use crate::mdp::SparseMdp;
use crate::solve::{self, EvaluationOptions, PolicyIterationOptions, Solution, SolveError};

/// `T` is refused when `|E_rho[V^{pi_E}]|` is below this times `max(1, max |R|)`.
pub const CRITERION_FLOOR: f64 = 1e-12;

/// An MDP with its expert, solved once, that scores learned policies by `T`.
#[derive(Debug, Clone)]
pub struct Evaluator<'a> {
    mdp: &'a SparseMdp,
    expert: Solution,
    expert_mean: f64,
    options: EvaluationOptions,
}

impl<'a> Evaluator<'a> {
    /// Solve `mdp` for its expert (policy iteration with the tie rule).
    pub fn new(mdp: &'a SparseMdp) -> Result<Self, SolveError> {
        let expert = solve::policy_iteration(mdp, &PolicyIterationOptions::default())?;
        Ok(Self::with_expert(mdp, expert))
    }

    /// An evaluator for an expert already solved.
    pub fn with_expert(mdp: &'a SparseMdp, expert: Solution) -> Self {
        let expert_mean = mean(&expert.values);
        Evaluator {
            mdp,
            expert,
            expert_mean,
            options: EvaluationOptions::default(),
        }
    }

    /// The MDP.
    pub fn mdp(&self) -> &'a SparseMdp {
        self.mdp
    }

    /// The expert's policy and values.
    pub fn expert(&self) -> &Solution {
        &self.expert
    }

    /// `E_rho[V^{pi_E}]`.
    pub fn expert_value(&self) -> f64 {
        self.expert_mean
    }

    /// `E_rho[V^{pi}]`, the value of `policy` averaged uniformly over states.
    pub fn mean_value(&self, policy: &[usize]) -> Result<f64, SolveError> {
        if policy == self.expert.policy.as_slice() {
            return Ok(self.expert_mean);
        }
        Ok(mean(&solve::evaluate_policy(
            self.mdp,
            policy,
            &self.options,
        )?))
    }

    /// The criterion `T` of `policy`.
    ///
    /// Errors when the expert's mean value is 0 (`T` is then undefined) or the evaluation fails.
    pub fn criterion(&self, policy: &[usize]) -> Result<f64, SolveError> {
        self.check_defined()?;
        Ok((self.expert_mean - self.mean_value(policy)?) / self.expert_mean.abs())
    }

    /// `E_rho[V^{pi}]` of a stochastic policy given by pair-indexed weights
    /// `weights[s * N_A + a] = pi(a | s)` (see [`solve::evaluate_stochastic_policy`]);
    /// [`solve::uniform_weights`] gives the uniform random policy.
    pub fn stochastic_mean_value(&self, weights: &[f64]) -> Result<f64, SolveError> {
        Ok(mean(&solve::evaluate_stochastic_policy(
            self.mdp,
            weights,
            &self.options,
        )?))
    }

    /// The criterion `T` of a stochastic policy given by pair-indexed weights.
    pub fn stochastic_criterion(&self, weights: &[f64]) -> Result<f64, SolveError> {
        self.check_defined()?;
        Ok((self.expert_mean - self.stochastic_mean_value(weights)?) / self.expert_mean.abs())
    }

    /// `true` when `T` is defined: `|E_rho[V^{pi_E}]| >= 1e-12 * max(1, max |R|)`.
    pub fn criterion_defined(&self) -> bool {
        self.check_defined().is_ok()
    }

    fn check_defined(&self) -> Result<(), SolveError> {
        let rmax = self
            .mdp
            .rewards()
            .iter()
            .fold(0.0f64, |m, r| m.max(r.abs()));
        let floor = CRITERION_FLOOR * rmax.max(1.0);
        if self.expert_mean.is_nan() || self.expert_mean.abs() < floor {
            return Err(SolveError::Policy(format!(
                "the criterion T is undefined: the expert's mean value {} is below {} in absolute value (1e-12 * max(1, max |R|))",
                crate::limits::number(self.expert_mean),
                crate::limits::number(floor)
            )));
        }
        Ok(())
    }
}

/// The arithmetic mean (0 for an empty slice).
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        0.0
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}
