//! `P = Phi^T Phi + ridge I`, the policy-free part of LSTDQ's matrix, block diagonal and
//! factorised by Cholesky: the preconditioner of the GMRES solves and the base of the
//! next-state solves.
//!
//! Each `phi(s_j, a_j)` has its support inside one block of contiguous active indices (the
//! features of action `a_j`, for the Gaussian dictionaries, which are numbered action by action).
//! The blocks are found from the samples' supports (overlapping index ranges merged).

use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Llt;
use faer::prelude::Solve;
use faer::{Accum, ColMut, Mat, Par, Side};

use super::lstdq::Transitions;

/// A block of `P` with a squared Cholesky pivot below this fraction of its largest diagonal
/// entry counts as singular.
const SINGULAR_PIVOT: f64 = 1e-13;

/// The blocks of `P = Phi^T Phi + ridge I` and their Cholesky factors.
pub(super) struct Gram {
    /// `(start, end)` of each diagonal block, in active indices.
    pub(super) blocks: Vec<(usize, usize)>,
    /// The Cholesky factors of the blocks.
    factors: Vec<Llt<f64>>,
}

impl Gram {
    /// `P` of `sys`, or `None` when a block is not positive definite (`ridge = 0` and a
    /// feature that is a combination of others on the samples).
    pub(super) fn new(sys: &Transitions, ridge: f64) -> Option<Self> {
        let m = sys.m;
        // each sample's support [first, last], merged into disjoint ranges
        let mut reach: Vec<usize> = (0..m).collect();
        for phi in &sys.phi {
            if let (Some(first), Some(last)) = (phi.first(), phi.last()) {
                reach[first.0] = reach[first.0].max(last.0);
            }
        }
        let mut blocks = Vec::new();
        let mut start = 0;
        let mut end = 0;
        for (i, &r) in reach.iter().enumerate() {
            end = end.max(r);
            if i == end {
                blocks.push((start, end + 1));
                start = i + 1;
            }
        }
        let mut block_of = vec![0; m];
        for (k, &(s, e)) in blocks.iter().enumerate() {
            block_of[s..e].iter_mut().for_each(|b| *b = k);
        }
        // the samples of each block, as the rows of a dense matrix X_k: P_k = ridge I + X_k^T X_k
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); blocks.len()];
        for (j, phi) in sys.phi.iter().enumerate() {
            if let Some(&(first, _)) = phi.first() {
                members[block_of[first]].push(j);
            }
        }
        let grams: Vec<Mat<f64>> = blocks
            .iter()
            .zip(&members)
            .map(|(&(s, e), rows)| {
                let mut x = Mat::<f64>::zeros(rows.len(), e - s);
                for (r, &j) in rows.iter().enumerate() {
                    for &(p, v) in &sys.phi[j] {
                        x[(r, p - s)] = v;
                    }
                }
                let mut g =
                    Mat::<f64>::from_fn(e - s, e - s, |i, j| if i == j { ridge } else { 0.0 });
                matmul(
                    g.as_mut(),
                    Accum::Add,
                    x.transpose(),
                    x.as_ref(),
                    1.0,
                    Par::Seq,
                );
                g
            })
            .collect();
        let mut factors = Vec::with_capacity(blocks.len());
        for g in &grams {
            let f = g.llt(Side::Lower).ok()?;
            // numerically singular (a pivot at rounding level)
            let l = f.L();
            let top = (0..g.nrows()).fold(0.0f64, |a, i| a.max(g[(i, i)]));
            if (0..g.nrows()).any(|i| l[(i, i)] * l[(i, i)] <= SINGULAR_PIVOT * top) {
                return None;
            }
            factors.push(f);
        }
        Some(Gram { blocks, factors })
    }

    /// `x <- P^{-1} x`, block by block.
    pub(super) fn solve_in_place(&self, x: &mut [f64]) {
        for (&(s, e), f) in self.blocks.iter().zip(&self.factors) {
            f.solve_in_place(ColMut::from_slice_mut(&mut x[s..e]).as_mat_mut());
        }
    }

    /// `P^{-1} Y` for the sparse columns `cols` of `Y` (`m x cols.len()`, dense): each block
    /// solves only the columns with entries in its rows.
    pub(super) fn solve_sparse_columns(&self, m: usize, cols: &[Vec<(usize, f64)>]) -> Mat<f64> {
        let mut out = Mat::<f64>::zeros(m, cols.len());
        let mut block_of = vec![0; m];
        for (k, &(s, e)) in self.blocks.iter().enumerate() {
            block_of[s..e].iter_mut().for_each(|b| *b = k);
        }
        // the columns of each block
        let mut of_block: Vec<Vec<usize>> = vec![Vec::new(); self.blocks.len()];
        for (c, col) in cols.iter().enumerate() {
            let mut last = usize::MAX;
            for &(p, _) in col {
                let k = block_of[p];
                if k != last && of_block[k].last() != Some(&c) {
                    of_block[k].push(c);
                }
                last = k;
            }
        }
        for ((&(s, e), f), these) in self.blocks.iter().zip(&self.factors).zip(&of_block) {
            if these.is_empty() {
                continue;
            }
            let mut y = Mat::<f64>::zeros(e - s, these.len());
            for (r, &c) in these.iter().enumerate() {
                let dst = y.col_as_slice_mut(r);
                for &(p, v) in &cols[c] {
                    if (s..e).contains(&p) {
                        dst[p - s] += v;
                    }
                }
            }
            f.solve_in_place(y.as_mut());
            for (r, &c) in these.iter().enumerate() {
                out.col_as_slice_mut(c)[s..e].copy_from_slice(y.col_as_slice(r));
            }
        }
        out
    }
}
