//! Regularisers `W(q)` of the score function, computed on the `D_P` transitions.
//!
//! The booster minimises `J_W(q) = J(q) + lambda W(q)`. The paper's `W` is the **reward
//! sparsity** ([`RewardSparsity`]): the mean absolute empirical reward
//! `W(q) = 1/N_P sum_j |R_hat_j|`, `R_hat_j = q(s_j, a_j) - gamma max_b q(s'_j, b)`, the reward
//! that `q` implies through the inverse Bellman equation, estimated on each transition.
//! [`NoRegularizer`] is `W = 0` (boosted classification).
//!
//! A new regulariser implements [`Regularizer`]: its value and its subgradient as point masses.
//! For any `W = sum_j f(R_hat_j)`, the subgradient is one
//! [`PointMasses::add_reward`]`(j, f'(R_hat_j))` per transition (see
//! `examples/custom_regularizer.rs`, a squared-reward penalty in a few lines).
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. Section 3.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

use super::objective::{PointMasses, RegularizerContext};
pub use crate::base::sign;

/// A regulariser `W(q) >= 0` of the score function on the `D_P` transitions.
pub trait Regularizer: Send + Sync + Debug {
    /// `W(q)` (finite).
    fn value(&self, ctx: &RegularizerContext<'_>) -> f64;

    /// Add a subgradient of `W` at `q` into `masses`, as point masses on `(state, action)` pairs
    /// of the data. The booster scales them by `lambda`.
    fn subgradient(&self, ctx: &RegularizerContext<'_>, masses: &mut PointMasses<'_>);
}

/// The paper's reward sparsity: `W(q) = 1/N_P sum_j |R_hat_j|`.
///
/// Subgradient: `sgn(R_hat_j)/N_P` at `(s_j, a_j)` and `-gamma sgn(R_hat_j)/N_P` at
/// `(s'_j, b*_j)`, with `sgn(0) = 0` (so at `q = 0` it adds nothing).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RewardSparsity;

impl Regularizer for RewardSparsity {
    fn value(&self, ctx: &RegularizerContext<'_>) -> f64 {
        let r = ctx.empirical_rewards();
        r.iter().map(|x| x.abs()).sum::<f64>() / r.len() as f64
    }

    fn subgradient(&self, ctx: &RegularizerContext<'_>, masses: &mut PointMasses<'_>) {
        let inv = 1.0 / ctx.len() as f64;
        for (j, &r) in ctx.empirical_rewards().iter().enumerate() {
            let s = sign(r);
            if s != 0.0 {
                masses.add_reward(j, s * inv);
            }
        }
    }
}

/// No regulariser: `W = 0`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NoRegularizer;

impl Regularizer for NoRegularizer {
    fn value(&self, _ctx: &RegularizerContext<'_>) -> f64 {
        0.0
    }
    fn subgradient(&self, _ctx: &RegularizerContext<'_>, _masses: &mut PointMasses<'_>) {}
}

/// A regulariser behind a reference (a `&dyn Regularizer` chosen at run time) is a regulariser.
impl<R: Regularizer + ?Sized> Regularizer for &R {
    fn value(&self, ctx: &RegularizerContext<'_>) -> f64 {
        (**self).value(ctx)
    }
    fn subgradient(&self, ctx: &RegularizerContext<'_>, masses: &mut PointMasses<'_>) {
        (**self).subgradient(ctx, masses)
    }
}
