//! The built-in tree weak learners: the paper's classification tree, a regression tree, a stump.
//!
//! Each is the CART grower of [`cart`](super::cart) on [`Rows`] whose inputs are the state's
//! features and the action (a categorical input, split by subsets); see that module for the
//! splits, the criteria and the tie rules.
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. (Section 4: weighted classification
//!   trees as the weak learners.)
//! - L. Breiman, J. H. Friedman, R. A. Olshen, C. J. Stone. *Classification and Regression
//!   Trees*. Wadsworth, 1984.

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use super::cart::{self, Criterion, Growth, Problem, Response, Tree};
use super::{LearnerError, Rows, WeakLearner, WeakModel};
use crate::params::{ParamError, ParamGuard};

/// The paper's weak learner: a weighted CART classification tree with outputs in `{-1, +1}`.
///
/// A classifier (see [`Rows`]): row `i` has class `sign(targets[i])` and weight `weights[i]`;
/// rows with a zero target or weight are left out. A leaf outputs `+1` when its `+1` rows
/// outweigh its `-1` rows, else `-1` (a tie gives `-1`, the lower class).
///
/// | parameter | default | requirement |
/// |---|---|---|
/// | `max_depth` | `None` (no cap) | `>= 1` when set |
/// | `min_samples_split` | 10 | `>= 2` (rows, by count) |
/// | `min_samples_leaf` | 1 | `>= 1` (rows, by count) |
/// | `criterion` | [`Criterion::Gini`] | gini or entropy |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct ClassificationTree {
    /// The maximum depth, `None` for no cap. Default `None`.
    pub max_depth: Option<usize>,
    /// The fewest rows a node needs to be split. Default 10.
    pub min_samples_split: usize,
    /// The fewest rows a leaf may hold. Default 1.
    pub min_samples_leaf: usize,
    /// Gini or entropy. Default gini.
    pub criterion: Criterion,
}

impl Default for ClassificationTree {
    fn default() -> Self {
        let g = Growth::default();
        ClassificationTree {
            max_depth: g.max_depth,
            min_samples_split: g.min_samples_split,
            min_samples_leaf: g.min_samples_leaf,
            criterion: Criterion::Gini,
        }
    }
}

impl ClassificationTree {
    /// Set the maximum depth (`None`: no cap).
    pub fn with_max_depth(mut self, max_depth: Option<usize>) -> Self {
        self.max_depth = max_depth;
        self
    }
    /// Set the fewest rows a node needs to be split.
    pub fn with_min_samples_split(mut self, n: usize) -> Self {
        self.min_samples_split = n;
        self
    }
    /// Set the fewest rows a leaf may hold.
    pub fn with_min_samples_leaf(mut self, n: usize) -> Self {
        self.min_samples_leaf = n;
        self
    }
    /// Set the criterion (gini or entropy).
    pub fn with_criterion(mut self, criterion: Criterion) -> Self {
        self.criterion = criterion;
        self
    }
    fn growth(&self) -> Growth {
        Growth {
            max_depth: self.max_depth,
            min_samples_split: self.min_samples_split,
            min_samples_leaf: self.min_samples_leaf,
        }
    }
}

impl ParamGuard for ClassificationTree {
    fn check(&self) -> Result<(), ParamError> {
        self.growth().check()?;
        check_classification(self.criterion)
    }
}

fn check_classification(criterion: Criterion) -> Result<(), ParamError> {
    if criterion.is_classification() {
        Ok(())
    } else {
        Err(ParamError::new(
            "criterion",
            criterion,
            "a classification tree needs gini or entropy (use the regression tree for squared_error)",
        ))
    }
}

/// Fit a `{-1, +1}` tree on the signs of the targets.
fn fit_signs(
    rows: &Rows<'_>,
    growth: &Growth,
    criterion: Criterion,
) -> Result<Tree<f64>, LearnerError> {
    rows.validate()?;
    let keep: Vec<usize> = (0..rows.len())
        .filter(|&i| rows.weights[i] > 0.0 && rows.targets[i] != 0.0)
        .collect();
    if keep.is_empty() {
        return Err(LearnerError::Empty);
    }
    let labels: Vec<usize> = rows.targets.iter().map(|&t| usize::from(t > 0.0)).collect();
    let problem = Problem {
        features: rows.features,
        actions: Some((rows.actions, rows.num_actions)),
        weights: rows.weights,
        rows: keep,
    };
    let response = Response::Classes {
        labels: &labels,
        num_classes: 2,
        criterion,
    };
    cart::grow(&problem, response, growth, |s| {
        if s[1] > s[0] { 1.0 } else { -1.0 }
    })
}

/// Fit a regression tree on the targets.
fn fit_values(rows: &Rows<'_>, growth: &Growth) -> Result<Tree<f64>, LearnerError> {
    rows.validate()?;
    let keep: Vec<usize> = (0..rows.len()).filter(|&i| rows.weights[i] > 0.0).collect();
    let problem = Problem {
        features: rows.features,
        actions: Some((rows.actions, rows.num_actions)),
        weights: rows.weights,
        rows: keep,
    };
    cart::grow(&problem, Response::Values(rows.targets), growth, |s| {
        s[1] / s[0]
    })
}

impl WeakLearner for ClassificationTree {
    type Model = ClassificationTreeModel;

    fn is_classifier(&self) -> bool {
        true
    }

    fn fit(
        &self,
        rows: &Rows<'_>,
        _rng: &mut dyn rand::RngCore,
    ) -> Result<ClassificationTreeModel, LearnerError> {
        self.check()?;
        let tree = fit_signs(rows, &self.growth(), self.criterion)?;
        Ok(ClassificationTreeModel { tree })
    }
}

/// `Ok(())` when every leaf of `tree` is `-1` or `+1`.
fn check_signs(tree: &Tree<f64>) -> Result<(), LearnerError> {
    for (i, node) in tree.nodes().iter().enumerate() {
        if let cart::Node::Leaf { value } = node
            && *value != 1.0
            && *value != -1.0
        {
            return Err(LearnerError::Model(format!(
                "classification leaf {i} has value {value}, not -1 or +1"
            )));
        }
    }
    Ok(())
}

/// `Ok(())` when `tree` reads the action (every weak model is a function of `(x, a)`).
fn check_has_actions(tree: &Tree<f64>) -> Result<(), LearnerError> {
    if tree.num_actions().is_none() {
        return Err(LearnerError::Model(
            "a weak-learner tree must record its number of actions".into(),
        ));
    }
    Ok(())
}

/// A fitted [`ClassificationTree`]: a tree over `(state features, action)` with leaves in
/// `{-1, +1}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TreeModelParts")]
pub struct ClassificationTreeModel {
    /// The tree.
    tree: Tree<f64>,
}

#[derive(Deserialize)]
struct TreeModelParts {
    tree: Tree<f64>,
}

impl TryFrom<TreeModelParts> for ClassificationTreeModel {
    type Error = LearnerError;
    fn try_from(p: TreeModelParts) -> Result<Self, LearnerError> {
        Self::new(p.tree)
    }
}

impl ClassificationTreeModel {
    /// A model from its tree, which must read the action and have leaves in `{-1, +1}`.
    pub fn new(tree: Tree<f64>) -> Result<Self, LearnerError> {
        check_has_actions(&tree)?;
        check_signs(&tree)?;
        Ok(ClassificationTreeModel { tree })
    }
    /// The tree.
    pub fn tree(&self) -> &Tree<f64> {
        &self.tree
    }
}

/// Evaluate a weak-learner tree: NaN when `features` is shorter than the tree reads (the
/// caller's [`WeakModel::check`] catches that up front).
fn eval(tree: &Tree<f64>, features: &[f64], action: usize) -> f64 {
    tree.leaf(features, action).copied().unwrap_or(f64::NAN)
}

/// Evaluate a weak-learner tree on a batch of rows, every action (see
/// [`WeakModel::predict_rows`]).
fn eval_rows(tree: &Tree<f64>, features: ArrayView2<'_, f64>, out: &mut [f64]) {
    let n = features.nrows();
    if n == 0 {
        return;
    }
    let k = out.len() / n;
    if k == 0
        || k * n != out.len()
        || !tree.for_each_row_action(features, k, |r, a, &v| out[r * k + a] = v)
    {
        out.fill(f64::NAN);
    }
}

/// Evaluate a weak-learner tree for every action at once (one walk of the shared path).
fn eval_actions(tree: &Tree<f64>, features: &[f64], out: &mut [f64]) {
    let n = out.len();
    if !tree.for_each_action(features, n, |a, &v| out[a] = v) {
        out.fill(f64::NAN);
    }
}

#[typetag::serde(name = "classification_tree")]
impl WeakModel for ClassificationTreeModel {
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        eval(&self.tree, features, action)
    }
    fn predict_actions(&self, features: &[f64], out: &mut [f64]) {
        eval_actions(&self.tree, features, out)
    }
    fn predict_rows(&self, features: ArrayView2<'_, f64>, out: &mut [f64]) {
        eval_rows(&self.tree, features, out)
    }
    fn check(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        self.tree.check_sizes(num_actions, feature_dim)
    }
}

/// A weighted CART regression tree over `(state features, action)`: a regressor.
///
/// Fits the targets by weighted least squares (criterion squared error); a leaf predicts the
/// weighted mean of its rows' targets. Rows with weight 0 are left out.
///
/// | parameter | default | requirement |
/// |---|---|---|
/// | `max_depth` | `None` (no cap) | `>= 1` when set |
/// | `min_samples_split` | 10 | `>= 2` (rows, by count) |
/// | `min_samples_leaf` | 1 | `>= 1` (rows, by count) |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct RegressionTree {
    /// How far the tree grows (defaults: no depth cap, 10, 1).
    #[serde(flatten)]
    pub growth: Growth,
}

impl RegressionTree {
    /// Set the maximum depth (`None`: no cap).
    pub fn with_max_depth(mut self, max_depth: Option<usize>) -> Self {
        self.growth.max_depth = max_depth;
        self
    }
    /// Set the fewest rows a node needs to be split.
    pub fn with_min_samples_split(mut self, n: usize) -> Self {
        self.growth.min_samples_split = n;
        self
    }
    /// Set the fewest rows a leaf may hold.
    pub fn with_min_samples_leaf(mut self, n: usize) -> Self {
        self.growth.min_samples_leaf = n;
        self
    }
}

impl ParamGuard for RegressionTree {
    fn check(&self) -> Result<(), ParamError> {
        self.growth.check()
    }
}

impl WeakLearner for RegressionTree {
    type Model = RegressionTreeModel;

    fn is_classifier(&self) -> bool {
        false
    }

    fn fit(
        &self,
        rows: &Rows<'_>,
        _rng: &mut dyn rand::RngCore,
    ) -> Result<RegressionTreeModel, LearnerError> {
        self.check()?;
        let tree = fit_values(rows, &self.growth)?;
        Ok(RegressionTreeModel { tree })
    }
}

/// A fitted [`RegressionTree`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TreeModelParts")]
pub struct RegressionTreeModel {
    tree: Tree<f64>,
}

impl TryFrom<TreeModelParts> for RegressionTreeModel {
    type Error = LearnerError;
    fn try_from(p: TreeModelParts) -> Result<Self, LearnerError> {
        Self::new(p.tree)
    }
}

impl RegressionTreeModel {
    /// A model from its tree, which must read the action.
    pub fn new(tree: Tree<f64>) -> Result<Self, LearnerError> {
        check_has_actions(&tree)?;
        Ok(RegressionTreeModel { tree })
    }
    /// The tree.
    pub fn tree(&self) -> &Tree<f64> {
        &self.tree
    }
}

#[typetag::serde(name = "regression_tree")]
impl WeakModel for RegressionTreeModel {
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        eval(&self.tree, features, action)
    }
    fn predict_actions(&self, features: &[f64], out: &mut [f64]) {
        eval_actions(&self.tree, features, out)
    }
    fn predict_rows(&self, features: ArrayView2<'_, f64>, out: &mut [f64]) {
        eval_rows(&self.tree, features, out)
    }
    fn check(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        self.tree.check_sizes(num_actions, feature_dim)
    }
}

/// A decision stump: one split on a state feature or on the action (a depth-1 tree).
///
/// With a classification criterion (gini, the default, or entropy) it is a **classifier** with
/// outputs in `{-1, +1}`, like the paper's trees (the booster then projects on signs); with
/// [`Criterion::SquaredError`] it is a **regressor** whose two leaves are weighted means. The
/// stump splits whenever it has at least two rows and a split leaving `min_samples_leaf` rows
/// on each side (there is no `min_samples_split`: a stump that refused to split would be a
/// constant).
///
/// | parameter | default | requirement |
/// |---|---|---|
/// | `criterion` | [`Criterion::Gini`] | any |
/// | `min_samples_leaf` | 1 | `>= 1` (rows, by count) |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Stump {
    /// Gini or entropy (a classifier) or squared error (a regressor). Default gini.
    pub criterion: Criterion,
    /// The fewest rows each side may hold. Default 1.
    pub min_samples_leaf: usize,
}

impl Default for Stump {
    fn default() -> Self {
        Stump {
            criterion: Criterion::Gini,
            min_samples_leaf: 1,
        }
    }
}

impl Stump {
    /// A regression stump (criterion squared error).
    pub fn regressor() -> Self {
        Stump {
            criterion: Criterion::SquaredError,
            ..Stump::default()
        }
    }
    /// Set the criterion.
    pub fn with_criterion(mut self, criterion: Criterion) -> Self {
        self.criterion = criterion;
        self
    }
    /// Set the fewest rows each side may hold.
    pub fn with_min_samples_leaf(mut self, n: usize) -> Self {
        self.min_samples_leaf = n;
        self
    }
    fn growth(&self) -> Growth {
        Growth {
            max_depth: Some(1),
            min_samples_split: 2,
            min_samples_leaf: self.min_samples_leaf,
        }
    }
}

impl ParamGuard for Stump {
    fn check(&self) -> Result<(), ParamError> {
        self.growth().check()
    }
}

impl WeakLearner for Stump {
    type Model = StumpModel;

    fn is_classifier(&self) -> bool {
        self.criterion.is_classification()
    }

    fn fit(
        &self,
        rows: &Rows<'_>,
        _rng: &mut dyn rand::RngCore,
    ) -> Result<StumpModel, LearnerError> {
        self.check()?;
        let tree = if self.is_classifier() {
            fit_signs(rows, &self.growth(), self.criterion)?
        } else {
            fit_values(rows, &self.growth())?
        };
        Ok(StumpModel { tree })
    }
}

/// A fitted [`Stump`]: a tree of depth at most 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TreeModelParts")]
pub struct StumpModel {
    tree: Tree<f64>,
}

impl TryFrom<TreeModelParts> for StumpModel {
    type Error = LearnerError;
    fn try_from(p: TreeModelParts) -> Result<Self, LearnerError> {
        Self::new(p.tree)
    }
}

impl StumpModel {
    /// A model from its tree, which must read the action and have depth at most 1.
    pub fn new(tree: Tree<f64>) -> Result<Self, LearnerError> {
        check_has_actions(&tree)?;
        if tree.depth() > 1 {
            return Err(LearnerError::Model(format!(
                "a stump has depth at most 1, this tree has depth {}",
                tree.depth()
            )));
        }
        Ok(StumpModel { tree })
    }
    /// The tree.
    pub fn tree(&self) -> &Tree<f64> {
        &self.tree
    }
}

#[typetag::serde(name = "stump")]
impl WeakModel for StumpModel {
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        eval(&self.tree, features, action)
    }
    fn predict_actions(&self, features: &[f64], out: &mut [f64]) {
        eval_actions(&self.tree, features, out)
    }
    fn predict_rows(&self, features: ArrayView2<'_, f64>, out: &mut [f64]) {
        eval_rows(&self.tree, features, out)
    }
    fn check(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        self.tree.check_sizes(num_actions, feature_dim)
    }
}
