//! The fitted booster: a weighted sum of weak models, saved with typetag.

use std::sync::Arc;

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::learners::WeakModel;
use crate::mdp::Task;
use crate::model::Scorer;
use crate::policy::DeterministicPolicy;

/// `q_T(x, a) = -sum_i xi_i k_i(x, a)`: the boosted score function, the paper's
/// `q_T = q_0 - sum_i xi_i k*_i` with `q_0 = 0`.
///
/// Each term is a step `xi_i` and a weak model `k_i`, stored as `Box<dyn WeakModel>`, so one
/// ensemble can mix weak-learner types and still save and load (each model type is registered
/// with typetag under its own name). Build one from its parts with [`Ensemble::new`].
#[derive(Debug, Serialize, Deserialize)]
pub struct Ensemble {
    num_actions: usize,
    feature_dim: usize,
    terms: Vec<(f64, Box<dyn WeakModel>)>,
    /// `q_T` at the fit's data points, kept by the booster (not saved: a loaded ensemble walks
    /// every row, with the same results).
    #[serde(skip)]
    points: Option<PointCache>,
}

/// The most features (points x feature length) an ensemble keeps with its point cache (2 MB).
const POINT_CACHE_VALUES: usize = 1 << 18;

/// The booster's `q_T` at the data points of its fit: the state, the features and the scores
/// of each point (every term, added in order: bit for bit what a walk gives).
#[derive(Debug)]
struct PointCache {
    states: Vec<usize>,
    features: Vec<f64>,
    scores: Vec<f64>,
}

impl Ensemble {
    /// An ensemble scoring `num_actions` actions of states with `feature_dim` features, from its
    /// `(xi_i, k_i)` terms in order.
    pub fn new(
        num_actions: usize,
        feature_dim: usize,
        terms: Vec<(f64, Box<dyn WeakModel>)>,
    ) -> Self {
        Ensemble {
            num_actions,
            feature_dim,
            terms,
            points: None,
        }
    }

    /// Keep `q_T` at the fit's data points: `states[p]` with features `features.row(p)` has
    /// scores `scores[p * num_actions..][..num_actions]`, the booster's incremental cache after
    /// the last term (equal bit for bit to what [`scores_into`](Self::scores_into) gives).
    /// [`Scorer::scores_all`] copies them for a row `states[p]` whose features are bit for bit
    /// `features.row(p)`, and walks the trees for the other rows only.
    pub(crate) fn with_point_scores(
        mut self,
        states: &[usize],
        features: ArrayView2<'_, f64>,
        scores: &[f64],
    ) -> Self {
        // (A cache of more than `POINT_CACHE_VALUES` features is not kept: walking is cheaper
        // than holding it in every fitted model.)
        if features.ncols() == self.feature_dim
            && features.nrows() == states.len()
            && scores.len() == states.len() * self.num_actions
            && features.len() <= POINT_CACHE_VALUES
        {
            self.points = Some(PointCache {
                states: states.to_vec(),
                features: features.iter().copied().collect(),
                scores: scores.to_vec(),
            });
        }
        self
    }

    /// `out[r * num_actions + a] = q_T(features.row(r), a)` by one batch walk per term over
    /// every row.
    fn walk_rows(&self, features: ArrayView2<'_, f64>, out: &mut [f64]) {
        out.fill(0.0);
        for (step, model) in &self.terms {
            // `o + (-step) k` is `o - step k` bit for bit (negation is exact)
            model.add_rows(features, -step, out);
        }
    }

    /// The `(xi_i, k_i)` terms.
    pub fn terms(&self) -> &[(f64, Box<dyn WeakModel>)] {
        &self.terms
    }

    /// The number of weak models.
    pub fn len(&self) -> usize {
        self.terms.len()
    }

    /// Whether there are no weak models (`q = 0`).
    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// The ensemble of the first `len` terms, for each `len` of `lengths` in order (all the
    /// terms when `len >= self.len()`): for a booster whose steps depend only on the round
    /// index, its `len`-round fit from the same random stream (a fit that stopped early, at a
    /// stationary point, is its own prefix at every longer length).
    ///
    /// The prefixes share the weak models (nothing is copied): each term is a
    /// [`SharedModel`], which predicts, checks and scores exactly as the model it shares, so a
    /// prefix scores bit for bit as the `len`-term ensemble does (saved, its terms are tagged
    /// `shared` around each model).
    pub fn prefixes(self, lengths: &[usize]) -> Vec<Ensemble> {
        let terms: Vec<(f64, Arc<dyn WeakModel>)> = self
            .terms
            .into_iter()
            .map(|(step, model)| (step, Arc::from(model)))
            .collect();
        lengths
            .iter()
            .map(|&len| {
                let shared = terms[..len.min(terms.len())]
                    .iter()
                    .map(|(step, model)| {
                        let model: Box<dyn WeakModel> = Box::new(SharedModel {
                            model: Arc::clone(model),
                        });
                        (*step, model)
                    })
                    .collect();
                Ensemble::new(self.num_actions, self.feature_dim, shared)
            })
            .collect()
    }

    /// `q_T(s, a)` for every pair of `task` (`s * num_actions + a`), computed as a saved model
    /// computes them (bit for bit). Panics if the task's sizes differ from the ensemble's; use
    /// [`Scorer::check`] first on an ensemble of unknown origin.
    pub fn scores(&self, task: &Task<'_>) -> Vec<f64> {
        assert_eq!(
            (task.num_actions(), task.feature_dim()),
            (self.num_actions, self.feature_dim),
            "the task's actions and features must be the ensemble's"
        );
        let mut q = vec![0.0; task.num_states() * self.num_actions];
        Scorer::scores_all(self, task.features().view(), &mut q);
        q
    }

    /// The greedy policy `argmax_a q_T(s, a)` over every state of `task`, ties to the lowest
    /// action (as [`FittedModel::policy`](crate::model::FittedModel::policy) gives it).
    pub fn policy(&self, task: &Task<'_>) -> DeterministicPolicy {
        DeterministicPolicy::greedy(&self.scores(task), self.num_actions)
    }

    /// `q_T(features, a)` for every action, written into `out` (`out.len() == num_actions`).
    ///
    /// Terms are added in order, so the result equals, bit for bit, the booster's incremental
    /// cache at the data points.
    pub fn scores_into(&self, features: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        let mut stack = [0.0; 16];
        let mut heap = Vec::new();
        let buf: &mut [f64] = if out.len() <= stack.len() {
            &mut stack[..out.len()]
        } else {
            heap.resize(out.len(), 0.0);
            &mut heap
        };
        for (step, model) in &self.terms {
            model.predict_actions(features, buf);
            for (o, k) in out.iter_mut().zip(buf.iter()) {
                *o -= step * k;
            }
        }
    }
}

#[typetag::serde(name = "ensemble")]
impl Scorer for Ensemble {
    fn scores(&self, _state: usize, features: &[f64], out: &mut [f64]) {
        self.scores_into(features, out);
    }

    /// Model by model over every state (each model stays in cache), adding the terms of each
    /// score in the same order as [`Ensemble::scores_into`], so the results are identical.
    ///
    /// The rows that are data points of the booster's fit (row `s` holding, bit for bit, the
    /// features of the fit's state `s`) take the booster's cached scores, which are the same
    /// sums; only the other rows are walked, copied out, unless they are at least three
    /// quarters of the rows: then every row is walked where it is (a grid of states, such as a
    /// Garnet's, is walked box by box, see [`Tree::for_each_row_action`]).
    ///
    /// [`Tree::for_each_row_action`]: crate::learners::Tree::for_each_row_action
    fn scores_all(&self, features: ArrayView2<'_, f64>, out: &mut [f64]) {
        let (n, dim) = features.dim();
        let na = self.num_actions;
        let Some(cache) = self
            .points
            .as_ref()
            .filter(|_| dim == self.feature_dim && out.len() == n * na && na > 0)
        else {
            return self.walk_rows(features, out);
        };
        let mut cached = vec![false; n];
        for (p, &s) in cache.states.iter().enumerate() {
            let x = &cache.features[p * dim..(p + 1) * dim];
            if s < n
                && features
                    .row(s)
                    .iter()
                    .zip(x)
                    .all(|(u, v)| u.to_bits() == v.to_bits())
            {
                out[s * na..(s + 1) * na].copy_from_slice(&cache.scores[p * na..(p + 1) * na]);
                cached[s] = true;
            }
        }
        let rest: Vec<usize> = (0..n).filter(|&r| !cached[r]).collect();
        if rest.is_empty() {
            return;
        }
        if rest.len() * 4 >= n * 3 {
            // Most rows are not data points: walk them all, in the caller's layout (a grid of
            // states stays one, see `Tree::for_each_row_action`), rather than copy the rest out;
            // the data points' scores come out the same as the cached ones.
            return self.walk_rows(features, out);
        }
        let rows = Array2::from_shape_fn((rest.len(), dim), |(i, k)| features[[rest[i], k]]);
        let mut scores = vec![0.0; rest.len() * na];
        self.walk_rows(rows.view(), &mut scores);
        for (&r, q) in rest.iter().zip(scores.chunks_exact(na)) {
            out[r * na..(r + 1) * na].copy_from_slice(q);
        }
    }

    fn check(&self, _: usize, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        if self.num_actions != num_actions || self.feature_dim != feature_dim {
            return Err(format!(
                "the ensemble scores {} actions of {}-feature states; the task has {num_actions} \
                 actions and {feature_dim} features",
                self.num_actions, self.feature_dim
            ));
        }
        for (i, (step, model)) in self.terms.iter().enumerate() {
            if !step.is_finite() {
                return Err(format!("the step of term {i} is {step} (not finite)"));
            }
            model
                .check(num_actions, feature_dim)
                .map_err(|e| format!("weak model {i}: {e}"))?;
        }
        Ok(())
    }
}

/// A weak model shared by the prefixes of one ensemble ([`Ensemble::prefixes`]): it predicts
/// and checks as `model` does (every method forwards), and saves as `{"type": "shared",
/// "model": ...}`.
#[derive(Debug, Clone)]
pub struct SharedModel {
    /// The shared model.
    pub model: Arc<dyn WeakModel>,
}

impl Serialize for SharedModel {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Saved<'a> {
            model: &'a dyn WeakModel,
        }
        Saved {
            model: &*self.model,
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for SharedModel {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Saved {
            model: Box<dyn WeakModel>,
        }
        let saved = Saved::deserialize(deserializer)?;
        Ok(SharedModel {
            model: Arc::from(saved.model),
        })
    }
}

#[typetag::serde(name = "shared")]
impl WeakModel for SharedModel {
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        self.model.predict(features, action)
    }

    fn predict_actions(&self, features: &[f64], out: &mut [f64]) {
        self.model.predict_actions(features, out)
    }

    fn predict_rows(&self, features: ArrayView2<'_, f64>, out: &mut [f64]) {
        self.model.predict_rows(features, out)
    }

    fn add_rows(&self, features: ArrayView2<'_, f64>, scale: f64, out: &mut [f64]) {
        self.model.add_rows(features, scale, out)
    }

    fn check(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        self.model.check(num_actions, feature_dim)
    }
}
