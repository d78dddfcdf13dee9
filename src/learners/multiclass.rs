//! A plain multi-class CART classifier of state features, for the "classification tree" baseline.
//!
//! [`MultiClassTree`] fits one tree on `(state features -> class)` rows, typically
//! `(s_i -> a_i)` over the expert data `D_E`, with the CART grower of [`cart`](super::cart)
//! (no action input). Its [`MultiClassTreeModel`] stores the weighted class distribution of each
//! leaf and is a [`Scorer`]: the score of action `a` in a state is the share of `a` in the
//! state's leaf, so the greedy policy (ties to the lowest action) is the leaf's majority class
//! with ties to the lowest class.
//!
//! ## References
//! - L. Breiman, J. H. Friedman, R. A. Olshen, C. J. Stone. *Classification and Regression
//!   Trees*. Wadsworth, 1984.
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. (Section 5: the classification-tree
//!   baseline.)

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use super::cart::{self, Inputs, Node, Problem, Response, Tree};
use super::tree_params::{TreeParams, tree_builders};
use super::{LearnerError, Rows};
use crate::base::argmax_lowest;
use crate::model::Scorer;
use crate::params::{ParamError, ParamGuard};

/// A weighted multi-class CART classifier of state features.
///
/// Its options are the shared [`TreeParams`] (defaults: no depth cap, split nodes of at least
/// 10 rows by count, leaves of at least 1 row, no weight rule, gini), set with the `with_*`
/// builders; the criterion must be gini or entropy, and `action_encoding` must stay
/// categorical (the tree has no action input).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct MultiClassTree {
    /// The options.
    pub params: TreeParams,
}

tree_builders!(MultiClassTree);

impl ParamGuard for MultiClassTree {
    fn check(&self) -> Result<(), ParamError> {
        self.params.check()?;
        self.params.check_classification()?;
        if !self.params.action_encoding.is_categorical() {
            return Err(ParamError::new(
                "action_encoding",
                self.params.action_encoding,
                "the multi-class tree has no action input",
            ));
        }
        Ok(())
    }
}

impl MultiClassTree {
    /// Fit `features.row(i) -> labels[i]` (`labels[i] < num_classes`), row `i` weighted by
    /// `weights[i]` (all 1 when `None`). Rows of weight 0 are left out.
    ///
    /// Errors: a bad parameter; lengths that disagree; a NaN or infinite feature; a label out of
    /// range (reported as [`LearnerError::Action`], since the labels of the baseline are
    /// actions); a negative or non-finite weight; no row of positive weight.
    pub fn fit(
        &self,
        features: ArrayView2<'_, f64>,
        labels: &[usize],
        num_classes: usize,
        weights: Option<&[f64]>,
    ) -> Result<MultiClassTreeModel, LearnerError> {
        self.check()?;
        let ones;
        let weights = match weights {
            Some(w) => w,
            None => {
                ones = vec![1.0; labels.len()];
                &ones
            }
        };
        // The same checks as a weak learner's rows, with the labels in the action's place.
        let no_targets = vec![0.0; labels.len()];
        Rows {
            features,
            actions: labels,
            num_actions: num_classes,
            targets: &no_targets,
            weights,
        }
        .validate()?;
        let keep: Vec<usize> = (0..labels.len()).filter(|&i| weights[i] > 0.0).collect();
        let problem = Problem {
            inputs: Inputs::Rows(features),
            actions: None,
            weights,
            rows: keep,
        };
        let response = Response::Classes {
            labels,
            num_classes,
            criterion: self.params.criterion,
        };
        let tree = cart::grow(&problem, response, &self.params.growth(), |s| {
            let w: f64 = s.iter().sum();
            s.iter().map(|v| v / w).collect::<Vec<f64>>()
        })?;
        Ok(MultiClassTreeModel { num_classes, tree })
    }
}

/// A fitted [`MultiClassTree`]: each leaf holds its weighted class distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MultiClassParts")]
pub struct MultiClassTreeModel {
    num_classes: usize,
    tree: Tree<Vec<f64>>,
}

#[derive(Deserialize)]
struct MultiClassParts {
    num_classes: usize,
    tree: Tree<Vec<f64>>,
}

impl TryFrom<MultiClassParts> for MultiClassTreeModel {
    type Error = LearnerError;
    fn try_from(p: MultiClassParts) -> Result<Self, LearnerError> {
        Self::new(p.num_classes, p.tree)
    }
}

impl MultiClassTreeModel {
    /// A model from its parts: a tree of state features only whose leaves hold `num_classes`
    /// class shares each.
    pub fn new(num_classes: usize, tree: Tree<Vec<f64>>) -> Result<Self, LearnerError> {
        if tree.num_actions().is_some() {
            return Err(LearnerError::Model(
                "a multi-class tree reads state features only (no action input)".into(),
            ));
        }
        for (i, node) in tree.nodes().iter().enumerate() {
            if let Node::Leaf { value } = node
                && value.len() != num_classes
            {
                return Err(LearnerError::Model(format!(
                    "leaf {i} has {} class shares for {num_classes} classes",
                    value.len()
                )));
            }
        }
        Ok(MultiClassTreeModel { num_classes, tree })
    }

    /// The number of classes.
    pub fn num_classes(&self) -> usize {
        self.num_classes
    }

    /// The tree.
    pub fn tree(&self) -> &Tree<Vec<f64>> {
        &self.tree
    }

    /// The class distribution of the leaf `features` falls into; `None` when `features` is
    /// shorter than the tree reads.
    pub fn probabilities(&self, features: &[f64]) -> Option<&[f64]> {
        self.tree.leaf(features, 0).map(Vec::as_slice)
    }

    /// The predicted class: the leaf's majority, ties to the lowest class; `None` when
    /// `features` is shorter than the tree reads.
    pub fn predict(&self, features: &[f64]) -> Option<usize> {
        self.probabilities(features).map(argmax_lowest)
    }
}

#[typetag::serde(name = "multiclass_tree")]
impl Scorer for MultiClassTreeModel {
    fn scores(&self, _state: usize, features: &[f64], out: &mut [f64]) {
        match self.probabilities(features) {
            Some(p) if p.len() == out.len() => out.copy_from_slice(p),
            _ => out.iter_mut().for_each(|o| *o = f64::NAN),
        }
    }

    fn check(
        &self,
        _num_states: usize,
        num_actions: usize,
        feature_dim: usize,
    ) -> Result<(), String> {
        if self.num_classes != num_actions {
            return Err(format!(
                "the tree has {} classes, the task has {num_actions} actions",
                self.num_classes
            ));
        }
        self.tree.check_sizes(num_actions, feature_dim)
    }
}
