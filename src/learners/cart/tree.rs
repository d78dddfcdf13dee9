//! The fitted tree: its nodes ([`Node`]), the check of a tree built from parts or loaded, and
//! prediction (one walk, every action at once, or a batch of rows walking down together).

use std::fmt::Debug;

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use super::partition::stable_partition;
use crate::grid::Grid;
use crate::learners::LearnerError;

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

impl<V> Node<V> {
    /// The child that `(features, action)` goes to from this node (`features[feature] <=
    /// threshold` goes left, NaN right; an action in `left_actions` goes left); `None` at a
    /// leaf. Panics if `features` is shorter than the split's feature index.
    pub fn child(&self, features: &[f64], action: usize) -> Option<usize> {
        match self {
            Node::Leaf { .. } => None,
            Node::Split {
                feature,
                threshold,
                left,
                right,
            } => Some(if features[*feature] <= *threshold {
                *left
            } else {
                *right
            }),
            Node::ActionSplit {
                left_actions,
                left,
                right,
            } => Some(if left_actions.contains(&action) {
                *left
            } else {
                *right
            }),
        }
    }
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
    pub(super) fn assemble(
        num_features: usize,
        num_actions: Option<usize>,
        nodes: Vec<Node<V>>,
    ) -> Self {
        let flat_node = |n: &Node<V>| match n {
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
        };
        // (A loop into the whole capacity: collecting into an `Option<Vec>` grows the vector
        // node by node.)
        let mut flat = (nodes.len() <= u32::MAX as usize).then(|| Vec::with_capacity(nodes.len()));
        for node in &nodes {
            match (flat_node(node), &mut flat) {
                (Some(f), Some(v)) => v.push(f),
                _ => {
                    flat = None;
                    break;
                }
            }
        }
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
    /// every action `a < num_actions`, once each, in no particular order. The rows travel down
    /// the tree together, partitioned at each feature split (the action set splits at action
    /// splits), so a batch costs about one pass over the rows per level, without the
    /// unpredictable branches of one walk per row. When the rows are a full grid in row-major
    /// order (every combination of the distinct values of the columns the tree reads, the last
    /// column fastest: the states of a Garnet), the tree is walked once with boxes of the grid
    /// instead of rows, and each leaf visits the rows of its boxes directly: about one pass over
    /// the rows in all. Returns `false`, calling nothing, when `features` has fewer than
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
        if let Some(grid) = Grid::of(features, n, d, self.num_features) {
            self.paint(flat, &grid, all, &mut f);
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
                let (column, threshold) =
                    (&columns[feature * n..(feature + 1) * n], node.threshold);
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

    /// [`for_each_row_action`](Self::for_each_row_action) on the rows of `grid`: the tree
    /// walked once with boxes (a range of value positions per column), each leaf calling `f`
    /// for the rows of its box. A split on column `c` at `t` sends the positions whose values
    /// are `<= t` left: a prefix of the column's increasing values, the same rows the row-wise
    /// comparison sends left.
    fn paint(&self, flat: &[Flat], grid: &Grid, all: u64, f: &mut impl FnMut(usize, usize, &V)) {
        let d = grid.values.len();
        // pending (node, action set), and their boxes in step: `2 d` bounds per entry
        let mut stack = vec![(0u32, all)];
        let mut boxes: Vec<usize> = grid.values.iter().flat_map(|v| [0, v.len()]).collect();
        let mut current = vec![0usize; 2 * d];
        let mut index = vec![0usize; d];
        while let Some((i, set)) = stack.pop() {
            let top = boxes.len() - 2 * d;
            current.copy_from_slice(&boxes[top..]);
            boxes.truncate(top);
            let node = &flat[i as usize];
            if node.left == 0 {
                if let Node::Leaf { value } = &self.nodes[i as usize] {
                    grid.for_each_row(&current, &mut index, |r| {
                        let mut rest = set;
                        while rest != 0 {
                            f(r, rest.trailing_zeros() as usize, value);
                            rest &= rest - 1;
                        }
                    });
                }
            } else if node.mask == 0 {
                let c = node.feature as usize;
                let threshold = node.threshold;
                let split = grid.values[c].partition_point(|&v| v <= threshold);
                let (lo, hi) = (current[2 * c], current[2 * c + 1]);
                if split.max(lo) < hi {
                    stack.push((node.right, set));
                    boxes.extend_from_slice(&current);
                    boxes[top + 2 * c] = split.max(lo);
                }
                if lo < split.min(hi) {
                    stack.push((node.left, set));
                    boxes.extend_from_slice(&current);
                    let at = boxes.len() - 2 * d;
                    boxes[at + 2 * c + 1] = split.min(hi);
                }
            } else {
                let (l, r) = (set & node.mask, set & !node.mask);
                for (child, part) in [(node.right, r), (node.left, l)] {
                    if part != 0 {
                        stack.push((child, part));
                        boxes.extend_from_slice(&current);
                    }
                }
            }
        }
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
        while let Some(child) = self.nodes[i].child(features, action) {
            i = child;
        }
        Some(i)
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

#[cfg(test)]
mod tests {
    use super::*;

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
