//! The parameters every CART tree shares, declared once: the weak-learner trees
//! ([`ClassificationTree`](super::ClassificationTree), [`RegressionTree`](super::RegressionTree),
//! [`Stump`](super::Stump)), the multi-class tree of the baseline
//! ([`MultiClassTree`](super::MultiClassTree)) and the flat parameters of the apprentices built
//! on them all read their options from [`TreeParams`].
//!
//! The defaults are MATLAB `fitctree`'s (`algorithms.md`): split only nodes of at least 10 rows
//! (by count), leaves of at least 1 row, no depth cap, gini, and the action as a categorical input.

use serde::{Deserialize, Serialize};

use super::cart::{Criterion, Growth};
use super::encoding::ActionEncoding;
use crate::params::{ParamError, ParamGuard};

/// The options of a CART tree.
///
/// | field | default | requirement |
/// |---|---|---|
/// | `max_depth` | `None` (no cap) | `>= 1` when set; the root has depth 0, `1` is a stump |
/// | `min_samples_split` | 10 | `>= 2`; a node with fewer rows (by count) is a leaf |
/// | `min_samples_leaf` | 1 | `>= 1`; every leaf keeps at least this many rows (by count) |
/// | `min_weight_fraction_leaf` | 0 | in `[0, 0.5]`; every leaf keeps at least this fraction of the fit's total row weight (scikit-learn's meaning) |
/// | `criterion` | gini | gini or entropy for classifiers, squared error for regression trees |
/// | `action_encoding` | categorical | how the action enters a weak-learner tree ([`ActionEncoding`]) |
///
/// Each tree type refuses the options it cannot honour (a stump's depth is 1, a regression
/// tree splits by squared error, the multi-class tree has no action input).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TreeParams {
    /// The maximum depth, `None` for no cap. Default `None`.
    pub max_depth: Option<usize>,
    /// The fewest rows a node needs to be split. Default 10.
    pub min_samples_split: usize,
    /// The fewest rows a leaf may hold. Default 1.
    pub min_samples_leaf: usize,
    /// The smallest fraction of the fit's total row weight a leaf may hold. Default 0.
    pub min_weight_fraction_leaf: f64,
    /// The split criterion. Default gini.
    pub criterion: Criterion,
    /// How the action enters the tree. Default categorical (subset splits).
    pub action_encoding: ActionEncoding,
}

impl Default for TreeParams {
    fn default() -> Self {
        let g = Growth::default();
        TreeParams {
            max_depth: g.max_depth,
            min_samples_split: g.min_samples_split,
            min_samples_leaf: g.min_samples_leaf,
            min_weight_fraction_leaf: g.min_weight_fraction_leaf,
            criterion: Criterion::Gini,
            action_encoding: ActionEncoding::Categorical,
        }
    }
}

impl TreeParams {
    /// The growth rules of these parameters.
    pub fn growth(&self) -> Growth {
        Growth {
            max_depth: self.max_depth,
            min_samples_split: self.min_samples_split,
            min_samples_leaf: self.min_samples_leaf,
            min_weight_fraction_leaf: self.min_weight_fraction_leaf,
        }
    }

    /// `Ok(())` when `criterion` is a classification criterion.
    pub(crate) fn check_classification(&self) -> Result<(), ParamError> {
        if self.criterion.is_classification() {
            Ok(())
        } else {
            Err(ParamError::new(
                "criterion",
                self.criterion,
                "a classification tree needs gini or entropy (use the regression tree for squared-error)",
            ))
        }
    }
}

impl ParamGuard for TreeParams {
    /// The growth rules (the criterion and the encoding are checked by each tree type).
    fn check(&self) -> Result<(), ParamError> {
        self.growth().check()
    }
}

/// The `with_*` builders of a tree type whose options are its field `params: TreeParams`.
macro_rules! tree_builders {
    ($t:ty) => {
        impl $t {
            /// Set the maximum depth (`None`: no cap).
            pub fn with_max_depth(mut self, max_depth: Option<usize>) -> Self {
                self.params.max_depth = max_depth;
                self
            }
            /// Set the fewest rows a node needs to be split.
            pub fn with_min_samples_split(mut self, n: usize) -> Self {
                self.params.min_samples_split = n;
                self
            }
            /// Set the fewest rows a leaf may hold.
            pub fn with_min_samples_leaf(mut self, n: usize) -> Self {
                self.params.min_samples_leaf = n;
                self
            }
            /// Set the smallest fraction of the total row weight a leaf may hold.
            pub fn with_min_weight_fraction_leaf(mut self, fraction: f64) -> Self {
                self.params.min_weight_fraction_leaf = fraction;
                self
            }
            /// Set the split criterion.
            pub fn with_criterion(mut self, criterion: $crate::learners::Criterion) -> Self {
                self.params.criterion = criterion;
                self
            }
            /// Set how the action enters the tree.
            pub fn with_action_encoding(
                mut self,
                encoding: $crate::learners::ActionEncoding,
            ) -> Self {
                self.params.action_encoding = encoding;
                self
            }
            /// Every option at once.
            pub fn with_params(mut self, params: $crate::learners::TreeParams) -> Self {
                self.params = params;
                self
            }
        }
    };
}
pub(crate) use tree_builders;
