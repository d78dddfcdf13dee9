//! Weak learners: the function classes the booster projects its subgradient on.
//!
//! A [`WeakLearner`] fits [`Rows`] (inputs: a state's features and an action; a target and a
//! weight per row) and returns a [`WeakModel`], a function `k(x, a)`. The generic side
//! (`WeakLearner` with its associated `Model`) is statically dispatched; the fitted side is an
//! object-safe, `f64`-only trait serialised with typetag, so a saved ensemble can mix weak-learner
//! types. Each built-in model type is registered under an explicit name.
//!
//! # Built-in learners
//!
//! | learner | kind | fitted model (typetag name) | what it fits |
//! |---|---|---|---|
//! | [`ClassificationTree`] | classifier | [`ClassificationTreeModel`] (`"classification_tree"`) | the paper's weighted CART tree, outputs in `{-1, +1}` |
//! | [`RegressionTree`] | regressor | [`RegressionTreeModel`] (`"regression_tree"`) | weighted CART regression tree, leaf = weighted mean |
//! | [`Stump`] | classifier (gini, entropy) or regressor (squared error) | [`StumpModel`] (`"stump"`) | a depth-1 tree |
//! | [`LinearLeastSquares`] | regressor | [`LinearModel`] (`"linear"`) | ridge least squares, one linear function of the state per action |
//! | [`TabularLearner`] | regressor or classifier | [`TabularModel`] (`"tabular_cells"`) | one value per `(state, action)` cell: the exact projection, for small tabular MDPs |
//!
//! Every tree is the one CART grower of [`cart`] (weighted rows, the action as a categorical
//! input split by subsets, gini / entropy / squared error, deterministic ties); its defaults
//! are the project's (`algorithms.md`) for the paper's weak learner: split nodes of at least 10
//! rows, leaves of at least 1 row, no depth cap. [`MultiClassTree`] is the same grower as a plain multi-class classifier
//! of state features (no action input), for the "classification tree" baseline; its
//! [`MultiClassTreeModel`] is a [`Scorer`](crate::model::Scorer) (`"multiclass_tree"`).
//!
//! A new weak learner implements [`WeakLearner`] and its model [`WeakModel`] under its own
//! typetag name (see `examples/custom_learner.rs`).
//!
//! A boosting run fits its rounds through one [`RoundFitter`] per run
//! ([`WeakLearner::round_fitter`]) on [`PointRows`]: rows that all lie on the run's data
//! points. The default ([`EachRound`]) gathers each round's features and calls
//! [`WeakLearner::fit`]; the trees encode the points' features once per run instead, with the
//! same trees bit for bit.
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014.
//! - L. Mason, J. Baxter, P. Bartlett, M. Frean. Boosting algorithms as gradient descent. In
//!   *NIPS*, 2000.
//! - L. Breiman, J. H. Friedman, R. A. Olshen, C. J. Stone. *Classification and Regression
//!   Trees*. Wadsworth, 1984.

mod tabular;

pub use tabular::{TabularLearner, TabularModel};

use std::fmt::Debug;

use ndarray::ArrayView2;

pub mod cart;
pub mod encoding;
mod linear;
mod multiclass;
#[cfg(test)]
mod tests;
mod tree_params;
mod trees;

pub use cart::{Criterion, Growth, Node, Tree};
pub use encoding::{ActionEncoding, Encoded};
pub use linear::{LinearLeastSquares, LinearModel};
pub use multiclass::{MultiClassTree, MultiClassTreeModel};
pub use tree_params::TreeParams;
pub use trees::{
    ClassificationTree, ClassificationTreeModel, RegressionTree, RegressionTreeModel, Stump,
    StumpModel,
};

/// Training rows for a weak learner.
///
/// Row `i` has input `(features.row(i), actions[i])`, target `targets[i]` and weight
/// `weights[i] >= 0`. A **classifier** fits the sign of each target (`+1` or `-1`; rows with a zero
/// target carry no information) and weights row `i` by `weights[i]`; a **regressor** fits the
/// targets by weighted least squares.
#[derive(Debug, Clone, Copy)]
pub struct Rows<'a> {
    /// One row of state features per training row.
    pub features: ArrayView2<'a, f64>,
    /// The action of each row, `< num_actions`.
    pub actions: &'a [usize],
    /// The number of actions of the MDP.
    pub num_actions: usize,
    /// The target of each row.
    pub targets: &'a [f64],
    /// The weight of each row, `>= 0`.
    pub weights: &'a [f64],
}

/// A bad training set or learner parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LearnerError {
    /// No rows, or no row with positive weight.
    #[error("no training rows with positive weight")]
    Empty,
    /// Lengths that disagree.
    #[error("`{field}` has {found} entries for {expected} rows")]
    Length {
        /// The field.
        field: &'static str,
        /// Entries found.
        found: usize,
        /// Rows.
        expected: usize,
    },
    /// A NaN or infinite input, target or weight, or a negative weight.
    #[error("row {row}: {field} = {value} is invalid (must be finite{extra})")]
    BadValue {
        /// The row.
        row: usize,
        /// `"feature"`, `"target"` or `"weight"`.
        field: &'static str,
        /// The value.
        value: f64,
        /// Any further requirement (`", >= 0"`).
        extra: &'static str,
    },
    /// An action index `>= num_actions`.
    #[error("row {row}: action {action} is out of range (num_actions = {num_actions})")]
    Action {
        /// The row.
        row: usize,
        /// The action.
        action: usize,
        /// The number of actions.
        num_actions: usize,
    },
    /// A point index `>= num_points` in [`PointRows`].
    #[error("row {row}: point {point} is out of range (there are {num_points} points)")]
    Point {
        /// The row.
        row: usize,
        /// The point.
        point: usize,
        /// The number of points.
        num_points: usize,
    },
    /// An invalid learner parameter.
    #[error(transparent)]
    Param(#[from] crate::params::ParamError),
    /// A linear system that is singular or too ill-conditioned to solve reliably.
    #[error("singular system: {0}")]
    Singular(String),
    /// A model built from parts (or loaded) that is not a valid model.
    #[error("invalid model: {0}")]
    Model(String),
}

impl Rows<'_> {
    /// The number of rows.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// `Ok(())` when lengths agree, every value is finite, weights are `>= 0`, actions are in
    /// range, and some row has positive weight.
    pub fn validate(&self) -> Result<(), LearnerError> {
        let n = self.len();
        for (field, found) in [
            ("features", self.features.nrows()),
            ("targets", self.targets.len()),
            ("weights", self.weights.len()),
        ] {
            if found != n {
                return Err(LearnerError::Length {
                    field,
                    found,
                    expected: n,
                });
            }
        }
        // A bulk pass first (the common case: everything valid); the row-by-row pass below only
        // runs to name the first bad row.
        let features_ok = match self.features.as_slice() {
            Some(flat) => all_finite(flat),
            None => self.features.iter().all(|v| v.is_finite()),
        };
        let all_ok = features_ok
            && all_below(self.actions, self.num_actions)
            && all_finite(self.targets)
            && weights_ok(self.weights);
        if !all_ok {
            for i in 0..n {
                if self.actions[i] >= self.num_actions {
                    return Err(LearnerError::Action {
                        row: i,
                        action: self.actions[i],
                        num_actions: self.num_actions,
                    });
                }
                if let Some(&value) = self.features.row(i).iter().find(|v| !v.is_finite()) {
                    return Err(LearnerError::BadValue {
                        row: i,
                        field: "feature",
                        value,
                        extra: "",
                    });
                }
                if !self.targets[i].is_finite() {
                    let value = self.targets[i];
                    return Err(LearnerError::BadValue {
                        row: i,
                        field: "target",
                        value,
                        extra: "",
                    });
                }
                let w = self.weights[i];
                if !(w.is_finite() && w >= 0.0) {
                    return Err(LearnerError::BadValue {
                        row: i,
                        field: "weight",
                        value: w,
                        extra: ", >= 0",
                    });
                }
            }
        }
        if !self.weights.iter().any(|&w| w > 0.0) {
            return Err(LearnerError::Empty);
        }
        Ok(())
    }
}

// The bulk checks: folds without early exits, so that they compile to vector code (a check
// that passes reads everything anyway).

/// Whether every value is finite.
fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// Whether every index is `< bound`.
fn all_below(indices: &[usize], bound: usize) -> bool {
    indices.iter().fold(true, |ok, &i| ok & (i < bound))
}

/// Whether every weight is finite and `>= 0`.
fn weights_ok(weights: &[f64]) -> bool {
    weights
        .iter()
        .fold(true, |ok, &w| ok & (w.is_finite() & (w >= 0.0)))
}

/// The training rows of one round of a run whose rows all lie on one fixed set of **points**
/// (the booster's data points): row `i` has the state features of point `point[i]` (a row of
/// the points' matrix, which the [`RoundFitter`] of the run holds), action `actions[i]`, target
/// `targets[i]` and weight `weights[i]`, with the meaning of [`Rows`]. A point may carry any
/// number of rows, or none.
#[derive(Debug, Clone, Copy)]
pub struct PointRows<'a> {
    /// The point of each row (a row index of the points' matrix).
    pub point: &'a [usize],
    /// The action of each row, `< num_actions`.
    pub actions: &'a [usize],
    /// The number of actions of the MDP.
    pub num_actions: usize,
    /// The target of each row.
    pub targets: &'a [f64],
    /// The weight of each row, `>= 0`.
    pub weights: &'a [f64],
}

impl<'a> PointRows<'a> {
    /// The number of rows.
    pub fn len(&self) -> usize {
        self.point.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.point.is_empty()
    }

    /// These rows as [`Rows`] over `points`, their features copied into `buf` (one row of
    /// `points` per training row); [`LearnerError::Point`] for a point index out of range.
    pub fn gather<'b>(
        &self,
        points: ArrayView2<'_, f64>,
        buf: &'b mut Vec<f64>,
    ) -> Result<Rows<'b>, LearnerError>
    where
        'a: 'b,
    {
        let num_points = points.nrows();
        if let Some((row, &point)) = self.point.iter().enumerate().find(|e| *e.1 >= num_points) {
            return Err(LearnerError::Point {
                row,
                point,
                num_points,
            });
        }
        let dim = points.ncols();
        buf.clear();
        buf.reserve(self.len() * dim);
        match points.as_slice() {
            Some(flat) => {
                for &p in self.point {
                    // (An element loop: a `memcpy` call per row of a few features costs more.)
                    buf.extend(flat[p * dim..(p + 1) * dim].iter().copied());
                }
            }
            None => {
                for &p in self.point {
                    buf.extend(points.row(p).iter().copied());
                }
            }
        }
        Ok(Rows {
            features: ArrayView2::from_shape((self.len(), dim), buf).expect("rows x dim features"),
            actions: self.actions,
            num_actions: self.num_actions,
            targets: self.targets,
            weights: self.weights,
        })
    }

    /// Whether the rows pass [`Rows::validate`] over points with `num_points` rows of finite
    /// features: lengths agree, every point index is `< num_points`, every action is in range,
    /// every target is finite, every weight is finite and `>= 0`, and some weight is positive.
    /// One bulk pass; when it fails, [`gather`](Self::gather) and [`Rows::validate`] name what
    /// is wrong.
    pub fn is_valid(&self, num_points: usize) -> bool {
        let n = self.len();
        self.actions.len() == n
            && self.targets.len() == n
            && self.weights.len() == n
            && all_below(self.point, num_points)
            && all_below(self.actions, self.num_actions)
            && all_finite(self.targets)
            && weights_ok(self.weights)
            && self.weights.iter().any(|&w| w > 0.0)
    }
}

/// `out[i] += scale * p[i]` for the values `p` that `predict` writes into a buffer of `out`'s
/// length: [`WeakModel::add_rows`] by way of a prediction (its default, and the trees' on the
/// rows they do not walk themselves).
pub(crate) fn add_predicted(out: &mut [f64], scale: f64, predict: impl FnOnce(&mut [f64])) {
    let mut buf = vec![0.0; out.len()];
    predict(&mut buf);
    for (o, p) in out.iter_mut().zip(&buf) {
        *o += scale * p;
    }
}

/// A fitted weak function `k(x, a)`: object-safe, serialisable under a registered name.
#[typetag::serde(tag = "type")]
pub trait WeakModel: Send + Sync + Debug {
    /// `k(features, action)`.
    fn predict(&self, features: &[f64], action: usize) -> f64;

    /// `k(features, a)` for every action `a < out.len()`, written into `out`.
    fn predict_actions(&self, features: &[f64], out: &mut [f64]) {
        for (a, o) in out.iter_mut().enumerate() {
            *o = self.predict(features, a);
        }
    }

    /// `k(features.row(r), a)` for every row `r` and action `a`, written into `out` at
    /// `r * num_actions + a`, where `num_actions = out.len() / features.nrows()` (`out` holds
    /// `features.nrows() * num_actions` values; otherwise it is filled with NaN). The default
    /// calls [`predict_actions`](WeakModel::predict_actions) row by row; the trees override it
    /// with a batch walk that is about twice as fast.
    fn predict_rows(&self, features: ArrayView2<'_, f64>, out: &mut [f64]) {
        let n = features.nrows();
        if n == 0 {
            return;
        }
        let k = out.len() / n;
        if k == 0 || k * n != out.len() {
            out.fill(f64::NAN);
            return;
        }
        let mut chunks = out.chunks_mut(k);
        crate::base::for_each_row(features, |_, x| {
            let chunk = chunks.next().expect("one chunk of k values per row");
            self.predict_actions(x, chunk);
        });
    }

    /// `out[i] += scale * p[i]` for the values `p` that [`predict_rows`](WeakModel::predict_rows)
    /// writes (NaN where it writes NaN): what a booster does with each of its terms. The default
    /// predicts into a buffer and adds it; the trees add each leaf value as they reach it, with
    /// the same operations, so the sums are the same bit for bit.
    fn add_rows(&self, features: ArrayView2<'_, f64>, scale: f64, out: &mut [f64]) {
        add_predicted(out, scale, |buf| self.predict_rows(features, buf));
    }

    /// `Ok(())` when the model can be evaluated on tasks with `num_actions` actions and
    /// `feature_dim` state features (a loaded model may not fit); else what disagrees. The
    /// default accepts everything.
    fn check(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        let _ = (num_actions, feature_dim);
        Ok(())
    }
}

/// A weak learner: fits [`Rows`] into a [`WeakModel`].
///
/// Implement it for a new function class (see `examples/custom_learner.rs`); the booster is
/// generic over it.
pub trait WeakLearner: Send + Sync + Debug {
    /// The fitted function.
    type Model: WeakModel + 'static;

    /// Whether this learner fits target signs (a classifier, outputs in `{-1, +1}`) or target
    /// values (a regressor); see [`Rows`].
    fn is_classifier(&self) -> bool;

    /// Fit the rows. Implementations call [`Rows::validate`] (or check as much) first.
    ///
    /// `rng` is the run's random stream (the booster passes the stream its caller gave it), so
    /// a randomised learner (subsampled rows, random splits, random projections) draws from it
    /// and stays reproducible from the run's seed; a deterministic learner ignores it.
    fn fit(
        &self,
        rows: &Rows<'_>,
        rng: &mut dyn rand::RngCore,
    ) -> Result<Self::Model, LearnerError>;

    /// A fitter for the rounds of one run whose rows all lie on `points` (one row of state
    /// features per point, see [`PointRows`]): the booster makes one per fit, so a learner can
    /// prepare what depends on the points alone once for every round (the built-in trees encode
    /// the features as bin codes once).
    ///
    /// Each [`RoundFitter::fit`] must return what [`fit`](Self::fit) returns on the same rows
    /// with their features gathered. The default, [`EachRound`], does exactly that: it gathers
    /// the features and calls `fit`, so a learner that implements `fit` alone works unchanged.
    fn round_fitter<'a>(
        &'a self,
        points: ArrayView2<'a, f64>,
    ) -> Box<dyn RoundFitter<Self::Model> + 'a> {
        Box::new(EachRound::new(self, points))
    }
}

/// Fits the rounds of one run on rows over a fixed set of points; made by
/// [`WeakLearner::round_fitter`], which holds the points.
pub trait RoundFitter<M> {
    /// Fit one round's rows: the same model, and the same errors, as the learner's
    /// [`WeakLearner::fit`] on the rows with their features gathered
    /// ([`PointRows::gather`]).
    fn fit(&mut self, rows: &PointRows<'_>, rng: &mut dyn rand::RngCore)
    -> Result<M, LearnerError>;
}

/// The default [`RoundFitter`]: each round's features gathered into a buffer (kept from round
/// to round) and passed to [`WeakLearner::fit`].
#[derive(Debug)]
pub struct EachRound<'a, L: ?Sized> {
    learner: &'a L,
    points: ArrayView2<'a, f64>,
    features: Vec<f64>,
}

impl<'a, L: WeakLearner + ?Sized> EachRound<'a, L> {
    /// `learner`'s fits on rows over `points`.
    pub fn new(learner: &'a L, points: ArrayView2<'a, f64>) -> Self {
        EachRound {
            learner,
            points,
            features: Vec::new(),
        }
    }
}

impl<L: WeakLearner + ?Sized> RoundFitter<L::Model> for EachRound<'_, L> {
    fn fit(
        &mut self,
        rows: &PointRows<'_>,
        rng: &mut dyn rand::RngCore,
    ) -> Result<L::Model, LearnerError> {
        let rows = rows.gather(self.points, &mut self.features)?;
        self.learner.fit(&rows, rng)
    }
}
