//! How the action enters a weak-learner tree: as a categorical input (subset splits), as one-hot
//! columns, or as one ordinal column.
//!
//! The categorical encoding is the grower's own (see [`cart`](super::cart)): the tree reads the
//! action directly. The two others append columns to the state's features before growing, and
//! the fitted model appends the same columns before every prediction ([`Encoded`]), so the
//! grower sees an ordinary feature matrix:
//!
//! | encoding | extra columns of `(x, a)` |
//! |---|---|
//! | `onehot` | `k` columns, column `d + b` is `1` when `a == b`, else `0` (as a scikit-learn user would write) |
//! | `ordinal` | one column, the action index `a` as a number |

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use super::cart::Tree;

/// How the action enters a weak-learner tree.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionEncoding {
    /// A categorical input split by subsets (Breiman's ordering). The default.
    #[default]
    Categorical,
    /// One 0/1 column per action.
    Onehot,
    /// The action index as one numeric column.
    Ordinal,
}

impl ActionEncoding {
    /// The name, as parameters spell it.
    pub fn name(self) -> &'static str {
        match self {
            ActionEncoding::Categorical => "categorical",
            ActionEncoding::Onehot => "onehot",
            ActionEncoding::Ordinal => "ordinal",
        }
    }

    /// `true` for the categorical encoding (the tree reads the action itself).
    pub fn is_categorical(&self) -> bool {
        *self == ActionEncoding::Categorical
    }
}

impl std::fmt::Display for ActionEncoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a fitted tree with a non-categorical encoding appends to the state's features: the
/// encoding and the number of actions. Saved with the model (absent for a categorical tree, so
/// such models save as before).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Encoded {
    /// `onehot` or `ordinal`.
    pub encoding: ActionEncoding,
    /// The number of actions.
    pub num_actions: usize,
}

impl Encoded {
    /// The number of columns appended to the state's features.
    pub fn extra(&self) -> usize {
        match self.encoding {
            ActionEncoding::Categorical => 0,
            ActionEncoding::Onehot => self.num_actions,
            ActionEncoding::Ordinal => 1,
        }
    }

    /// Append the columns of `action` to `out`.
    fn push(&self, action: usize, out: &mut Vec<f64>) {
        match self.encoding {
            ActionEncoding::Categorical => {}
            ActionEncoding::Onehot => {
                out.extend((0..self.num_actions).map(|b| if b == action { 1.0 } else { 0.0 }))
            }
            ActionEncoding::Ordinal => out.push(action as f64),
        }
    }

    /// The encoded inputs of training rows: each row's features followed by its action's
    /// columns.
    pub(crate) fn rows(&self, features: ArrayView2<'_, f64>, actions: &[usize]) -> Array2<f64> {
        let (n, d) = features.dim();
        let width = d + self.extra();
        let mut flat = Vec::with_capacity(n * width);
        for (row, &a) in features.rows().into_iter().zip(actions) {
            flat.extend(row.iter().copied());
            self.push(a, &mut flat);
        }
        Array2::from_shape_vec((n, width), flat).expect("n x width values")
    }

    /// The leaf value of `(features, action)`; NaN when `features` is shorter than the tree
    /// reads.
    pub(crate) fn eval(&self, tree: &Tree<f64>, features: &[f64], action: usize) -> f64 {
        let mut x = Vec::with_capacity(features.len() + self.extra());
        x.extend_from_slice(features);
        self.push(action, &mut x);
        tree.leaf(&x, 0).copied().unwrap_or(f64::NAN)
    }

    /// The leaf values of every action of `features` into `out`.
    pub(crate) fn eval_actions(&self, tree: &Tree<f64>, features: &[f64], out: &mut [f64]) {
        let mut x = Vec::with_capacity(features.len() + self.extra());
        for (a, o) in out.iter_mut().enumerate() {
            x.clear();
            x.extend_from_slice(features);
            self.push(a, &mut x);
            *o = tree.leaf(&x, 0).copied().unwrap_or(f64::NAN);
        }
    }

    /// The leaf values of every row and action (`out[r * k + a]`).
    pub(crate) fn eval_rows(
        &self,
        tree: &Tree<f64>,
        features: ArrayView2<'_, f64>,
        out: &mut [f64],
    ) {
        let n = features.nrows();
        if n == 0 {
            return;
        }
        let k = out.len() / n;
        if k * n != out.len() {
            out.fill(f64::NAN);
            return;
        }
        let mut row = Vec::new();
        for (r, chunk) in out.chunks_mut(k).enumerate() {
            row.clear();
            row.extend(features.row(r).iter().copied());
            self.eval_actions(tree, &row, chunk);
        }
    }

    /// `Ok(())` when the tree and the encoding fit a task of these sizes.
    pub(crate) fn check(
        &self,
        tree: &Tree<f64>,
        num_actions: usize,
        feature_dim: usize,
    ) -> Result<(), String> {
        if self.num_actions != num_actions {
            return Err(format!(
                "the tree was fitted on {} actions, the task has {num_actions}",
                self.num_actions
            ));
        }
        tree.check_sizes(num_actions, feature_dim + self.extra())
    }
}
