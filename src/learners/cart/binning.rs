//! The encoding of the features as bin codes over their sorted distinct values, once per fit.

use super::grow::{Problem, Workspace};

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
            let start = offset[f];
            let column_cells = &mut by_column[f * m..(f + 1) * m];
            let emit = |i: usize, code: u32| {
                let cell = (start + code as usize * c) as u32;
                cells[i * cols + f] = cell;
                column_cells[i] = cell;
            };
            let distinct = match p.features.as_slice() {
                // Row-major features: the integer pass reads the rows directly (no copy of
                // the column unless it needs sorting).
                Some(flat) => {
                    let grid = integer_codes(scratch, p.rows.iter().map(|&r| flat[r * d + f]));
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
                    let source = p.features.column(f);
                    for (x, &r) in column.iter_mut().zip(&p.rows) {
                        *x = source[r];
                    }
                    encode_column(column, scratch, &mut ws.slot, emit)
                }
            };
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
}
