//! The encoding of the features as bin codes over their sorted distinct values, once per fit.

use ndarray::ArrayView2;

use super::grow::{Inputs, Problem, Workspace};

/// The encoded inputs of one fit, over the kept rows (local indices `0..m`).
///
/// Every node histogram lives in one flat array: column `f` (a feature, then the action as
/// column `d` when it has at least two values) owns the range `offset[f]..offset[f + 1]`, one
/// *cell* of `c` floats per bin (the response's statistics, then a row count). `cells` holds,
/// for every row and column, the offset of the row's cell, so a histogram pass is one add per
/// row and column, and comparing offsets compares bin codes.
pub(super) struct Data {
    pub(super) m: usize,
    pub(super) d: usize,
    /// The number of histogram columns (`d`, plus the action).
    pub(super) cols: usize,
    /// The cell size.
    pub(super) c: usize,
    /// `cells[i * cols + f]`: row `i`'s cell in column `f`.
    pub(super) cells: Vec<u32>,
    /// The same, column by column: `by_column[f * m + i] = cells[i * cols + f]` (for the
    /// partitions, which read one column).
    pub(super) by_column: Vec<u32>,
    /// Where each column starts; `offset[cols]` is the histogram's length.
    pub(super) offset: Vec<usize>,
    /// The sorted distinct values of each feature (bin `code` of column `f` holds
    /// `values[f][code]`).
    pub(super) values: Vec<Vec<f64>>,
    /// The number of actions when the action is an input.
    pub(super) num_actions: Option<usize>,
}

impl Data {
    pub(super) fn encode(p: &Problem<'_>, c: usize, ws: &mut Workspace) -> Data {
        let m = p.rows.len();
        let d = p.inputs.num_features();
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
        match p.inputs {
            Inputs::Rows(features) => {
                let column = &mut ws.column;
                column.clear();
                column.resize(m, 0.0);
                let scratch = &mut ws.codes;
                scratch.clear();
                scratch.resize(m, 0);
                for f in 0..d {
                    let start = offset[f];
                    let column_cells = &mut by_column[f * m..(f + 1) * m];
                    let emit = |i: usize, code: u32| {
                        let cell = (start + code as usize * c) as u32;
                        cells[i * cols + f] = cell;
                        column_cells[i] = cell;
                    };
                    let distinct = match features.as_slice() {
                        // Row-major features: the integer pass reads the rows directly (no
                        // copy of the column unless it needs sorting).
                        Some(flat) => {
                            let grid =
                                integer_codes(scratch, p.rows.iter().map(|&r| flat[r * d + f]));
                            match grid {
                                Some(grid) => count_grid(scratch, grid, &mut ws.slot, emit),
                                None => {
                                    for (x, &r) in column.iter_mut().zip(&p.rows) {
                                        *x = flat[r * d + f];
                                    }
                                    sort_column(column, emit)
                                }
                            }
                        }
                        None => {
                            let source = features.column(f);
                            for (x, &r) in column.iter_mut().zip(&p.rows) {
                                *x = source[r];
                            }
                            encode_column(column, scratch, &mut ws.slot, emit)
                        }
                    };
                    offset.push(start + distinct.len() * c);
                    values.push(distinct);
                }
            }
            Inputs::Points { codes, point } => {
                codes.encode_rows(point, &p.rows, c, ws, &mut offset, &mut values);
                // Every row's cells are its point's (element loops: a `memcpy` call per row of
                // a few features costs more), then the columns from the rows.
                let point_cells = &ws.point_cells;
                for (row, &r) in cells.chunks_exact_mut(cols).zip(&p.rows) {
                    let from = &point_cells[point[r] * d..][..d];
                    for (to, &cell) in row.iter_mut().zip(from) {
                        *to = cell;
                    }
                }
                for (f, column) in by_column.chunks_exact_mut(m).take(d).enumerate() {
                    for (to, row) in column.iter_mut().zip(cells.chunks_exact(cols)) {
                        *to = row[f];
                    }
                }
            }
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

    pub(super) fn has_action_column(&self) -> bool {
        self.cols > self.d
    }

    /// Return the buffers to `ws`.
    pub(super) fn into_workspace(self, ws: &mut Workspace) {
        ws.cells = self.cells;
        ws.by_column = self.by_column;
    }

    /// The cells of column `f`, by row.
    pub(super) fn column(&self, f: usize) -> &[u32] {
        &self.by_column[f * self.m..(f + 1) * self.m]
    }
}

/// The state features of a fixed set of points, encoded once for every fit on rows over them
/// (the rounds of a boosting run): per feature, the sorted distinct values over all the points,
/// and each point's index among them.
///
/// A fit's encoding depends on the values present among its rows only, so the codes of the
/// points give it directly ([`Data::encode`] on [`Inputs::Points`]), the same bit for bit as
/// encoding the rows' features: the values present, in order, merged where they compare equal
/// (`-0.0` and `0.0`, kept apart here, become one bin of the first present value, as the sort
/// of [`sort_column`] gives), and `0.0` for that bin when the rows' values take the integer
/// path of [`integer_codes`] (whose values are the integers' own).
#[derive(Debug, Clone)]
pub(crate) struct PointCodes {
    /// The number of points.
    n: usize,
    /// The number of features.
    d: usize,
    /// The sorted distinct values of each feature over every point (by bit pattern: `-0.0`
    /// before and apart from `0.0`).
    values: Vec<Vec<f64>>,
    /// `codes[p * d + f]`: point `p`'s index in `values[f]`.
    codes: Vec<u32>,
}

impl PointCodes {
    /// The codes of `points` (one row per point), whose features must be finite.
    pub(crate) fn new(points: ArrayView2<'_, f64>) -> Self {
        let (n, d) = points.dim();
        let mut codes = vec![0; n * d];
        let mut values = Vec::with_capacity(d);
        for f in 0..d {
            let column = points.column(f);
            let mut distinct = column.to_vec();
            distinct.sort_unstable_by(f64::total_cmp);
            distinct.dedup_by(|a, b| a.to_bits() == b.to_bits());
            for (p, v) in column.iter().enumerate() {
                codes[p * d + f] = distinct.partition_point(|u| u.total_cmp(v).is_lt()) as u32;
            }
            values.push(distinct);
        }
        PointCodes {
            n,
            d,
            values,
            codes,
        }
    }

    /// The number of points.
    pub(crate) fn num_points(&self) -> usize {
        self.n
    }

    /// The number of features.
    pub(crate) fn num_features(&self) -> usize {
        self.d
    }

    /// The encoding of the rows `rows` (row `r` on point `point[r]`): each feature's bins
    /// (their offsets, from `offset`'s last, onto `offset`, their values onto `values`), and
    /// the cells of every point of the rows in `ws.point_cells[p * d..(p + 1) * d]` (the other
    /// points' are stale).
    fn encode_rows(
        &self,
        point: &[usize],
        rows: &[usize],
        c: usize,
        ws: &mut Workspace,
        offset: &mut Vec<usize>,
        values: &mut Vec<Vec<f64>>,
    ) {
        let (n, d, m) = (self.n, self.d, rows.len());
        let present = &mut ws.present;
        present.clear();
        present.resize(n, false);
        for &r in rows {
            present[point[r]] = true;
        }
        let point_cells = &mut ws.point_cells;
        point_cells.resize(n * d, 0);
        let bin = &mut ws.slot;
        for (f, all) in self.values.iter().enumerate() {
            // The bin of each value present (u32::MAX: absent).
            bin.clear();
            bin.resize(all.len(), u32::MAX);
            for p in (0..n).filter(|&p| present[p]) {
                bin[self.codes[p * d + f] as usize] = 0;
            }
            let mut distinct: Vec<f64> = Vec::new();
            let mut integral = true;
            for (b, &v) in bin.iter_mut().zip(all) {
                if *b == u32::MAX {
                    continue;
                }
                // `-0.0 == 0.0`: one bin, of the first.
                if distinct.last() != Some(&v) {
                    integral &= v as i64 as f64 == v;
                    distinct.push(v);
                }
                *b = distinct.len() as u32 - 1;
            }
            // The integer path's test and values (see `integer_codes`, `count_grid`): the rows'
            // range is the range of the values present, `as i64` being monotone.
            let (lo, hi) = (distinct[0] as i64, distinct[distinct.len() - 1] as i64);
            if integral && hi.abs_diff(lo) <= (4 * m + 64) as u64 {
                for v in &mut distinct {
                    *v = *v as i64 as f64;
                }
            }
            let start = offset[f];
            for p in (0..n).filter(|&p| present[p]) {
                point_cells[p * d + f] =
                    (start + bin[self.codes[p * d + f] as usize] as usize * c) as u32;
            }
            offset.push(start + distinct.len() * c);
            values.push(distinct);
        }
    }
}

/// The sorted distinct values of `column`; `emit(i, code)` receives each row's code (its index
/// among them). `scratch` has the column's length.
pub(super) fn encode_column(
    column: &[f64],
    scratch: &mut [u32],
    slot: &mut Vec<u32>,
    emit: impl FnMut(usize, u32),
) -> Vec<f64> {
    match integer_codes(scratch, column.iter().copied()) {
        Some(grid) => count_grid(scratch, grid, slot, emit),
        None => sort_column(column, emit),
    }
}

/// One pass over a column's `values` (as many as `scratch` holds): the low 32 bits of each
/// value's integer part into `scratch`, and `Some((lowest value, range))` when every value is an
/// integer and their range is a small grid (at most `4 n + 64` wide), for [`count_grid`].
#[inline]
fn integer_codes(scratch: &mut [u32], values: impl Iterator<Item = f64>) -> Option<(i64, u64)> {
    let (mut lo, mut hi, mut integral) = (i64::MAX, i64::MIN, true);
    for (c, v) in scratch.iter_mut().zip(values) {
        let iv = v as i64;
        integral &= iv as f64 == v;
        lo = lo.min(iv);
        hi = hi.max(iv);
        *c = iv as u32;
    }
    let range = hi.abs_diff(lo);
    (integral && range <= (4 * scratch.len() + 64) as u64).then_some((lo, range))
}

/// The codes of a small integer grid (see [`integer_codes`]): a counting pass, no sort.
/// `scratch` holds the low 32 bits of each value, so `value - lo` (wrapping) is the offset in
/// the grid.
fn count_grid(
    scratch: &[u32],
    (lo, range): (i64, u64),
    slot: &mut Vec<u32>,
    mut emit: impl FnMut(usize, u32),
) -> Vec<f64> {
    let base = lo as u32;
    slot.clear();
    slot.resize(range as usize + 1, u32::MAX);
    for c in scratch {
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
}

/// The codes of any column: its sorted distinct values, each row's code by binary search.
fn sort_column(column: &[f64], mut emit: impl FnMut(usize, u32)) -> Vec<f64> {
    let mut distinct = column.to_vec();
    distinct.sort_unstable_by(f64::total_cmp);
    // `-0.0 == 0.0`: they share a code (they are adjacent in the total order).
    distinct.dedup_by(|a, b| a == b);
    for (i, &v) in column.iter().enumerate() {
        emit(i, distinct.partition_point(|&u| u < v) as u32);
    }
    distinct
}

#[cfg(test)]
mod tests {
    use ndarray::Array2;
    use rand::Rng;

    use super::*;
    use crate::learners::PointRows;

    /// `a` and `b` encode the same bins, cells and values (bit for bit: `-0.0` is not `0.0`).
    fn assert_same(a: &Data, b: &Data, what: &str) {
        assert_eq!((a.m, a.d, a.cols, a.c), (b.m, b.d, b.cols, b.c), "{what}");
        assert_eq!(a.cells, b.cells, "{what}: cells");
        assert_eq!(a.by_column, b.by_column, "{what}: columns");
        assert_eq!(a.offset, b.offset, "{what}: offsets");
        let bits = |d: &Data| -> Vec<Vec<u64>> {
            d.values
                .iter()
                .map(|v| v.iter().map(|x| x.to_bits()).collect())
                .collect()
        };
        assert_eq!(bits(a), bits(b), "{what}: values");
        assert_eq!(a.num_actions, b.num_actions, "{what}");
    }

    #[test]
    fn points_encode_like_their_gathered_rows() {
        // Every kind of column: a small integer grid with both zeros, a wide integer range
        // (the integer path for some row sets, the sort for others), reals with both zeros,
        // and a constant. Many rounds of rows per point set, with repeated points, absent
        // points and dropped rows (weight 0), on buffers kept from fit to fit.
        let mut rng = crate::rng::seeded(3);
        let (mut ws_rows, mut ws_points) = (Workspace::default(), Workspace::default());
        for case in 0..60 {
            let n = rng.random_range(1..40);
            let d = rng.random_range(1..5);
            let kinds: Vec<usize> = (0..d).map(|_| rng.random_range(0..4)).collect();
            let points = Array2::from_shape_fn((n, d), |(_, f)| match kinds[f] {
                0 => [-0.0, 0.0, 1.0, -2.0, 3.0][rng.random_range(0..5)],
                1 => (rng.random_range(-40i64..40) * 7) as f64,
                2 => [-0.0, 0.0, 0.25, -1.5, 1e9][rng.random_range(0..5)],
                _ => 4.0,
            });
            let codes = PointCodes::new(points.view());
            let k = rng.random_range(1..4);
            for round in 0..8 {
                let m = rng.random_range(1..4 * n + 2);
                let point: Vec<usize> = (0..m).map(|_| rng.random_range(0..n)).collect();
                let actions: Vec<usize> = (0..m).map(|_| rng.random_range(0..k)).collect();
                let weights: Vec<f64> =
                    (0..m).map(|_| [0.0, 1.0][rng.random_range(0..2)]).collect();
                let targets = vec![1.0; m];
                let keep: Vec<usize> = (0..m).filter(|&i| weights[i] > 0.0).collect();
                if keep.is_empty() {
                    continue;
                }
                let rows = PointRows {
                    point: &point,
                    actions: &actions,
                    num_actions: k,
                    targets: &targets,
                    weights: &weights,
                };
                let mut buf = Vec::new();
                let gathered = rows.gather(points.view(), &mut buf).unwrap();
                let problem = |inputs| Problem {
                    inputs,
                    actions: Some((&actions, k)),
                    weights: &weights,
                    rows: keep.clone(),
                };
                let c = 2 + 2 * (round % 2);
                let a = Data::encode(&problem(Inputs::Rows(gathered.features)), c, &mut ws_rows);
                let b = Data::encode(
                    &problem(Inputs::Points {
                        codes: &codes,
                        point: &point,
                    }),
                    c,
                    &mut ws_points,
                );
                assert_same(
                    &a,
                    &b,
                    &format!("case {case}, round {round}, kinds {kinds:?}"),
                );
                a.into_workspace(&mut ws_rows);
                b.into_workspace(&mut ws_points);
            }
        }
    }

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
}
