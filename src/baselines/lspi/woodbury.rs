//! LSTDQ by a dense LU, reused across iterations through the Woodbury identity.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor, solve as lu_solve};
use faer::linalg::matmul::matmul;
use faer::prelude::Solve;
use faer::{Accum, ColMut, ColRef, Mat, MatMut, Par};

use super::check_solution;
use super::lstdq::System;
use crate::baselines::features::sparse_dot;
use crate::error::Result;

/// The dense LSTDQ system across iterations: `A` (kept up to date), the LU factors of
/// `M_b = A_b + ridge I` at a base iteration, and what the Woodbury identity needs to solve later
/// systems without factorising again.
///
/// Between the base and the current iteration, `A` changed by `sum_{j in C} phi_j delta_j^T`,
/// `delta_j = -gamma (phi(s'_j, pi(s'_j)) - phi(s'_j, pi_b(s'_j)))`, over the samples `C` whose
/// greedy next action differs from the base's. The greedy action is a function of the next
/// state, so the samples of one next state `s'` all change together and share `delta_{s'}`: the
/// change is `sum_{s' in C'} u_{s'} delta_{s'}^T` over the next states `C'` whose action changed,
/// `u_{s'}` the sum of `phi_j` over the samples that lead to `s'`. Its rank is at most `|C'|`,
/// never more than the number of distinct next states (70 on a 70-state Garnet, whatever the
/// number of samples). With `U = [u_{s'}]`, `V = [delta_{s'}]`, `Z = M_b^{-1} U` and
/// `y = M_b^{-1} b`,
///
/// ```text
/// (M_b + U V^T)^{-1} b = y - Z (I + V^T Z)^{-1} V^T y,
/// ```
///
/// which costs a triangular solve per next state newly in `C'` (`Z`'s columns depend only on
/// `u_{s'}`, so they are kept) and an `|C'| x |C'|` solve. The base is refactorised when `|C'|`
/// exceeds [`WOODBURY_MAX_RANK`] of the features, and whenever the Woodbury solution fails the
/// residual check.
#[derive(Clone)]
pub(super) struct Dense {
    pub(super) a: Mat<f64>,
    lu: Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    has_base: bool,
    /// The greedy next action of each sample at the base.
    base_policy: Vec<usize>,
    /// `M_b^{-1} b`.
    y: Vec<f64>,
    /// `M_b^{-1} u_{s'}` for the next states (slots) that have been in `C'` since the base.
    z: std::collections::HashMap<usize, Vec<f64>>,
    /// Factorisations done.
    pub(super) factorisations: usize,
    /// Whether the update's columns are next states (`u_{s'}`), else samples (`phi_j`, one
    /// column per sample whose greedy next action changed: one-hot features, whose results
    /// stay those of the per-sample update bit for bit).
    by_next_state: bool,
}

/// The Woodbury update is used while at most this fraction of the features' count of distinct
/// next states have a greedy action that differs from the base policy's.
pub const WOODBURY_MAX_RANK: f64 = 0.25;

impl Dense {
    /// The system of `m` features and `n` samples; `by_next_state` chooses the update's columns.
    pub(super) fn new(m: usize, n: usize, by_next_state: bool) -> Self {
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
            by_next_state,
        }
    }

    /// The samples of the update's column `unit`: a next state's, or the sample `unit`.
    fn samples_of<'s>(&self, sys: &'s System, unit: usize) -> &'s [usize] {
        if self.by_next_state {
            &sys.members[unit]
        } else {
            std::slice::from_ref(&sys.sample_ids[unit])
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
            for (k, &slot) in fresh.iter().enumerate() {
                let col = cols.col_as_slice_mut(k);
                for &j in self.samples_of(sys, slot) {
                    for &(p, v) in &sys.phi[j] {
                        col[p] += v;
                    }
                }
            }
            self.lu_solve(cols.as_mut());
            for (k, &j) in fresh.iter().enumerate() {
                self.z.insert(j, cols.col_as_slice(k).to_vec());
            }
        }
        let r = changed.len();
        // delta_{s'} = -gamma (phi'_new - phi'_base), sparse
        let delta = |slot: usize| -> Vec<(usize, f64)> {
            let j = self.samples_of(sys, slot)[0];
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

    /// `true` when this system was factorised, once, at `policy` and not changed since (what a
    /// shared first iteration must be).
    pub(super) fn at_base(&self, policy: &[usize]) -> bool {
        self.has_base && self.factorisations == 1 && self.base_policy == policy
    }

    /// A copy for another right-hand side: `A` and its factors, without `M_b^{-1} b` and the
    /// Woodbury columns (`Z` depends on the features only, but is rebuilt as needed).
    pub(super) fn resumed(&self) -> Self {
        Dense {
            y: Vec::new(),
            z: Default::default(),
            ..self.clone()
        }
    }

    /// The solution at the base for the system's own `b` (`A` and its factors as they are): the
    /// last step of [`solve`](Self::solve) after a factorisation.
    pub(super) fn solve_at_base(
        &mut self,
        sys: &System,
        ridge: f64,
        iteration: usize,
    ) -> Result<Vec<f64>> {
        let mut y = sys.b.clone();
        self.lu_solve(ColMut::from_slice_mut(&mut y).as_mat_mut());
        self.y = y;
        self.z.clear();
        let w = self.y.clone();
        self.check(&w, &sys.b, ridge, iteration)?;
        Ok(w)
    }

    /// The largest absolute row sum of `A + ridge I`.
    fn row_norm(&self, ridge: f64) -> f64 {
        let m = self.a.nrows();
        let mut row_norm = vec![0.0; m];
        for j in 0..m {
            for (r, v) in row_norm.iter_mut().zip(self.a.col_as_slice(j)) {
                *r += v.abs();
            }
            row_norm[j] += ridge;
        }
        row_norm.into_iter().fold(0.0f64, f64::max)
    }

    /// The residual `||(A + ridge I) w - b||_inf` of a solution `w`.
    fn residual(&self, b: &[f64], ridge: f64, w: &[f64]) -> f64 {
        let aw = &self.a * ColRef::from_slice(w);
        (0..b.len())
            .map(|i| (aw[i] + ridge * w[i] - b[i]).abs())
            .fold(0.0f64, f64::max)
    }

    /// `Ok` when `w` solves `(A + ridge I) w = b` ([`check_solution`]).
    fn check(&self, w: &[f64], b: &[f64], ridge: f64, iteration: usize) -> Result<()> {
        let residual = self.residual(b, ridge, w);
        check_solution(w, b, residual, || self.row_norm(ridge), iteration)
    }

    /// Solve `(A + ridge I) w = b` for the current `A` (policy `policy`).
    pub(super) fn solve(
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
        if self.has_base {
            // the next states (slots), or samples, whose greedy action differs from the base's
            let units = if self.by_next_state {
                sys.num_slots
            } else {
                policy.len()
            };
            let changed: Vec<usize> = (0..units)
                .filter(|&k| {
                    let j = self.samples_of(sys, k)[0];
                    policy[j] != self.base_policy[j]
                })
                .collect();
            if (changed.len() as f64) <= WOODBURY_MAX_RANK * m as f64
                && let Some(w) = self.woodbury(sys, &changed, policy, num_actions, gamma)
                && self.check(&w, b, ridge, iteration).is_ok()
            {
                return Ok(w);
            }
        }
        self.factorise(ridge, policy, b);
        let w = self.y.clone();
        self.check(&w, b, ridge, iteration)?;
        Ok(w)
    }
}
