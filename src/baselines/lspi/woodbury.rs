//! LSTDQ by a dense LU, reused across iterations through the Woodbury identity.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor, solve as lu_solve};
use faer::linalg::matmul::matmul;
use faer::prelude::Solve;
use faer::{Accum, ColMut, Mat, MatMut, Par};

use super::check_solution;
use super::lstdq::System;
use crate::baselines::features::sparse_dot;
use crate::error::Result;

/// The dense LSTDQ system across iterations: `A`, the LU factors of `M_b = A_b + ridge I` at a
/// base iteration, and what the Woodbury identity needs to solve later systems without
/// factorising again.
///
/// `A` is brought from one greedy policy to the next lazily: the policies of the iterations are
/// queued, and their updates ([`System::update_dense`], one per iteration, in order) are applied
/// only when the dense `A` is read (a factorisation, or the row norm that a residual check
/// reads when the residual is not far below its tolerance).
/// `A` then has the same bits as if each update had been applied at its iteration, and the
/// updates of the iterations after the last factorisation, which nothing reads, are never
/// computed. The residual check reads `A w` through the sparse feature vectors, not the dense
/// `A`.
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
    /// `A` at the policy `a_policy`.
    a: Mat<f64>,
    /// The greedy next action of each sample that `a` was assembled for (`usize::MAX`: none).
    a_policy: Vec<usize>,
    /// The policies of the iterations since `a_policy`, in order: `A` is `a` with their
    /// updates applied one after the other.
    pending: Vec<Vec<usize>>,
    num_actions: usize,
    gamma: f64,
    /// The LU factors of `M_b`.
    lu: Lu,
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

/// A square matrix and, once [`factor`](Lu::factor) ran, its LU factors with partial pivoting.
#[derive(Clone)]
pub(super) struct Lu {
    /// The matrix, then its factors.
    pub(super) lu: Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
}

impl Lu {
    /// The `m x m` zero matrix, to be filled.
    pub(super) fn zeros(m: usize) -> Self {
        Lu {
            lu: Mat::zeros(m, m),
            perm: vec![0; m],
            perm_inv: vec![0; m],
        }
    }

    /// The LU factors of `mat` (square).
    pub(super) fn factored(mat: Mat<f64>) -> Self {
        let m = mat.nrows();
        let mut lu = Lu {
            lu: mat,
            perm: vec![0; m],
            perm_inv: vec![0; m],
        };
        lu.factor();
        lu
    }

    /// Replace the matrix by its LU factors.
    pub(super) fn factor(&mut self) {
        let m = self.lu.nrows();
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
    }

    /// `rhs <- M^{-1} rhs`, every column, from the factors.
    pub(super) fn solve(&self, rhs: MatMut<'_, f64>) {
        let m = self.lu.nrows();
        let par = faer::get_global_parallelism();
        // the permutation `lu_in_place` wrote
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
}

impl Dense {
    /// The system of `m` features and `n` samples of an MDP with `num_actions` actions, discount
    /// `gamma`; `by_next_state` chooses the update's columns.
    pub(super) fn new(
        m: usize,
        n: usize,
        num_actions: usize,
        gamma: f64,
        by_next_state: bool,
    ) -> Self {
        Dense {
            a: Mat::zeros(m, m),
            a_policy: vec![usize::MAX; n],
            pending: Vec::new(),
            num_actions,
            gamma,
            lu: Lu::zeros(m),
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

    /// The policy of the current `A`.
    fn policy(&self) -> &[usize] {
        self.pending.last().unwrap_or(&self.a_policy)
    }

    /// Queue the update of `A` to `policy` (the greedy next action of each sample).
    fn advance(&mut self, policy: &[usize]) {
        if self.policy() != policy {
            self.pending.push(policy.to_vec());
        }
    }

    /// Apply the queued updates to the dense `A`, in order.
    fn materialise(&mut self, sys: &System) {
        for policy in std::mem::take(&mut self.pending) {
            sys.update_dense(
                &mut self.a,
                &self.a_policy,
                &policy,
                self.num_actions,
                self.gamma,
            );
            self.a_policy = policy;
        }
    }

    /// Factorise `M = A + ridge I` at the current policy (its queued updates applied) as the
    /// new base; [`solve_at_base`](Self::solve_at_base) then solves for `b`.
    fn factorise(&mut self, sys: &System, ridge: f64) {
        let m = sys.m;
        self.materialise(sys);
        self.lu.lu.copy_from(&self.a);
        for j in 0..m {
            self.lu.lu[(j, j)] += ridge;
        }
        self.lu.factor();
        self.has_base = true;
        self.factorisations += 1;
        self.base_policy.copy_from_slice(&self.a_policy);
    }

    /// `(M_b + U V^T)^{-1} b` by the Woodbury identity, or `None` if its small system is
    /// singular.
    fn woodbury(&mut self, sys: &System, changed: &[usize], policy: &[usize]) -> Option<Vec<f64>> {
        let (m, num_actions, gamma) = (sys.m, self.num_actions, self.gamma);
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
            self.lu.solve(cols.as_mut());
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

    /// The solution at the base for the system's own `b` (`A` and its factors as they are):
    /// `y = M_b^{-1} b`, kept for the Woodbury solves, and checked. The last step of
    /// [`solve`](Self::solve) after a factorisation, and of a fit that resumes a shared base.
    pub(super) fn solve_at_base(
        &mut self,
        sys: &System,
        ridge: f64,
        iteration: usize,
    ) -> Result<Vec<f64>> {
        let mut y = sys.b.clone();
        self.lu.solve(ColMut::from_slice_mut(&mut y).as_mat_mut());
        self.y = y;
        self.z.clear();
        let w = self.y.clone();
        self.check(sys, &w, ridge, iteration)?;
        Ok(w)
    }

    /// The largest absolute row sum of `A + ridge I` (the queued updates applied first).
    fn row_norm(&mut self, sys: &System, ridge: f64) -> f64 {
        self.materialise(sys);
        row_norm(&self.a, ridge)
    }

    /// `Ok` when `w` solves `(A + ridge I) w = b` ([`check_solution`]).
    fn check(&mut self, sys: &System, w: &[f64], ridge: f64, iteration: usize) -> Result<()> {
        let residual = sys.residual(self.policy(), self.num_actions, self.gamma, ridge, w);
        check_solution(w, &sys.b, residual, || self.row_norm(sys, ridge), iteration)
    }

    /// Solve `(A + ridge I) w = b` for `A` at the policy `policy` (the greedy next action of each
    /// sample).
    pub(super) fn solve(
        &mut self,
        sys: &System,
        policy: &[usize],
        ridge: f64,
        iteration: usize,
    ) -> Result<Vec<f64>> {
        let m = sys.m;
        self.advance(policy);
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
                && let Some(w) = self.woodbury(sys, &changed, policy)
                && self.check(sys, &w, ridge, iteration).is_ok()
            {
                return Ok(w);
            }
        }
        self.factorise(sys, ridge);
        self.solve_at_base(sys, ridge, iteration)
    }
}

/// The largest absolute row sum of `a + ridge I`.
pub(super) fn row_norm(a: &Mat<f64>, ridge: f64) -> f64 {
    let m = a.nrows();
    let mut row_norm = vec![0.0; m];
    for j in 0..m {
        for (r, v) in row_norm.iter_mut().zip(a.col_as_slice(j)) {
            *r += v.abs();
        }
        row_norm[j] += ridge;
    }
    row_norm.into_iter().fold(0.0f64, f64::max)
}

#[cfg(test)]
mod tests {
    use faer::Mat;
    use faer::prelude::Solve;
    use rand::Rng;

    use super::*;
    use crate::baselines::lspi::Lspi;
    use crate::baselines::lspi::test_problem::{NUM_ACTIONS, dense_m, policies, problem};
    use crate::rng::seeded;

    const GAMMA: f64 = 0.95;
    const RIDGE: f64 = 0.1;

    fn system(seed: u64) -> System {
        let (x, phi, samples) = problem(seed);
        System::assemble(&Lspi::default(), &phi, x.view(), NUM_ACTIONS, &samples).unwrap()
    }

    fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
        v.into_iter().fold(0.0f64, |a, x| a.max(x.abs()))
    }

    #[test]
    fn queued_updates_give_the_bits_of_updates_applied_in_turn() {
        let sys = system(11);
        let n = sys.phi.len();
        let ps = policies(&sys, 6, 12);
        let mut eager = Mat::<f64>::zeros(sys.m, sys.m);
        let mut before = vec![usize::MAX; n];
        for p in &ps {
            sys.update_dense(&mut eager, &before, p, NUM_ACTIONS, GAMMA);
            before = p.clone();
        }
        // queued, applied in two goes (as a factorisation in between would)
        let mut d = Dense::new(sys.m, n, NUM_ACTIONS, GAMMA, true);
        for p in &ps[..3] {
            d.advance(p);
        }
        d.materialise(&sys);
        assert!(d.pending.is_empty() && d.a_policy == ps[2]);
        for p in &ps[3..] {
            d.advance(p);
        }
        assert_eq!(d.pending.len(), ps.len() - 3);
        d.materialise(&sys);
        for j in 0..sys.m {
            for i in 0..sys.m {
                assert_eq!(d.a[(i, j)].to_bits(), eager[(i, j)].to_bits(), "({i}, {j})");
            }
        }
        // and that is the matrix of the last policy, from its definition
        let m = dense_m(&sys, ps.last().unwrap(), 0.0, GAMMA);
        let scale = max_abs((0..sys.m).flat_map(|j| m.col_as_slice(j).to_vec()));
        for j in 0..sys.m {
            for i in 0..sys.m {
                assert!((d.a[(i, j)] - m[(i, j)]).abs() <= 1e-12 * scale);
            }
        }
    }

    #[test]
    fn the_residual_with_queued_updates_is_that_of_the_current_matrix() {
        let sys = system(13);
        let n = sys.phi.len();
        let ps = policies(&sys, 3, 14);
        let mut d = Dense::new(sys.m, n, NUM_ACTIONS, GAMMA, true);
        d.solve(&sys, &ps[0], RIDGE, 1).unwrap();
        for p in &ps[1..] {
            d.advance(p);
        }
        assert_eq!(d.pending.len(), 3, "the updates are queued, not applied");
        let mut rng = seeded(15);
        let w: Vec<f64> = (0..sys.m).map(|_| rng.random_range(-1.0..1.0)).collect();
        // `||M w - b||_inf` with `M` from its definition at `policy`
        let direct_residual = |policy: &[usize]| {
            let mw = &dense_m(&sys, policy, RIDGE, GAMMA) * faer::ColRef::from_slice(&w);
            max_abs((0..sys.m).map(|i| mw[i] - sys.b[i]))
        };
        let direct = direct_residual(&ps[3]);
        let lazy = sys.residual(d.policy(), NUM_ACTIONS, GAMMA, RIDGE, &w);
        assert!(direct > 1.0, "{direct}: a residual far from 0, to compare");
        assert!((lazy - direct).abs() <= 1e-12 * direct, "{lazy} {direct}");
        // and at the base policy, with nothing queued
        let mut d0 = Dense::new(sys.m, n, NUM_ACTIONS, GAMMA, true);
        d0.solve(&sys, &ps[0], RIDGE, 1).unwrap();
        let direct0 = direct_residual(&ps[0]);
        let lazy0 = sys.residual(d0.policy(), NUM_ACTIONS, GAMMA, RIDGE, &w);
        assert!(
            (lazy0 - direct0).abs() <= 1e-12 * direct0,
            "{lazy0} {direct0}"
        );
    }

    #[test]
    fn solves_along_policies_match_direct_lus_and_skip_the_last_updates() {
        let sys = system(17);
        let n = sys.phi.len();
        let ps = policies(&sys, 8, 18);
        let mut d = Dense::new(sys.m, n, NUM_ACTIONS, GAMMA, true);
        for (k, p) in ps.iter().enumerate() {
            let w = d.solve(&sys, p, RIDGE, k + 1).unwrap();
            let m = dense_m(&sys, p, RIDGE, GAMMA);
            let rhs = Mat::from_fn(sys.m, 1, |i, _| sys.b[i]);
            let direct = m.partial_piv_lu().solve(&rhs);
            let scale = max_abs((0..sys.m).map(|i| direct[(i, 0)]));
            let diff = max_abs((0..sys.m).map(|i| w[i] - direct[(i, 0)]));
            assert!(
                diff <= 1e-9 * scale,
                "policy {k}: {diff:e} against {scale:e}"
            );
        }
        // some solves were Woodbury updates (fewer factorisations than solves, more than one),
        // and the updates after the last factorisation were never applied to `A`
        assert!(
            d.factorisations > 1 && d.factorisations < ps.len(),
            "{} factorisations",
            d.factorisations
        );
        assert!(!d.pending.is_empty());
        assert_eq!(d.policy(), ps.last().unwrap().as_slice());
    }
}
