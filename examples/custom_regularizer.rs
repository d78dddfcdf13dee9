//! A new regulariser in a few lines, plugged into the booster and fitted on the Highway.
//!
//! `SquaredReward` penalises the mean **squared** empirical reward,
//! `W(q) = 1/N_P sum_j R_hat_j^2`, `R_hat_j = q(s_j, a_j) - gamma max_b q(s'_j, b)`, instead of the
//! paper's mean absolute value. Its subgradient is `2 R_hat_j / N_P` times that of `R_hat_j`,
//! which [`PointMasses::add_reward`] spreads on `(s_j, a_j)` and `(s'_j, b*_j)`.
//!
//! Registered under the name `squared`, it goes through every door the built-ins use: this
//! example is the full `rcal` command with it inside, so the paper's protocol runs on it,
//! resumable and parallel, with the usual outputs:
//!
//! `cargo run --release --example custom_regularizer -- experiment highway-random --set regularizer=squared --sweep lambda=0.01,0.1,1`

use std::process::ExitCode;

use rcal::registry::Registry;

// The regulariser itself, in a file `tests/registry.rs` shares.
#[path = "components/squared_reward.rs"]
mod squared_reward;
use squared_reward::SquaredReward;

/// The full `rcal` command with `squared` among the regularisers, e.g.
/// `cargo run --release --example custom_regularizer -- experiment highway-random --set regularizer=squared --sweep lambda=0.01,0.1,1`.
fn main() -> ExitCode {
    let mut registry = Registry::builtin();
    registry.regularizer::<SquaredReward>("squared");
    rcal::cli::main(registry)
}
