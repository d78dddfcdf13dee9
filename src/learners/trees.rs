//! The built-in tree weak learners: the paper's classification tree, a regression tree, a stump.
//!
//! Each is the CART grower of [`cart`](super::cart) on [`Rows`] whose inputs are the state's
//! features and the action (by default a categorical input, split by subsets; one-hot or ordinal
//! columns with `action_encoding`, see [`encoding`](super::encoding)); see that module for the
//! splits, the criteria and the tie rules. Their options are the shared [`TreeParams`].
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. (Section 4: weighted classification
//!   trees as the weak learners.)
//! - L. Breiman, J. H. Friedman, R. A. Olshen, C. J. Stone. *Classification and Regression
//!   Trees*. Wadsworth, 1984.

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use super::cart::{self, Criterion, Inputs, PointCodes, Problem, Response, Tree};
use super::encoding::{ActionEncoding, Encoded};
use super::tree_params::{TreeParams, tree_builders};
use super::{LearnerError, PointRows, RoundFitter, Rows, WeakLearner, WeakModel};
use crate::params::{ParamError, ParamGuard};

/// The paper's weak learner: a weighted CART classification tree with outputs in `{-1, +1}`.
///
/// A classifier (see [`Rows`]): row `i` has class `sign(targets[i])` and weight `weights[i]`;
/// rows with a zero target or weight are left out. A leaf outputs `+1` when its `+1` rows
/// outweigh its `-1` rows, else `-1` (a tie gives `-1`, the lower class).
///
/// Its options are the shared [`TreeParams`] (defaults: no depth cap, split nodes of at least
/// 10 rows by count, leaves of at least 1 row, no weight rule, gini, categorical action), set with
/// the `with_*` builders; the criterion must be gini or entropy.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ClassificationTree {
    /// The options.
    pub params: TreeParams,
}

tree_builders!(ClassificationTree);

impl ParamGuard for ClassificationTree {
    fn check(&self) -> Result<(), ParamError> {
        self.params.check()?;
        self.params.check_classification()
    }
}

/// The rows a weak-learner tree grows on: the state features with the action (categorical), or
/// the features with the action's encoded columns and no action input.
fn encoded_problem<'a, 'b: 'a>(
    rows: &Rows<'b>,
    encoding: ActionEncoding,
    encoded: &'a Option<Array2<f64>>,
    keep: Vec<usize>,
) -> Problem<'a> {
    match encoded {
        Some(x) => Problem {
            inputs: Inputs::Rows(x.view()),
            actions: None,
            weights: rows.weights,
            rows: keep,
        },
        None => {
            debug_assert!(encoding.is_categorical());
            Problem {
                inputs: Inputs::Rows(rows.features),
                actions: Some((rows.actions, rows.num_actions)),
                weights: rows.weights,
                rows: keep,
            }
        }
    }
}

/// The encoding a fit with `encoding` records in its model (`None`: categorical).
fn encoding_of(rows: &Rows<'_>, encoding: ActionEncoding) -> Option<Encoded> {
    (!encoding.is_categorical()).then_some(Encoded {
        encoding,
        num_actions: rows.num_actions,
    })
}

/// What a weak-learner tree fits: the signs of the targets (a classifier) or their values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fit {
    /// A `{-1, +1}` tree on the signs, rows weighted.
    Signs,
    /// A regression tree on the values.
    Values,
}

impl Fit {
    /// The rows a tree keeps: positive weight, and a non-zero target for signs.
    fn keep(self, targets: &[f64], weights: &[f64]) -> Vec<usize> {
        (0..weights.len())
            .filter(|&i| weights[i] > 0.0 && (self == Fit::Values || targets[i] != 0.0))
            .collect()
    }

    /// Grow the tree on `problem` (its rows kept by [`keep`](Self::keep)), `targets` indexed
    /// like its arrays.
    fn grow(
        self,
        problem: &Problem<'_>,
        targets: &[f64],
        params: &TreeParams,
    ) -> Result<Tree<f64>, LearnerError> {
        if problem.rows.is_empty() {
            return Err(LearnerError::Empty);
        }
        match self {
            Fit::Signs => {
                let labels: Vec<usize> = targets.iter().map(|&t| usize::from(t > 0.0)).collect();
                let response = Response::Classes {
                    labels: &labels,
                    num_classes: 2,
                    criterion: params.criterion,
                };
                cart::grow(problem, response, &params.growth(), |s| {
                    if s[1] > s[0] { 1.0 } else { -1.0 }
                })
            }
            Fit::Values => cart::grow(problem, Response::Values(targets), &params.growth(), |s| {
                s[1] / s[0]
            }),
        }
    }

    /// Fit the tree on `rows`, with its encoding.
    fn rows(
        self,
        rows: &Rows<'_>,
        params: &TreeParams,
    ) -> Result<(Tree<f64>, Option<Encoded>), LearnerError> {
        rows.validate()?;
        let keep = self.keep(rows.targets, rows.weights);
        let encoded = encoding_of(rows, params.action_encoding);
        let x = encoded.map(|e| e.rows(rows.features, rows.actions));
        let problem = encoded_problem(rows, params.action_encoding, &x, keep);
        Ok((self.grow(&problem, rows.targets, params)?, encoded))
    }
}

/// The [`RoundFitter`] of the tree learners: with the categorical action (the default), the
/// points' features are encoded once ([`PointCodes`]) and every round's tree grows from those
/// codes, the same tree bit for bit as [`Fit::rows`] on the gathered rows (the encoding of a
/// fit depends on the values present among its rows only). With encoded action columns, or on
/// rows that fail the checks (so that the errors are the same), a round gathers its rows'
/// features and fits them.
struct TreeRounds<'a, L> {
    learner: &'a L,
    fit: Fit,
    params: TreeParams,
    points: ArrayView2<'a, f64>,
    /// The points' codes, made at the first round (`None` after it: not categorical, or some
    /// feature is not finite).
    codes: Option<Option<PointCodes>>,
    /// The gathered features of a round that takes the general path.
    features: Vec<f64>,
}

impl<'a, L: WeakLearner + ParamGuard> TreeRounds<'a, L> {
    fn new(learner: &'a L, fit: Fit, params: TreeParams, points: ArrayView2<'a, f64>) -> Self {
        TreeRounds {
            learner,
            fit,
            params,
            points,
            codes: None,
            features: Vec::new(),
        }
    }
}

impl<L: WeakLearner + ParamGuard> RoundFitter<L::Model> for TreeRounds<'_, L>
where
    L::Model: Grown,
{
    fn fit(
        &mut self,
        rows: &PointRows<'_>,
        rng: &mut dyn rand::RngCore,
    ) -> Result<L::Model, LearnerError> {
        let (points, params) = (self.points, &self.params);
        let codes = self.codes.get_or_insert_with(|| {
            let finite = points.iter().fold(true, |ok, v| ok & v.is_finite());
            (params.action_encoding.is_categorical() && finite).then(|| PointCodes::new(points))
        });
        match codes {
            Some(codes) if self.learner.check().is_ok() && rows.is_valid(codes.num_points()) => {
                let problem = Problem {
                    inputs: Inputs::Points {
                        codes,
                        point: rows.point,
                    },
                    actions: Some((rows.actions, rows.num_actions)),
                    weights: rows.weights,
                    rows: self.fit.keep(rows.targets, rows.weights),
                };
                let tree = self.fit.grow(&problem, rows.targets, params)?;
                Ok(L::Model::grown(tree, None))
            }
            _ => self
                .learner
                .fit(&rows.gather(points, &mut self.features)?, rng),
        }
    }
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
        let (tree, encoded) = Fit::Signs.rows(rows, &self.params)?;
        Ok(ClassificationTreeModel::grown(tree, encoded))
    }

    fn round_fitter<'a>(
        &'a self,
        points: ArrayView2<'a, f64>,
    ) -> Box<dyn RoundFitter<ClassificationTreeModel> + 'a> {
        Box::new(TreeRounds::new(self, Fit::Signs, self.params, points))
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

/// `Ok(())` when `tree` reads the action (every weak model is a function of `(x, a)`): as a
/// categorical input, or through its encoded columns.
fn check_has_actions(tree: &Tree<f64>, encoded: Option<&Encoded>) -> Result<(), LearnerError> {
    match encoded {
        None if tree.num_actions().is_none() => Err(LearnerError::Model(
            "a weak-learner tree must record its number of actions".into(),
        )),
        Some(e) if e.encoding.is_categorical() || tree.num_actions().is_some() => {
            Err(LearnerError::Model(
                "an encoded weak-learner tree reads the action through its columns only (onehot or ordinal, no action input)".into(),
            ))
        }
        Some(e) if tree.num_features() < e.extra() => Err(LearnerError::Model(format!(
            "an {} tree over {} actions reads at least {} columns, this one {}",
            e.encoding,
            e.num_actions,
            e.extra(),
            tree.num_features()
        ))),
        _ => Ok(()),
    }
}

/// The saved form of every weak-learner tree model: the tree, and its action encoding when it
/// is not categorical (absent otherwise, so categorical models save as they always have).
#[derive(Deserialize)]
struct TreeModelParts {
    tree: Tree<f64>,
    #[serde(default)]
    encoded: Option<Encoded>,
}

/// Evaluate a weak-learner tree: NaN when `features` is shorter than the tree reads (the
/// caller's [`WeakModel::check`] catches that up front).
fn eval(tree: &Tree<f64>, encoded: Option<&Encoded>, features: &[f64], action: usize) -> f64 {
    match encoded {
        Some(e) => e.eval(tree, features, action),
        None => tree.leaf(features, action).copied().unwrap_or(f64::NAN),
    }
}

/// Evaluate a weak-learner tree on a batch of rows, every action (see
/// [`WeakModel::predict_rows`]).
fn eval_rows(
    tree: &Tree<f64>,
    encoded: Option<&Encoded>,
    features: ArrayView2<'_, f64>,
    out: &mut [f64],
) {
    if let Some(e) = encoded {
        return e.eval_rows(tree, features, out);
    }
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

/// Add `scale` times a weak-learner tree's values on a batch of rows, every action, to `out`
/// (see [`WeakModel::add_rows`]): each leaf value is added where the batch walk reaches it
/// (every row and action once), the same operation as adding the values of [`eval_rows`].
fn add_rows(
    tree: &Tree<f64>,
    encoded: Option<&Encoded>,
    features: ArrayView2<'_, f64>,
    scale: f64,
    out: &mut [f64],
) {
    let n = features.nrows();
    if encoded.is_some() || n == 0 {
        return super::add_predicted(out, scale, |buf| eval_rows(tree, encoded, features, buf));
    }
    let k = out.len() / n;
    if k == 0
        || k * n != out.len()
        || !tree.for_each_row_action(features, k, |r, a, &v| out[r * k + a] += scale * v)
    {
        // what adding eval_rows's NaN gives
        out.fill(f64::NAN);
    }
}

/// Evaluate a weak-learner tree for every action at once (one walk of the shared path).
fn eval_actions(tree: &Tree<f64>, encoded: Option<&Encoded>, features: &[f64], out: &mut [f64]) {
    if let Some(e) = encoded {
        return e.eval_actions(tree, features, out);
    }
    let n = out.len();
    if !tree.for_each_action(features, n, |a, &v| out[a] = v) {
        out.fill(f64::NAN);
    }
}

/// `Ok(())` when a weak-learner tree fits a task of these sizes.
fn check_sizes(
    tree: &Tree<f64>,
    encoded: Option<&Encoded>,
    num_actions: usize,
    feature_dim: usize,
) -> Result<(), String> {
    match encoded {
        Some(e) => e.check(tree, num_actions, feature_dim),
        None => tree.check_sizes(num_actions, feature_dim),
    }
}

/// A weak-learner tree model from the tree its learner grew and the encoding it grew it with
/// (valid by construction: the public constructors check).
trait Grown {
    fn grown(tree: Tree<f64>, encoded: Option<Encoded>) -> Self;
}

/// A fitted weak-learner tree model type: the tree and its encoding, saved under its typetag
/// name, checked on construction by `$check`.
macro_rules! tree_model {
    ($(#[$doc:meta])* $model:ident, $tag:literal, $check:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(try_from = "TreeModelParts")]
        pub struct $model {
            /// The tree.
            tree: Tree<f64>,
            /// The action's encoding, when not categorical.
            #[serde(default, skip_serializing_if = "Option::is_none")]
            encoded: Option<Encoded>,
        }

        impl Grown for $model {
            fn grown(tree: Tree<f64>, encoded: Option<Encoded>) -> Self {
                $model { tree, encoded }
            }
        }

        impl TryFrom<TreeModelParts> for $model {
            type Error = LearnerError;
            fn try_from(p: TreeModelParts) -> Result<Self, LearnerError> {
                Self::encoded(p.tree, p.encoded)
            }
        }

        impl $model {
            /// A model from its tree, which must read the action (a categorical input).
            pub fn new(tree: Tree<f64>) -> Result<Self, LearnerError> {
                Self::encoded(tree, None)
            }
            /// A model from its tree and the encoding of its action columns (`None`: the tree
            /// reads the action as a categorical input).
            pub fn encoded(tree: Tree<f64>, encoded: Option<Encoded>) -> Result<Self, LearnerError> {
                check_has_actions(&tree, encoded.as_ref())?;
                let check: fn(&Tree<f64>) -> Result<(), LearnerError> = $check;
                check(&tree)?;
                Ok($model { tree, encoded })
            }
            /// The tree.
            pub fn tree(&self) -> &Tree<f64> {
                &self.tree
            }
            /// The encoding of the action's columns (`None`: categorical).
            pub fn encoding(&self) -> Option<&Encoded> {
                self.encoded.as_ref()
            }
        }

        #[typetag::serde(name = $tag)]
        impl WeakModel for $model {
            fn predict(&self, features: &[f64], action: usize) -> f64 {
                eval(&self.tree, self.encoded.as_ref(), features, action)
            }
            fn predict_actions(&self, features: &[f64], out: &mut [f64]) {
                eval_actions(&self.tree, self.encoded.as_ref(), features, out)
            }
            fn predict_rows(&self, features: ArrayView2<'_, f64>, out: &mut [f64]) {
                eval_rows(&self.tree, self.encoded.as_ref(), features, out)
            }
            fn add_rows(&self, features: ArrayView2<'_, f64>, scale: f64, out: &mut [f64]) {
                add_rows(&self.tree, self.encoded.as_ref(), features, scale, out)
            }
            fn check(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
                check_sizes(&self.tree, self.encoded.as_ref(), num_actions, feature_dim)
            }
        }
    };
}

tree_model!(
    /// A fitted [`ClassificationTree`]: a tree over `(state features, action)` with leaves in
    /// `{-1, +1}`.
    ClassificationTreeModel,
    "classification_tree",
    check_signs
);

/// A weighted CART regression tree over `(state features, action)`: a regressor.
///
/// Fits the targets by weighted least squares (criterion squared error, the only one it
/// accepts); a leaf predicts the weighted mean of its rows' targets. Rows with weight 0 are left
/// out. Its options are the shared [`TreeParams`], with the criterion `squared-error` by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RegressionTree {
    /// The options.
    pub params: TreeParams,
}

impl Default for RegressionTree {
    fn default() -> Self {
        RegressionTree {
            params: TreeParams {
                criterion: Criterion::SquaredError,
                ..TreeParams::default()
            },
        }
    }
}

tree_builders!(RegressionTree);

impl ParamGuard for RegressionTree {
    fn check(&self) -> Result<(), ParamError> {
        self.params.check()?;
        if self.params.criterion != Criterion::SquaredError {
            return Err(ParamError::new(
                "criterion",
                self.params.criterion,
                "the regression tree splits by squared error only",
            ));
        }
        Ok(())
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
        let (tree, encoded) = Fit::Values.rows(rows, &self.params)?;
        Ok(RegressionTreeModel::grown(tree, encoded))
    }

    fn round_fitter<'a>(
        &'a self,
        points: ArrayView2<'a, f64>,
    ) -> Box<dyn RoundFitter<RegressionTreeModel> + 'a> {
        Box::new(TreeRounds::new(self, Fit::Values, self.params, points))
    }
}

tree_model!(
    /// A fitted [`RegressionTree`].
    RegressionTreeModel,
    "regression_tree",
    |_| Ok(())
);

/// A decision stump: one split on a state feature or on the action (a depth-1 tree).
///
/// With a classification criterion (gini, the default, or entropy) it is a **classifier** with
/// outputs in `{-1, +1}`, like the paper's trees (the booster then projects on signs); with
/// [`Criterion::SquaredError`] it is a **regressor** whose two leaves are weighted means. The
/// stump splits whenever it has at least two rows and a split leaving `min_samples_leaf` rows
/// (and `min_weight_fraction_leaf` of the weight) on each side: its [`TreeParams`] have
/// `max_depth = 1` and `min_samples_split = 2`, and it refuses other values (a stump that refused
/// to split would be a constant).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Stump {
    /// The options (`max_depth` 1 and `min_samples_split` 2, fixed).
    pub params: TreeParams,
}

impl Default for Stump {
    fn default() -> Self {
        Stump {
            params: TreeParams {
                max_depth: Some(1),
                min_samples_split: 2,
                ..TreeParams::default()
            },
        }
    }
}

tree_builders!(Stump);

impl Stump {
    /// A regression stump (criterion squared error).
    pub fn regressor() -> Self {
        Stump::default().with_criterion(Criterion::SquaredError)
    }
}

impl ParamGuard for Stump {
    fn check(&self) -> Result<(), ParamError> {
        if self.params.max_depth != Some(1) {
            return Err(ParamError::new(
                "max_depth",
                format!("{:?}", self.params.max_depth),
                "a stump has depth 1",
            ));
        }
        if self.params.min_samples_split != 2 {
            return Err(ParamError::new(
                "min_samples_split",
                self.params.min_samples_split,
                "a stump splits any node of at least 2 rows",
            ));
        }
        self.params.check()
    }
}

impl WeakLearner for Stump {
    type Model = StumpModel;

    fn is_classifier(&self) -> bool {
        self.params.criterion.is_classification()
    }

    fn fit(
        &self,
        rows: &Rows<'_>,
        _rng: &mut dyn rand::RngCore,
    ) -> Result<StumpModel, LearnerError> {
        self.check()?;
        let (tree, encoded) = self.kind().rows(rows, &self.params)?;
        Ok(StumpModel::grown(tree, encoded))
    }

    fn round_fitter<'a>(
        &'a self,
        points: ArrayView2<'a, f64>,
    ) -> Box<dyn RoundFitter<StumpModel> + 'a> {
        Box::new(TreeRounds::new(self, self.kind(), self.params, points))
    }
}

impl Stump {
    /// What the stump fits.
    fn kind(&self) -> Fit {
        if self.is_classifier() {
            Fit::Signs
        } else {
            Fit::Values
        }
    }
}

/// `Ok(())` when `tree` has depth at most 1.
fn check_stump(tree: &Tree<f64>) -> Result<(), LearnerError> {
    if tree.depth() > 1 {
        return Err(LearnerError::Model(format!(
            "a stump has depth at most 1, this tree has depth {}",
            tree.depth()
        )));
    }
    Ok(())
}

tree_model!(
    /// A fitted [`Stump`]: a tree of depth at most 1.
    StumpModel,
    "stump",
    check_stump
);
