//! Growth: the entry point [`grow`], the per-thread buffers, and the node loop (best split,
//! partition, the children's histograms).

use ndarray::ArrayView2;

use super::binning::{Data, PointCodes};
use super::criteria::{ClassResp, Many, Resp, Two, ValueResp};
use super::partition::stable_partition;
use super::split::{Choice, Scanner, TIE, midpoint};
use super::{Criterion, Growth, LeafValue, Node, Tree};
use crate::learners::LearnerError;
use crate::params::{ParamError, ParamGuard};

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

/// The state features of a [`Problem`]'s rows.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Inputs<'a> {
    /// One row of features per training row.
    Rows(ArrayView2<'a, f64>),
    /// Training row `r` has the features of point `point[r]`, encoded in `codes`.
    Points {
        codes: &'a PointCodes,
        point: &'a [usize],
    },
}

impl Inputs<'_> {
    /// The number of state features.
    pub(crate) fn num_features(&self) -> usize {
        match self {
            Inputs::Rows(x) => x.ncols(),
            Inputs::Points { codes, .. } => codes.num_features(),
        }
    }
}

/// The inputs of [`grow`]. The caller has validated them (finite features, actions in range,
/// weights `> 0` on `rows`, point indices in range).
#[derive(Debug, Clone)]
pub(crate) struct Problem<'a> {
    /// The state features of the training rows.
    pub inputs: Inputs<'a>,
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
    let d = problem.inputs.num_features();
    let bins =
        problem.rows.len() as u128 * d as u128 + problem.actions.map_or(0, |(_, k)| k) as u128;
    if bins * 2 * classes as u128 >= u32::MAX as u128 {
        return Err(LearnerError::Model(format!(
            "{} rows x {d} features is too large for one tree",
            problem.rows.len(),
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
/// computes the same tree with or without them. A thread keeps at most [`WORKSPACE_BYTES`] of
/// them between fits (about 100 bytes per row of the largest fit).
#[derive(Default)]
pub(super) struct Workspace {
    pub(super) w: Vec<f64>,
    pub(super) labels: Vec<u32>,
    pub(super) targets: Vec<f64>,
    pub(super) cells: Vec<u32>,
    pub(super) by_column: Vec<u32>,
    pub(super) column: Vec<f64>,
    pub(super) codes: Vec<u32>,
    pub(super) slot: Vec<u32>,
    pub(super) present: Vec<bool>,
    pub(super) point_cells: Vec<u32>,
    pub(super) rows: Vec<u32>,
    pub(super) scratch: Vec<u32>,
    pub(super) pool: Vec<Vec<f64>>,
    /// The node count of the last tree (the next one's starting capacity).
    pub(super) nodes: usize,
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
                + self.point_cells.capacity()
                + self.rows.capacity()
                + self.scratch.capacity())
            + 8 * self.pool.iter().map(Vec::capacity).sum::<usize>()
            + self.present.capacity();
        if bytes <= WORKSPACE_BYTES {
            WORKSPACE.with(|w| w.set(self));
        }
    }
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

/// The grower of one tree: the encoded rows, the response, the rules and the buffers.
pub(super) struct Grower<'a, R: Resp> {
    pub(super) data: &'a Data,
    pub(super) resp: &'a R,
    pub(super) max_depth: usize,
    pub(super) min_split: usize,
    pub(super) min_leaf: usize,
    /// The smallest weight of a leaf (0: no rule).
    pub(super) min_weight: f64,
    /// Spare histogram buffers.
    pub(super) pool: Vec<Vec<f64>>,
    /// Column lists.
    pub(super) cols_a: Vec<usize>,
    pub(super) cols_b: Vec<usize>,
    /// Bins built by sorting (features with many distinct values at a small node).
    pub(super) aux: Vec<f64>,
    pub(super) aux_cells: Vec<u32>,
    pub(super) pairs: Vec<(u32, u32)>,
    /// The bins of the current scan (offsets into the histogram or `aux`).
    pub(super) bins: Vec<u32>,
    pub(super) keys: Vec<(f64, usize)>,
    pub(super) scanner: Scanner<'a, R>,
    pub(super) scratch: Vec<u32>,
    /// The rows, partitioned node by node.
    pub(super) rows: Vec<u32>,
    /// The node count of the previous tree on this thread (a capacity hint).
    pub(super) nodes_hint: usize,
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
    pub(super) fn is_dense(&self, f: usize, m: usize) -> bool {
        f == self.data.d || self.data.values[f].len() <= 4 * m
    }

    /// The dense columns at a node of `m` rows, into `out`.
    pub(super) fn dense_columns(&self, m: usize, out: &mut Vec<usize>) {
        out.clear();
        out.extend((0..self.data.cols).filter(|&f| self.is_dense(f, m)));
    }

    /// Whether a node of `m` rows at `depth` with cell `cell` may be split (regression
    /// purity is only known from the rows, checked when the node is processed).
    pub(super) fn may_split(&self, m: usize, depth: usize, cell: &[f64]) -> bool {
        m >= self.min_split
            && depth < self.max_depth
            && m >= 2 * self.min_leaf
            && (self.min_weight == 0.0 || self.resp.weight(cell) >= 2.0 * self.min_weight)
            && self.resp.maybe_impure(cell)
    }

    /// A histogram buffer (its columns are zeroed or overwritten before they are read).
    pub(super) fn buffer(&mut self) -> Vec<f64> {
        let len = self.data.offset[self.data.cols];
        let mut h = self.pool.pop().unwrap_or_default();
        h.resize(len, 0.0);
        h
    }

    /// Zero the columns `cols` of `hist` and add `rows` to them.
    pub(super) fn accumulate(&self, hist: &mut [f64], rows: &[u32], cols: &[usize]) {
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
        if nodes.capacity() > 2 * nodes.len() {
            // A hint from a larger tree: no more slack than the doubling growth would leave.
            nodes.shrink_to_fit();
        }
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
}
