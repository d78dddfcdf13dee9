//! The responses and their criteria: per-bin statistics, the impurity decrease of a split
//! (gini, entropy, squared error), purity, and the leaf statistics.

/// A response and its criterion. Statistics live in cells of `cell()` floats: for classes the
/// weight of each class, then the row count of each class; for values the weight, the
/// weighted target sum, then the row count. Counts are exact integers, and a cell is
/// [`fix`](Resp::fix)ed after every subtraction so that sums over no rows are exactly 0.
pub(super) trait Resp {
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
pub(super) trait NumClasses: Copy {
    fn get(self) -> usize;
}

#[derive(Clone, Copy)]
pub(super) struct Two;

impl NumClasses for Two {
    #[inline(always)]
    fn get(self) -> usize {
        2
    }
}

#[derive(Clone, Copy)]
pub(super) struct Many(pub(super) usize);

impl NumClasses for Many {
    #[inline(always)]
    fn get(self) -> usize {
        self.0
    }
}

pub(super) struct ClassResp<N: NumClasses> {
    pub(super) y: Vec<u32>,
    pub(super) w: Vec<f64>,
    pub(super) k: N,
    pub(super) entropy: bool,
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

pub(super) struct ValueResp {
    pub(super) y: Vec<f64>,
    pub(super) w: Vec<f64>,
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
