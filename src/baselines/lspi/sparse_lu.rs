//! LSTDQ by a sparse LU (one-hot features, where `A` stays sparse).

use faer::Col;
use faer::prelude::Solve;
use faer::sparse::{SparseColMat, Triplet};

use super::lstdq::System;
use super::{Lspi, check_solution};
use crate::baselines::BaselineError;
use crate::error::Result;

impl Lspi {
    /// Solve `(A + ridge I) w = b` for the greedy next actions `policy`, assembling `A` afresh.
    pub(super) fn solve_sparse(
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
        check_solution(&w, &sys.b, residual, || row_norm, iteration)?;
        Ok(w)
    }
}
