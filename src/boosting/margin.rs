//! Margins `l(s, a_E, a)` of the large-margin term.
//!
//! The large-margin classifier asks the expert's action to score higher than every other action
//! `a` by `l(s, a_E, a)`. The paper uses the unit margin ([`UnitMargin`]); the zero margin
//! ([`ZeroMargin`]) only asks the expert's action to score highest. Add your own by implementing
//! [`Margin`].
//!
//! ## References
//! - N. Ratliff, J. A. Bagnell, S. Srinivasa. Imitation learning for locomotion and manipulation.
//!   In *Proc. of IEEE-RAS Humanoids*, 2007.
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

/// A margin function `l(s, a_E, a)`.
///
/// Values must be finite (the booster refuses a non-finite one, naming the state and actions);
/// they are usually `>= 0` and 0 when `a == a_E`.
pub trait Margin: Send + Sync + Debug {
    /// `l(state, expert_action, action)`.
    fn margin(&self, state: usize, expert_action: usize, action: usize) -> f64;
}

/// The paper's margin: `l(s, a_E, a) = 0` if `a == a_E`, else 1.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct UnitMargin;

impl Margin for UnitMargin {
    #[inline]
    fn margin(&self, _state: usize, expert_action: usize, action: usize) -> f64 {
        if action == expert_action { 0.0 } else { 1.0 }
    }
}

/// The zero margin: `l = 0` everywhere (the expert's action need only score highest).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ZeroMargin;

impl Margin for ZeroMargin {
    #[inline]
    fn margin(&self, _state: usize, _expert_action: usize, _action: usize) -> f64 {
        0.0
    }
}

/// A margin behind a reference (a `&dyn Margin` chosen at run time) is a margin.
impl<M: Margin + ?Sized> Margin for &M {
    #[inline]
    fn margin(&self, state: usize, expert_action: usize, action: usize) -> f64 {
        (**self).margin(state, expert_action, action)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margins_follow_their_definitions() {
        assert_eq!(UnitMargin.margin(3, 1, 1), 0.0);
        assert_eq!(UnitMargin.margin(3, 1, 0), 1.0);
        assert_eq!(ZeroMargin.margin(3, 1, 0), 0.0);
        let dynamic: &dyn Margin = &ZeroMargin;
        assert_eq!((&dynamic).margin(0, 2, 4), 0.0);
    }
}
