//! LSTDQ in the space of the distinct next states: an `N' x N'` system instead of `m x m`.
//!
//! Group the samples by their next state: with `u_{s'} = sum_{j: s'_j = s'} phi_j` (the columns
//! of `Y`, `m x N'`) and `phi(s', pi(s'))` (the columns of `Z_pi`), LSTDQ's matrix is
//!
//! ```text
//! M_pi = A_pi + ridge I = P - gamma Y Z_pi^T,    P = Phi^T Phi + ridge I,
//! ```
//!
//! `P` policy-free and block diagonal ([`Gram`]). By the Woodbury identity, with `H = P^{-1} Y`
//! and the capacitance matrix `K_pi = I - gamma Z_pi^T H` (`N' x N'`),
//!
//! ```text
//! M_pi^{-1} b = P^{-1} b + gamma H K_pi^{-1} Z_pi^T P^{-1} b.
//! ```
//!
//! `P`'s factors and `H` depend on the samples' transitions only: they are computed once per
//! LSPI (and shared by the fits on the same transitions). Row `s'` of `K_pi` is `e_{s'}^T - gamma
//! phi(s', pi(s'))^T H`, a function of the greedy action at `s'` alone: a new policy changes
//! the rows of the next states whose greedy action changed, and nothing has to be accumulated
//! (the full solver's dense `A` is updated by outer products of every changed sample). An
//! iteration factorises `K_pi` (LU with partial pivoting), or, while at most
//! [`WOODBURY_MAX_RANK`] of the rows differ from the base's, reuses the base's factors through
//! the Woodbury identity again, now on rows: with `C` the changed rows, `D` their difference
//! from the base's rows (`|C| x N'`), `Z = K_b^{-1} E_C` (columns of `K_b^{-1}`, kept) and `y =
//! K_b^{-1} r`,
//!
//! ```text
//! (K_b + E_C D)^{-1} r = y - Z (I + D Z)^{-1} D y.
//! ```
//!
//! LSPI's default solver takes this path when `N'` is at most
//! [`NEXT_STATE_MAX_FRACTION`](super::NEXT_STATE_MAX_FRACTION) of `m` (on the Garnets with random
//! trajectories the median system has 448 next states for 872 features): a factorisation costs
//! `(N'/m)^3` of the full one. Near `N' = m` it loses, since the rows of every action cost `2 N'^2
//! m` flops to compute (`docs/performance.md`). Its weights are those of the full system up to
//! rounding, not bit for bit; every solution passes the same residual check against the full `A`
//! (from the sparse features), and a solution that fails it, or a singular block of `P` (`ridge =
//! 0`), sends LSPI to the full system.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use faer::linalg::matmul::matmul;
use faer::prelude::Solve;
use faer::{Accum, ColMut, Mat, Par};

use super::check_solution;
use super::gram::Gram;
use super::lstdq::{System, Transitions};
use super::woodbury::{Lu, WOODBURY_MAX_RANK, row_norm};
use crate::baselines::features::sparse_dots_into;

/// The policy-free part: `P`'s factors, `H = P^{-1} Y`, and the rows of `K` at every action.
struct Basis {
    gram: Gram,
    /// `H = P^{-1} Y`, `m x N'`.
    h: Mat<f64>,
    /// `I - gamma Z_a^T H` for each action `a` (row `s'`: the row of `K` when the greedy action
    /// at `s'` is `a`), when they fit in [`MAX_ROWS_ENTRIES`]; else each row is computed when a
    /// factorisation or a Woodbury solve needs it.
    rows: Option<Vec<Mat<f64>>>,
}

/// The rows of `K` at every action are kept while they have at most this many entries (256 MiB).
const MAX_ROWS_ENTRIES: usize = 1 << 25;

/// The base: the LU factors of `K_b`.
struct Base {
    lu: Lu,
    /// The greedy action at each next state (slot).
    policy: Vec<usize>,
}

/// The next-state system of one LSPI solve, across its iterations.
#[derive(Clone)]
pub(super) struct NextState {
    basis: Arc<Basis>,
    base: Option<Arc<Base>>,
    pub(super) num_actions: usize,
    pub(super) gamma: f64,
    /// `P^{-1} b` (empty until the first solve).
    pb: Vec<f64>,
    /// `K_b^{-1} e_{s'}` for the rows (slots) that have been in `C` since the base.
    z: HashMap<usize, Vec<f64>>,
    /// Factorisations of `K` done.
    pub(super) factorisations: usize,
}

impl NextState {
    /// The system of `sys`'s transitions, or `None` when a block of `P` is not positive
    /// definite.
    pub(super) fn new(
        sys: &Transitions,
        ridge: f64,
        num_actions: usize,
        gamma: f64,
    ) -> Option<Self> {
        let gram = Gram::new(sys, ridge)?;
        // the columns u_{s'} of Y, sparse (sorted, merged), then H = P^{-1} Y
        let mut acc = vec![0.0; sys.m];
        let mut seen = Vec::new();
        let cols: Vec<Vec<(usize, f64)>> = sys
            .members
            .iter()
            .map(|members| {
                for &j in members {
                    for &(p, v) in &sys.phi[j] {
                        if acc[p] == 0.0 {
                            seen.push(p);
                        }
                        acc[p] += v;
                    }
                }
                seen.sort_unstable();
                seen.dedup();
                let col = seen.iter().map(|&p| (p, acc[p])).collect();
                for &p in &seen {
                    acc[p] = 0.0;
                }
                seen.clear();
                col
            })
            .collect();
        let h = gram.solve_sparse_columns(sys.m, &cols);
        let mut ns = NextState {
            basis: Arc::new(Basis {
                gram,
                h,
                rows: None,
            }),
            base: None,
            num_actions,
            gamma,
            pb: Vec::new(),
            z: HashMap::new(),
            factorisations: 0,
        };
        let n1 = sys.num_slots;
        if num_actions.saturating_mul(n1).saturating_mul(n1) <= MAX_ROWS_ENTRIES {
            let all: Vec<usize> = (0..n1).collect();
            let rows = (0..num_actions)
                .map(|a| ns.dense_rows(sys, &all, |_| a))
                .collect();
            Arc::get_mut(&mut ns.basis)
                .expect("the basis is not shared yet")
                .rows = Some(rows);
        }
        Some(ns)
    }

    /// The system's rows `N'`.
    pub(super) fn rows_count(&self) -> usize {
        self.basis.h.ncols()
    }

    /// The greedy action at each next state of the per-sample `policy`.
    fn slot_policy(sys: &System, policy: &[usize]) -> Vec<usize> {
        sys.members.iter().map(|m| policy[m[0]]).collect()
    }

    /// Rows `slots` of `K` with the greedy action `action(s')` at each: `e_{s'}^T - gamma
    /// phi(s', a)^T H`, copied from the rows kept for every action, or computed
    /// ([`dense_rows`](Self::dense_rows)) when they are not kept.
    fn rows(
        &self,
        sys: &Transitions,
        slots: &[usize],
        action: impl Fn(usize) -> usize,
    ) -> Mat<f64> {
        let Some(g) = &self.basis.rows else {
            return self.dense_rows(sys, slots, action);
        };
        // the positions of each action's rows, then one column of each kept matrix at a time
        let mut by_action: Vec<Vec<(usize, usize)>> = vec![Vec::new(); self.num_actions];
        for (i, &k) in slots.iter().enumerate() {
            by_action[action(k)].push((i, k));
        }
        let mut out = Mat::<f64>::zeros(slots.len(), sys.num_slots);
        for c in 0..sys.num_slots {
            let dst = out.col_as_slice_mut(c);
            for (rows, ga) in by_action.iter().zip(g) {
                let src = ga.col_as_slice(c);
                for &(i, k) in rows {
                    dst[i] = src[k];
                }
            }
        }
        out
    }

    /// [`rows`](Self::rows), computed: the rows of one action as one dense product over the
    /// range of their supports (the features of one action are contiguous in the Gaussian
    /// dictionaries).
    fn dense_rows(
        &self,
        sys: &Transitions,
        slots: &[usize],
        action: impl Fn(usize) -> usize,
    ) -> Mat<f64> {
        let n1 = sys.num_slots;
        let h = &self.basis.h;
        let mut out = Mat::<f64>::zeros(slots.len(), n1);
        let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, &k) in slots.iter().enumerate() {
            groups.entry(action(k)).or_default().push(i);
        }
        for (a, rows) in groups {
            let phi = |i: usize| sys.next[slots[i] * self.num_actions + a].as_slice();
            let lo = rows
                .iter()
                .filter_map(|&i| phi(i).first())
                .map(|e| e.0)
                .min();
            let hi = rows
                .iter()
                .filter_map(|&i| phi(i).last())
                .map(|e| e.0)
                .max();
            let (Some(lo), Some(hi)) = (lo, hi) else {
                continue;
            };
            let width = hi - lo + 1;
            let mut x = Mat::<f64>::zeros(rows.len(), width);
            for (r, &i) in rows.iter().enumerate() {
                for &(p, v) in phi(i) {
                    x[(r, p - lo)] = v;
                }
            }
            let mut t = Mat::<f64>::zeros(rows.len(), n1);
            matmul(
                t.as_mut(),
                Accum::Replace,
                x.as_ref(),
                h.subrows(lo, width),
                -self.gamma,
                Par::Seq,
            );
            for c in 0..n1 {
                let src = t.col_as_slice(c);
                let dst = out.col_as_slice_mut(c);
                for (&i, &v) in rows.iter().zip(src) {
                    dst[i] = v;
                }
            }
        }
        for (i, &k) in slots.iter().enumerate() {
            out[(i, k)] += 1.0;
        }
        out
    }

    /// Factorise `K` at the greedy actions `policy` (per slot) as the new base.
    fn factorise(&mut self, sys: &System, policy: Vec<usize>) {
        let all: Vec<usize> = (0..sys.num_slots).collect();
        let k = self.rows(sys, &all, |s| policy[s]);
        self.base = Some(Arc::new(Base {
            lu: Lu::factored(k),
            policy,
        }));
        self.z.clear();
        self.factorisations += 1;
    }

    /// `M_pi^{-1} b` from the base's factors, through the Woodbury identity on the rows whose
    /// action differs from the base's; `None` if a value is not finite.
    fn solution(&mut self, sys: &System, policy: &[usize]) -> Option<Vec<f64>> {
        let base = Arc::clone(self.base.as_ref()?);
        let n1 = sys.num_slots;
        if self.pb.is_empty() {
            self.pb = sys.b.clone();
            self.basis.gram.solve_in_place(&mut self.pb);
        }
        // r = Z_pi^T P^{-1} b
        let mut y = vec![0.0; n1];
        let na = self.num_actions;
        sparse_dots_into(|k| &sys.next[k * na + policy[k]], &self.pb, &mut y);
        base.lu.solve(ColMut::from_slice_mut(&mut y).as_mat_mut());
        let changed: Vec<usize> = (0..n1).filter(|&k| policy[k] != base.policy[k]).collect();
        let x = if changed.is_empty() {
            y
        } else {
            let fresh: Vec<usize> = changed
                .iter()
                .copied()
                .filter(|k| !self.z.contains_key(k))
                .collect();
            if !fresh.is_empty() {
                let mut cols = Mat::<f64>::zeros(n1, fresh.len());
                for (c, &k) in fresh.iter().enumerate() {
                    cols[(k, c)] = 1.0;
                }
                base.lu.solve(cols.as_mut());
                for (c, &k) in fresh.iter().enumerate() {
                    self.z.insert(k, cols.col_as_slice(c).to_vec());
                }
            }
            let r = changed.len();
            let d = self.rows(sys, &changed, |k| policy[k])
                - self.rows(sys, &changed, |k| base.policy[k]);
            let mut z = Mat::<f64>::zeros(n1, r);
            for (c, &k) in changed.iter().enumerate() {
                z.col_as_slice_mut(c).copy_from_slice(&self.z[&k]);
            }
            let mut s = Mat::<f64>::identity(r, r);
            matmul(
                s.as_mut(),
                Accum::Add,
                d.as_ref(),
                z.as_ref(),
                1.0,
                Par::Seq,
            );
            let yv = faer::ColRef::from_slice(&y).as_mat();
            let mut t = Mat::<f64>::zeros(r, 1);
            matmul(t.as_mut(), Accum::Replace, d.as_ref(), yv, 1.0, Par::Seq);
            let u = s.partial_piv_lu().solve(&t);
            let mut x = Mat::<f64>::from_fn(n1, 1, |i, _| y[i]);
            matmul(
                x.as_mut(),
                Accum::Add,
                z.as_ref(),
                u.as_ref(),
                -1.0,
                Par::Seq,
            );
            (0..n1).map(|i| x[(i, 0)]).collect()
        };
        // w = P^{-1} b + gamma H x
        let mut w = Mat::<f64>::from_fn(sys.m, 1, |i, _| self.pb[i]);
        matmul(
            w.as_mut(),
            Accum::Add,
            self.basis.h.as_ref(),
            faer::ColRef::from_slice(&x).as_mat(),
            self.gamma,
            Par::Seq,
        );
        let w: Vec<f64> = (0..sys.m).map(|i| w[(i, 0)]).collect();
        w.iter().all(|v| v.is_finite()).then_some(w)
    }

    /// `true` when `w` passes the residual check against the full `A` at the per-sample
    /// `policy` ([`check_solution`]; the row norm, rarely read, from `A` assembled afresh).
    fn accurate(&self, sys: &System, policy: &[usize], w: &[f64], ridge: f64) -> bool {
        let residual = sys.residual(policy, self.num_actions, self.gamma, ridge, w);
        let norm = || {
            let mut a = Mat::<f64>::zeros(sys.m, sys.m);
            let none = vec![usize::MAX; policy.len()];
            sys.update_dense(&mut a, &none, policy, self.num_actions, self.gamma);
            row_norm(&a, ridge)
        };
        check_solution(w, &sys.b, residual, norm, 0).is_ok()
    }

    /// Solve `(A + ridge I) w = b` for `A` at the per-sample `policy`; `None` when the solution
    /// fails the residual check even from a fresh factorisation (the caller then solves the
    /// full system).
    pub(super) fn solve(&mut self, sys: &System, policy: &[usize], ridge: f64) -> Option<Vec<f64>> {
        let slots = Self::slot_policy(sys, policy);
        if let Some(base) = &self.base {
            let changed = (0..sys.num_slots)
                .filter(|&k| slots[k] != base.policy[k])
                .count();
            if (changed as f64) <= WOODBURY_MAX_RANK * sys.num_slots as f64
                && let Some(w) = self.solution(sys, &slots)
                && self.accurate(sys, policy, &w, ridge)
            {
                return Some(w);
            }
        }
        self.factorise(sys, slots.clone());
        self.solution(sys, &slots)
            .filter(|w| self.accurate(sys, policy, w, ridge))
    }

    /// `true` when this system was factorised, once, at the per-sample `policy` (what a shared
    /// first iteration must be).
    pub(super) fn at_base(&self, sys: &System, policy: &[usize]) -> bool {
        self.factorisations == 1
            && self
                .base
                .as_ref()
                .is_some_and(|b| b.policy == Self::slot_policy(sys, policy))
    }

    /// A copy for another right-hand side: the basis and the base's factors (shared), without
    /// `P^{-1} b` and the Woodbury columns.
    pub(super) fn resumed(&self) -> Self {
        NextState {
            pb: Vec::new(),
            z: HashMap::new(),
            ..self.clone()
        }
    }

    /// The checked solution at the base for the system's own `b`; `None` as in
    /// [`solve`](Self::solve).
    pub(super) fn solve_at_base(
        &mut self,
        sys: &System,
        policy: &[usize],
        ridge: f64,
    ) -> Option<Vec<f64>> {
        self.solution(sys, &Self::slot_policy(sys, policy))
            .filter(|w| self.accurate(sys, policy, w, ridge))
    }
}

#[cfg(test)]
mod tests {
    use faer::Mat;
    use faer::prelude::Solve;

    use super::*;
    use crate::baselines::lspi::direct::Direct;
    use crate::baselines::lspi::test_problem::{
        NUM_ACTIONS, dense_m, duplicate_first_centre, policies, problem, problem_reaching,
    };
    use crate::baselines::lspi::{LinearSolver, Lspi};

    const GAMMA: f64 = 0.95;
    const RIDGE: f64 = 0.1;

    /// The random problem with its next states among the first 60 states: 60 rows against
    /// about 180 features.
    fn system(seed: u64) -> System {
        let (x, phi, samples) = problem_reaching(seed, 60);
        let sys =
            System::assemble(&Lspi::default(), &phi, x.view(), NUM_ACTIONS, &samples).unwrap();
        assert!(2 * sys.num_slots < sys.m, "{} {}", sys.num_slots, sys.m);
        sys
    }

    fn direct(sys: &System, policy: &[usize]) -> Vec<f64> {
        let m = dense_m(sys, policy, RIDGE, GAMMA);
        let rhs = Mat::from_fn(sys.m, 1, |i, _| sys.b[i]);
        let x = m.partial_piv_lu().solve(&rhs);
        (0..sys.m).map(|i| x[(i, 0)]).collect()
    }

    fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
        v.into_iter().fold(0.0f64, |a, x| a.max(x.abs()))
    }

    #[test]
    fn solves_along_policies_match_direct_lus_of_the_full_matrix() {
        for (with_rows, seed) in [(true, 21), (false, 22)] {
            let sys = system(seed);
            let ps = policies(&sys, 10, seed + 100);
            let mut ns = NextState::new(&sys, RIDGE, NUM_ACTIONS, GAMMA).unwrap();
            assert!(ns.basis.rows.is_some());
            if !with_rows {
                // the rows computed on demand, as for systems too large to keep them
                Arc::get_mut(&mut ns.basis).unwrap().rows = None;
            }
            for (k, p) in ps.iter().enumerate() {
                let w = ns.solve(&sys, p, RIDGE).unwrap();
                let d = direct(&sys, p);
                let scale = max_abs(d.iter().copied());
                let diff = max_abs(w.iter().zip(&d).map(|(a, b)| a - b));
                assert!(
                    diff <= 1e-10 * scale,
                    "policy {k}: {diff:e} against {scale:e}"
                );
            }
            // some solves reused the base through the Woodbury identity on rows, and the base
            // was refactorised when too many rows had changed
            assert!(
                ns.factorisations > 1 && ns.factorisations < ps.len(),
                "{} factorisations",
                ns.factorisations
            );
        }
    }

    #[test]
    fn the_rows_of_k_kept_are_the_rows_computed() {
        let sys = system(23);
        let ns = NextState::new(&sys, RIDGE, NUM_ACTIONS, GAMMA).unwrap();
        let slots: Vec<usize> = (0..sys.num_slots).rev().step_by(3).collect();
        let action = |k: usize| (k * 7) % NUM_ACTIONS;
        let kept = ns.rows(&sys, &slots, action);
        let computed = ns.dense_rows(&sys, &slots, action);
        assert_eq!(kept, computed);
        // against the definition: e_{s'} - gamma phi(s', a)^T P^{-1} u, with P^{-1} u from the
        // full Gram matrix
        let m = sys.m;
        let mut p = Mat::<f64>::identity(m, m) * RIDGE;
        for phi in &sys.phi {
            for &(i, vi) in phi {
                for &(j, vj) in phi {
                    p[(i, j)] += vi * vj;
                }
            }
        }
        let mut y = Mat::<f64>::zeros(m, sys.num_slots);
        for (k, members) in sys.members.iter().enumerate() {
            for &j in members {
                for &(i, v) in &sys.phi[j] {
                    y[(i, k)] += v;
                }
            }
        }
        let h = p.partial_piv_lu().solve(&y);
        for (r, &k) in slots.iter().enumerate() {
            for c in 0..sys.num_slots {
                let dot: f64 = sys.next[k * NUM_ACTIONS + action(k)]
                    .iter()
                    .map(|&(i, v)| v * h[(i, c)])
                    .sum();
                let want = if c == k { 1.0 } else { 0.0 } - GAMMA * dot;
                assert!((kept[(r, c)] - want).abs() <= 1e-12, "{r} {c}");
            }
        }
    }

    #[test]
    fn lspi_on_few_next_states_matches_the_full_solver() {
        let (x, phi, samples) = problem_reaching(24, 60);
        let solve = |solver| {
            Lspi {
                solver,
                ..Lspi::default()
            }
            .solve(&phi, x.view(), NUM_ACTIONS, 0.99, &samples)
            .unwrap()
        };
        let (auto, full) = (solve(LinearSolver::Auto), solve(LinearSolver::Dense));
        assert_eq!(auto.iterations, full.iterations);
        assert_eq!(auto.converged, full.converged);
        let scale = max_abs(full.weights.iter().copied());
        let diff = max_abs(auto.weights.iter().zip(&full.weights).map(|(a, b)| a - b));
        assert!(diff <= 1e-9 * scale, "{diff:e} against {scale:e}");
        assert!(auto.iterations > 2, "{}", auto.iterations);
    }

    #[test]
    fn the_full_system_when_next_states_are_many_or_p_is_singular() {
        // more next states than features: the full system
        let (x, phi, samples) = problem(25);
        let sys =
            System::assemble(&Lspi::default(), &phi, x.view(), NUM_ACTIONS, &samples).unwrap();
        assert!(sys.num_slots > sys.m);
        let d = Direct::new(&sys, NUM_ACTIONS, GAMMA, RIDGE, true, true);
        assert!(matches!(d, Direct::Full(_)));
        // few next states, but ridge 0 and a centre given twice: P is singular
        let (x, mut phi, samples) = problem_reaching(26, 60);
        duplicate_first_centre(&mut phi);
        let lspi = Lspi {
            ridge: 0.0,
            ..Lspi::default()
        };
        let sys = System::assemble(&lspi, &phi, x.view(), NUM_ACTIONS, &samples).unwrap();
        assert!(sys.num_slots < sys.m);
        assert!(NextState::new(&sys, 0.0, NUM_ACTIONS, GAMMA).is_none());
        let d = Direct::new(&sys, NUM_ACTIONS, GAMMA, 0.0, true, true);
        assert!(matches!(d, Direct::Full(_)));
        let d = Direct::new(&sys, NUM_ACTIONS, GAMMA, RIDGE, true, true);
        assert!(matches!(d, Direct::NextState(_)));
        // and not for one-hot features (`by_next_state` false) or another solver
        let d = Direct::new(&sys, NUM_ACTIONS, GAMMA, RIDGE, false, true);
        assert!(matches!(d, Direct::Full(_)));
        let d = Direct::new(&sys, NUM_ACTIONS, GAMMA, RIDGE, true, false);
        assert!(matches!(d, Direct::Full(_)));
    }
}
