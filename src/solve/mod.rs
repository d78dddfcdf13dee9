//! Exact solvers on the sparse form: policy evaluation, value iteration, policy iteration.
//!
//! Everything works on [`SparseMdp`] and never forms an `N x N` matrix: policy evaluation solves
//! `(I - gamma P_pi) v = r_pi` with restarted GMRES through sparse products, so memory stays
//! linear in the number of transitions and `10^5` states solve in well under a second.
//!
//! Ties between actions break to the **lowest index** among the actions whose value is within
//! `1e-9 * max(1, |max|)` of the maximum ([`argmax_lowest`]), the rule of the Highway spec; every
//! greedy policy in the crate uses it. The solvers cap `|max|` at the spread of the MDP's values
//! ([`tie_scale`], [`argmax_lowest_scaled`]): the same rule on the paper's MDPs, and on a user's
//! MDP with huge values (rewards `1e9` and `1e9 + 1`) the tolerance can never tie a suboptimal
//! action.
//!
//! ## References
//! - M. L. Puterman. *Markov Decision Processes: Discrete Stochastic Dynamic Programming*.
//!   Wiley, 1994. Chapter 6.
//! - R. A. Howard. *Dynamic Programming and Markov Processes*. MIT Press, 1960.

pub(crate) mod gmres;

use serde::{Deserialize, Serialize};

use crate::mdp::SparseMdp;
use crate::params::{ParamError, ParamGuard};

pub use crate::base::{TIE_TOLERANCE, argmax_lowest, argmax_lowest_scaled, tie_tolerance};

/// A solver failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The iterative linear solve of a policy evaluation did not reach its tolerance.
    #[error(
        "policy evaluation did not converge: residual {residual:e} > {tolerance:e} after {iterations} GMRES iterations"
    )]
    Evaluation {
        /// Iterations used.
        iterations: usize,
        /// The residual reached (max norm).
        residual: f64,
        /// The residual required.
        tolerance: f64,
    },
    /// Value or policy iteration reached its iteration cap.
    #[error("{method} did not converge within {iterations} iterations")]
    NotConverged {
        /// `"value iteration"` or `"policy iteration"`.
        method: &'static str,
        /// The cap.
        iterations: usize,
    },
    /// A policy of the wrong length, or an action out of range.
    #[error("invalid policy: {0}")]
    Policy(String),
    /// A solver that would need more iterations than its cap (known before it starts).
    #[error(
        "{method} would need about {} sweeps at gamma = {gamma} (more than its cap of {cap}): use policy iteration (`--method pi`, the default) or a larger tolerance",
        crate::limits::number(*.needed)
    )]
    TooSlow {
        /// `"value iteration"`.
        method: &'static str,
        /// The sweeps the contraction bound gives.
        needed: f64,
        /// The cap.
        cap: usize,
        /// The discount.
        gamma: f64,
    },
    /// Invalid solver options.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Rewards so large that the values `|V| <= max |R| / (1 - gamma)` would overflow `f64`.
    #[error(
        "values out of range: max |R| = {max_reward:e} with gamma = {gamma} bounds |V| by {bound:e} (at most 1e300 supported)"
    )]
    Overflow {
        /// The largest absolute reward.
        max_reward: f64,
        /// The discount.
        gamma: f64,
        /// `max |R| / (1 - gamma)`.
        bound: f64,
    },
}

/// `Ok(())` when values bounded by `max |r| / (1 - gamma)` stay far from `f64`'s range.
fn check_scale(rewards: &[f64], gamma: f64) -> Result<(), SolveError> {
    let max_reward = rewards.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let bound = max_reward / (1.0 - gamma);
    if bound <= 1e300 {
        Ok(())
    } else {
        Err(SolveError::Overflow {
            max_reward,
            gamma,
            bound,
        })
    }
}

/// The spread of the values of `mdp`, `(max R - min R) / (1 - gamma)`: every difference between
/// two values (or two `Q` values of a state) is at most this, whatever constant is added to the
/// rewards. On an MDP whose rewards include 0 or both signs it is at least `max |Q|`, so the tie
/// rule is exactly the Highway spec's `1e-9 * max(1, |max Q|)` there (the paper's MDPs).
pub fn tie_scale(mdp: &SparseMdp) -> f64 {
    let (lo, hi) = mdp
        .rewards()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
            (lo.min(r), hi.max(r))
        });
    if hi < lo {
        return f64::INFINITY;
    }
    (hi - lo) / (1.0 - mdp.gamma())
}

/// `Q(s, a) = R(s, a) + gamma sum_{s'} P(s' | s, a) V(s')`, indexed by pair (`s * N_A + a`).
///
/// Parallel over fixed blocks of pairs, so the result does not depend on the thread count.
///
/// # Panics
/// If `v.len() != mdp.num_states()`.
pub fn q_from_v(mdp: &SparseMdp, v: &[f64]) -> Vec<f64> {
    assert_eq!(v.len(), mdp.num_states(), "q_from_v: one value per state");
    let g = mdp.gamma();
    let mut q = vec![0.0; mdp.num_pairs()];
    fill(&mut q, |p| mdp.rewards()[p] + g * mdp.expect(p, v));
    q
}

/// The greedy policy of a pair-indexed score (`q[s * num_actions + a]`), with the tie rule.
pub fn greedy_from_q(q: &[f64], num_actions: usize) -> Vec<usize> {
    q.chunks(num_actions).map(argmax_lowest).collect()
}

/// The greedy policy of `v` in `mdp`, with the tie rule.
pub fn greedy(mdp: &SparseMdp, v: &[f64]) -> Vec<usize> {
    let scale = tie_scale(mdp);
    q_from_v(mdp, v)
        .chunks(mdp.num_actions())
        .map(|row| argmax_lowest_scaled(row, scale))
        .collect()
}

/// Options of [`evaluate_policy`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvaluationOptions {
    /// Accuracy of the values: `||v - v_pi||_inf <= tolerance * max(1, ||r_pi||_inf / (1 - gamma))`.
    /// Default `1e-10`.
    pub tolerance: f64,
    /// GMRES restart length, in `1..=1000`. Default 30.
    pub restart: usize,
    /// Cap on GMRES iterations (matrix-vector products). Default 20,000.
    pub max_iterations: usize,
}

impl Default for EvaluationOptions {
    fn default() -> Self {
        EvaluationOptions {
            tolerance: 1e-10,
            restart: 30,
            max_iterations: 20_000,
        }
    }
}

impl ParamGuard for EvaluationOptions {
    fn check(&self) -> Result<(), ParamError> {
        crate::params::positive("tolerance", self.tolerance)?;
        crate::params::at_least_one("restart", self.restart)?;
        if self.restart > 1000 {
            return Err(ParamError::new(
                "restart",
                self.restart,
                "must be at most 1000 (the Krylov basis holds `restart` vectors of num_states values)",
            ));
        }
        crate::params::at_least_one("max_iterations", self.max_iterations)
    }
}

fn check_policy(mdp: &SparseMdp, policy: &[usize]) -> Result<(), SolveError> {
    if policy.len() != mdp.num_states() {
        return Err(SolveError::Policy(format!(
            "{} actions given for {} states",
            policy.len(),
            mdp.num_states()
        )));
    }
    if let Some((s, &a)) = policy
        .iter()
        .enumerate()
        .find(|&(_, &a)| a >= mdp.num_actions())
    {
        return Err(SolveError::Policy(format!(
            "state {s}: action {a} is out of range (num_actions = {})",
            mdp.num_actions()
        )));
    }
    Ok(())
}

/// The exact value `v_pi` of the deterministic policy `policy` (one action per state).
pub fn evaluate_policy(
    mdp: &SparseMdp,
    policy: &[usize],
    options: &EvaluationOptions,
) -> Result<Vec<f64>, SolveError> {
    let mut v = vec![0.0; mdp.num_states()];
    evaluate_policy_from(mdp, policy, options, &mut v)?;
    Ok(v)
}

/// [`evaluate_policy`] warm-started from the values in `v`, which it overwrites; returns the
/// GMRES iterations used.
///
/// The policy's rows are first copied into a compact sparse matrix (`N_S` rows, one pass over
/// the MDP), so that every GMRES product streams through memory instead of striding across the
/// other actions' rows; products run in parallel over fixed blocks of states (the result does
/// not depend on the thread count).
pub fn evaluate_policy_from(
    mdp: &SparseMdp,
    policy: &[usize],
    options: &EvaluationOptions,
    v: &mut [f64],
) -> Result<usize, SolveError> {
    options.check()?;
    check_policy(mdp, policy)?;
    if v.len() != mdp.num_states() {
        return Err(SolveError::Param(ParamError::new(
            "v",
            format!("{} values", v.len()),
            format!(
                "the warm start needs one value per state ({})",
                mdp.num_states()
            ),
        )));
    }
    evaluate_unchecked(mdp, policy, options, v, 0.0, &mut Workspace::default())
}

/// The buffers of repeated policy evaluations (policy iteration), kept between rounds.
#[derive(Default)]
struct Workspace {
    rewards: Vec<f64>,
    system: PolicySystem,
    solver: SolverWorkspace,
}

/// The buffers of [`solve_discounted`].
#[derive(Default)]
struct SolverWorkspace {
    gmres: gmres::Workspace,
    ones: Vec<f64>,
    a_ones: Vec<f64>,
}

/// [`evaluate_policy_from`] on checked inputs, to the options' accuracy or to the absolute
/// max-norm residual `loose`, whichever is larger.
fn evaluate_unchecked(
    mdp: &SparseMdp,
    policy: &[usize],
    options: &EvaluationOptions,
    v: &mut [f64],
    loose: f64,
    workspace: &mut Workspace,
) -> Result<usize, SolveError> {
    let na = mdp.num_actions();
    let Workspace {
        rewards,
        system,
        solver,
    } = workspace;
    rewards.clear();
    rewards.extend(
        policy
            .iter()
            .enumerate()
            .map(|(s, &a)| mdp.rewards()[s * na + a]),
    );
    system.rebuild(mdp, policy);
    solve_discounted(
        mdp.gamma(),
        rewards,
        |x: &[f64], out: &mut [f64]| system.apply(x, out),
        options,
        v,
        loose,
        solver,
    )
}

/// Solve `(I - gamma P) v = r` for a stochastic matrix `P` by GMRES from the guess in `v`, to
/// the accuracy of `options` or the absolute max-norm residual `loose`, whichever is larger;
/// `apply(x, out)` writes `(I - gamma P) x`. Returns the GMRES iterations.
///
/// Right preconditioner `M^-1 = I + c 1 1^T`, `c = gamma / ((1 - gamma) n)`: as `P 1 = 1`, the
/// eigenvalue `1 - gamma` of `A = I - gamma P` (eigenvector `1`) moves to 1 and the others stay
/// (Brauer's theorem), so restarted GMRES no longer has to rediscover this slow mode in every
/// cycle. GMRES solves `A M^-1 u = r` with `u = M v`, `M = I - (gamma / n) 1 1^T`.
fn solve_discounted<F>(
    g: f64,
    r: &[f64],
    apply: F,
    options: &EvaluationOptions,
    v: &mut [f64],
    loose: f64,
    workspace: &mut SolverWorkspace,
) -> Result<usize, SolveError>
where
    F: Fn(&[f64], &mut [f64]),
{
    check_scale(r, g)?;
    let rmax = r.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    // ||v - v*||_inf <= ||residual||_inf / (1 - gamma).
    let scale = (rmax / (1.0 - g)).max(1.0);
    let tol = (options.tolerance * scale * (1.0 - g)).max(loose);
    let n = v.len() as f64;
    let c = g / ((1.0 - g) * n);
    let SolverWorkspace {
        gmres: krylov,
        ones,
        a_ones,
    } = workspace;
    ones.clear();
    ones.resize(v.len(), 1.0);
    a_ones.resize(v.len(), 0.0);
    apply(ones, a_ones);
    let preconditioned = |u: &[f64], out: &mut [f64]| {
        let shift = c * gmres::sum(u);
        apply(u, out);
        for (o, a) in out.iter_mut().zip(a_ones.iter()) {
            *o += shift * a;
        }
    };
    // GMRES stops on the residual of its preconditioned iterate; mapping it back to `v` rounds,
    // so the residual of `v` itself can land a hair above `tol` (seen once in 300,000 Garnet
    // runs: 1.00002e-10 against 1e-10). Then GMRES resumes from `v` with a target ten times
    // tighter, within the same iteration budget. A first pass that meets `tol` returns as before.
    let mut inner_tol = tol;
    let mut iterations = 0;
    let mut residual;
    loop {
        let shift = g / n * gmres::sum(v);
        v.iter_mut().for_each(|x| *x -= shift);
        let rep = gmres::gmres(
            preconditioned,
            r,
            v,
            inner_tol,
            options.restart,
            options.max_iterations - iterations,
            krylov,
        );
        iterations += rep.iterations;
        let shift = c * gmres::sum(v);
        v.iter_mut().for_each(|x| *x += shift);
        // The residual of the values returned, not of the preconditioned iterate (`ones` is
        // free once `a_ones` holds `A 1`).
        apply(v, ones);
        residual = r
            .iter()
            .zip(ones.iter())
            .map(|(ri, ai)| ri - ai)
            .fold(
                0.0f64,
                |m, d| if d.is_nan() { f64::NAN } else { m.max(d.abs()) },
            );
        let resumable = rep.converged && residual.is_finite() && inner_tol > tol * 1e-3;
        if residual <= tol || !resumable || iterations >= options.max_iterations {
            break;
        }
        inner_tol *= 0.1;
    }
    if residual <= tol {
        Ok(iterations)
    } else {
        Err(SolveError::Evaluation {
            iterations,
            residual,
            tolerance: tol,
        })
    }
}

/// `I - gamma P_pi` of one deterministic policy, its rows copied out of the MDP into a compact
/// CSR block (scaled by `gamma`) so that each GMRES product streams through memory once.
#[derive(Default)]
struct PolicySystem {
    offsets: Vec<usize>,
    next: Vec<u32>,
    coef: Vec<f64>,
    /// The length of every row, when they all have the same (a Garnet's branching).
    width: Option<usize>,
}

/// States per block of a parallel product: blocks are fixed, so results are identical for any
/// thread count (each output entry is computed by the same code in the same order).
const PRODUCT_BLOCK: usize = 4096;

impl PolicySystem {
    /// Copy the rows of `policy` out of `mdp`, reusing the buffers.
    fn rebuild(&mut self, mdp: &SparseMdp, policy: &[usize]) {
        let na = mdp.num_actions();
        let g = mdp.gamma();
        let PolicySystem {
            offsets,
            next,
            coef,
            width,
        } = self;
        offsets.clear();
        next.clear();
        coef.clear();
        offsets.reserve(policy.len() + 1);
        offsets.push(0);
        // The average row length, rounded up: exact for constant branching.
        let estimate = policy.len() * mdp.num_transitions().div_ceil(mdp.num_pairs());
        next.reserve(estimate);
        coef.reserve(estimate);
        for (s, &a) in policy.iter().enumerate() {
            let (n, p) = mdp.pair_row(s * na + a);
            next.extend_from_slice(n);
            coef.extend(p.iter().map(|&p| g * p));
            offsets.push(next.len());
        }
        let first = offsets.get(1).copied().unwrap_or(0);
        *width = offsets
            .windows(2)
            .all(|w| w[1] - w[0] == first)
            .then_some(first);
    }

    /// `out = (I - gamma P_pi) x`.
    fn apply(&self, x: &[f64], out: &mut [f64]) {
        match self.width {
            Some(2) => self.apply_fixed::<2>(x, out),
            Some(3) => self.apply_fixed::<3>(x, out),
            Some(4) => self.apply_fixed::<4>(x, out),
            Some(5) => self.apply_fixed::<5>(x, out),
            Some(6) => self.apply_fixed::<6>(x, out),
            Some(7) => self.apply_fixed::<7>(x, out),
            Some(8) => self.apply_fixed::<8>(x, out),
            Some(9) => self.apply_fixed::<9>(x, out),
            Some(10) => self.apply_fixed::<10>(x, out),
            _ => fill(out, |s| {
                let (lo, hi) = (self.offsets[s], self.offsets[s + 1]);
                let mut acc = 0.0;
                for (&n, &c) in self.next[lo..hi].iter().zip(&self.coef[lo..hi]) {
                    acc += c * x[n as usize];
                }
                x[s] - acc
            }),
        }
    }

    /// [`apply`](Self::apply) when every row has `L` entries (the Garnets' 2 to 10 next
    /// states): a loop of known length, the same terms in the same order.
    fn apply_fixed<const L: usize>(&self, x: &[f64], out: &mut [f64]) {
        fill(out, |s| {
            let next: &[u32; L] = self.next[s * L..(s + 1) * L]
                .try_into()
                .expect("rows of L entries");
            let coef: &[f64; L] = self.coef[s * L..(s + 1) * L]
                .try_into()
                .expect("rows of L entries");
            let mut acc = 0.0;
            for j in 0..L {
                acc += coef[j] * x[next[j] as usize];
            }
            x[s] - acc
        });
    }
}

/// `out[i] = f(i)` for every `i`, in parallel over fixed blocks of [`PRODUCT_BLOCK`] entries
/// when `out` is long. Each entry is computed by the same code whatever the thread count, so the
/// result is bitwise independent of it.
fn fill<F: Fn(usize) -> f64 + Sync>(out: &mut [f64], f: F) {
    let block = |first: usize, chunk: &mut [f64]| {
        for (i, o) in chunk.iter_mut().enumerate() {
            *o = f(first + i);
        }
    };
    if out.len() >= 4 * PRODUCT_BLOCK {
        use rayon::prelude::*;
        out.par_chunks_mut(PRODUCT_BLOCK)
            .enumerate()
            .for_each(|(b, chunk)| block(b * PRODUCT_BLOCK, chunk));
    } else {
        block(0, out);
    }
}

/// The weights `pi(a | s) = 1 / N_A` of the uniform random policy, by pair.
pub fn uniform_weights(mdp: &SparseMdp) -> Vec<f64> {
    vec![1.0 / mdp.num_actions() as f64; mdp.num_pairs()]
}

/// The exact value of a stochastic policy given by its pair-indexed weights
/// `weights[s * N_A + a] = pi(a | s)`.
///
/// Solves `(I - gamma P_pi) v = r_pi` with `r_pi(s) = sum_a pi(a|s) R(s, a)` and
/// `P_pi(s' | s) = sum_a pi(a|s) P(s' | s, a)` by GMRES, never forming `P_pi`: each product
/// walks the state's pairs, which are contiguous (in parallel over fixed blocks of states). Errors when the weights have the wrong length,
/// are negative or not finite, or do not sum to 1 (within `1e-9`) in some state.
pub fn evaluate_stochastic_policy(
    mdp: &SparseMdp,
    weights: &[f64],
    options: &EvaluationOptions,
) -> Result<Vec<f64>, SolveError> {
    options.check()?;
    let na = mdp.num_actions();
    if weights.len() != mdp.num_pairs() {
        return Err(SolveError::Policy(format!(
            "{} weights given for {} state-action pairs",
            weights.len(),
            mdp.num_pairs()
        )));
    }
    for (s, row) in weights.chunks(na).enumerate() {
        if let Some(a) = row.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(SolveError::Policy(format!(
                "state {s}, action {a}: weight {} is negative or not finite",
                row[a]
            )));
        }
        let sum: f64 = row.iter().sum();
        if (sum - 1.0).abs() > crate::mdp::PROBABILITY_TOLERANCE {
            return Err(SolveError::Policy(format!(
                "state {s}: action weights sum to {sum}, not 1"
            )));
        }
    }
    let r: Vec<f64> = weights
        .chunks(na)
        .zip(mdp.rewards().chunks(na))
        .map(|(w, r)| w.iter().zip(r).map(|(w, r)| w * r).sum())
        .collect();
    let g = mdp.gamma();
    let apply = |x: &[f64], out: &mut [f64]| {
        fill(out, |s| {
            let e: f64 = (0..na)
                .filter(|&a| weights[s * na + a] != 0.0)
                .map(|a| weights[s * na + a] * mdp.expect(s * na + a, x))
                .sum();
            x[s] - g * e
        })
    };
    let mut v = vec![0.0; mdp.num_states()];
    solve_discounted(
        g,
        &r,
        apply,
        options,
        &mut v,
        0.0,
        &mut SolverWorkspace::default(),
    )?;
    Ok(v)
}

/// An optimal policy and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// `V*(s)`, the value of `policy`.
    pub values: Vec<f64>,
    /// For each state, the lowest-index action among the optimal ones (tie rule).
    pub policy: Vec<usize>,
    /// Outer iterations: policy improvements, or value-iteration sweeps.
    pub iterations: usize,
}

/// Options of [`policy_iteration`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PolicyIterationOptions {
    /// The options of every policy evaluation. Default [`EvaluationOptions::default`].
    pub evaluation: EvaluationOptions,
    /// Cap on policy improvements. Default 1,000.
    pub max_iterations: usize,
}

impl Default for PolicyIterationOptions {
    fn default() -> Self {
        PolicyIterationOptions {
            evaluation: EvaluationOptions::default(),
            max_iterations: 1000,
        }
    }
}

impl ParamGuard for PolicyIterationOptions {
    fn check(&self) -> Result<(), ParamError> {
        self.evaluation.check()?;
        crate::params::at_least_one("max_iterations", self.max_iterations)
    }
}

/// Policy iteration with GMRES policy evaluation, from the policy "action 0 everywhere".
///
/// Inexact policy iteration (Gargiani et al., 2023): while the policy is still changing, an
/// evaluation stops once its residual is below a tenth of the Bellman residual of the previous
/// values, which saves most of the linear-solver work of the early rounds. The policy is
/// accepted only when an **exact** evaluation (to [`EvaluationOptions::tolerance`]) finds no
/// improvement, so the result is the one of classic policy iteration; from round 50 on every
/// evaluation is exact.
///
/// An improvement step changes the action of a state only when some action beats the current one
/// by more than the tie tolerance, so the iteration terminates even when many actions tie. At the
/// end the policy is made greedy with the tie rule on `Q*`, so each state gets the
/// lowest-index optimal action; `values` are that policy's exact values. `iterations` counts the
/// evaluate-and-improve rounds, the confirming exact round included.
///
/// # References
/// - M. Gargiani, D. Liao-McPherson, A. Zanelli, J. Lygeros. Inexact GMRES policy iteration for
///   large-scale Markov decision processes. *IFAC World Congress*, 2023 (arXiv:2211.04299).
pub fn policy_iteration(
    mdp: &SparseMdp,
    options: &PolicyIterationOptions,
) -> Result<Solution, SolveError> {
    options.check()?;
    check_scale(mdp.rewards(), mdp.gamma())?;
    let cap = options.max_iterations;
    let na = mdp.num_actions();
    let mut policy = vec![0usize; mdp.num_states()];
    let mut v = vec![0.0; mdp.num_states()];
    let mut iterations = 0;
    // The Bellman residual max_s |max_a Q(s, a) - v(s)| of the current values; for v = 0 it is
    // max_s |max_a R(s, a)|.
    let mut bellman = mdp
        .rewards()
        .chunks(na)
        .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max).abs())
        .fold(0.0f64, f64::max);
    let mut greedy_policy = vec![0usize; mdp.num_states()];
    let mut workspace = Workspace::default();
    let mut exact = false;
    loop {
        let loose = if exact {
            0.0
        } else {
            INEXACT_FORCING * bellman
        };
        evaluate_unchecked(
            mdp,
            &policy,
            &options.evaluation,
            &mut v,
            loose,
            &mut workspace,
        )?;
        iterations += 1;
        let (changed, residual) = improve(mdp, &v, &mut policy, &mut greedy_policy);
        bellman = residual;
        if !changed && exact {
            if greedy_policy != policy {
                std::mem::swap(&mut policy, &mut greedy_policy);
                evaluate_unchecked(
                    mdp,
                    &policy,
                    &options.evaluation,
                    &mut v,
                    0.0,
                    &mut workspace,
                )?;
            }
            return Ok(Solution {
                values: v,
                policy,
                iterations,
            });
        }
        // No improvement on inexact values: confirm on exact ones. After INEXACT_CAP rounds,
        // classic policy iteration (exact evaluations), which always terminates.
        exact = exact || !changed || iterations >= INEXACT_CAP;
        if iterations >= cap {
            return Err(SolveError::NotConverged {
                method: "policy iteration",
                iterations,
            });
        }
    }
}

/// Forcing factor of inexact policy iteration: every evaluation but the last stops at a residual
/// of `INEXACT_FORCING` times the Bellman residual of the previous values.
const INEXACT_FORCING: f64 = 0.1;

/// Policy iteration evaluates exactly from this round on.
const INEXACT_CAP: usize = 50;

/// One improvement step of policy iteration on the values `v`.
///
/// For every state: `greedy[s]` is the tie-ruled greedy action of `v`, and `policy[s]` becomes it
/// when it beats the current action by more than the tie tolerance. Returns whether any action
/// changed and the Bellman residual `max_s |max_a Q(s, a) - v(s)|`. Parallel over fixed blocks
/// of states; the combination (or, max) is exact, so the result does not depend on the thread
/// count.
fn improve(mdp: &SparseMdp, v: &[f64], policy: &mut [usize], greedy: &mut [usize]) -> (bool, f64) {
    let (na, g) = (mdp.num_actions(), mdp.gamma());
    let scale = tie_scale(mdp);
    let block = |first: usize, policy: &mut [usize], greedy: &mut [usize]| {
        let mut row = vec![0.0; na];
        let (mut changed, mut residual) = (false, 0.0f64);
        for (i, (pol, gr)) in policy.iter_mut().zip(greedy.iter_mut()).enumerate() {
            let s = first + i;
            for (a, q) in row.iter_mut().enumerate() {
                let p = s * na + a;
                *q = mdp.rewards()[p] + g * mdp.expect(p, v);
            }
            let best = argmax_lowest_scaled(&row, scale);
            *gr = best;
            residual = residual.max((row[best] - v[s]).abs());
            let current = row[*pol];
            if row[best] > current + tie_tolerance(current, scale) {
                *pol = best;
                changed = true;
            }
        }
        (changed, residual)
    };
    let block_states = (PRODUCT_BLOCK / na).max(1);
    if v.len() * na >= 4 * PRODUCT_BLOCK {
        use rayon::prelude::*;
        policy
            .par_chunks_mut(block_states)
            .zip(greedy.par_chunks_mut(block_states))
            .enumerate()
            .map(|(b, (p, gr))| block(b * block_states, p, gr))
            .reduce(|| (false, 0.0), |x, y| (x.0 || y.0, x.1.max(y.1)))
    } else {
        block(0, policy, greedy)
    }
}

/// Options of [`value_iteration`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ValueIterationOptions {
    /// Stop when `||V_{k+1} - V_k||_inf <= tolerance * (1 - gamma) / (2 gamma)`, which bounds the
    /// error of the greedy policy's value by `tolerance` (Puterman, Thm. 6.3.1). Default `1e-9`.
    pub tolerance: f64,
    /// Cap on sweeps. Default 1,000,000.
    pub max_iterations: usize,
}

impl Default for ValueIterationOptions {
    fn default() -> Self {
        ValueIterationOptions {
            tolerance: 1e-9,
            max_iterations: 1_000_000,
        }
    }
}

impl ParamGuard for ValueIterationOptions {
    fn check(&self) -> Result<(), ParamError> {
        crate::params::positive("tolerance", self.tolerance)?;
        crate::params::at_least_one("max_iterations", self.max_iterations)
    }
}

/// The number of sweeps that value iteration from `V = 0` may need to reach `tolerance`: the
/// contraction bound `||V_{k+1} - V_k|| <= gamma^k max |R|` against the stopping threshold,
/// `ln(threshold / max |R|) / ln(gamma)` (0 when the rewards are 0 or `gamma = 0`).
pub fn value_iteration_sweeps(mdp: &SparseMdp, tolerance: f64) -> f64 {
    let g = mdp.gamma();
    let rmax = mdp.rewards().iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if g == 0.0 || rmax == 0.0 {
        return 1.0;
    }
    let threshold = tolerance * (1.0 - g) / (2.0 * g);
    if threshold >= rmax {
        return 1.0;
    }
    ((threshold / rmax).ln() / g.ln()).ceil() + 1.0
}

/// Value iteration (Gauss-Seidel sweeps, in place), then the greedy policy with the tie rule.
///
/// `values` are the last iterate, within `tolerance` of `V*`. When the contraction bound
/// ([`value_iteration_sweeps`]) says the sweeps needed exceed `max_iterations` (a discount close
/// to 1), it refuses at once with [`SolveError::TooSlow`] instead of sweeping to the cap: policy
/// iteration solves such MDPs exactly in a few rounds.
pub fn value_iteration(
    mdp: &SparseMdp,
    options: &ValueIterationOptions,
) -> Result<Solution, SolveError> {
    options.check()?;
    let (na, g) = (mdp.num_actions(), mdp.gamma());
    check_scale(mdp.rewards(), g)?;
    let threshold = if g == 0.0 {
        0.0
    } else {
        options.tolerance * (1.0 - g) / (2.0 * g)
    };
    let needed = value_iteration_sweeps(mdp, options.tolerance);
    if needed > options.max_iterations as f64 {
        return Err(SolveError::TooSlow {
            method: "value iteration",
            needed,
            cap: options.max_iterations,
            gamma: g,
        });
    }
    let mut v = vec![0.0; mdp.num_states()];
    for sweep in 1..=options.max_iterations {
        let mut delta = 0.0f64;
        for s in 0..mdp.num_states() {
            let best = (0..na)
                .map(|a| {
                    let p = s * na + a;
                    mdp.rewards()[p] + g * mdp.expect(p, &v)
                })
                .fold(f64::NEG_INFINITY, f64::max);
            delta = delta.max((best - v[s]).abs());
            v[s] = best;
        }
        if delta <= threshold {
            let policy = greedy(mdp, &v);
            return Ok(Solution {
                values: v,
                policy,
                iterations: sweep,
            });
        }
    }
    Err(SolveError::NotConverged {
        method: "value iteration",
        iterations: options.max_iterations,
    })
}

#[cfg(test)]
mod tests;
