//! The CART core: one weighted tree grower behind every built-in tree.
//!
//! One grower fits a binary tree (Breiman et al. 1984) to weighted rows whose inputs are real state
//! features and, optionally, the action as a **categorical** input. Every built-in tree
//! ([`ClassificationTree`](super::ClassificationTree), [`RegressionTree`](super::RegressionTree),
//! [`Stump`](super::Stump), [`MultiClassTree`](super::MultiClassTree)) is this one grower with a
//! different response and leaf rule; the fitted result is a [`Tree`], a plain serde-derived
//! node list that any model type wraps.
//!
//! # Layout
//! | file | what it holds |
//! |---|---|
//! | `params.rs` | the options: [`Criterion`], [`Growth`] |
//! | `tree.rs` | the fitted [`Tree`] and its [`Node`]s: checks, one walk, every action at once, batches of rows |
//! | `grow.rs` | the entry point, the per-thread buffers, the node loop and the children's histograms |
//! | `binning.rs` | the features as bin codes over their sorted distinct values |
//! | `criteria.rs` | the responses (classes, values): bin statistics, gini / entropy / squared-error decreases, leaf statistics |
//! | `split.rs` | the split search at a node: the boundary scan, the features, the action's subsets |
//! | `partition.rs` | the stable partition of a node's rows |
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
//! pass for small integer grids, one sort otherwise). The rounds of a boosting run, whose rows
//! all lie on the run's data points, encode the points once (`PointCodes`, through the trees'
//! [`RoundFitter`](crate::learners::RoundFitter)): a round's bins are then the values present
//! among its rows, read from its points' codes, the same encoding bit for bit. A node that may be split has a histogram
//! of its rows per column (each feature, then the action): per bin, the class weights and class
//! row counts, or the weight, weighted target sum and row count. The smaller child's histogram
//! is one pass over its rows; the larger child's is the parent's minus the smaller's. Counts
//! stay exact, and a class without rows is reset to weight exactly 0, so purity and the size
//! rules are exact; leaf values are summed exactly from the leaf's rows. Scanning a column costs
//! its number of bins, so nothing is sorted per node, except for a feature with more distinct
//! values than four times the node's rows (real-valued features at small nodes), whose node
//! codes are sorted instead (cheaper than a histogram there). A tree costs
//! `O(n x columns x depth)`. The buffers of a fit (the codes, the rows, the histograms) are kept
//! per thread for the next fit, so the rounds of a boosting run allocate little after the first.
//!
//! ## References
//! - L. Breiman, J. H. Friedman, R. A. Olshen, C. J. Stone. *Classification and Regression
//!   Trees*. Wadsworth, 1984.
//! - W. D. Fisher. On grouping for maximum homogeneity. *Journal of the American Statistical
//!   Association* 53(284):789-798, 1958.
//! - T. Hastie, R. Tibshirani, J. Friedman. *The Elements of Statistical Learning*, 2nd ed.
//!   Springer, 2009. (Section 9.2.4: categorical predictors, the ordering of the classes.)

mod binning;
mod criteria;
mod grow;
mod params;
mod partition;
mod split;
mod tree;

pub(crate) use binning::PointCodes;
pub(crate) use grow::{Inputs, Problem, Response, grow};
pub use params::{Criterion, Growth};
pub use tree::{LeafValue, Node, Tree};
