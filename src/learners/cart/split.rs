//! The split search at a node: the boundary scan over a column's bins, each feature in turn,
//! then the action by Breiman's ordering (see [the module](super)).

use super::criteria::Resp;
use super::grow::Grower;

/// The relative size, in units of the node's impurity, below which two decreases tie.
pub(super) const TIE: f64 = 1e-10;

/// The split chosen at a node.
pub(super) enum Choice {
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

/// The boundary scan over a list of bins, with its buffers.
pub(super) struct Scanner<'a, R: Resp> {
    pub(super) resp: &'a R,
    pub(super) min_leaf: usize,
    /// The smallest weight a side may hold (`min_weight_fraction_leaf` times the total).
    pub(super) min_weight: f64,
    pub(super) left: Vec<f64>,
    pub(super) right: Vec<f64>,
    /// The children's cells of the best split found so far at the node.
    pub(super) best_left: Vec<f64>,
    pub(super) best_right: Vec<f64>,
}

impl<R: Resp> Scanner<'_, R> {
    /// Scan the boundaries between consecutive `bins` (cell offsets into `region`, in split
    /// order) of a node with cell `parent`; `Some((gain, j))` (left = bins `0..=j`) for the last
    /// boundary that beat the best so far by more than `tol`, whose children's cells are then in
    /// `best_left`, `best_right`.
    pub(super) fn scan(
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

impl<R: Resp> Grower<'_, R> {
    /// The best split of a node with histogram `hist` and cell `parent`, or `None` when no
    /// split leaves `min_samples_leaf` rows a side; the children's cells are then in the
    /// scanner's `best_left`, `best_right`.
    pub(super) fn best_split(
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
pub(super) fn midpoint(lo: f64, hi: f64) -> f64 {
    let mid = lo + (hi - lo) / 2.0;
    if mid < hi { mid } else { lo }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn midpoints_never_round_up() {
        assert_eq!(midpoint(1.0, 2.0), 1.5);
        let a = 1.0f64;
        let b = f64::from_bits(a.to_bits() + 1);
        assert_eq!(midpoint(a, b), a);
        assert_eq!(midpoint(-3.0, 1.0), -1.0);
    }
}
