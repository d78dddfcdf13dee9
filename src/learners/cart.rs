//! The CART core: one weighted tree grower behind every built-in tree.
//!
//! One grower fits a binary tree (Breiman et al. 1984) to weighted rows whose inputs are real state
//! features and, optionally, the action as a **categorical** input. Every built-in tree
//! ([`ClassificationTree`](super::ClassificationTree), [`RegressionTree`](super::RegressionTree),
//! [`Stump`](super::Stump), [`MultiClassTree`](super::MultiClassTree)) is this one grower with a
//! different response and leaf rule; the fitted result is a [`Tree`], a plain serde-derived
//! node list that any model type wraps.
//!
//! # Splits
//! - **A feature** `f` splits at a threshold `t`: rows with `x[f] <= t` go left. Thresholds are
//!   the midpoints between consecutive distinct values present at the node (`lo + (hi - lo)/2`,
//!   or `lo` if that rounds up to `hi`), as in scikit-learn and smartcore.
//! - **The action** splits into a subset `A_L` (left) and its complement. The best subset is
//!   found with Breiman's ordering trick: sort the actions present at the node by the share of
//!   class `+1` (two classes) or by the mean target (regression), ties by action index, and scan
//!   the `k - 1` prefixes of that order. This is *exact* (it finds the best of all
//!   `2^(k-1) - 1` subsets) for two-class problems under any concave impurity, gini and entropy
//!   included (Breiman et al. 1984), and for squared error (Fisher 1958); see Hastie et al.
//!   (2009, Section 9.2.4). One-hot
//!   columns would need up to `k - 1` nested splits to isolate a subset and would split the
//!   data thinner on the way; subset splits cost one node. The multi-class tree has no action
//!   input, so the trick is never needed where it is not exact.
//!   Actions absent from the node's rows go to the child with the larger total weight (left on
//!   a tie), so an unseen action gets the prediction that covers most of the node.
//!
//! # Criteria
//! With `W_L`, `W_R` the children's weights and `W = W_L + W_R`, the impurity decrease of a split
//! is, for
//! - **gini**: `W_L W_R / W * sum_c (p_Lc - p_Rc)^2` (equal to the decrease of
//!   `sum_node W (1 - sum_c p_c^2)`; written without cancellation);
//! - **entropy**: `sum_c [ w_Lc ln(p_Lc / p_c) + w_Rc ln(p_Rc / p_c) ]` (the decrease of
//!   `sum_node W H(p)`, in nats);
//! - **squared error**: `W_L W_R / W * (mean_L - mean_R)^2` (the decrease of the weighted sum of
//!   squared errors).
//!
//! # Growth
//! A node is split when it has at least `min_samples_split` rows (a count, not a weight), lies
//! above `max_depth` (the root has depth 0; `max_depth = 1` is a stump), is not pure (one class
//! with positive weight, or one target value), and has a split leaving at least
//! `min_samples_leaf` rows on each side (and, when `min_weight_fraction_leaf = f > 0`, a weight of
//! at least `2 f W`, with a split keeping at least `f W` on each side, `W` the fit's total row
//! weight). The best such split is taken even when its decrease is
//! zero (as scikit-learn and smartcore do). Rows of weight 0 are left out entirely (they count
//! for nothing, not even the sizes). A candidate whose side weights are not positive, which
//! only rounding can cause (weights spanning more than about `1e15`), is skipped.
//!
//! # Ties
//! Candidates are scanned feature by feature (`0, 1, ...`), the action last, thresholds in
//! increasing order, action prefixes in the order above. A candidate replaces the best so far
//! only when its decrease exceeds it by more than `1e-10` times the node's impurity, so among
//! equal splits (up to rounding) the **lowest feature, then the lowest threshold** wins, and a
//! feature split wins over an equal action split.
//!
//! # Speed
//! Features are encoded once per fit as bin codes over their sorted distinct values (a counting
//! pass for small integer grids, one sort otherwise). A node that may be split has a histogram
//! of its rows per column (each feature, then the action): per bin, the class weights and class
//! row counts, or the weight, weighted target sum and row count. The smaller child's histogram
//! is one pass over its rows; the larger child's is the parent's minus the smaller's. Counts
//! stay exact, and a class without rows is reset to weight exactly 0, so purity and the size
//! rules are exact; leaf values are summed exactly from the leaf's rows. Scanning a column costs
//! its number of bins, so nothing is sorted per node, except for a feature with more distinct
//! values than four times the node's rows (real-valued features at small nodes), whose node
//! codes are sorted instead (cheaper than a histogram there). A tree costs
//! `O(n x columns x depth)`.
//!
//! ## References
//! - L. Breiman, J. H. Friedman, R. A. Olshen, C. J. Stone. *Classification and Regression
//!   Trees*. Wadsworth, 1984.
//! - W. D. Fisher. On grouping for maximum homogeneity. *Journal of the American Statistical
//!   Association* 53(284):789-798, 1958.
//! - T. Hastie, R. Tibshirani, J. Friedman. *The Elements of Statistical Learning*, 2nd ed.
//!   Springer, 2009. (Section 9.2.4: categorical predictors, the ordering of the classes.)

use std::fmt::Debug;

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use super::LearnerError;
use crate::params::{ParamError, ParamGuard};

/// A split criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// Gini impurity `1 - sum_c p_c^2` (classification). The default.
    #[default]
    Gini,
    /// Entropy `-sum_c p_c ln p_c` (classification).
    Entropy,
    /// Weighted squared error around the mean (regression).
    SquaredError,
}

impl Criterion {
    /// The name, as the command line and saved parameters spell it.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Gini => "gini",
            Criterion::Entropy => "entropy",
            Criterion::SquaredError => "squared_error",
        }
    }

    /// Whether this is a classification criterion (gini, entropy).
    pub fn is_classification(self) -> bool {
        self != Criterion::SquaredError
    }
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Criterion {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        match s {
            "gini" => Ok(Criterion::Gini),
            "entropy" => Ok(Criterion::Entropy),
            "squared_error" | "mse" => Ok(Criterion::SquaredError),
            _ => Err(ParamError::new(
                "criterion",
                s,
                "must be one of gini, entropy, squared_error",
            )),
        }
    }
}

/// How far a tree grows. Checked by [`ParamGuard::check`].
///
/// | field | default | requirement |
/// |---|---|---|
/// | `max_depth` | `None` (no cap) | `>= 1` when set; the root has depth 0, `1` is a stump |
/// | `min_samples_split` | 10 | `>= 2`; a node with fewer rows (by count) is a leaf |
/// | `min_samples_leaf` | 1 | `>= 1`; every leaf keeps at least this many rows (by count) |
/// | `min_weight_fraction_leaf` | 0 | in `[0, 0.5]`; every leaf keeps at least this fraction of the total weight of the fit's rows |
///
/// With `min_weight_fraction_leaf = f > 0` (scikit-learn's meaning), a node is split only when
/// its weight is at least `2 f W` (`W` the total weight of the rows the tree is fitted on), and
/// a split only when each side keeps at least `f W`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Growth {
    /// The maximum depth, `None` for no cap. Default `None`.
    pub max_depth: Option<usize>,
    /// The fewest rows a node needs to be split. Default 10.
    pub min_samples_split: usize,
    /// The fewest rows a leaf may hold. Default 1.
    pub min_samples_leaf: usize,
    /// The smallest fraction of the total row weight a leaf may hold. Default 0.
    pub min_weight_fraction_leaf: f64,
}

impl Default for Growth {
    fn default() -> Self {
        Growth {
            max_depth: None,
            min_samples_split: 10,
            min_samples_leaf: 1,
            min_weight_fraction_leaf: 0.0,
        }
    }
}

impl ParamGuard for Growth {
    fn check(&self) -> Result<(), ParamError> {
        if self.max_depth == Some(0) {
            return Err(ParamError::new(
                "max_depth",
                0,
                "must be at least 1 (or unset for no cap)",
            ));
        }
        if self.min_samples_split < 2 {
            return Err(ParamError::new(
                "min_samples_split",
                self.min_samples_split,
                "must be at least 2",
            ));
        }
        crate::params::at_least_one("min_samples_leaf", self.min_samples_leaf)?;
        let f = self.min_weight_fraction_leaf;
        if !(f.is_finite() && (0.0..=0.5).contains(&f)) {
            return Err(ParamError::new(
                "min_weight_fraction_leaf",
                f,
                "must be a number in [0, 0.5]",
            ));
        }
        Ok(())
    }
}

/// A value a leaf can hold, checked when a tree is built from its parts or loaded.
pub trait LeafValue: Clone + Debug + PartialEq {
    /// `Ok(())` when the value is valid, else what is wrong with it.
    fn check(&self) -> Result<(), String>;
}

impl LeafValue for f64 {
    fn check(&self) -> Result<(), String> {
        if self.is_finite() {
            Ok(())
        } else {
            Err(format!("leaf value {self} is not finite"))
        }
    }
}

/// A class distribution: non-empty, finite, non-negative.
impl LeafValue for Vec<f64> {
    fn check(&self) -> Result<(), String> {
        if self.is_empty() {
            return Err("empty leaf distribution".into());
        }
        match self.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            Some(v) => Err(format!("leaf probability {v} is not a finite number >= 0")),
            None => Ok(()),
        }
    }
}

/// One node of a [`Tree`], indexed in preorder (root 0, children after their parent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Node<V> {
    /// A leaf and its value.
    Leaf {
        /// The prediction.
        value: V,
    },
    /// A feature split: rows with `features[feature] <= threshold` go to `left` (NaN goes right).
    Split {
        /// The feature's index.
        feature: usize,
        /// The threshold.
        threshold: f64,
        /// The left child's index.
        left: usize,
        /// The right child's index.
        right: usize,
    },
    /// An action split: actions in `left_actions` go to `left`, every other action to `right`.
    ActionSplit {
        /// The actions that go left, increasing.
        left_actions: Vec<usize>,
        /// The left child's index.
        left: usize,
        /// The right child's index.
        right: usize,
    },
}

/// A fitted binary tree over state features and (optionally) the action.
///
/// Built by the learners or from its parts with [`Tree::new`], which checks that the nodes form one
/// tree (children after their parent, each node the child of exactly one other, indices and
/// features in range); loading from JSON runs the same check, so prediction never indexes out of
/// range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    try_from = "TreeParts<V>",
    bound(
        serialize = "V: Serialize",
        deserialize = "V: LeafValue + Deserialize<'de>"
    )
)]
pub struct Tree<V> {
    num_features: usize,
    num_actions: Option<usize>,
    nodes: Vec<Node<V>>,
    /// A compact copy of the nodes for fast evaluation (derived from `nodes`, not saved); `None`
    /// when an action split holds an action of 64 or more.
    #[serde(skip)]
    flat: Option<Vec<Flat>>,
}

/// One node, compact: `left == 0` marks a leaf (a child always comes after its parent, so no
/// child is the root); `mask != 0` marks an action split (its left actions as bits).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Flat {
    threshold: f64,
    mask: u64,
    feature: u32,
    left: u32,
    right: u32,
}

#[derive(Deserialize)]
struct TreeParts<V> {
    num_features: usize,
    num_actions: Option<usize>,
    nodes: Vec<Node<V>>,
}

impl<V: LeafValue> TryFrom<TreeParts<V>> for Tree<V> {
    type Error = LearnerError;
    fn try_from(p: TreeParts<V>) -> Result<Self, LearnerError> {
        Tree::new(p.num_features, p.num_actions, p.nodes)
    }
}

impl<V: LeafValue> Tree<V> {
    /// A tree from its parts: `num_features` state features, `num_actions` if it reads the
    /// action, `nodes` in preorder (root first; every child's index is larger than its
    /// parent's).
    pub fn new(
        num_features: usize,
        num_actions: Option<usize>,
        nodes: Vec<Node<V>>,
    ) -> Result<Self, LearnerError> {
        let bad = |i: usize, what: String| LearnerError::Model(format!("tree node {i}: {what}"));
        if nodes.is_empty() {
            return Err(LearnerError::Model("a tree needs at least one node".into()));
        }
        let n = nodes.len();
        let mut parent_of = vec![false; n];
        for (i, node) in nodes.iter().enumerate() {
            let (left, right) = match node {
                Node::Leaf { value } => {
                    value.check().map_err(|e| bad(i, e))?;
                    continue;
                }
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => {
                    if *feature >= num_features {
                        return Err(bad(
                            i,
                            format!("feature {feature} >= num_features {num_features}"),
                        ));
                    }
                    if !threshold.is_finite() {
                        return Err(bad(i, format!("threshold {threshold} is not finite")));
                    }
                    (*left, *right)
                }
                Node::ActionSplit {
                    left_actions,
                    left,
                    right,
                } => {
                    let Some(k) = num_actions else {
                        return Err(bad(i, "an action split in a tree without actions".into()));
                    };
                    if left_actions.windows(2).any(|w| w[0] >= w[1]) {
                        return Err(bad(i, "left_actions must be strictly increasing".into()));
                    }
                    if let Some(a) = left_actions.iter().find(|&&a| a >= k) {
                        return Err(bad(i, format!("action {a} >= num_actions {k}")));
                    }
                    (*left, *right)
                }
            };
            for c in [left, right] {
                if c <= i || c >= n {
                    return Err(bad(
                        i,
                        format!("child {c} is not after the node and before {n}"),
                    ));
                }
                if parent_of[c] {
                    return Err(bad(i, format!("node {c} has two parents")));
                }
                parent_of[c] = true;
            }
        }
        if let Some(orphan) = (1..n).find(|&c| !parent_of[c]) {
            return Err(LearnerError::Model(format!(
                "tree node {orphan} has no parent"
            )));
        }
        Ok(Tree::assemble(num_features, num_actions, nodes))
    }
}

impl<V> Tree<V> {
    /// A tree from checked parts, with its compact copy.
    fn assemble(num_features: usize, num_actions: Option<usize>, nodes: Vec<Node<V>>) -> Self {
        let flat = nodes
            .iter()
            .map(|n| match n {
                Node::Leaf { .. } => Some(Flat {
                    threshold: 0.0,
                    mask: 0,
                    feature: 0,
                    left: 0,
                    right: 0,
                }),
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => Some(Flat {
                    threshold: *threshold,
                    mask: 0,
                    feature: *feature as u32,
                    left: *left as u32,
                    right: *right as u32,
                }),
                // An empty left set sends every action right: a mask of 0 would read as a
                // feature split, so such a node (never grown, but buildable) disables the copy.
                Node::ActionSplit {
                    left_actions,
                    left,
                    right,
                } => left_actions
                    .iter()
                    .try_fold(0u64, |m, &a| (a < 64).then(|| m | (1 << a)))
                    .filter(|&m| m != 0)
                    .map(|mask| Flat {
                        threshold: 0.0,
                        mask,
                        feature: 0,
                        left: *left as u32,
                        right: *right as u32,
                    }),
            })
            .collect::<Option<Vec<Flat>>>()
            .filter(|_| nodes.len() <= u32::MAX as usize);
        Tree {
            num_features,
            num_actions,
            nodes,
            flat,
        }
    }

    /// Call `f(a, value)` with the leaf value of `(features, a)` for every action
    /// `a < num_actions`, walking the shared part of the paths once (the tree splits the set of
    /// actions at its action splits). Returns `false`, calling nothing, when `features` has
    /// fewer than [`num_features`](Self::num_features) entries.
    pub fn for_each_action(
        &self,
        features: &[f64],
        num_actions: usize,
        mut f: impl FnMut(usize, &V),
    ) -> bool {
        if features.len() < self.num_features {
            return false;
        }
        let Some(flat) = self.flat.as_deref().filter(|_| num_actions <= 64) else {
            // Many actions: one walk per action.
            for a in 0..num_actions {
                if let Some(v) = self.leaf(features, a) {
                    f(a, v);
                }
            }
            return true;
        };
        let all = if num_actions == 64 {
            u64::MAX
        } else {
            (1u64 << num_actions) - 1
        };
        if all == 0 {
            return true;
        }
        // Pending (node, action set) pairs: the sets are disjoint and non-empty, so there are
        // fewer than `num_actions` (a small array for the common case of few actions).
        let mut small = [(0u32, 0u64); 16];
        let mut large = Vec::new();
        let stack: &mut [(u32, u64)] = if num_actions <= small.len() {
            &mut small
        } else {
            large.resize(num_actions, (0, 0));
            &mut large
        };
        let mut top = 1;
        stack[0] = (0, all);
        while top > 0 {
            top -= 1;
            let (mut i, mut set) = stack[top];
            loop {
                let node = &flat[i as usize];
                if node.left == 0 {
                    if let Node::Leaf { value } = &self.nodes[i as usize] {
                        while set != 0 {
                            f(set.trailing_zeros() as usize, value);
                            set &= set - 1;
                        }
                    }
                    break;
                }
                if node.mask == 0 {
                    i = if features[node.feature as usize] <= node.threshold {
                        node.left
                    } else {
                        node.right
                    };
                } else {
                    let (l, r) = (set & node.mask, set & !node.mask);
                    if l != 0 && r != 0 {
                        stack[top] = (node.right, r);
                        top += 1;
                    }
                    (i, set) = if l != 0 {
                        (node.left, l)
                    } else {
                        (node.right, r)
                    };
                }
            }
        }
        true
    }

    /// Call `f(r, a, value)` with the leaf value of `(features.row(r), a)` for every row `r` and
    /// every action `a < num_actions`. The rows travel down the tree together, partitioned at
    /// each feature split (the action set splits at action splits), so a batch costs about one
    /// pass over the rows per level, without the unpredictable branches of one walk per row.
    /// Returns `false`, calling nothing, when `features` has fewer than
    /// [`num_features`](Self::num_features) columns.
    pub fn for_each_row_action(
        &self,
        features: ArrayView2<'_, f64>,
        num_actions: usize,
        mut f: impl FnMut(usize, usize, &V),
    ) -> bool {
        let (n, stride) = features.dim();
        if stride < self.num_features {
            return false;
        }
        let owned: Vec<f64>;
        let features: &[f64] = match features.as_slice() {
            Some(flat) => flat,
            None => {
                owned = features.iter().copied().collect();
                &owned
            }
        };
        let d = stride;
        let Some(flat) = self.flat.as_deref().filter(|_| num_actions <= 64) else {
            // Many actions: one walk per row and action.
            for r in 0..n {
                let x = &features[r * d..(r + 1) * d];
                for a in 0..num_actions {
                    if let Some(v) = self.leaf(x, a) {
                        f(r, a, v);
                    }
                }
            }
            return true;
        };
        let all = if num_actions == 64 {
            u64::MAX
        } else {
            (1u64 << num_actions) - 1
        };
        if all == 0 || n == 0 {
            return true;
        }
        // Column by column, so that a split reads one contiguous column.
        let mut columns = vec![0.0; n * self.num_features];
        for (r, x) in features.chunks_exact(d).enumerate() {
            for (f, &v) in x[..self.num_features].iter().enumerate() {
                columns[f * n + r] = v;
            }
        }
        let mut rows: Vec<u32> = (0..n as u32).collect();
        let mut scratch = Vec::with_capacity(n);
        // Pending (node, rows lo..hi, action set).
        let mut stack = vec![(0u32, 0usize, n, all)];
        while let Some((i, lo, hi, set)) = stack.pop() {
            let node = &flat[i as usize];
            if node.left == 0 {
                if let Node::Leaf { value } = &self.nodes[i as usize] {
                    for &r in &rows[lo..hi] {
                        let mut rest = set;
                        while rest != 0 {
                            f(r as usize, rest.trailing_zeros() as usize, value);
                            rest &= rest - 1;
                        }
                    }
                }
            } else if node.mask == 0 {
                let feature = node.feature as usize;
                let (column, threshold) = (&columns[feature * n..(feature + 1) * n], node.threshold);
                let n_left = stable_partition(&mut rows[lo..hi], &mut scratch, |r| {
                    column[r as usize] <= threshold
                });
                if n_left < hi - lo {
                    stack.push((node.right, lo + n_left, hi, set));
                }
                if n_left > 0 {
                    stack.push((node.left, lo, lo + n_left, set));
                }
            } else {
                // The same rows go both ways, with the two halves of the action set.
                let (l, r) = (set & node.mask, set & !node.mask);
                if r != 0 {
                    stack.push((node.right, lo, hi, r));
                }
                if l != 0 {
                    stack.push((node.left, lo, hi, l));
                }
            }
        }
        true
    }

    /// The nodes, root first (preorder).
    pub fn nodes(&self) -> &[Node<V>] {
        &self.nodes
    }

    /// The number of state features the tree reads.
    pub fn num_features(&self) -> usize {
        self.num_features
    }

    /// The number of actions, if the tree reads the action.
    pub fn num_actions(&self) -> Option<usize> {
        self.num_actions
    }

    /// The number of leaves.
    pub fn num_leaves(&self) -> usize {
        self.nodes
            .iter()
            .filter(|n| matches!(n, Node::Leaf { .. }))
            .count()
    }

    /// The depth: the largest number of splits from the root to a leaf.
    pub fn depth(&self) -> usize {
        // Preorder with children after parents: one forward pass propagates depths.
        let mut depth = vec![0usize; self.nodes.len()];
        let mut max = 0;
        for (i, node) in self.nodes.iter().enumerate() {
            max = max.max(depth[i]);
            if let Node::Split { left, right, .. } | Node::ActionSplit { left, right, .. } = node {
                depth[*left] = depth[i] + 1;
                depth[*right] = depth[i] + 1;
            }
        }
        max
    }

    /// The index of the leaf that `(features, action)` falls into; `None` when `features` has
    /// fewer than [`num_features`](Self::num_features) entries.
    pub fn leaf_index(&self, features: &[f64], action: usize) -> Option<usize> {
        if features.len() < self.num_features {
            return None;
        }
        if let Some(flat) = self.flat.as_deref() {
            let bit = if action < 64 { 1u64 << action } else { 0 };
            let mut i = 0;
            loop {
                let node = &flat[i];
                if node.left == 0 {
                    return Some(i);
                }
                let go_left = if node.mask == 0 {
                    features[node.feature as usize] <= node.threshold
                } else {
                    node.mask & bit != 0
                };
                i = if go_left { node.left } else { node.right } as usize;
            }
        }
        let mut i = 0;
        loop {
            match &self.nodes[i] {
                Node::Leaf { .. } => return Some(i),
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => {
                    i = if features[*feature] <= *threshold {
                        *left
                    } else {
                        *right
                    };
                }
                Node::ActionSplit {
                    left_actions,
                    left,
                    right,
                } => {
                    i = if left_actions.contains(&action) {
                        *left
                    } else {
                        *right
                    };
                }
            }
        }
    }

    /// The value of the leaf that `(features, action)` falls into (see
    /// [`leaf_index`](Self::leaf_index)).
    pub fn leaf(&self, features: &[f64], action: usize) -> Option<&V> {
        match &self.nodes[self.leaf_index(features, action)?] {
            Node::Leaf { value } => Some(value),
            _ => None,
        }
    }

    /// `Ok(())` when the tree reads exactly `feature_dim` features and, if it reads the action,
    /// `num_actions` actions.
    pub fn check_sizes(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        if self.num_features != feature_dim {
            return Err(format!(
                "the tree reads {} state features, the task has {feature_dim}",
                self.num_features
            ));
        }
        match self.num_actions {
            Some(k) if k != num_actions => Err(format!(
                "the tree was fitted on {k} actions, the task has {num_actions}"
            )),
            _ => Ok(()),
        }
    }
}

/// What a tree fits: class labels or real targets, indexed like the rows.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Response<'a> {
    /// Class labels `< num_classes`, with the criterion (gini or entropy).
    Classes {
        labels: &'a [usize],
        num_classes: usize,
        criterion: Criterion,
    },
    /// Real targets (squared error).
    Values(&'a [f64]),
}

/// The inputs of [`grow`]. The caller has validated them (finite features, actions in range,
/// weights `> 0` on `rows`).
#[derive(Debug, Clone)]
pub(crate) struct Problem<'a> {
    /// State features, one row per training row.
    pub features: ArrayView2<'a, f64>,
    /// The action of each row and the number of actions, when the action is an input.
    pub actions: Option<(&'a [usize], usize)>,
    /// The weight of each row.
    pub weights: &'a [f64],
    /// The rows to fit (indices into the arrays above).
    pub rows: Vec<usize>,
}

/// Grow a tree on `problem`; `leaf` turns a leaf's statistics (per-class weights for classes,
/// `[weight, weighted target sum]` for values) into its value.
pub(crate) fn grow<V: LeafValue>(
    problem: &Problem<'_>,
    response: Response<'_>,
    growth: &Growth,
    leaf: impl Fn(&[f64]) -> V,
) -> Result<Tree<V>, LearnerError> {
    growth.check()?;
    if problem.rows.is_empty() {
        return Err(LearnerError::Empty);
    }
    // Histogram offsets are `u32`: bound their range (at most one bin per row and feature,
    // plus the actions, times the cell size of at most twice the number of classes).
    let classes = match response {
        Response::Classes { num_classes, .. } => num_classes.max(2),
        Response::Values(_) => 2,
    };
    let bins = problem.rows.len() as u128 * problem.features.ncols() as u128
        + problem.actions.map_or(0, |(_, k)| k) as u128;
    if bins * 2 * classes as u128 >= u32::MAX as u128 {
        return Err(LearnerError::Model(format!(
            "{} rows x {} features is too large for one tree",
            problem.rows.len(),
            problem.features.ncols()
        )));
    }
    let mut ws = Workspace::take();
    let mut w = std::mem::take(&mut ws.w);
    w.clear();
    w.extend(problem.rows.iter().map(|&r| problem.weights[r]));
    let tree = match response {
        Response::Classes {
            labels,
            num_classes,
            criterion,
        } => {
            if num_classes > 2 && problem.actions.is_some() {
                // Not reachable from the public API: the multi-class tree has no action input.
                return Err(LearnerError::Model(
                    "an action input needs two classes or a regression target".into(),
                ));
            }
            if criterion == Criterion::SquaredError {
                return Err(ParamError::new(
                    "criterion",
                    criterion,
                    "a classification tree needs gini or entropy",
                )
                .into());
            }
            let mut y = std::mem::take(&mut ws.labels);
            y.clear();
            y.extend(problem.rows.iter().map(|&r| labels[r] as u32));
            let entropy = criterion == Criterion::Entropy;
            if num_classes == 2 {
                let resp = ClassResp {
                    y,
                    w,
                    k: Two,
                    entropy,
                };
                let tree = grow_with(problem, &resp, growth, &leaf, &mut ws);
                (ws.labels, ws.w) = (resp.y, resp.w);
                tree
            } else {
                let resp = ClassResp {
                    y,
                    w,
                    k: Many(num_classes),
                    entropy,
                };
                let tree = grow_with(problem, &resp, growth, &leaf, &mut ws);
                (ws.labels, ws.w) = (resp.y, resp.w);
                tree
            }
        }
        Response::Values(targets) => {
            let mut y = std::mem::take(&mut ws.targets);
            y.clear();
            y.extend(problem.rows.iter().map(|&r| targets[r]));
            let resp = ValueResp { y, w };
            let tree = grow_with(problem, &resp, growth, &leaf, &mut ws);
            (ws.targets, ws.w) = (resp.y, resp.w);
            tree
        }
    };
    ws.put_back();
    Ok(tree)
}

/// Encode `problem` and grow its tree with the buffers of `ws`.
fn grow_with<R: Resp, V>(
    problem: &Problem<'_>,
    resp: &R,
    growth: &Growth,
    leaf: &impl Fn(&[f64]) -> V,
    ws: &mut Workspace,
) -> Tree<V> {
    let data = Data::encode(problem, resp.cell(), ws);
    let mut grower = Grower::new(&data, resp, growth, ws);
    let tree = grower.run(leaf);
    ws.nodes = grower.nodes_hint;
    grower.into_workspace(ws);
    data.into_workspace(ws);
    tree
}

/// The buffers of a fit, kept per thread from one fit to the next (a boosting run fits one tree
/// per round on rows of the same size, so after the first round the grower allocates little).
/// Only capacity carries over: every buffer is cleared or overwritten before it is read, so a fit
/// computes the same tree with or without them.
#[derive(Default)]
struct Workspace {
    w: Vec<f64>,
    labels: Vec<u32>,
    targets: Vec<f64>,
    cells: Vec<u32>,
    by_column: Vec<u32>,
    column: Vec<f64>,
    codes: Vec<u32>,
    slot: Vec<u32>,
    rows: Vec<u32>,
    scratch: Vec<u32>,
    pool: Vec<Vec<f64>>,
    /// The node count of the last tree (the next one's starting capacity).
    nodes: usize,
}

/// Buffers above this many bytes in total are not kept for the next fit.
const WORKSPACE_BYTES: usize = 64 << 20;

thread_local! {
    static WORKSPACE: std::cell::Cell<Workspace> = std::cell::Cell::new(Workspace::default());
}

impl Workspace {
    /// This thread's buffers (empty the first time, or inside a fit on the same thread).
    fn take() -> Workspace {
        WORKSPACE.with(|w| w.take())
    }

    /// Keep the buffers for the next fit on this thread, unless they are very large.
    fn put_back(self) {
        let bytes = 8 * (self.w.capacity() + self.targets.capacity() + self.column.capacity())
            + 4 * (self.labels.capacity()
                + self.cells.capacity()
                + self.by_column.capacity()
                + self.codes.capacity()
                + self.slot.capacity()
                + self.rows.capacity()
                + self.scratch.capacity())
            + 8 * self.pool.iter().map(Vec::capacity).sum::<usize>();
        if bytes <= WORKSPACE_BYTES {
            WORKSPACE.with(|w| w.set(self));
        }
    }
}

/// The encoded inputs of one fit, over the kept rows (local indices `0..m`).
///
/// Every node histogram lives in one flat array: column `f` (a feature, then the action as
/// column `d` when it has at least two values) owns the range `offset[f]..offset[f + 1]`, one
/// *cell* of `c` floats per bin (the response's statistics, then a row count). `cells` holds,
/// for every row and column, the offset of the row's cell, so a histogram pass is one add per
/// row and column, and comparing offsets compares bin codes.
struct Data {
    m: usize,
    d: usize,
    /// The number of histogram columns (`d`, plus the action).
    cols: usize,
    /// The cell size.
    c: usize,
    /// `cells[i * cols + f]`: row `i`'s cell in column `f`.
    cells: Vec<u32>,
    /// The same, column by column: `by_column[f * m + i] = cells[i * cols + f]` (for the
    /// partitions, which read one column).
    by_column: Vec<u32>,
    /// Where each column starts; `offset[cols]` is the histogram's length.
    offset: Vec<usize>,
    /// The sorted distinct values of each feature (bin `code` of column `f` holds
    /// `values[f][code]`).
    values: Vec<Vec<f64>>,
    /// The number of actions when the action is an input.
    num_actions: Option<usize>,
}

impl Data {
    fn encode(p: &Problem<'_>, c: usize, ws: &mut Workspace) -> Data {
        let m = p.rows.len();
        let d = p.features.ncols();
        let action_column = matches!(p.actions, Some((_, k)) if k >= 2);
        let cols = d + usize::from(action_column);
        let mut cells = std::mem::take(&mut ws.cells);
        cells.clear();
        cells.resize(m * cols, 0);
        let mut by_column = std::mem::take(&mut ws.by_column);
        by_column.clear();
        by_column.resize(m * cols, 0);
        let mut offset = Vec::with_capacity(cols + 1);
        offset.push(0usize);
        let mut values = Vec::with_capacity(d);
        let column = &mut ws.column;
        column.clear();
        column.resize(m, 0.0);
        let scratch = &mut ws.codes;
        scratch.clear();
        scratch.resize(m, 0);
        for f in 0..d {
            match p.features.as_slice() {
                Some(flat) => {
                    for (x, &r) in column.iter_mut().zip(&p.rows) {
                        *x = flat[r * d + f];
                    }
                }
                None => {
                    let source = p.features.column(f);
                    for (x, &r) in column.iter_mut().zip(&p.rows) {
                        *x = source[r];
                    }
                }
            }
            let start = offset[f];
            let column_cells = &mut by_column[f * m..(f + 1) * m];
            let distinct = encode_column(column, scratch, &mut ws.slot, |i, code| {
                let cell = (start + code as usize * c) as u32;
                cells[i * cols + f] = cell;
                column_cells[i] = cell;
            });
            offset.push(start + distinct.len() * c);
            values.push(distinct);
        }
        if let (true, Some((actions, k))) = (action_column, p.actions) {
            let start = offset[d];
            for (i, &r) in p.rows.iter().enumerate() {
                let cell = (start + actions[r] * c) as u32;
                cells[i * cols + d] = cell;
                by_column[d * m + i] = cell;
            }
            offset.push(start + k * c);
        }
        Data {
            m,
            d,
            cols,
            c,
            cells,
            by_column,
            offset,
            values,
            num_actions: p.actions.map(|(_, k)| k),
        }
    }

    fn has_action_column(&self) -> bool {
        self.cols > self.d
    }

    /// Return the buffers to `ws`.
    fn into_workspace(self, ws: &mut Workspace) {
        ws.cells = self.cells;
        ws.by_column = self.by_column;
    }

    /// The cells of column `f`, by row.
    fn column(&self, f: usize) -> &[u32] {
        &self.by_column[f * self.m..(f + 1) * self.m]
    }
}

/// The sorted distinct values of `column`; `emit(i, code)` receives each row's code (its index
/// among them). `scratch` has the column's length.
fn encode_column(
    column: &[f64],
    scratch: &mut [u32],
    slot: &mut Vec<u32>,
    mut emit: impl FnMut(usize, u32),
) -> Vec<f64> {
    // One pass: integer values, their range, and whether every value is an integer.
    let (mut lo, mut hi, mut integral) = (i64::MAX, i64::MIN, true);
    for (c, &v) in scratch.iter_mut().zip(column) {
        let iv = v as i64;
        integral &= iv as f64 == v;
        lo = lo.min(iv);
        hi = hi.max(iv);
        *c = iv as u32;
    }
    let range = hi.abs_diff(lo);
    if integral && range <= (4 * column.len() + 64) as u64 {
        // A small integer grid: a counting pass, no sort. `scratch` holds the low 32 bits of
        // each value, so `value - lo` (wrapping) is the offset in the grid.
        let base = lo as u32;
        slot.clear();
        slot.resize(range as usize + 1, u32::MAX);
        for c in scratch.iter() {
            slot[c.wrapping_sub(base) as usize] = 0;
        }
        let mut distinct = Vec::new();
        for (j, s) in slot.iter_mut().enumerate() {
            if *s == 0 {
                *s = distinct.len() as u32;
                distinct.push((lo + j as i64) as f64);
            }
        }
        for (i, c) in scratch.iter().enumerate() {
            emit(i, slot[c.wrapping_sub(base) as usize]);
        }
        distinct
    } else {
        let mut distinct = column.to_vec();
        distinct.sort_unstable_by(f64::total_cmp);
        // `-0.0 == 0.0`: they share a code (they are adjacent in the total order).
        distinct.dedup_by(|a, b| a == b);
        for (i, &v) in column.iter().enumerate() {
            emit(i, distinct.partition_point(|&u| u < v) as u32);
        }
        distinct
    }
}

/// A response and its criterion. Statistics live in cells of `cell()` floats: for classes the
/// weight of each class, then the row count of each class; for values the weight, the
/// weighted target sum, then the row count. Counts are exact integers, and a cell is
/// [`fix`](Resp::fix)ed after every subtraction so that sums over no rows are exactly 0.
trait Resp {
    /// What one row adds to a cell.
    type Row: Copy;
    /// The cell size.
    fn cell(&self) -> usize;
    /// Row `i`'s contribution.
    fn row(&self, i: usize) -> Self::Row;
    /// Add a row's contribution to the cell at `hist[at..]`.
    fn add(hist: &mut [f64], at: usize, row: Self::Row);
    /// The row count of a cell (an exact integer).
    fn count(&self, cell: &[f64]) -> f64;
    /// The total weight of a cell.
    fn weight(&self, cell: &[f64]) -> f64;
    /// Zero the sums of a cell over no rows, and clamp rounding below zero.
    fn fix(&self, cell: &mut [f64]);
    /// The impurity decrease of splitting `left + right` into `left` and `right`.
    fn gain(&self, left: &[f64], right: &[f64]) -> f64;
    /// Whether a node with this cell may be impure (exact for classes; for values purity is
    /// only known from the rows).
    fn maybe_impure(&self, cell: &[f64]) -> bool;
    /// The node's impurity (0 exactly when the node is pure).
    fn impurity(&self, cell: &[f64], rows: &[u32]) -> f64;
    /// The key that orders categories for an exact subset split.
    fn order_key(&self, cell: &[f64]) -> f64;
    /// The leaf statistics of `rows`, summed exactly in row order into `out`: per-class
    /// weights, or `[weight, weighted target sum]`.
    fn leaf_stats(&self, rows: &[u32], out: &mut Vec<f64>);
}

/// The number of classes: a compile-time 2 (the weak learners) or any (the multi-class tree),
/// so the two-class grower is compiled with fixed-size cells.
trait NumClasses: Copy {
    fn get(self) -> usize;
}

#[derive(Clone, Copy)]
struct Two;

impl NumClasses for Two {
    #[inline(always)]
    fn get(self) -> usize {
        2
    }
}

#[derive(Clone, Copy)]
struct Many(usize);

impl NumClasses for Many {
    #[inline(always)]
    fn get(self) -> usize {
        self.0
    }
}

struct ClassResp<N: NumClasses> {
    y: Vec<u32>,
    w: Vec<f64>,
    k: N,
    entropy: bool,
}

impl<N: NumClasses> Resp for ClassResp<N> {
    /// (weight slot, count slot, weight).
    type Row = (usize, usize, f64);
    fn cell(&self) -> usize {
        2 * self.k.get()
    }
    #[inline]
    fn row(&self, i: usize) -> Self::Row {
        let y = self.y[i] as usize;
        (y, self.k.get() + y, self.w[i])
    }
    #[inline]
    fn add(hist: &mut [f64], at: usize, (slot, count, w): Self::Row) {
        hist[at + slot] += w;
        hist[at + count] += 1.0;
    }
    #[inline]
    fn count(&self, cell: &[f64]) -> f64 {
        cell[self.k.get()..2 * self.k.get()].iter().sum()
    }
    #[inline]
    fn weight(&self, cell: &[f64]) -> f64 {
        cell[..self.k.get()].iter().sum()
    }
    #[inline]
    fn fix(&self, cell: &mut [f64]) {
        for c in 0..self.k.get() {
            let empty = cell[self.k.get() + c] == 0.0 || cell[c] < 0.0;
            cell[c] = if empty { 0.0 } else { cell[c] };
        }
    }
    #[inline]
    fn gain(&self, left: &[f64], right: &[f64]) -> f64 {
        let wl = self.weight(left);
        let wr = self.weight(right);
        if wl <= 0.0 || wr <= 0.0 {
            // Only from rounding, with weights spanning more than ~1e15: not a usable split.
            return f64::NEG_INFINITY;
        }
        if self.entropy {
            let w = wl + wr;
            let mut g = 0.0;
            for c in 0..self.k.get() {
                let pc = (left[c] + right[c]) / w;
                if left[c] > 0.0 {
                    g += left[c] * (left[c] / wl / pc).ln();
                }
                if right[c] > 0.0 {
                    g += right[c] * (right[c] / wr / pc).ln();
                }
            }
            g
        } else {
            let mut s = 0.0;
            for c in 0..self.k.get() {
                let d = left[c] / wl - right[c] / wr;
                s += d * d;
            }
            wl * wr / (wl + wr) * s
        }
    }
    fn maybe_impure(&self, cell: &[f64]) -> bool {
        (0..self.k.get())
            .filter(|&c| cell[self.k.get() + c] > 0.0)
            .count()
            > 1
    }
    fn impurity(&self, cell: &[f64], _rows: &[u32]) -> f64 {
        let present = (0..self.k.get())
            .filter(|&c| cell[self.k.get() + c] > 0.0)
            .count();
        if present <= 1 {
            return 0.0;
        }
        let stats = &cell[..self.k.get()];
        let w = self.weight(cell);
        if self.entropy {
            stats
                .iter()
                .filter(|&&v| v > 0.0)
                .map(|&v| v * (w / v).ln())
                .sum()
        } else {
            stats.iter().map(|&v| v * (w - v) / w).sum()
        }
    }
    fn order_key(&self, cell: &[f64]) -> f64 {
        // Two classes (the only case with an action input): the share of class 1.
        cell[1] / (cell[0] + cell[1])
    }
    fn leaf_stats(&self, rows: &[u32], out: &mut Vec<f64>) {
        out.clear();
        out.resize(self.k.get(), 0.0);
        for &i in rows {
            out[self.y[i as usize] as usize] += self.w[i as usize];
        }
    }
}

struct ValueResp {
    y: Vec<f64>,
    w: Vec<f64>,
}

impl Resp for ValueResp {
    /// (weight, weight x target).
    type Row = (f64, f64);
    fn cell(&self) -> usize {
        3
    }
    #[inline]
    fn row(&self, i: usize) -> Self::Row {
        (self.w[i], self.w[i] * self.y[i])
    }
    #[inline]
    fn add(hist: &mut [f64], at: usize, (w, wy): Self::Row) {
        hist[at] += w;
        hist[at + 1] += wy;
        hist[at + 2] += 1.0;
    }
    #[inline]
    fn count(&self, cell: &[f64]) -> f64 {
        cell[2]
    }
    #[inline]
    fn weight(&self, cell: &[f64]) -> f64 {
        cell[0]
    }
    #[inline]
    fn fix(&self, cell: &mut [f64]) {
        let empty = cell[2] == 0.0;
        cell[0] = if empty { 0.0 } else { cell[0] };
        cell[1] = if empty { 0.0 } else { cell[1] };
    }
    #[inline]
    fn gain(&self, left: &[f64], right: &[f64]) -> f64 {
        let (wl, wr) = (left[0], right[0]);
        if wl <= 0.0 || wr <= 0.0 {
            // Only from rounding, with weights spanning more than ~1e15: not a usable split.
            return f64::NEG_INFINITY;
        }
        let d = left[1] / wl - right[1] / wr;
        wl * wr / (wl + wr) * d * d
    }
    fn maybe_impure(&self, cell: &[f64]) -> bool {
        cell[2] >= 2.0
    }
    fn impurity(&self, cell: &[f64], rows: &[u32]) -> f64 {
        let first = self.y[rows[0] as usize];
        if rows.iter().all(|&i| self.y[i as usize] == first) {
            return 0.0;
        }
        let mean = cell[1] / cell[0];
        rows.iter()
            .map(|&i| {
                let e = self.y[i as usize] - mean;
                self.w[i as usize] * e * e
            })
            .sum()
    }
    fn order_key(&self, cell: &[f64]) -> f64 {
        cell[1] / cell[0]
    }
    fn leaf_stats(&self, rows: &[u32], out: &mut Vec<f64>) {
        let (mut w, mut wy) = (0.0, 0.0);
        for &i in rows {
            w += self.w[i as usize];
            wy += self.w[i as usize] * self.y[i as usize];
        }
        out.clear();
        out.extend([w, wy]);
    }
}

/// The relative size, in units of the node's impurity, below which two decreases tie.
const TIE: f64 = 1e-10;

/// The split chosen at a node.
enum Choice {
    /// Rows whose cell in column `feature` is `<= cell` go left; `code` and `next` are the
    /// bins on either side of the boundary.
    Feature {
        feature: usize,
        cell: u32,
        code: usize,
        next: usize,
    },
    /// Rows whose action is marked go left.
    Action { left: Vec<bool> },
}

struct Task {
    lo: usize,
    hi: usize,
    depth: usize,
    /// The parent's node index and whether this is its left child.
    parent: Option<(usize, bool)>,
    /// The node's histogram, when the node may be split.
    hist: Option<Vec<f64>>,
}

/// The boundary scan over a list of bins, with its buffers.
struct Scanner<'a, R: Resp> {
    resp: &'a R,
    min_leaf: usize,
    /// The smallest weight a side may hold (`min_weight_fraction_leaf` times the total).
    min_weight: f64,
    left: Vec<f64>,
    right: Vec<f64>,
    /// The children's cells of the best split found so far at the node.
    best_left: Vec<f64>,
    best_right: Vec<f64>,
}

impl<R: Resp> Scanner<'_, R> {
    /// Scan the boundaries between consecutive `bins` (cell offsets into `region`, in split
    /// order) of a node with cell `parent`; `Some((gain, j))` (left = bins `0..=j`) for the last
    /// boundary that beat the best so far by more than `tol`, whose children's cells are then in
    /// `best_left`, `best_right`.
    fn scan(
        &mut self,
        region: &[f64],
        bins: &[u32],
        parent: &[f64],
        best: Option<f64>,
        tol: f64,
    ) -> Option<(f64, usize)> {
        let Scanner {
            resp,
            min_leaf,
            min_weight,
            left,
            right,
            best_left,
            best_right,
            ..
        } = self;
        let (resp, min_leaf, min_weight) = (*resp, *min_leaf as f64, *min_weight);
        let c = resp.cell();
        let (left, right) = (&mut left[..c], &mut right[..c]);
        let parent = &parent[..c];
        let m = resp.count(parent);
        left.fill(0.0);
        let mut found = None;
        let mut best = best;
        let mut n_left = 0.0;
        for (j, &at) in bins.iter().enumerate().take(bins.len().saturating_sub(1)) {
            let cell = &region[at as usize..at as usize + c];
            for (l, v) in left.iter_mut().zip(cell) {
                *l += v;
            }
            n_left += resp.count(cell);
            if n_left < min_leaf {
                continue;
            }
            if m - n_left < min_leaf {
                break;
            }
            for ((r, p), l) in right.iter_mut().zip(parent).zip(left.iter()) {
                *r = p - l;
            }
            resp.fix(right);
            if min_weight > 0.0 {
                // The left side only grows along the scan, the right side only shrinks.
                if resp.weight(left) < min_weight {
                    continue;
                }
                if resp.weight(right) < min_weight {
                    break;
                }
            }
            let g = resp.gain(left, right);
            if g.is_finite() && best.is_none_or(|b| g > b + tol) {
                best = Some(g);
                found = Some((g, j));
                best_left.copy_from_slice(left);
                best_right.copy_from_slice(right);
            }
        }
        found
    }
}

struct Grower<'a, R: Resp> {
    data: &'a Data,
    resp: &'a R,
    max_depth: usize,
    min_split: usize,
    min_leaf: usize,
    /// The smallest weight of a leaf (0: no rule).
    min_weight: f64,
    /// Spare histogram buffers.
    pool: Vec<Vec<f64>>,
    /// Column lists.
    cols_a: Vec<usize>,
    cols_b: Vec<usize>,
    /// Bins built by sorting (features with many distinct values at a small node).
    aux: Vec<f64>,
    aux_cells: Vec<u32>,
    pairs: Vec<(u32, u32)>,
    /// The bins of the current scan (offsets into the histogram or `aux`).
    bins: Vec<u32>,
    keys: Vec<(f64, usize)>,
    scanner: Scanner<'a, R>,
    scratch: Vec<u32>,
    /// The rows, partitioned node by node.
    rows: Vec<u32>,
    /// The node count of the previous tree on this thread (a capacity hint).
    nodes_hint: usize,
}

impl<'a, R: Resp> Grower<'a, R> {
    fn new(data: &'a Data, resp: &'a R, growth: &Growth, ws: &mut Workspace) -> Self {
        let c = data.c;
        let min_weight = if growth.min_weight_fraction_leaf > 0.0 {
            let mut total = vec![0.0; c];
            for i in 0..data.m {
                R::add(&mut total, 0, resp.row(i));
            }
            growth.min_weight_fraction_leaf * resp.weight(&total)
        } else {
            0.0
        };
        Grower {
            data,
            resp,
            max_depth: growth.max_depth.unwrap_or(usize::MAX),
            min_split: growth.min_samples_split,
            min_leaf: growth.min_samples_leaf,
            min_weight,
            pool: std::mem::take(&mut ws.pool),
            cols_a: Vec::with_capacity(data.cols),
            cols_b: Vec::with_capacity(data.cols),
            aux: Vec::new(),
            aux_cells: Vec::new(),
            pairs: Vec::new(),
            bins: Vec::new(),
            keys: Vec::new(),
            scanner: Scanner {
                resp,
                min_leaf: growth.min_samples_leaf,
                min_weight,
                left: vec![0.0; c],
                right: vec![0.0; c],
                best_left: vec![0.0; c],
                best_right: vec![0.0; c],
            },
            scratch: std::mem::take(&mut ws.scratch),
            rows: std::mem::take(&mut ws.rows),
            nodes_hint: ws.nodes,
        }
    }

    /// Return the buffers to `ws`.
    fn into_workspace(self, ws: &mut Workspace) {
        ws.pool = self.pool;
        ws.scratch = self.scratch;
        ws.rows = self.rows;
    }

    /// Whether column `f` is histogrammed densely at a node of `m` rows (the action always).
    fn is_dense(&self, f: usize, m: usize) -> bool {
        f == self.data.d || self.data.values[f].len() <= 4 * m
    }

    /// The dense columns at a node of `m` rows, into `out`.
    fn dense_columns(&self, m: usize, out: &mut Vec<usize>) {
        out.clear();
        out.extend((0..self.data.cols).filter(|&f| self.is_dense(f, m)));
    }

    /// Whether a node of `m` rows at `depth` with cell `cell` may be split (regression
    /// purity is only known from the rows, checked when the node is processed).
    fn may_split(&self, m: usize, depth: usize, cell: &[f64]) -> bool {
        m >= self.min_split
            && depth < self.max_depth
            && m >= 2 * self.min_leaf
            && (self.min_weight == 0.0 || self.resp.weight(cell) >= 2.0 * self.min_weight)
            && self.resp.maybe_impure(cell)
    }

    /// A histogram buffer (its columns are zeroed or overwritten before they are read).
    fn buffer(&mut self) -> Vec<f64> {
        let len = self.data.offset[self.data.cols];
        let mut h = self.pool.pop().unwrap_or_default();
        h.resize(len, 0.0);
        h
    }

    /// Zero the columns `cols` of `hist` and add `rows` to them.
    fn accumulate(&self, hist: &mut [f64], rows: &[u32], cols: &[usize]) {
        let data = self.data;
        for &f in cols {
            hist[data.offset[f]..data.offset[f + 1]]
                .iter_mut()
                .for_each(|v| *v = 0.0);
        }
        let nc = data.cols;
        if cols.len() == nc {
            // Every column (the common case): no column list to follow.
            for &i in rows {
                let i = i as usize;
                let row = self.resp.row(i);
                for &cell in &data.cells[i * nc..(i + 1) * nc] {
                    R::add(hist, cell as usize, row);
                }
            }
        } else {
            for &i in rows {
                let i = i as usize;
                let row = self.resp.row(i);
                let row_cells = &data.cells[i * nc..(i + 1) * nc];
                for &f in cols {
                    R::add(hist, row_cells[f] as usize, row);
                }
            }
        }
    }

    fn run<V>(&mut self, leaf: &impl Fn(&[f64]) -> V) -> Tree<V> {
        let c = self.resp.cell();
        let m0 = self.data.m;
        let mut rows = std::mem::take(&mut self.rows);
        rows.clear();
        rows.extend(0..m0 as u32);
        let mut nodes: Vec<Node<V>> = Vec::with_capacity(self.nodes_hint.min(2 * m0));
        // The cells of pending nodes, a stack in step with `tasks`.
        let mut pending = vec![0.0; c];
        for i in 0..m0 {
            R::add(&mut pending, 0, self.resp.row(i));
        }
        let root_hist = self.may_split(m0, 0, &pending).then(|| {
            let mut h = self.buffer();
            let mut cols = std::mem::take(&mut self.cols_a);
            self.dense_columns(m0, &mut cols);
            self.accumulate(&mut h, &rows, &cols);
            self.cols_a = cols;
            h
        });
        let mut stats = vec![0.0; c];
        let mut leaf_stats = Vec::new();
        let mut tasks = vec![Task {
            lo: 0,
            hi: rows.len(),
            depth: 0,
            parent: None,
            hist: root_hist,
        }];
        while let Some(task) = tasks.pop() {
            let top = pending.len() - c;
            stats.copy_from_slice(&pending[top..]);
            pending.truncate(top);
            let id = nodes.len();
            if let Some((p, is_left)) = task.parent {
                match &mut nodes[p] {
                    Node::Split { left, right, .. } | Node::ActionSplit { left, right, .. } => {
                        *(if is_left { left } else { right }) = id;
                    }
                    Node::Leaf { .. } => unreachable!("a leaf has no children"),
                }
            }
            let node_rows = &rows[task.lo..task.hi];
            let mut choice = None;
            if let Some(hist) = &task.hist {
                let impurity = self.resp.impurity(&stats, node_rows);
                if impurity > 0.0 {
                    choice = self.best_split(node_rows, hist, &stats, TIE * impurity);
                }
            }
            let Some(choice) = choice else {
                if let Some(h) = task.hist {
                    self.pool.push(h);
                }
                self.resp.leaf_stats(node_rows, &mut leaf_stats);
                nodes.push(Node::Leaf {
                    value: leaf(&leaf_stats),
                });
                continue;
            };
            let parent_hist = task.hist.expect("a split node has a histogram");
            let n_left = match &choice {
                Choice::Feature { feature, cell, .. } => {
                    let (column, cell) = (self.data.column(*feature), *cell);
                    stable_partition(&mut rows[task.lo..task.hi], &mut self.scratch, |i| {
                        column[i as usize] <= cell
                    })
                }
                Choice::Action { left } => {
                    let column = self.data.column(self.data.d);
                    let start = self.data.offset[self.data.d];
                    stable_partition(&mut rows[task.lo..task.hi], &mut self.scratch, |i| {
                        left[(column[i as usize] as usize - start) / c]
                    })
                }
            };
            nodes.push(match choice {
                Choice::Feature {
                    feature,
                    code,
                    next,
                    ..
                } => {
                    let values = &self.data.values[feature];
                    Node::Split {
                        feature,
                        threshold: midpoint(values[code], values[next]),
                        left: 0,
                        right: 0,
                    }
                }
                Choice::Action { left } => Node::ActionSplit {
                    left_actions: (0..left.len()).filter(|&a| left[a]).collect(),
                    left: 0,
                    right: 0,
                },
            });
            let mid = task.lo + n_left;
            let depth = task.depth + 1;
            // The children's cells go on the stack (right, then left: the left is popped
            // first, so nodes come in preorder).
            pending.extend_from_slice(&self.scanner.best_right);
            pending.extend_from_slice(&self.scanner.best_left);
            let n = pending.len();
            let (hl, hr) = self.child_histograms(
                parent_hist,
                (&rows[task.lo..mid], &pending[n - c..]),
                (&rows[mid..task.hi], &pending[n - 2 * c..n - c]),
                depth,
            );
            tasks.push(Task {
                lo: mid,
                hi: task.hi,
                depth,
                parent: Some((id, false)),
                hist: hr,
            });
            tasks.push(Task {
                lo: task.lo,
                hi: mid,
                depth,
                parent: Some((id, true)),
                hist: hl,
            });
        }
        self.rows = rows;
        self.nodes_hint = nodes.len();
        Tree::assemble(self.data.d, self.data.num_actions, nodes)
    }

    /// The histograms of the two children that may be split: the smaller child's by a pass over
    /// its rows, the larger's as the parent's minus the smaller's.
    fn child_histograms(
        &mut self,
        parent: Vec<f64>,
        left: (&[u32], &[f64]),
        right: (&[u32], &[f64]),
        depth: usize,
    ) -> (Option<Vec<f64>>, Option<Vec<f64>>) {
        let left_small = left.0.len() <= right.0.len();
        let (small, large) = if left_small {
            (left, right)
        } else {
            (right, left)
        };
        let need_small = self.may_split(small.0.len(), depth, small.1);
        let need_large = self.may_split(large.0.len(), depth, large.1);
        let mut cols_a = std::mem::take(&mut self.cols_a);
        let mut cols_b = std::mem::take(&mut self.cols_b);
        let (mut h_small, mut h_large) = (None, None);
        if need_large {
            // The large child's dense columns include the small child's.
            self.dense_columns(large.0.len(), &mut cols_b);
            let mut hs = self.buffer();
            self.accumulate(&mut hs, small.0, &cols_b);
            let mut hl = self.buffer();
            let c = self.resp.cell();
            for &f in &cols_b {
                let range = self.data.offset[f]..self.data.offset[f + 1];
                let cells = hl[range.clone()]
                    .chunks_exact_mut(c)
                    .zip(parent[range.clone()].chunks_exact(c))
                    .zip(hs[range].chunks_exact(c));
                for ((out, p), q) in cells {
                    for ((o, p), q) in out.iter_mut().zip(p).zip(q) {
                        *o = p - q;
                    }
                    self.resp.fix(out);
                }
            }
            h_large = Some(hl);
            if need_small {
                h_small = Some(hs);
            } else {
                self.pool.push(hs);
            }
        } else if need_small {
            self.dense_columns(small.0.len(), &mut cols_a);
            let mut hs = self.buffer();
            self.accumulate(&mut hs, small.0, &cols_a);
            h_small = Some(hs);
        }
        self.pool.push(parent);
        self.cols_a = cols_a;
        self.cols_b = cols_b;
        if left_small {
            (h_small, h_large)
        } else {
            (h_large, h_small)
        }
    }

    /// The best split of a node with histogram `hist` and cell `parent`, or `None` when no
    /// split leaves `min_samples_leaf` rows a side; the children's cells are then in the
    /// scanner's `best_left`, `best_right`.
    fn best_split(
        &mut self,
        rows: &[u32],
        hist: &[f64],
        parent: &[f64],
        tol: f64,
    ) -> Option<Choice> {
        let data = self.data;
        let (d, c, m) = (data.d, self.resp.cell(), rows.len());
        let mut best: Option<f64> = None;
        let mut choice = None;

        for f in 0..d {
            let start = data.offset[f];
            let found = if self.is_dense(f, m) {
                self.bins.clear();
                let end = data.offset[f + 1];
                let resp = self.resp;
                self.bins.extend(
                    hist[start..end]
                        .chunks_exact(c)
                        .enumerate()
                        .filter(|(_, cell)| resp.count(cell) > 0.0)
                        .map(|(j, _)| (start + j * c) as u32),
                );
                self.scanner
                    .scan(hist, &self.bins, parent, best, tol)
                    .map(|(g, j)| (g, self.bins[j], self.bins[j + 1]))
            } else {
                self.sort_bins(rows, f);
                self.scanner
                    .scan(&self.aux, &self.bins, parent, best, tol)
                    .map(|(g, j)| (g, self.aux_cells[j], self.aux_cells[j + 1]))
            };
            if let Some((g, cell, next)) = found {
                best = Some(g);
                choice = Some(Choice::Feature {
                    feature: f,
                    cell,
                    code: (cell as usize - start) / c,
                    next: (next as usize - start) / c,
                });
            }
        }

        if data.has_action_column() {
            let (start, end) = (data.offset[d], data.offset[d + 1]);
            // Breiman's order: by share of class +1 / mean target, ties by action index.
            self.keys.clear();
            for (a, cell) in hist[start..end].chunks_exact(c).enumerate() {
                if self.resp.count(cell) > 0.0 {
                    self.keys.push((self.resp.order_key(cell), a));
                }
            }
            if self.keys.len() >= 2 {
                self.keys
                    .sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
                self.bins.clear();
                self.bins
                    .extend(self.keys.iter().map(|&(_, a)| (start + a * c) as u32));
                if let Some((_, j)) = self.scanner.scan(hist, &self.bins, parent, best, tol) {
                    let k = (end - start) / c;
                    // Absent actions follow the heavier side.
                    let wl = self.resp.weight(&self.scanner.best_left);
                    let wr = self.resp.weight(&self.scanner.best_right);
                    let mut left = vec![wl >= wr; k];
                    for (pos, &(_, a)) in self.keys.iter().enumerate() {
                        left[a] = pos <= j;
                    }
                    choice = Some(Choice::Action { left });
                }
            }
        }
        choice
    }

    /// Build the bins of feature `f` at a node by sorting the node's cells into `aux`.
    fn sort_bins(&mut self, rows: &[u32], f: usize) {
        let c = self.resp.cell();
        let column = self.data.column(f);
        self.pairs.clear();
        self.pairs
            .extend(rows.iter().map(|&i| (column[i as usize], i)));
        self.pairs.sort_unstable();
        self.aux.clear();
        self.aux_cells.clear();
        self.bins.clear();
        for &(cell, i) in &self.pairs {
            if self.aux_cells.last() != Some(&cell) {
                self.bins.push(self.aux.len() as u32);
                self.aux_cells.push(cell);
                self.aux.extend(std::iter::repeat_n(0.0, c));
            }
            let at = self.aux.len() - c;
            R::add(&mut self.aux, at, self.resp.row(i as usize));
        }
    }
}

/// The midpoint of `lo < hi`, never rounded up to `hi`.
fn midpoint(lo: f64, hi: f64) -> f64 {
    let mid = lo + (hi - lo) / 2.0;
    if mid < hi { mid } else { lo }
}

/// Stable partition of `rows` (left first); returns the number of left rows.
fn stable_partition(
    rows: &mut [u32],
    scratch: &mut Vec<u32>,
    goes_left: impl Fn(u32) -> bool,
) -> usize {
    // Branch-free, reading a copy (so that no read waits on a write): every row is written to
    // both ends, the left rows from the front and the right rows from the back, and only the
    // matching cursor moves. With `l + r = k` rows placed, the slots `l` and `n - 1 - r` are
    // free, so no placed row is overwritten; the right rows end up reversed.
    let n = rows.len();
    if n == 0 {
        return 0;
    }
    scratch.clear();
    scratch.extend_from_slice(rows);
    let (mut l, mut r) = (0, 0);
    for &i in scratch.iter() {
        let left = goes_left(i);
        rows[l.min(n - 1)] = i;
        rows[(n - 1).saturating_sub(r)] = i;
        l += usize::from(left);
        r += usize::from(!left);
    }
    rows[l..].reverse();
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_encode_to_sorted_distinct_values() {
        let encode = |column: &[f64]| {
            let mut codes = vec![u32::MAX; column.len()];
            let mut scratch = vec![0; column.len()];
            let values = encode_column(column, &mut scratch, &mut Vec::new(), |i, c| codes[i] = c);
            (values, codes)
        };
        // A small integer grid (counting path), with negatives.
        let (v, codes) = encode(&[3.0, -1.0, 3.0, 0.0, -1.0]);
        assert_eq!(v, [-1.0, 0.0, 3.0]);
        assert_eq!(codes, [2, 0, 2, 1, 0]);
        // Real values and a wide integer range (sorting path); -0 and 0 share a code.
        let (v, codes) = encode(&[0.5, -0.0, 1e9, 0.0, 0.5]);
        assert_eq!(v.len(), 3);
        assert_eq!(codes, [1, 0, 2, 0, 1]);
        let (v, codes) = encode(&[-4e9, 4e9]);
        assert_eq!((v, codes), (vec![-4e9, 4e9], vec![0, 1]));
        assert_eq!(encode(&[7.0]), (vec![7.0], vec![0]));
    }

    #[test]
    fn midpoints_never_round_up() {
        assert_eq!(midpoint(1.0, 2.0), 1.5);
        let a = 1.0f64;
        let b = f64::from_bits(a.to_bits() + 1);
        assert_eq!(midpoint(a, b), a);
        assert_eq!(midpoint(-3.0, 1.0), -1.0);
    }

    #[test]
    fn partition_is_stable() {
        let mut rows = vec![5, 2, 8, 1, 9, 4];
        let mut scratch = Vec::new();
        let n = stable_partition(&mut rows, &mut scratch, |i| i % 2 == 0);
        assert_eq!((n, rows), (3, vec![2, 8, 4, 5, 1, 9]));
    }

    #[test]
    fn depth_and_leaves_are_counted() {
        let leaf = |v| Node::Leaf { value: v };
        let tree = Tree::new(
            2,
            None,
            vec![
                Node::Split {
                    feature: 1,
                    threshold: 0.0,
                    left: 1,
                    right: 2,
                },
                leaf(1.0),
                Node::Split {
                    feature: 0,
                    threshold: 0.0,
                    left: 3,
                    right: 4,
                },
                leaf(2.0),
                leaf(3.0),
            ],
        )
        .unwrap();
        assert_eq!((tree.depth(), tree.num_leaves()), (2, 3));
        assert_eq!(tree.leaf(&[1.0, 1.0], 0), Some(&3.0));
        assert_eq!(tree.leaf(&[-1.0, 1.0], 0), Some(&2.0));
        // NaN goes right; a short feature vector finds no leaf.
        assert_eq!(tree.leaf(&[0.0, f64::NAN], 0), Some(&2.0));
        assert_eq!(tree.leaf(&[0.0], 0), None);
        assert!(tree.check_sizes(5, 2).is_ok());
        assert!(tree.check_sizes(5, 3).is_err());
    }
}
