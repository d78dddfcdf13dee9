//! The direct solver of LSPI's dense path: the next-state system ([`NextState`]) when it is
//! smaller than the features' and LSPI chooses the solver ([`LinearSolver::Auto`]), else the
//! full `A` ([`Dense`]); a next-state solution that fails its residual check hands the rest of
//! the LSPI to the full system.
//!
//! [`LinearSolver::Auto`]: super::LinearSolver::Auto

use super::lstdq::System;
use super::next_state::NextState;
use super::woodbury::Dense;
use crate::error::Result;

/// The next-state system is used while it has at most this fraction of the features' count of
/// rows. Measured on SCIRL's and RE's LSPI over every Garnet with random trajectories: 0.8 took
/// 0.77 of the full system's time (medians of 3 and 4 runs), 0.7 0.79, 0.9 0.82 and every
/// system (1.0) 0.84 (`docs/performance.md`).
pub const NEXT_STATE_MAX_FRACTION: f64 = 0.8;

/// One LSPI's direct solver, across its iterations.
#[derive(Clone)]
pub(super) enum Direct {
    /// The `m x m` system.
    Full(Box<Dense>),
    /// The `N' x N'` system of the distinct next states.
    NextState(NextState),
}

impl Direct {
    /// The solver of `sys`: the next-state system when `next_state` allows it
    /// (features of more than one non-zero, `N' <= NEXT_STATE_MAX_FRACTION m`, `P` positive
    /// definite), else the full one (`by_next_state` chooses its update's columns).
    pub(super) fn new(
        sys: &System,
        num_actions: usize,
        gamma: f64,
        ridge: f64,
        by_next_state: bool,
        next_state: bool,
    ) -> Self {
        let small = (sys.num_slots as f64) <= NEXT_STATE_MAX_FRACTION * sys.m as f64;
        if next_state
            && by_next_state
            && small
            && let Some(ns) = NextState::new(sys, ridge, num_actions, gamma)
        {
            return Direct::NextState(ns);
        }
        Direct::Full(Box::new(Dense::new(
            sys.m,
            sys.phi.len(),
            num_actions,
            gamma,
            by_next_state,
        )))
    }

    /// Factorisations done.
    pub(super) fn factorisations(&self) -> usize {
        match self {
            Direct::Full(d) => d.factorisations,
            Direct::NextState(n) => n.factorisations,
        }
    }

    /// The rows of the next-state system, `None` for the full one.
    pub(super) fn next_states(&self) -> Option<usize> {
        match self {
            Direct::Full(_) => None,
            Direct::NextState(n) => Some(n.rows_count()),
        }
    }

    /// `true` when this system was factorised, once, at `policy` and not changed since.
    pub(super) fn at_base(&self, sys: &System, policy: &[usize]) -> bool {
        match self {
            Direct::Full(d) => d.at_base(policy),
            Direct::NextState(n) => n.at_base(sys, policy),
        }
    }

    /// A copy for another right-hand side, sharing the factorisation.
    pub(super) fn resumed(&self) -> Self {
        match self {
            Direct::Full(d) => Direct::Full(Box::new(d.resumed())),
            Direct::NextState(n) => Direct::NextState(n.resumed()),
        }
    }

    /// Solve `(A + ridge I) w = b` for `A` at `policy` (the greedy next action of each sample).
    pub(super) fn solve(
        &mut self,
        sys: &System,
        policy: &[usize],
        ridge: f64,
        iteration: usize,
    ) -> Result<Vec<f64>> {
        if let Direct::Full(d) = self {
            return d.solve(sys, policy, ridge, iteration);
        }
        self.next_state_or_full(sys, policy, ridge, iteration, |n| {
            n.solve(sys, policy, ridge)
        })
    }

    /// The solution at the base for the system's own `b` (a fit resuming a shared base at
    /// `policy`).
    pub(super) fn solve_at_base(
        &mut self,
        sys: &System,
        policy: &[usize],
        ridge: f64,
        iteration: usize,
    ) -> Result<Vec<f64>> {
        if let Direct::Full(d) = self {
            return d.solve_at_base(sys, ridge, iteration);
        }
        self.next_state_or_full(sys, policy, ridge, iteration, |n| {
            n.solve_at_base(sys, policy, ridge)
        })
    }

    /// The next-state system's solution by `solve`; when it fails its check, the full system
    /// from here on (its factorisation count continued), solved afresh.
    fn next_state_or_full(
        &mut self,
        sys: &System,
        policy: &[usize],
        ridge: f64,
        iteration: usize,
        solve: impl FnOnce(&mut NextState) -> Option<Vec<f64>>,
    ) -> Result<Vec<f64>> {
        if let Direct::NextState(n) = self {
            if let Some(w) = solve(n) {
                return Ok(w);
            }
            let mut d = Dense::new(sys.m, sys.phi.len(), n.num_actions, n.gamma, true);
            d.factorisations = n.factorisations;
            *self = Direct::Full(Box::new(d));
        }
        match self {
            Direct::Full(d) => d.solve(sys, policy, ridge, iteration),
            Direct::NextState(_) => unreachable!("replaced above"),
        }
    }
}
