//! The regulariser of `examples/custom_regularizer.rs` (shared with `tests/registry.rs`, which
//! includes this file): the mean squared empirical reward.

use rcal::boosting::{PointMasses, Regularizer, RegularizerContext};
use serde::{Deserialize, Serialize};

/// `W(q) = 1/N_P sum_j R_hat_j^2` (no options: a unit struct).
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct SquaredReward;

impl Regularizer for SquaredReward {
    fn value(&self, ctx: &RegularizerContext<'_>) -> f64 {
        let r = ctx.empirical_rewards();
        r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64
    }

    fn subgradient(&self, ctx: &RegularizerContext<'_>, masses: &mut PointMasses<'_>) {
        let n = ctx.len() as f64;
        for (j, &r) in ctx.empirical_rewards().iter().enumerate() {
            masses.add_reward(j, 2.0 * r / n);
        }
    }
}
