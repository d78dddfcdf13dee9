//! The LSTDQ system: the sparse feature vectors of the samples and of their next states in
//! active-feature indices, `b`, and the dense `A` brought from one greedy policy to the next by
//! outer products of the samples whose greedy next action changed.

use std::collections::BTreeMap;
use std::sync::Arc;

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use ndarray::ArrayView2;

use super::{Lspi, LspiSolution, Sample};
use crate::baselines::BaselineError;
use crate::baselines::features::{Features, sparse_dots};
use crate::error::Result;

/// The LSTDQ system restricted to the active features, with the sparse feature vectors cached:
/// its [`Transitions`] (read through `Deref`) and `b`.
pub(super) struct System {
    transitions: Arc<Transitions>,
    /// `b = sum_j phi(s_j, a_j) r_j`, in active indices.
    pub(super) b: Vec<f64>,
}

impl std::ops::Deref for System {
    type Target = Transitions;
    fn deref(&self) -> &Transitions {
        &self.transitions
    }
}

/// What the LSTDQ system takes from the samples' transitions `(s, a, s')` and the features, not
/// from the rewards: fits on the same transitions with other rewards (SCIRL's and RE's LSPI on
/// one dataset) share it through a memo.
pub(super) struct Transitions {
    /// Active features.
    pub(super) m: usize,
    /// `phi(s_j, a_j)` in active indices.
    pub(super) phi: Vec<Vec<(usize, f64)>>,
    /// `phi(s', a)` in active indices for each distinct next state `s'`, at
    /// `next[slot * num_actions + a]`.
    pub(super) next: Vec<Vec<(usize, f64)>>,
    /// The slot of each sample's next state.
    pub(super) slots: Vec<usize>,
    /// The number of distinct next states.
    pub(super) num_slots: usize,
    /// The samples of each slot, in order.
    pub(super) members: Vec<Vec<usize>>,
    /// `0, 1, ..., n - 1`.
    pub(super) sample_ids: Vec<usize>,
    /// The action of each sample.
    pub(super) actions: Vec<usize>,
    /// The feature index of each active index, increasing.
    pub(super) active: Vec<usize>,
}

impl System {
    /// The system of `samples` with `features` in one call (the tests'); `ridge` only decides
    /// whether an inactive feature makes `A` singular.
    #[cfg(test)]
    pub(super) fn assemble(
        lspi: &Lspi,
        features: &dyn Features,
        state_features: ArrayView2<'_, f64>,
        num_actions: usize,
        samples: &[Sample],
    ) -> Result<System> {
        let transitions =
            Transitions::assemble(lspi, features, state_features, num_actions, samples)?;
        Ok(System::with_rewards(Arc::new(transitions), samples))
    }

    /// The system of `transitions` (assembled from `samples`, maybe by another fit) with the
    /// rewards of `samples`.
    pub(super) fn with_rewards(transitions: Arc<Transitions>, samples: &[Sample]) -> System {
        let mut b = vec![0.0; transitions.m];
        for (p, s) in transitions.phi.iter().zip(samples) {
            for &(i, v) in p {
                b[i] += v * s.reward;
            }
        }
        System { transitions, b }
    }
}

impl Transitions {
    /// The transitions' part of the system of `samples` with `features`; `ridge` only decides
    /// whether an inactive feature makes `A` singular (an error at `ridge = 0`).
    pub(super) fn assemble(
        lspi: &Lspi,
        features: &dyn Features,
        state_features: ArrayView2<'_, f64>,
        num_actions: usize,
        samples: &[Sample],
    ) -> Result<Transitions> {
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
        if lspi.ridge == 0.0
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
        let phi: Vec<Vec<(usize, f64)>> = phi_full.iter().map(|e| to_local(e)).collect();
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
        let mut members = vec![Vec::new(); slot_of.len()];
        for (j, &k) in slots.iter().enumerate() {
            members[k].push(j);
        }
        Ok(Transitions {
            m,
            phi,
            next,
            slots,
            num_slots: slot_of.len(),
            members,
            sample_ids: (0..samples.len()).collect(),
            actions: samples.iter().map(|s| s.action).collect(),
            active,
        })
    }
}

impl System {
    /// Bring the dense `A` from the policy `old` (`usize::MAX`: not yet assembled) to `new`.
    pub(super) fn update_dense(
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

    /// The residual `||(A + ridge I) w - b||_inf` of a solution `w`, for `A` at `policy` (the
    /// greedy next action of each sample), from the sparse feature vectors: `A w = sum_j phi_j
    /// (phi_j - gamma phi'_j) . w`, `phi'_j = phi(s'_j, pi(s'_j))`. That reads the samples'
    /// vectors (a few hundred entries each) rather than an `m x m` dense `A`.
    pub(super) fn residual(
        &self,
        policy: &[usize],
        num_actions: usize,
        gamma: f64,
        ridge: f64,
        w: &[f64],
    ) -> f64 {
        let mut aw: Vec<f64> = w.iter().map(|&x| ridge * x).collect();
        let next = |j: usize| self.next[self.slots[j] * num_actions + policy[j]].as_slice();
        let mut add = |phi: &[(usize, f64)], s: f64| {
            for &(p, v) in phi {
                aw[p] += s * v;
            }
        };
        // two samples' four sums at a time (the scatters in sample order, as one at a time)
        let mut pairs = self.phi.chunks_exact(2);
        let mut j = 0;
        for pair in &mut pairs {
            let [p0, n0, p1, n1] = sparse_dots([&pair[0], next(j), &pair[1], next(j + 1)], w);
            add(&pair[0], p0 - gamma * n0);
            add(&pair[1], p1 - gamma * n1);
            j += 2;
        }
        if let [phi] = pairs.remainder() {
            let [p, n] = sparse_dots([phi, next(j)], w);
            add(phi, p - gamma * n);
        }
        aw.iter()
            .zip(&self.b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f64, f64::max)
    }

    pub(super) fn solution(
        &self,
        dim: usize,
        w: &[f64],
        iterations: usize,
        converged: bool,
        last_change: f64,
        (factorisations, krylov_iterations, next_states): (usize, usize, Option<usize>),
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
            krylov_iterations,
            next_states,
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
    let sparse = |a: &mut Mat<f64>| {
        for (u, v) in batch {
            add_outer(a, u, v, scale);
        }
    };
    if batch.len() < 4 {
        return sparse(a);
    }
    let rows = union_support(batch.iter().map(|o| o.0), scratch);
    let cols = union_support(batch.iter().map(|o| o.1), scratch);
    let sparse_cost: f64 = batch.iter().map(|o| (o.0.len() * o.1.len()) as f64).sum();
    let dense_cost = (batch.len() * rows.len() * cols.len()) as f64 / DENSE_BATCH_ADVANTAGE;
    if sparse_cost <= dense_cost {
        return sparse(a);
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
    // the rows are often one contiguous range (the features of one action): then each column
    // is added as a slice, the same additions without the indexed stores
    let first = rows.first().copied().unwrap_or(0);
    let contiguous = rows
        .last()
        .is_some_and(|&last| last - first + 1 == rows.len());
    for (k, &q) in cols.iter().enumerate() {
        let dst = a.col_as_slice_mut(q);
        let src = c.col_as_slice(k);
        if contiguous {
            for (d, v) in dst[first..first + rows.len()].iter_mut().zip(src) {
                *d += v;
            }
        } else {
            for (&p, v) in rows.iter().zip(src) {
                dst[p] += v;
            }
        }
    }
}

/// The sorted union of the supports of sparse vectors. `scratch` (`usize::MAX` in every entry,
/// restored on return) marks the indices seen, so the cost is the entries' count plus a sort of
/// the distinct indices only.
fn union_support<'a>(
    vectors: impl Iterator<Item = &'a [(usize, f64)]>,
    scratch: &mut [usize],
) -> Vec<usize> {
    let mut idx = Vec::new();
    for v in vectors {
        for &(i, _) in v {
            if scratch[i] == usize::MAX {
                scratch[i] = 0;
                idx.push(i);
            }
        }
    }
    for &i in &idx {
        scratch[i] = usize::MAX;
    }
    idx.sort_unstable();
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
