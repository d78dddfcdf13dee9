//! Structured classification for IRL (SCIRL): a large-margin classifier on expert feature
//! expectations whose weights are a reward.
//!
//! With reward features `psi(s)` (one-hot states on the Highway, Gaussian on Garnets), the expert
//! feature expectation is estimated by Monte Carlo along each expert trajectory to its end,
//!
//! ```text
//! mu(s_t, a_t) = sum_{k >= t} gamma^(k - t) psi(s_k),
//! ```
//!
//! averaged over repeats of the same `(s, a)`, and `mu(s_t, a) = gamma mu(s_t, a_t)` for the
//! other actions (Klein et al.'s heuristic). The classifier `q_theta(s, a) = theta . mu(s, a)`
//! minimises the structured large-margin loss with RCAL's unit margin,
//!
//! ```text
//! J(theta) = 1/N_E sum_i [ max_a (q_theta(s_i, a) + l(s_i, a_i, a)) - q_theta(s_i, a_i) ],
//! ```
//!
//! by normalised subgradient descent from `theta = 0` with steps `3 / (t + 1)` over 40
//! iterations, returning the iterate with the smallest objective (the latest on ties; `theta = 0`
//! is an iterate too). The argmax breaks ties to the lowest action. There is no early stop on the
//! subgradient's norm: the heuristic scales it by `1 - gamma`, so an absolute threshold would stop
//! at `theta = 0` (only an exactly zero subgradient, an optimum, stops the descent). The reward is
//! `R(s) = theta . psi(s)`.
//!
//! ## References
//! - E. Klein, M. Geist, B. Piot, O. Pietquin. Inverse reinforcement learning through structured
//!   classification. In *Advances in Neural Information Processing Systems (NIPS)*, 2012.

use std::collections::HashMap;

use rand::RngCore;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::FeatureSpec;
use super::features::{StateFeatures, sparse_dots_into};
use super::irl::{Irl, Reward, StateReward, trajectories};
use crate::base::argmax_lowest;
use crate::data::{DataError, Demonstrations, Transition};
use crate::error::Result;
use crate::mdp::Task;
use crate::params::{self, ParamError, ParamGuard};

/// SCIRL's reward learner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scirl {
    /// The reward features `psi`. Default `auto` (one-hot states on the Highway).
    pub features: FeatureSpec,
    /// Subgradient iterations, `>= 1`. Default 40.
    pub iterations: usize,
    /// Step scale: iteration `t` (from 0) moves by `step / (t + 1)`, `> 0`. Default 3.
    pub step: f64,
}

impl Default for Scirl {
    fn default() -> Self {
        Scirl {
            features: FeatureSpec::default(),
            iterations: 40,
            step: 3.0,
        }
    }
}

impl ParamGuard for Scirl {
    fn check(&self) -> Result<(), ParamError> {
        self.features.check()?;
        params::count_at_most("iterations", self.iterations, crate::limits::MAX_ROUNDS)?;
        params::positive("step", self.step)
    }
}

/// One distinct expert pair `(s, a)`: its weight (count over `N_E`) and `mu(s, a)`.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    state: usize,
    action: usize,
    weight: f64,
    mu: Vec<(usize, f64)>,
}

/// The largest `N_E x dim` for which [`ScirlProblem::new`] sums the feature expectations of
/// each expert pair in a dense row (32 MB of rows); larger problems use a map per pair.
const DENSE_SUMS_MAX: usize = 1 << 22;

/// The sum of the discounted feature sums `acc` over the visits of one expert pair, by feature:
/// a dense row, or a map of the features touched. Both add the same terms in the same order
/// from `0.0`, so they hold the same sums bit for bit.
enum PairSums {
    Dense(Vec<f64>),
    Sparse(HashMap<usize, f64>),
}

impl PairSums {
    fn new(dense: bool, dim: usize) -> Self {
        if dense {
            PairSums::Dense(vec![0.0; dim])
        } else {
            PairSums::Sparse(HashMap::new())
        }
    }

    /// Add `acc[i]` for every feature `i` of `touched`.
    fn add(&mut self, touched: &[usize], acc: &[f64]) {
        match self {
            PairSums::Dense(row) => {
                for &i in touched {
                    row[i] += acc[i];
                }
            }
            PairSums::Sparse(map) => {
                for &i in touched {
                    *map.entry(i).or_insert(0.0) += acc[i];
                }
            }
        }
    }

    /// The sums over `count` visits, as sparse entries in increasing feature, zeros dropped
    /// (a feature never touched is a zero in the row and absent from the map).
    fn mean(self, count: f64) -> Vec<(usize, f64)> {
        let mut mu: Vec<(usize, f64)> = match self {
            PairSums::Dense(row) => row
                .into_iter()
                .enumerate()
                .map(|(i, v)| (i, v / count))
                .filter(|e| e.1 != 0.0)
                .collect(),
            PairSums::Sparse(map) => map
                .into_iter()
                .map(|(i, v)| (i, v / count))
                .filter(|e| e.1 != 0.0)
                .collect(),
        };
        mu.sort_by_key(|e| e.0);
        mu
    }
}

/// SCIRL's classification problem: the expert feature expectations and the objective.
#[derive(Debug, Clone, PartialEq)]
pub struct ScirlProblem {
    rows: Vec<Row>,
    num_actions: usize,
    gamma: f64,
    dim: usize,
}

impl ScirlProblem {
    /// The problem of the expert transitions `expert` with reward features `psi`.
    pub fn new(psi: &dyn StateFeatures, task: &Task<'_>, expert: &[Transition]) -> Result<Self> {
        Self::build(psi, task, expert, DENSE_SUMS_MAX)
    }

    /// [`new`](Self::new), with dense sums up to `dense_max` entries.
    fn build(
        psi: &dyn StateFeatures,
        task: &Task<'_>,
        expert: &[Transition],
        dense_max: usize,
    ) -> Result<Self> {
        if expert.is_empty() {
            return Err(DataError::Empty("the expert dataset D_E".into()).into());
        }
        psi.check(task.num_states(), task.feature_dim())
            .map_err(super::BaselineError::Features)?;
        let dim = psi.dim();
        let gamma = task.gamma();
        let x = task.features();
        let mut acc = vec![0.0; dim];
        let mut touched: Vec<usize> = Vec::new();
        let mut is_touched = vec![false; dim];
        let mut buf = Vec::new();
        // a dense row per pair while every pair's row fits in the cap
        let dense = expert.len().saturating_mul(dim) <= dense_max;
        let mut sums: Vec<(usize, usize, usize, PairSums)> = Vec::new();
        let mut index: HashMap<(usize, usize), usize> = HashMap::new();
        for traj in trajectories(expert) {
            for t in traj.iter().rev() {
                for &i in &touched {
                    acc[i] *= gamma;
                }
                buf.clear();
                psi.psi(t.state, &x.row(t.state).to_vec(), &mut buf);
                for &(i, v) in &buf {
                    if i >= dim || !v.is_finite() {
                        return Err(super::BaselineError::Features(format!(
                            "psi(state {}) has entry ({i}, {v})",
                            t.state
                        ))
                        .into());
                    }
                    acc[i] += v;
                    if !is_touched[i] {
                        is_touched[i] = true;
                        touched.push(i);
                    }
                }
                let k = *index.entry((t.state, t.action)).or_insert_with(|| {
                    sums.push((t.state, t.action, 0, PairSums::new(dense, dim)));
                    sums.len() - 1
                });
                let entry = &mut sums[k];
                entry.2 += 1;
                entry.3.add(&touched, &acc);
            }
            for &i in &touched {
                acc[i] = 0.0;
                is_touched[i] = false;
            }
            touched.clear();
        }
        let n = expert.len() as f64;
        let rows = sums
            .into_iter()
            .map(|(state, action, count, sum)| {
                let c = count as f64;
                Row {
                    state,
                    action,
                    weight: c / n,
                    mu: sum.mean(c),
                }
            })
            .collect();
        Ok(ScirlProblem {
            rows,
            num_actions: task.num_actions(),
            gamma,
            dim,
        })
    }

    /// The number of reward features.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The distinct expert pairs `(s, a)` with `mu(s, a)`, in order of first appearance.
    pub fn expectations(&self) -> impl Iterator<Item = (usize, usize, &[(usize, f64)])> {
        self.rows
            .iter()
            .map(|r| (r.state, r.action, r.mu.as_slice()))
    }

    /// The objective `J(theta)` and a subgradient (the argmax's lowest-index choice).
    pub fn subgradient(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        let mut g = vec![0.0; self.dim];
        let mut values = vec![0.0; self.num_actions];
        let mut j = 0.0;
        let mut dots = vec![0.0; self.rows.len()];
        sparse_dots_into(|i| &self.rows[i].mu, theta, &mut dots);
        for (r, &v) in self.rows.iter().zip(&dots) {
            for (a, q) in values.iter_mut().enumerate() {
                *q = if a == r.action {
                    v
                } else {
                    self.gamma * v + 1.0
                };
            }
            let best = argmax_lowest(&values);
            j += r.weight * (values[best] - v);
            if best != r.action {
                // d/dtheta [gamma theta.mu + 1 - theta.mu]
                let c = r.weight * (self.gamma - 1.0);
                for &(i, m) in &r.mu {
                    g[i] += c * m;
                }
            }
        }
        (j, g)
    }

    /// The objective `J(theta)`.
    pub fn objective(&self, theta: &[f64]) -> f64 {
        self.subgradient(theta).0
    }

    /// Normalised subgradient descent from 0: `iterations` steps of `step / (t + 1)`; the
    /// iterate with the smallest objective (the latest on ties) and its objective.
    pub fn minimise(&self, iterations: usize, step: f64) -> (Vec<f64>, f64) {
        let mut theta = vec![0.0; self.dim];
        let (mut j, mut g) = self.subgradient(&theta);
        let mut best = (theta.clone(), j);
        for t in 0..iterations {
            let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm == 0.0 {
                break; // a zero subgradient: theta is optimal
            }
            let eta = step / (t as f64 + 1.0) / norm;
            for (th, gi) in theta.iter_mut().zip(&g) {
                *th -= eta * gi;
            }
            (j, g) = self.subgradient(&theta);
            if j <= best.1 {
                best = (theta.clone(), j);
            }
        }
        best
    }
}

impl Irl for Scirl {
    fn name(&self) -> &str {
        "scirl"
    }

    fn parameters(&self) -> Value {
        serde_json::json!({
            "reward_features": self.features.kind,
            "nu": self.features.ald.nu,
            "cutoff": self.features.ald.cutoff,
            "iterations": self.iterations,
            "step": self.step,
        })
    }

    fn fit_reward(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        _rng: &mut dyn RngCore,
    ) -> Result<Box<dyn Reward>> {
        self.check()?;
        demos.validate(task.num_states(), task.num_actions())?;
        let psi = self.features.state_features(task, demos)?;
        let problem = ScirlProblem::new(&*psi, task, demos.expert())?;
        let (theta, _) = problem.minimise(self.iterations, self.step);
        Ok(Box::new(StateReward { psi, theta }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::ald::{AldParams, ald_states};
    use crate::data::sample_trajectories;
    use crate::env::{Garnet, GarnetParams};
    use crate::policy::UniformPolicy;
    use crate::rng::seeded;

    /// The feature expectations summed in dense rows against maps, bit for bit, on Gaussian
    /// features of a Garnet (an expert trajectory that revisits pairs, so that sums of several
    /// visits are averaged), and their objective and subgradient.
    #[test]
    fn dense_and_sparse_sums_give_the_same_expectations_bit_for_bit() {
        let params = GarnetParams::default().dims(2).sizes(vec![5, 4]).actions(3);
        let garnet = Garnet::new(&params, 4).unwrap();
        let mdp = garnet.sparse();
        let task = Task::new(mdp);
        let mut rng = seeded(8);
        let pi = UniformPolicy { num_actions: 3 };
        let expert = sample_trajectories(mdp, &pi, 3, 40, 0, &mut rng);
        let demos = Demonstrations::new(expert.clone(), vec![]).unwrap();
        let psi = ald_states(mdp.features().view(), &demos, &AldParams::default()).unwrap();
        let dense = ScirlProblem::build(&psi, &task, &expert, usize::MAX).unwrap();
        let sparse = ScirlProblem::build(&psi, &task, &expert, 0).unwrap();
        assert!(
            dense.rows.len() < expert.len(),
            "some pairs are visited more than once"
        );
        assert_eq!(dense.rows.len(), sparse.rows.len());
        for (d, s) in dense.rows.iter().zip(&sparse.rows) {
            assert_eq!((d.state, d.action), (s.state, s.action));
            assert_eq!(d.weight.to_bits(), s.weight.to_bits());
            let bits = |mu: &[(usize, f64)]| -> Vec<(usize, u64)> {
                mu.iter().map(|&(i, v)| (i, v.to_bits())).collect()
            };
            assert_eq!(bits(&d.mu), bits(&s.mu), "pair ({}, {})", d.state, d.action);
            assert!(!d.mu.is_empty() && d.mu.windows(2).all(|w| w[0].0 < w[1].0));
        }
        let theta: Vec<f64> = (0..dense.dim()).map(|i| (i as f64 * 0.37).sin()).collect();
        assert_eq!(
            dense.objective(&theta).to_bits(),
            sparse.objective(&theta).to_bits()
        );
        // the default cap takes the dense rows here
        assert_eq!(ScirlProblem::new(&psi, &task, &expert).unwrap(), dense);
    }
}
