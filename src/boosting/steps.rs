//! Step-size schedules `xi_i` of the boosting update `q_{i+1} = q_i - xi_i k_i`.
//!
//! The paper uses `xi_i = 1/(i+1)`, `i = 0, 1, ...` ([`Harmonic`], the default). [`Constant`] and
//! [`PowerDecay`] (`scale / (i+1)^exponent`, which covers both) are the other built-ins; add your
//! own by implementing [`StepSize`].
//!
//! By name (the `steps` parameter of `rcal` and `boosted`), the
//! [`Registry`](crate::registry::Registry) knows `"power-decay"` (the default, with the options
//! `step_scale` and `step_exponent`); register your own with
//! [`Registry::steps`](crate::registry::Registry::steps): a `Serialize + Deserialize + Default`
//! type whose fields are its options. A schedule depends on the round index only, so the first `k`
//! rounds of a fit are the `k`-round fit (what the `rounds` sweeps rely on).
//!
//! ## References
//! - L. Mason, J. Baxter, P. Bartlett, M. Frean. Boosting algorithms as gradient descent. In
//!   *Advances in NIPS 12*, 2000.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

/// A step-size schedule: the step `xi_i` of round `i` (from 0).
///
/// Steps must be finite and `> 0`; the booster refuses any other, naming the round.
pub trait StepSize: Send + Sync + Debug {
    /// `xi_i`.
    fn step(&self, round: usize) -> f64;
}

/// A schedule behind a reference (a `&dyn StepSize` chosen at run time) is a schedule.
impl<S: StepSize + ?Sized> StepSize for &S {
    #[inline]
    fn step(&self, round: usize) -> f64 {
        (**self).step(round)
    }
}

/// `xi_i = 1 / (i + 1)`: the paper's schedule and the default.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Harmonic;

impl StepSize for Harmonic {
    #[inline]
    fn step(&self, round: usize) -> f64 {
        1.0 / (round as f64 + 1.0)
    }
}

/// `xi_i = c` for every round.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Constant(pub f64);

impl StepSize for Constant {
    #[inline]
    fn step(&self, _round: usize) -> f64 {
        self.0
    }
}

/// `xi_i = scale / (i + 1)^exponent`: [`Harmonic`] at `(1, 1)`, [`Constant`] at exponent 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerDecay {
    /// The first step, `xi_0`.
    pub scale: f64,
    /// The decay exponent.
    pub exponent: f64,
}

impl Default for PowerDecay {
    /// The harmonic schedule, `scale = 1`, `exponent = 1`.
    fn default() -> Self {
        PowerDecay {
            scale: 1.0,
            exponent: 1.0,
        }
    }
}

impl StepSize for PowerDecay {
    #[inline]
    fn step(&self, round: usize) -> f64 {
        if self.exponent == 1.0 {
            // exactly Harmonic's arithmetic, so the default reproduces it bit for bit
            self.scale / (round as f64 + 1.0)
        } else {
            self.scale / (round as f64 + 1.0).powf(self.exponent)
        }
    }
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    #[test]
    fn schedules_follow_their_formulas() {
        assert_eq!(Harmonic.step(0), 1.0);
        assert_eq!(Harmonic.step(3), 0.25);
        assert_eq!(Constant(0.3).step(7), 0.3);
        let p = PowerDecay {
            scale: 2.0,
            exponent: 0.5,
        };
        assert_abs_diff_eq!(p.step(3), 1.0, epsilon = 1e-15); // 2 / sqrt(4)
        for i in 0..40 {
            assert_eq!(PowerDecay::default().step(i), Harmonic.step(i));
        }
    }
}
