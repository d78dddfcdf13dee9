//! Least-squares policy iteration (LSPI) with LSTDQ, on any linear [`Features`].
//!
//! From `w_0 = 0`, each iteration takes the greedy policy of `q_w(s, a) = w . phi(s, a)` (ties to
//! the lowest action, [`argmax_lowest`]) at every sampled next state, and solves LSTDQ:
//!
//! ```text
//! A = sum_j phi(s_j, a_j) (phi(s_j, a_j) - gamma phi(s'_j, pi(s'_j)))^T,   b = sum_j phi(s_j, a_j) r_j,
//! w' = (A + ridge I)^{-1} b
//! ```
//!
//! until `||w' - w||_2 < tolerance` or `max_iterations` solves (defaults: ridge 0.1, tolerance
//! 0.01, 50 iterations). Every transition bootstraps from its next state: the last transition of
//! a trajectory is not terminal. A solve that fails (a singular matrix, a non-finite solution, a
//! residual above `1e-8` relative) is an error, never a silent reuse of the old weights. Reaching
//! the iteration cap is not an error: the last weights are returned with `converged = false`.
//!
//! ## Linear algebra
//! A feature that is zero at every sampled `(s_j, a_j)` has a zero row in `A` and a zero entry in
//! `b`, so with `ridge > 0` its weight is exactly 0: the system is solved on the active features
//! only (on the Highway, the distinct sampled pairs rather than all 3,645). The system is
//! assembled from the sparse feature vectors and solved with faer: a sparse LU when `A` is
//! sparse (one-hot features), a dense LU with partial pivoting when it would fill more than 5% of
//! its entries or has at most 200 rows (Gaussian features). The dense `A` is kept between
//! iterations and updated only for the samples whose greedy next action changed, the outer
//! products batched by (action, next action) into dense products when their supports overlap
//! (the Gaussian features of one action are contiguous). The updates are queued and applied,
//! in order, only when the dense `A` is read (a factorisation): the updates of the iterations
//! after the last factorisation are never computed, and `A` has the bits it would have with
//! each update applied at its own iteration. Later iterations change `A` by a low-rank term, so
//! they reuse the LU factors of an earlier iteration through the Woodbury identity while the
//! rank is at most [`WOODBURY_MAX_RANK`] of the features, and factorise afresh otherwise; every
//! solution passes a residual check against the current `A` (computed through the sparse
//! features; a Woodbury solution that fails it is recomputed by a fresh LU). The greedy action
//! is a function of the next state, so the samples that lead to one next state change together:
//! with features of more than one non-zero (Gaussian), the update has one rank per next state
//! whose greedy action changed (its samples' `phi` summed), at most the number of distinct next
//! states (70 on a 70-state Garnet, against one per changed sample before: 5 to 29
//! factorisations per LSPI on the Garnets became 1 to 3, with the same greedy policies).
//! One-hot features keep one rank per changed sample, so that their results stay those of
//! earlier versions bit for bit.
//!
//! With fewer distinct next states `N'` than features (at most [`NEXT_STATE_MAX_FRACTION`] of
//! them), [`LinearSolver::Auto`] solves the same systems in the space of the next states
//! instead (`next_state.rs`): `M = P - gamma Y Z_pi^T`, with the policy-free, block-diagonal
//! `P = Phi^T Phi + ridge I`, `Y` the samples' `phi` summed per next state and `Z_pi` the next
//! states' `phi(s', pi(s'))`, so that by the Woodbury identity each iteration factorises the
//! `N' x N'` matrix `K_pi = I - gamma Z_pi^T P^{-1} Y`, whose row `s'` depends on the greedy
//! action at `s'` alone (kept for every action, no outer products to accumulate). The weights
//! are the full system's up to rounding (not bit for bit); they pass the same residual check,
//! and a solution that fails it hands the LSPI to the full system.
//!
//! [`LinearSolver::Krylov`] (opt-in) solves each system by restarted GMRES instead, on
//! `M P^{-1}` with `M = A + ridge I = P - gamma Phi^T Phi'_pi` and the policy-free
//! `P = Phi^T Phi + ridge I`, block diagonal by action and factorised once per LSPI by Cholesky,
//! `M` applied through the sparse features, warm-started from the previous weights, to a
//! relative residual of [`KRYLOV_TOLERANCE`] (far below the direct solver's check), falling back
//! to the dense LU when it does not get there within [`KRYLOV_MAX_ITERATIONS`] products. On the
//! Garnets (about 800 features, 130 non-zeros per feature vector, `gamma = 0.99`) it needs about
//! 70 products per LSPI iteration and is slower than the direct path (see
//! `docs/performance.md`), so it is not the default; it gives the same policies, and its cost
//! grows with the non-zeros rather than with `m^3`.
//!
//! The policy determines the system: a greedy policy seen at an earlier iteration `j` gives
//! `w_j` again, and the iterates cycle from there. LSPI detects this and returns what the
//! remaining iterations would give (the iterate at the cap, unconverged, or the cycle's end when
//! its last change is below the tolerance), without solving again; an unchanged policy is the
//! cycle of length 1 (converged).
//!
//! ## Files
//! This file holds the parameters and the policy-iteration loop; `lstdq.rs` the system (the
//! samples' sparse features in active indices, `b`, the outer-product updates of the dense `A`,
//! the residual); `direct.rs` the choice between the two dense direct solvers:
//! `woodbury.rs` the dense LU of `A`, its lazy updates and its reuse through the Woodbury
//! identity, and `next_state.rs` the next-state system; `gram.rs` the block-diagonal `P`;
//! `sparse_lu.rs` the sparse LU; `krylov.rs` the preconditioned GMRES; `test_problem.rs` the
//! tests' random systems.
//!
//! ## References
//! - M. G. Lagoudakis, R. Parr. Least-squares policy iteration. *Journal of Machine Learning
//!   Research* 4, 2003.

mod direct;
mod gram;
mod krylov;
mod lstdq;
mod next_state;
mod sparse_lu;
#[cfg(test)]
mod test_problem;
mod woodbury;

use std::sync::Arc;

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use super::BaselineError;
use super::features::{Features, sparse_dots_into};
use crate::base::argmax_lowest;
use crate::data::{DataError, check_transition};
use crate::error::Result;
use crate::mdp::{Memo, MemoKey};
use crate::params::{self, ParamError, ParamGuard};
use direct::Direct;
use krylov::Krylov;
use lstdq::{System, Transitions};

pub use direct::NEXT_STATE_MAX_FRACTION;
pub use krylov::{KRYLOV_MAX_ITERATIONS, KRYLOV_TOLERANCE};
pub use woodbury::WOODBURY_MAX_RANK;

/// Density of `A` above which the dense LU is used.
pub const DENSE_FRACTION: f64 = 0.05;
/// Active-feature count at or below which the dense LU is used.
pub const DENSE_MAX_SMALL: usize = 200;
/// Relative residual `||M w - b||_inf / (||M||_inf ||w||_inf + ||b||_inf)` above which a solve
/// counts as failed.
pub const RESIDUAL_TOLERANCE: f64 = 1e-8;

/// The LSPI solver and its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lspi {
    /// Ridge added to the diagonal of `A`, `>= 0`. Default `0.1`.
    pub ridge: f64,
    /// Stop when `||w' - w||_2 < tolerance`, `> 0`. Default `0.01`.
    pub tolerance: f64,
    /// Cap on LSTDQ solves, `>= 1`. Default 50.
    pub max_iterations: usize,
    /// Dense or sparse LU. Default [`LinearSolver::Auto`].
    pub solver: LinearSolver,
}

/// How LSTDQ solves its systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LinearSolver {
    /// Dense when `A` fills more than [`DENSE_FRACTION`] of its entries or has at most
    /// [`DENSE_MAX_SMALL`] rows, sparse otherwise; the dense systems of features with more than
    /// one non-zero in the space of the next states when there are at most
    /// [`NEXT_STATE_MAX_FRACTION`] as many of them as features. The default.
    #[default]
    Auto,
    /// Dense LU with partial pivoting of the full `A`.
    Dense,
    /// Sparse LU.
    Sparse,
    /// GMRES preconditioned by the block-diagonal `Phi^T Phi + ridge I`, falling back to the
    /// dense LU when it does not converge (opt-in: slower than the dense LU on the Garnets).
    Krylov,
}

impl Default for Lspi {
    fn default() -> Self {
        Lspi {
            ridge: 0.1,
            tolerance: 0.01,
            max_iterations: 50,
            solver: LinearSolver::Auto,
        }
    }
}

impl ParamGuard for Lspi {
    fn check(&self) -> Result<(), ParamError> {
        params::non_negative("ridge", self.ridge)?;
        params::positive("tolerance", self.tolerance)?;
        params::count_at_most("iterations", self.max_iterations, crate::limits::MAX_ROUNDS)
    }
}

/// One transition with its reward, as LSPI consumes it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// `s`.
    pub state: usize,
    /// `a`.
    pub action: usize,
    /// `s'`.
    pub next_state: usize,
    /// `r(s, a)`.
    pub reward: f64,
}

/// The result of [`Lspi::solve`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LspiSolution {
    /// The weights `w` of `q(s, a) = w . phi(s, a)`, one per feature.
    pub weights: Vec<f64>,
    /// LSPI iterations done (an iteration whose greedy policy equals the previous one skips its
    /// solve: the system, hence the solution, is the same).
    pub iterations: usize,
    /// Whether the last change `||w' - w||_2` was below the tolerance.
    pub converged: bool,
    /// The last change `||w' - w||_2`.
    pub last_change: f64,
    /// LU factorisations done: the other iterations were solved by GMRES, by a low-rank
    /// (Woodbury) update of an earlier factorisation, or needed no solve.
    pub factorisations: usize,
    /// Matrix-vector products of the GMRES solves (0 when every solve was direct).
    pub krylov_iterations: usize,
    /// The rows `N'` (distinct next states) of the next-state system when the solves went
    /// through it (the default solver, when `N'` is at most [`NEXT_STATE_MAX_FRACTION`] of the
    /// features); `None` when LSPI solved the full `m x m` system.
    #[serde(default)]
    pub next_states: Option<usize>,
}

/// [`LspiSolution::next_states`] of a direct solver.
fn next_rows(direct: &Option<Direct>) -> Option<usize> {
    direct.as_ref().and_then(Direct::next_states)
}

/// The memo of [`Lspi::solve_shared`] and its two keys: the system's reward-free part and the
/// first dense factorisation.
struct Share<'m> {
    memo: &'m Memo,
    transitions: MemoKey,
    base: MemoKey,
}

impl Lspi {
    /// Run LSPI on `samples` with the features `features`; `state_features` has one row per state
    /// (the task's features), `gamma` is the discount.
    pub fn solve(
        &self,
        features: &dyn Features,
        state_features: ArrayView2<'_, f64>,
        num_actions: usize,
        gamma: f64,
        samples: &[Sample],
    ) -> Result<LspiSolution> {
        self.solve_capped(
            features,
            state_features,
            num_actions,
            gamma,
            samples,
            KRYLOV_MAX_ITERATIONS,
            None,
        )
    }

    /// [`Lspi::solve`], sharing the reward-free part of its system and its first dense
    /// factorisation through `memo` under `key`.
    ///
    /// The samples' feature vectors (`phi(s, a)`, and `phi(s', a')` at every next state) depend
    /// on the features and the samples' transitions `(s, a, s')`, and the first iteration's
    /// system `A + ridge I` on those, `gamma` and `ridge`, not on the rewards (the first greedy
    /// policy is that of `w = 0`): fits on the same transitions with different rewards (SCIRL's
    /// and RE's LSPI on one dataset) compute them once. `key` must identify the features and the
    /// samples' transitions in order (the caller knows where they come from); `gamma` and the
    /// parameters that shape the system are added to it here. The weights are those of
    /// [`Lspi::solve`], bit for bit; only the time changes.
    #[allow(clippy::too_many_arguments)]
    pub fn solve_shared(
        &self,
        features: &dyn Features,
        state_features: ArrayView2<'_, f64>,
        num_actions: usize,
        gamma: f64,
        samples: &[Sample],
        memo: &Memo,
        key: MemoKey,
    ) -> Result<LspiSolution> {
        let share = Share {
            memo,
            // the transitions depend on `ridge` only through the refusal of an unused feature
            // at `ridge = 0`
            transitions: MemoKey {
                what: format!(
                    "lspi transitions {} ridge_zero={}",
                    key.what,
                    self.ridge == 0.0
                ),
                data: key.data.clone(),
            },
            base: MemoKey {
                what: format!(
                    "lspi base {} gamma={gamma:?} ridge={:?} solver={:?}",
                    key.what, self.ridge, self.solver
                ),
                data: key.data,
            },
        };
        self.solve_capped(
            features,
            state_features,
            num_actions,
            gamma,
            samples,
            KRYLOV_MAX_ITERATIONS,
            Some(share),
        )
    }

    /// [`Lspi::solve`] with a cap of `krylov_cap` products per GMRES solve, sharing the first
    /// dense factorisation through `share` ([`Lspi::solve_shared`]).
    #[allow(clippy::too_many_arguments)]
    fn solve_capped(
        &self,
        features: &dyn Features,
        state_features: ArrayView2<'_, f64>,
        num_actions: usize,
        gamma: f64,
        samples: &[Sample],
        krylov_cap: usize,
        share: Option<Share<'_>>,
    ) -> Result<LspiSolution> {
        self.check()?;
        params::discount("gamma", gamma)?;
        let num_states = state_features.nrows();
        features
            .check(num_states, num_actions, state_features.ncols())
            .map_err(BaselineError::Features)?;
        if samples.is_empty() {
            return Err(DataError::Empty("the LSPI sample set".into()).into());
        }
        for (i, s) in samples.iter().enumerate() {
            let t = crate::data::Transition {
                trajectory: 0,
                step: 0,
                state: s.state,
                action: s.action,
                next_state: s.next_state,
            };
            check_transition(&t, num_states, num_actions, || format!("LSPI sample {i}"))?;
            if !s.reward.is_finite() {
                return Err(BaselineError::NonFinite(format!(
                    "the reward of LSPI sample {i} is {}",
                    s.reward
                ))
                .into());
            }
        }
        // the transitions' part of the system is the same for every reward on these samples:
        // shared through the memo when there is one
        let assemble =
            || Transitions::assemble(self, features, state_features, num_actions, samples);
        let transitions = match &share {
            Some(share) => share
                .memo
                .get_or_try_insert(share.transitions.clone(), assemble)?,
            None => Arc::new(assemble()?),
        };
        let sys = System::with_rewards(transitions, samples);
        let filled = || {
            let est: usize = (0..samples.len())
                .map(|j| {
                    let k = sys.slots[j] * num_actions;
                    let widest = sys.next[k..k + num_actions]
                        .iter()
                        .map(Vec::len)
                        .max()
                        .unwrap_or(0);
                    sys.phi[j].len() * (sys.phi[j].len() + widest)
                })
                .sum();
            est as f64 > DENSE_FRACTION * (sys.m as f64) * (sys.m as f64)
        };
        let (dense, iterative) = match self.solver {
            LinearSolver::Dense => (true, false),
            LinearSolver::Sparse => (false, false),
            LinearSolver::Krylov => (true, true),
            LinearSolver::Auto => (sys.m <= DENSE_MAX_SMALL || filled(), false),
        };
        // one-hot features (one non-zero per feature vector) keep the per-sample Woodbury update
        let one_hot = sys.phi.iter().all(|p| p.len() <= 1);
        let mut krylov = if iterative {
            Krylov::new(&sys, self.ridge, gamma, krylov_cap)
        } else {
            None
        };
        let mut krylov_iterations = 0;
        let mut w = vec![0.0; sys.m];
        let mut dense_state: Option<Direct> = None;
        // q(s', a) at every distinct next state and action, `k * num_actions + a`
        let mut scores = vec![0.0; sys.num_slots * num_actions];
        let mut last_change = f64::INFINITY;
        // (greedy action at each distinct next state, weights) of iterations 1, 2, ...
        let mut history: Vec<(Vec<usize>, Vec<f64>)> = Vec::new();
        let mut factorisations = 0;
        let distance = |a: &[f64], b: &[f64]| -> f64 {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f64>()
                .sqrt()
        };
        for iteration in 1..=self.max_iterations {
            sparse_dots_into(|i| &sys.next[i], &w, &mut scores);
            let greedy: Vec<usize> = scores
                .chunks_exact(num_actions)
                .map(argmax_lowest)
                .collect();
            // The policy determines the system: a policy seen at iteration j gives w_j again,
            // and the iterates cycle with period `iteration - j` from there.
            if let Some(j) = history.iter().position(|(g, _)| *g == greedy) {
                let period = history.len() - j;
                let wrap = distance(&history[j].1, &w);
                if wrap < self.tolerance {
                    let w = &history[j].1;
                    return Ok(sys.solution(
                        features.dim(),
                        w,
                        iteration,
                        true,
                        wrap,
                        (factorisations, krylov_iterations, next_rows(&dense_state)),
                    ));
                }
                // the changes inside the cycle were all seen (and were not below the
                // tolerance): the cap is reached
                let at = |t: usize| &history[j + (t - 1 - j) % period].1;
                let last = self.max_iterations;
                let change = distance(at(last), at(last - 1));
                return Ok(sys.solution(
                    features.dim(),
                    at(last),
                    last,
                    false,
                    change,
                    (factorisations, krylov_iterations, next_rows(&dense_state)),
                ));
            }
            let new_policy: Vec<usize> = sys.slots.iter().map(|&k| greedy[k]).collect();
            let iterated = krylov.as_mut().and_then(|k| {
                let mut x = w.clone();
                let before = k.iterations;
                let done = k.solve(&sys, &new_policy, num_actions, &mut x).is_some();
                krylov_iterations += k.iterations - before;
                done.then_some(x)
            });
            if iterated.is_none() {
                // the direct LU from here on
                krylov = None;
            }
            let w_new = if let Some(x) = iterated {
                x
            } else if dense {
                // the first dense system is the same for every reward on these transitions:
                // shared through the memo when there is one (never after a Krylov solve)
                let share = share
                    .as_ref()
                    .filter(|_| dense_state.is_none() && !iterative);
                let shared = share.and_then(|s| s.memo.get::<Direct>(&s.base));
                match shared.filter(|base| base.at_base(&sys, &new_policy)) {
                    Some(base) => {
                        let d = dense_state.insert(base.resumed());
                        let w = d.solve_at_base(&sys, &new_policy, self.ridge, iteration)?;
                        factorisations += d.factorisations();
                        w
                    }
                    None => {
                        let d = dense_state.get_or_insert_with(|| {
                            let next_state = self.solver == LinearSolver::Auto;
                            Direct::new(&sys, num_actions, gamma, self.ridge, !one_hot, next_state)
                        });
                        let before = d.factorisations();
                        let w = d.solve(&sys, &new_policy, self.ridge, iteration)?;
                        factorisations += d.factorisations() - before;
                        if let Some(s) = share {
                            s.memo.insert(s.base.clone(), d.resumed());
                        }
                        w
                    }
                }
            } else {
                factorisations += 1;
                self.solve_sparse(&sys, &new_policy, num_actions, gamma, iteration)?
            };
            last_change = distance(&w_new, &w);
            w = w_new;
            if last_change < self.tolerance {
                return Ok(sys.solution(
                    features.dim(),
                    &w,
                    iteration,
                    true,
                    last_change,
                    (factorisations, krylov_iterations, next_rows(&dense_state)),
                ));
            }
            history.push((greedy, w.clone()));
        }
        Ok(sys.solution(
            features.dim(),
            &w,
            self.max_iterations,
            false,
            last_change,
            (factorisations, krylov_iterations, next_rows(&dense_state)),
        ))
    }
}

/// `Ok` when `w` is finite and its residual `residual` is within [`RESIDUAL_TOLERANCE`] of the
/// scale `row_norm ||w||_inf + ||b||_inf`; else the failed solve of `iteration`.
///
/// `row_norm` (the largest absolute row sum of the matrix, a pass over all of it when it is
/// dense) is only computed when the residual is above `RESIDUAL_TOLERANCE ||b||_inf`, a lower
/// bound of the threshold: the verdict is the one the full scale gives, in every case.
fn check_solution(
    w: &[f64],
    b: &[f64],
    residual: f64,
    row_norm: impl FnOnce() -> f64,
    iteration: usize,
) -> Result<()> {
    let fail =
        |reason: String| -> crate::Error { BaselineError::Solve { iteration, reason }.into() };
    if let Some(v) = w.iter().find(|v| !v.is_finite()) {
        return Err(fail(format!(
            "the LSTDQ matrix is singular (the solution has a weight {v})"
        )));
    }
    let bmax = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if residual <= RESIDUAL_TOLERANCE * bmax {
        return Ok(());
    }
    let wmax = w.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scale = row_norm() * wmax + bmax;
    if residual.is_nan() || residual > RESIDUAL_TOLERANCE * scale {
        return Err(fail(format!(
            "the LU solve is inaccurate: residual {residual:e} against a scale of {scale:e}"
        )));
    }
    Ok(())
}
