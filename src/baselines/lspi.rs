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
//! (the Gaussian features of one action are contiguous). Later iterations change `A` by a
//! low-rank term (one rank per sample whose greedy next action changed), so they reuse the LU
//! factors of an earlier iteration through the Woodbury identity while few samples changed,
//! and factorise afresh otherwise; every solution passes a residual check against the current
//! `A` (a Woodbury solution that fails it is recomputed by a fresh LU).
//!
//! The policy determines the system: a greedy policy seen at an earlier iteration `j` gives
//! `w_j` again, and the iterates cycle from there. LSPI detects this and returns what the
//! remaining iterations would give (the iterate at the cap, unconverged, or the cycle's end when
//! its last change is below the tolerance), without solving again; an unchanged policy is the
//! cycle of length 1 (converged).
//!
//! ## References
//! - M. G. Lagoudakis, R. Parr. Least-squares policy iteration. *Journal of Machine Learning
//!   Research* 4, 2003.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor, solve as lu_solve};
use faer::linalg::matmul::matmul;
use faer::prelude::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Accum, Col, ColMut, ColRef, Mat, MatMut, Par};
use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use super::BaselineError;
use super::features::{Features, sparse_dot};
use crate::base::argmax_lowest;
use crate::data::{DataError, check_transition};
use crate::error::Result;
use crate::params::{self, ParamError, ParamGuard};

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

/// Which LU factorisation LSTDQ uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LinearSolver {
    /// Dense when `A` fills more than [`DENSE_FRACTION`] of its entries or has at most
    /// [`DENSE_MAX_SMALL`] rows, sparse otherwise. The default.
    #[default]
    Auto,
    /// Dense LU with partial pivoting.
    Dense,
    /// Sparse LU.
    Sparse,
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
        params::at_least_one("iterations", self.max_iterations)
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
    /// LU factorisations done: the other iterations were solved by a low-rank (Woodbury) update
    /// of an earlier factorisation, or needed no solve.
    pub factorisations: usize,
}

/// The LSTDQ system restricted to the active features, with the sparse feature vectors cached.
struct System {
    /// Active features.
    m: usize,
    /// `phi(s_j, a_j)` in active indices.
    phi: Vec<Vec<(usize, f64)>>,
    /// `phi(s', a)` in active indices for each distinct next state `s'`, at
    /// `next[slot * num_actions + a]`.
    next: Vec<Vec<(usize, f64)>>,
    /// The slot of each sample's next state.
    slots: Vec<usize>,
    /// The number of distinct next states.
    num_slots: usize,
    /// The action of each sample.
    actions: Vec<usize>,
    b: Vec<f64>,
    active: Vec<usize>,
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
        let sys = self.assemble(features, state_features, num_actions, samples)?;
        let dense = match self.solver {
            LinearSolver::Dense => true,
            LinearSolver::Sparse => false,
            LinearSolver::Auto => {
                sys.m <= DENSE_MAX_SMALL || {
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
                }
            }
        };
        let mut w = vec![0.0; sys.m];
        let mut policy = vec![usize::MAX; samples.len()];
        let mut dense_state: Option<Dense> = None;
        let mut scores = vec![0.0; num_actions];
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
            let mut greedy = Vec::with_capacity(sys.num_slots);
            for k in 0..sys.num_slots {
                for (a, q) in scores.iter_mut().enumerate() {
                    *q = sparse_dot(&sys.next[k * num_actions + a], &w);
                }
                greedy.push(argmax_lowest(&scores));
            }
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
                        factorisations,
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
                    factorisations,
                ));
            }
            let new_policy: Vec<usize> = sys.slots.iter().map(|&k| greedy[k]).collect();
            let w_new = if dense {
                let d = dense_state.get_or_insert_with(|| Dense::new(sys.m, samples.len()));
                sys.update_dense(&mut d.a, &policy, &new_policy, num_actions, gamma);
                let before = d.factorisations;
                let w = d.solve(&sys, &new_policy, num_actions, gamma, self.ridge, iteration)?;
                factorisations += d.factorisations - before;
                w
            } else {
                factorisations += 1;
                self.solve_sparse(&sys, &new_policy, num_actions, gamma, iteration)?
            };
            policy = new_policy;
            last_change = distance(&w_new, &w);
            w = w_new;
            if last_change < self.tolerance {
                return Ok(sys.solution(
                    features.dim(),
                    &w,
                    iteration,
                    true,
                    last_change,
                    factorisations,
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
            factorisations,
        ))
    }

    fn assemble(
        &self,
        features: &dyn Features,
        state_features: ArrayView2<'_, f64>,
        num_actions: usize,
        samples: &[Sample],
    ) -> Result<System> {
        let dim = features.dim();
        let row = |s: usize| -> Vec<f64> { state_features.row(s).to_vec() };
        let mut buf = Vec::new();
        let mut phi_full = Vec::with_capacity(samples.len());
        let mut local = vec![usize::MAX; dim];
        let mut active = Vec::new();
        for s in samples {
            buf.clear();
            features.phi(s.state, &row(s.state), s.action, &mut buf);
            check_entries(&buf, dim, s.state, s.action)?;
            for &(i, v) in &buf {
                if v != 0.0 && local[i] == usize::MAX {
                    local[i] = active.len();
                    active.push(i);
                }
            }
            phi_full.push(buf.clone());
        }
        if self.ridge == 0.0
            && let Some(j) = local.iter().position(|&l| l == usize::MAX)
        {
            return Err(BaselineError::Solve {
                iteration: 1,
                reason: format!(
                    "ridge = 0 and feature {j} is zero at every sampled (s, a): the LSTDQ matrix is singular"
                ),
            }
            .into());
        }
        // sorted by active index, so that the dense updates walk each column in order
        // active features in index order: features of one action are contiguous in the Gaussian
        // dictionaries, which keeps the dense updates within a block of rows
        active.sort_unstable();
        for (k, &i) in active.iter().enumerate() {
            local[i] = k;
        }
        let to_local = |entries: &[(usize, f64)]| -> Vec<(usize, f64)> {
            let mut out: Vec<(usize, f64)> = entries
                .iter()
                .filter(|&&(i, v)| v != 0.0 && local[i] != usize::MAX)
                .map(|&(i, v)| (local[i], v))
                .collect();
            out.sort_unstable_by_key(|e| e.0);
            out
        };
        let m = active.len();
        let mut b = vec![0.0; m];
        let phi: Vec<Vec<(usize, f64)>> = phi_full.iter().map(|e| to_local(e)).collect();
        for (p, s) in phi.iter().zip(samples) {
            for &(i, v) in p {
                b[i] += v * s.reward;
            }
        }
        // next-state features once per distinct next state
        let mut slot_of = std::collections::HashMap::new();
        let mut slots = Vec::with_capacity(samples.len());
        let mut next = Vec::new();
        for s in samples {
            let slot = match slot_of.get(&s.next_state) {
                Some(&k) => k,
                None => {
                    let k = slot_of.len();
                    slot_of.insert(s.next_state, k);
                    let x = row(s.next_state);
                    for a in 0..num_actions {
                        buf.clear();
                        features.phi(s.next_state, &x, a, &mut buf);
                        check_entries(&buf, dim, s.next_state, a)?;
                        next.push(to_local(&buf));
                    }
                    k
                }
            };
            slots.push(slot);
        }
        Ok(System {
            m,
            phi,
            next,
            slots,
            num_slots: slot_of.len(),
            actions: samples.iter().map(|s| s.action).collect(),
            b,
            active,
        })
    }

    fn solve_sparse(
        &self,
        sys: &System,
        policy: &[usize],
        num_actions: usize,
        gamma: f64,
        iteration: usize,
    ) -> Result<Vec<f64>> {
        let m = sys.m;
        let mut triplets = Vec::new();
        for i in 0..m {
            triplets.push(Triplet::new(i, i, self.ridge));
        }
        for (j, phi) in sys.phi.iter().enumerate() {
            let next = &sys.next[sys.slots[j] * num_actions + policy[j]];
            for &(p, vp) in phi {
                for &(q, vq) in phi {
                    triplets.push(Triplet::new(p, q, vp * vq));
                }
                for &(q, vq) in next {
                    triplets.push(Triplet::new(p, q, -gamma * vp * vq));
                }
            }
        }
        let fail =
            |reason: String| -> crate::Error { BaselineError::Solve { iteration, reason }.into() };
        let mat = SparseColMat::<usize, f64>::try_new_from_triplets(m, m, &triplets)
            .map_err(|e| fail(format!("building the sparse matrix: {e:?}")))?;
        let lu = mat.sp_lu().map_err(|e| fail(format!("sparse LU: {e:?}")))?;
        let rhs = Col::from_fn(m, |i| sys.b[i]);
        let x = lu.solve(&rhs);
        let w: Vec<f64> = (0..m).map(|i| x[i]).collect();
        let mut mw = vec![0.0; m];
        let mut row_norm = vec![0.0; m];
        for t in &triplets {
            mw[t.row] += t.val * w[t.col];
            row_norm[t.row] += t.val.abs();
        }
        let residual = mw
            .iter()
            .zip(&sys.b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f64, f64::max);
        let row_norm = row_norm.into_iter().fold(0.0f64, f64::max);
        check_solution(&w, &sys.b, residual, row_norm, iteration)?;
        Ok(w)
    }
}

/// The dense LSTDQ system across iterations: `A` (kept up to date), the LU factors of
/// `M_b = A_b + ridge I` at a base iteration, and what the Woodbury identity needs to solve later
/// systems without factorising again.
///
/// Between the base and the current iteration, `A` changed by `sum_{j in C} phi_j delta_j^T`,
/// `delta_j = -gamma (phi(s'_j, pi(s'_j)) - phi(s'_j, pi_b(s'_j)))`, over the samples `C` whose
/// greedy next action differs from the base's. With `U = [phi_j]`, `V = [delta_j]`,
/// `Z = M_b^{-1} U` and `y = M_b^{-1} b`,
///
/// ```text
/// (M_b + U V^T)^{-1} b = y - Z (I + V^T Z)^{-1} V^T y,
/// ```
///
/// which costs a triangular solve per sample newly in `C` (`Z`'s columns depend only on
/// `phi_j`, so they are kept) and an `|C| x |C|` solve. The base is refactorised when `|C|`
/// exceeds [`WOODBURY_MAX_RANK`] of the features, and whenever the Woodbury solution fails the
/// residual check.
struct Dense {
    a: Mat<f64>,
    lu: Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    has_base: bool,
    /// The greedy next action of each sample at the base.
    base_policy: Vec<usize>,
    /// `M_b^{-1} b`.
    y: Vec<f64>,
    /// `M_b^{-1} phi_j` for the samples that have been in `C` since the base.
    z: std::collections::HashMap<usize, Vec<f64>>,
    /// Factorisations done.
    factorisations: usize,
}

/// The Woodbury update is used while at most this fraction of the features' count of samples
/// differ from the base policy.
pub const WOODBURY_MAX_RANK: f64 = 0.25;

impl Dense {
    fn new(m: usize, n: usize) -> Self {
        Dense {
            a: Mat::zeros(m, m),
            lu: Mat::zeros(m, m),
            perm: vec![0; m],
            perm_inv: vec![0; m],
            has_base: false,
            base_policy: vec![usize::MAX; n],
            y: Vec::new(),
            z: Default::default(),
            factorisations: 0,
        }
    }

    fn lu_solve(&self, rhs: MatMut<'_, f64>) {
        let m = self.lu.nrows();
        let par = faer::get_global_parallelism();
        // the permutation `lu_in_place` wrote at the base
        let perm = faer::perm::PermRef::new_checked(&self.perm, &self.perm_inv, m);
        let mut stack = MemBuffer::new(lu_solve::solve_in_place_scratch::<usize, f64>(
            m,
            rhs.ncols(),
            par,
        ));
        lu_solve::solve_in_place(
            self.lu.as_ref(),
            self.lu.as_ref(),
            perm,
            rhs,
            par,
            MemStack::new(&mut stack),
        );
    }

    /// Factorise `M = A + ridge I` as the new base.
    fn factorise(&mut self, ridge: f64, policy: &[usize], b: &[f64]) {
        let m = b.len();
        self.lu.copy_from(&self.a);
        for j in 0..m {
            self.lu[(j, j)] += ridge;
        }
        let par = faer::get_global_parallelism();
        let mut stack = MemBuffer::new(factor::lu_in_place_scratch::<usize, f64>(
            m,
            m,
            par,
            Default::default(),
        ));
        factor::lu_in_place(
            self.lu.as_mut(),
            &mut self.perm,
            &mut self.perm_inv,
            par,
            MemStack::new(&mut stack),
            Default::default(),
        );
        self.has_base = true;
        self.factorisations += 1;
        self.base_policy.copy_from_slice(policy);
        self.y = b.to_vec();
        let mut y = std::mem::take(&mut self.y);
        self.lu_solve(ColMut::from_slice_mut(&mut y).as_mat_mut());
        self.y = y;
        self.z.clear();
    }

    /// `(M_b + U V^T)^{-1} b` by the Woodbury identity, or `None` if its small system is
    /// singular.
    fn woodbury(
        &mut self,
        sys: &System,
        changed: &[usize],
        policy: &[usize],
        num_actions: usize,
        gamma: f64,
    ) -> Option<Vec<f64>> {
        let m = sys.m;
        let fresh: Vec<usize> = changed
            .iter()
            .copied()
            .filter(|j| !self.z.contains_key(j))
            .collect();
        if !fresh.is_empty() {
            let mut cols = Mat::<f64>::zeros(m, fresh.len());
            for (k, &j) in fresh.iter().enumerate() {
                for &(p, v) in &sys.phi[j] {
                    cols[(p, k)] = v;
                }
            }
            self.lu_solve(cols.as_mut());
            for (k, &j) in fresh.iter().enumerate() {
                self.z.insert(j, cols.col_as_slice(k).to_vec());
            }
        }
        let r = changed.len();
        // delta_j = -gamma (phi'_new - phi'_base), sparse
        let delta = |j: usize| -> Vec<(usize, f64)> {
            let k = sys.slots[j] * num_actions;
            let mut d: Vec<(usize, f64)> = sys.next[k + policy[j]]
                .iter()
                .map(|&(i, v)| (i, -gamma * v))
                .chain(
                    sys.next[k + self.base_policy[j]]
                        .iter()
                        .map(|&(i, v)| (i, gamma * v)),
                )
                .collect();
            d.sort_unstable_by_key(|e| e.0);
            d
        };
        // dense Z = M_b^{-1} U and V (m x r): the r x r products run as matrix products
        let mut z = Mat::<f64>::zeros(m, r);
        let mut v = Mat::<f64>::zeros(m, r);
        let mut t = Mat::<f64>::zeros(r, 1);
        for (k, &j) in changed.iter().enumerate() {
            z.col_as_slice_mut(k).copy_from_slice(&self.z[&j]);
            let d = delta(j);
            t[(k, 0)] = sparse_dot(&d, &self.y);
            let col = v.col_as_slice_mut(k);
            for (i, val) in d {
                col[i] += val;
            }
        }
        let mut s = Mat::<f64>::identity(r, r);
        matmul(
            s.as_mut(),
            Accum::Add,
            v.transpose(),
            z.as_ref(),
            1.0,
            Par::Seq,
        );
        let u = s.partial_piv_lu().solve(&t);
        if (0..r).any(|i| !u[(i, 0)].is_finite()) {
            return None;
        }
        let mut w = Mat::<f64>::from_fn(m, 1, |i, _| self.y[i]);
        matmul(
            w.as_mut(),
            Accum::Add,
            z.as_ref(),
            u.as_ref(),
            -1.0,
            Par::Seq,
        );
        let w: Vec<f64> = (0..m).map(|i| w[(i, 0)]).collect();
        Some(w)
    }

    /// Solve `(A + ridge I) w = b` for the current `A` (policy `policy`).
    fn solve(
        &mut self,
        sys: &System,
        policy: &[usize],
        num_actions: usize,
        gamma: f64,
        ridge: f64,
        iteration: usize,
    ) -> Result<Vec<f64>> {
        let m = sys.m;
        let b = &sys.b;
        let mut row_norm = vec![0.0; m];
        for j in 0..m {
            for (r, v) in row_norm.iter_mut().zip(self.a.col_as_slice(j)) {
                *r += v.abs();
            }
            row_norm[j] += ridge;
        }
        let row_norm = row_norm.into_iter().fold(0.0f64, f64::max);
        let residual = |a: &Mat<f64>, w: &[f64]| -> f64 {
            let aw = a * ColRef::from_slice(w);
            (0..m)
                .map(|i| (aw[i] + ridge * w[i] - b[i]).abs())
                .fold(0.0f64, f64::max)
        };
        if self.has_base {
            let changed: Vec<usize> = (0..policy.len())
                .filter(|&j| policy[j] != self.base_policy[j])
                .collect();
            if (changed.len() as f64) <= WOODBURY_MAX_RANK * m as f64
                && let Some(w) = self.woodbury(sys, &changed, policy, num_actions, gamma)
                && check_solution(&w, b, residual(&self.a, &w), row_norm, iteration).is_ok()
            {
                return Ok(w);
            }
        }
        self.factorise(ridge, policy, b);
        let w = self.y.clone();
        check_solution(&w, b, residual(&self.a, &w), row_norm, iteration)?;
        Ok(w)
    }
}

impl System {
    /// Bring the dense `A` from the policy `old` (`usize::MAX`: not yet assembled) to `new`.
    fn update_dense(
        &self,
        a: &mut Mat<f64>,
        old: &[usize],
        new: &[usize],
        num_actions: usize,
        gamma: f64,
    ) {
        // outer products batched by (sample action, next action): their supports share rows
        // and columns (the features of one action, for the Gaussian dictionaries), so each
        // batch can be one dense product
        let mut batches: BTreeMap<(usize, usize, usize), Vec<Outer<'_>>> = BTreeMap::new();
        for (j, phi) in self.phi.iter().enumerate() {
            if old[j] == new[j] {
                continue;
            }
            let next = |a: usize| self.next[self.slots[j] * num_actions + a].as_slice();
            let g = self.actions[j];
            if old[j] == usize::MAX {
                batches.entry((0, g, g)).or_default().push((phi, phi));
            } else {
                batches
                    .entry((1, g, old[j]))
                    .or_default()
                    .push((phi, next(old[j])));
            }
            batches
                .entry((2, g, new[j]))
                .or_default()
                .push((phi, next(new[j])));
        }
        let mut scratch = vec![usize::MAX; self.m];
        for ((kind, _, _), batch) in batches {
            let scale = [1.0, gamma, -gamma][kind];
            add_outer_batch(a, &batch, scale, &mut scratch);
        }
    }

    fn solution(
        &self,
        dim: usize,
        w: &[f64],
        iterations: usize,
        converged: bool,
        last_change: f64,
        factorisations: usize,
    ) -> LspiSolution {
        let mut weights = vec![0.0; dim];
        for (&i, &v) in self.active.iter().zip(w) {
            weights[i] = v;
        }
        LspiSolution {
            weights,
            iterations,
            converged,
            last_change,
            factorisations,
        }
    }
}

/// A pair `(u, v)` of sparse vectors whose outer product `u v^T` is to be added.
type Outer<'a> = (&'a [(usize, f64)], &'a [(usize, f64)]);

/// The dense product of a batch is used when it costs less than this many times the sparse
/// updates' multiply-adds (a dense product runs several times faster per flop than scattered
/// updates).
const DENSE_BATCH_ADVANTAGE: f64 = 24.0;

/// `a += scale * sum_k u_k v_k^T`: as one dense product `X^T Y` over the union of the supports
/// when the supports overlap enough, else by sparse updates. `scratch` (`usize::MAX` in every
/// entry, restored on return) maps feature indices to positions.
fn add_outer_batch(a: &mut Mat<f64>, batch: &[Outer<'_>], scale: f64, scratch: &mut [usize]) {
    let rows = union_support(batch.iter().map(|o| o.0));
    let cols = union_support(batch.iter().map(|o| o.1));
    let sparse_cost: f64 = batch.iter().map(|o| (o.0.len() * o.1.len()) as f64).sum();
    let dense_cost = (batch.len() * rows.len() * cols.len()) as f64 / DENSE_BATCH_ADVANTAGE;
    if batch.len() < 4 || sparse_cost <= dense_cost {
        for (u, v) in batch {
            add_outer(a, u, v, scale);
        }
        return;
    }
    let x = densify(batch.iter().map(|o| o.0), batch.len(), &rows, scratch);
    let y = densify(batch.iter().map(|o| o.1), batch.len(), &cols, scratch);
    let mut c = Mat::<f64>::zeros(rows.len(), cols.len());
    matmul(
        c.as_mut(),
        Accum::Replace,
        x.transpose(),
        y.as_ref(),
        scale,
        Par::Seq,
    );
    for (k, &q) in cols.iter().enumerate() {
        let dst = a.col_as_slice_mut(q);
        for (&p, v) in rows.iter().zip(c.col_as_slice(k)) {
            dst[p] += v;
        }
    }
}

/// The sorted union of the supports of sparse vectors.
fn union_support<'a>(vectors: impl Iterator<Item = &'a [(usize, f64)]>) -> Vec<usize> {
    let mut idx: Vec<usize> = vectors.flat_map(|v| v.iter().map(|e| e.0)).collect();
    idx.sort_unstable();
    idx.dedup();
    idx
}

/// The sparse vectors as the rows of a dense `n x idx.len()` matrix over the support `idx`.
fn densify<'a>(
    vectors: impl Iterator<Item = &'a [(usize, f64)]>,
    n: usize,
    idx: &[usize],
    scratch: &mut [usize],
) -> Mat<f64> {
    for (k, &i) in idx.iter().enumerate() {
        scratch[i] = k;
    }
    let mut x = Mat::<f64>::zeros(n, idx.len());
    for (r, v) in vectors.enumerate() {
        for &(i, val) in v {
            x[(r, scratch[i])] = val;
        }
    }
    for &i in idx {
        scratch[i] = usize::MAX;
    }
    x
}

/// `a += scale * u v^T` for sparse `u`, `v`, column by column.
fn add_outer(a: &mut Mat<f64>, u: &[(usize, f64)], v: &[(usize, f64)], scale: f64) {
    for &(q, vq) in v {
        let col = a.col_as_slice_mut(q);
        let s = scale * vq;
        for &(p, up) in u {
            col[p] += s * up;
        }
    }
}

fn check_entries(entries: &[(usize, f64)], dim: usize, state: usize, action: usize) -> Result<()> {
    for &(i, v) in entries {
        if i >= dim || !v.is_finite() {
            return Err(BaselineError::Features(format!(
                "phi(state {state}, action {action}) has entry ({i}, {v}): the index must be < {dim} and the value finite"
            ))
            .into());
        }
    }
    Ok(())
}

fn check_solution(
    w: &[f64],
    b: &[f64],
    residual: f64,
    row_norm: f64,
    iteration: usize,
) -> Result<()> {
    let fail =
        |reason: String| -> crate::Error { BaselineError::Solve { iteration, reason }.into() };
    if let Some(v) = w.iter().find(|v| !v.is_finite()) {
        return Err(fail(format!(
            "the LSTDQ matrix is singular (the solution has a weight {v})"
        )));
    }
    let wmax = w.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let bmax = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scale = row_norm * wmax + bmax;
    if residual.is_nan() || residual > RESIDUAL_TOLERANCE * scale {
        return Err(fail(format!(
            "the LU solve is inaccurate: residual {residual:e} against a scale of {scale:e}"
        )));
    }
    Ok(())
}
