//! LSTDQ by GMRES, preconditioned by the policy-free part of the matrix.
//!
//! With `Phi` the samples' features (`n x m`, row `j` = `phi(s_j, a_j)`) and `Phi'_pi` their
//! next states' features under the greedy policy,
//!
//! ```text
//! M = A + ridge I = (C + ridge I) - gamma Phi^T Phi'_pi,    C = Phi^T Phi.
//! ```
//!
//! `P = C + ridge I` does not depend on the policy, and is block diagonal ([`Gram`], factorised
//! once per LSPI solve by Cholesky, block by block). Each LSTDQ system is then solved by restarted GMRES on `M P^{-1}` (right
//! preconditioning, so GMRES's residual is the true one), warm-started from the previous
//! iteration's weights, with `M` applied through the sparse features (`Phi^T (Phi x - gamma
//! Phi'_pi x) + ridge x`, about `6 n k` flops for `k` non-zeros per feature vector) instead of a
//! dense `m x m` matrix.
//!
//! A solve is accepted when its true residual, recomputed from the sparse features, is at most
//! [`KRYLOV_TOLERANCE`] of the scale `N ||w||_inf + ||b||_inf`, `N >= ||M||_inf` a bound computed
//! from the features' absolute values: far tighter than the direct solver's check
//! ([`RESIDUAL_TOLERANCE`](super::RESIDUAL_TOLERANCE)), so that the weights agree with a dense LU
//! to about the LU's own rounding. A solve that does not reach it within
//! [`KRYLOV_MAX_ITERATIONS`] products (or a block that is not positive definite, `ridge = 0`) is
//! not an answer: the caller falls back to the dense LU.

use super::gram::Gram;
use super::lstdq::System;
use crate::baselines::features::sparse_dot;
use crate::solve::gmres::{Workspace, gmres};

/// Relative residual a Krylov solve must reach (see the module docs).
pub const KRYLOV_TOLERANCE: f64 = 1e-13;
/// Matrix-vector products allowed per LSTDQ solve before falling back to the dense LU.
pub const KRYLOV_MAX_ITERATIONS: usize = 600;
/// GMRES restart length.
const RESTART: usize = 120;
/// GMRES rounds (each from the last one's solution, with the tolerance recomputed from the new
/// `||w||_inf`) before giving up.
const ROUNDS: usize = 4;

/// The preconditioner and the sparse features of one LSPI solve.
pub(super) struct Krylov {
    /// `P = C + ridge I`, factorised block by block.
    gram: Gram,
    ridge: f64,
    gamma: f64,
    /// GMRES's buffers, kept across the LSPI iterations.
    workspace: Workspace,
    /// Scratch of length `n` and `m`.
    t: Vec<f64>,
    z: Vec<f64>,
    /// Products used by the solves so far.
    pub(super) iterations: usize,
    /// The cap on products per solve.
    pub(super) max_iterations: usize,
}

impl Krylov {
    /// The preconditioner of `sys`, or `None` when a block of `C + ridge I` is not positive
    /// definite.
    pub(super) fn new(sys: &System, ridge: f64, gamma: f64, max_iterations: usize) -> Option<Self> {
        let gram = Gram::new(sys, ridge)?;
        Some(Krylov {
            gram,
            ridge,
            gamma,
            workspace: Workspace::default(),
            t: vec![0.0; sys.phi.len()],
            z: vec![0.0; sys.m],
            iterations: 0,
            max_iterations,
        })
    }

    /// Solve `M w = b` for the greedy next actions `policy`, from the guess `w`. `None` when the
    /// tolerance was not reached within the cap (`w` is then unspecified).
    pub(super) fn solve(
        &mut self,
        sys: &System,
        policy: &[usize],
        num_actions: usize,
        w: &mut [f64],
    ) -> Option<f64> {
        let m = sys.m;
        let (ridge, gamma) = (self.ridge, self.gamma);
        let next: Vec<&[(usize, f64)]> = (0..sys.phi.len())
            .map(|j| sys.next[sys.slots[j] * num_actions + policy[j]].as_slice())
            .collect();
        // N >= ||M||_inf: max_p sum_j |phi_jp| (||phi_j||_1 + gamma ||phi'_j||_1) + ridge
        let mut bound = vec![ridge; m];
        for (phi, nx) in sys.phi.iter().zip(&next) {
            let l1 = |v: &[(usize, f64)]| v.iter().map(|e| e.1.abs()).sum::<f64>();
            let row = l1(phi) + gamma * l1(nx);
            for &(p, v) in phi {
                bound[p] += v.abs() * row;
            }
        }
        let norm = bound.iter().fold(0.0f64, |a, &b| a.max(b));
        let bmax = sys.b.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut t = std::mem::take(&mut self.t);
        // out = M x
        let apply = |x: &[f64], out: &mut [f64], t: &mut [f64]| {
            for ((tj, phi), nx) in t.iter_mut().zip(&sys.phi).zip(&next) {
                *tj = sparse_dot(phi, x) - gamma * sparse_dot(nx, x);
            }
            for (o, xi) in out.iter_mut().zip(x) {
                *o = ridge * xi;
            }
            for (phi, &tj) in sys.phi.iter().zip(t.iter()) {
                for &(p, v) in phi {
                    out[p] += v * tj;
                }
            }
        };
        // y = P w: the guess in preconditioned coordinates
        let mut y = vec![0.0; m];
        {
            for (tj, phi) in t.iter_mut().zip(&sys.phi) {
                *tj = sparse_dot(phi, w);
            }
            for (yi, wi) in y.iter_mut().zip(w.iter()) {
                *yi = ridge * wi;
            }
            for (phi, &tj) in sys.phi.iter().zip(t.iter()) {
                for &(p, v) in phi {
                    y[p] += v * tj;
                }
            }
        }
        let mut used = 0;
        let mut result = None;
        let mut z = std::mem::take(&mut self.z);
        let mut workspace = std::mem::take(&mut self.workspace);
        let gram = &self.gram;
        let precondition = |x: &mut [f64]| gram.solve_in_place(x);
        for _ in 0..ROUNDS {
            let wmax = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let tol = KRYLOV_TOLERANCE * (norm * wmax + bmax);
            if used >= self.max_iterations {
                break;
            }
            let t_cell = std::cell::RefCell::new(&mut t);
            let z_cell = std::cell::RefCell::new(&mut z);
            let report = gmres(
                |v: &[f64], out: &mut [f64]| {
                    let mut z = z_cell.borrow_mut();
                    z.copy_from_slice(v);
                    precondition(&mut z);
                    apply(&z, out, &mut t_cell.borrow_mut());
                },
                &sys.b,
                &mut y,
                tol,
                RESTART,
                self.max_iterations - used,
                &mut workspace,
            );
            used += report.iterations;
            w.copy_from_slice(&y);
            precondition(w);
            if !w.iter().all(|v| v.is_finite()) {
                break;
            }
            // the true residual of w itself
            apply(w, &mut z, &mut t);
            let residual = z
                .iter()
                .zip(&sys.b)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f64, f64::max);
            let wmax = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if residual <= KRYLOV_TOLERANCE * (norm * wmax + bmax) {
                result = Some(residual);
                break;
            }
            if !report.converged && report.iterations == 0 {
                break;
            }
        }
        self.iterations += used;
        self.workspace = workspace;
        self.t = t;
        self.z = z;
        result
    }
}

#[cfg(test)]
mod tests {
    use faer::Mat;
    use faer::prelude::Solve;
    use rand::Rng;

    use super::*;
    use crate::baselines::lspi::test_problem::{
        NUM_ACTIONS, dense_m, duplicate_first_centre, problem,
    };
    use crate::baselines::lspi::{LinearSolver, Lspi};
    use crate::rng::seeded;

    #[test]
    fn gmres_matches_a_dense_lu_on_a_random_system() {
        let (x, phi, samples) = problem(3);
        let lspi = Lspi::default();
        let sys = System::assemble(&lspi, &phi, x.view(), NUM_ACTIONS, &samples).unwrap();
        assert!(sys.m > 150, "{}", sys.m);
        let mut rng = seeded(5);
        for gamma in [0.9, 0.99] {
            let policy: Vec<usize> = (0..samples.len())
                .map(|_| rng.random_range(0..NUM_ACTIONS))
                .collect();
            let mut k = Krylov::new(&sys, lspi.ridge, gamma, KRYLOV_MAX_ITERATIONS).unwrap();
            // several blocks (one per action at least): the preconditioner is not M itself
            assert!(k.gram.blocks.len() >= NUM_ACTIONS, "{:?}", k.gram.blocks);
            let mut w = vec![0.0; sys.m];
            let residual = k.solve(&sys, &policy, NUM_ACTIONS, &mut w).unwrap();
            let m = dense_m(&sys, &policy, lspi.ridge, gamma);
            let rhs = Mat::from_fn(sys.m, 1, |i, _| sys.b[i]);
            let direct = m.partial_piv_lu().solve(&rhs);
            let scale = (0..sys.m).fold(0.0f64, |a, i| a.max(direct[(i, 0)].abs()));
            let diff = (0..sys.m).fold(0.0f64, |a, i| a.max((w[i] - direct[(i, 0)]).abs()));
            assert!(
                diff <= 1e-9 * scale,
                "gamma {gamma}: {diff:e} against {scale:e}"
            );
            // the residual it reports is the true one, within its tolerance
            let mw = &m * faer::ColRef::from_slice(&w);
            let true_res = (0..sys.m).fold(0.0f64, |a, i| a.max((mw[i] - sys.b[i]).abs()));
            assert!(
                (true_res - residual).abs() <= 1e-12 * scale.max(1.0),
                "{true_res:e} {residual:e}"
            );
            assert!(k.iterations > 1 && k.iterations < KRYLOV_MAX_ITERATIONS);
        }
    }

    #[test]
    fn a_solve_that_does_not_converge_is_not_an_answer() {
        let (x, phi, samples) = problem(4);
        let lspi = Lspi::default();
        let sys = System::assemble(&lspi, &phi, x.view(), NUM_ACTIONS, &samples).unwrap();
        let policy = vec![1; samples.len()];
        let mut k = Krylov::new(&sys, lspi.ridge, 0.99, 2).unwrap();
        let mut w = vec![0.0; sys.m];
        assert!(k.solve(&sys, &policy, NUM_ACTIONS, &mut w).is_none());
        // LSPI falls back to the dense LU: with a cap of 2 products, the Krylov solver's LSPI is
        // the dense solver's, bit for bit
        let krylov = Lspi {
            solver: LinearSolver::Krylov,
            ..Lspi::default()
        };
        let dense = Lspi {
            solver: LinearSolver::Dense,
            ..Lspi::default()
        };
        let capped = krylov
            .solve_capped(&phi, x.view(), NUM_ACTIONS, 0.99, &samples, 2, None)
            .unwrap();
        let direct = dense
            .solve(&phi, x.view(), NUM_ACTIONS, 0.99, &samples)
            .unwrap();
        assert_eq!(capped.weights, direct.weights);
        assert_eq!(capped.factorisations, direct.factorisations);
        assert!(direct.factorisations >= 1);
        assert!(capped.krylov_iterations >= 1 && direct.krylov_iterations == 0);
        // without the cap, the same policy iteration by GMRES alone: the same greedy actions
        // and weights within the LU's rounding
        let free = krylov
            .solve(&phi, x.view(), NUM_ACTIONS, 0.99, &samples)
            .unwrap();
        assert_eq!(free.factorisations, 0);
        assert_eq!(free.iterations, direct.iterations);
        let scale = direct.weights.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for (a, b) in free.weights.iter().zip(&direct.weights) {
            assert!((a - b).abs() <= 1e-9 * scale, "{a} {b}");
        }
    }

    #[test]
    fn a_singular_block_is_refused() {
        // ridge 0 and a centre of action 0 given twice: two equal columns in C's first block
        let (x, mut phi, samples) = problem(6);
        duplicate_first_centre(&mut phi);
        let lspi = Lspi {
            ridge: 0.0,
            ..Lspi::default()
        };
        let sys = System::assemble(&lspi, &phi, x.view(), NUM_ACTIONS, &samples).unwrap();
        assert!(Krylov::new(&sys, 0.0, 0.99, KRYLOV_MAX_ITERATIONS).is_none());
        // with a ridge, the same blocks are positive definite
        assert!(Krylov::new(&sys, 0.1, 0.99, KRYLOV_MAX_ITERATIONS).is_some());
    }
}
