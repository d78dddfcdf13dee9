//! Rows that form a full grid: every combination of their columns' values, in row-major order.
//!
//! The states of the Garnets and of the Highway are such grids. Whatever scores every state (a
//! tree's batch walk, the Gaussian features' dots) can then visit boxes or balls of grid points
//! instead of testing every row.

/// Rows that are a full grid in row-major order: row `r` is the point whose position in column
/// `c` is `(r / strides[c]) % values[c].len()`, the last column fastest.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Grid {
    /// Per column, its distinct values, increasing.
    pub(crate) values: Vec<Vec<f64>>,
    /// Per column, the distance in rows between consecutive positions.
    pub(crate) strides: Vec<usize>,
}

/// The magnitude bound of the coordinates, centres and reach of [`Grid::lattice`]: squares and
/// sums of a few such numbers stay far below `2^53`, so `f64` holds them exactly.
pub(crate) const LATTICE_MAX: i64 = 1 << 20;

/// `x` as a whole number of magnitude at most [`LATTICE_MAX`], else `None`.
pub(crate) fn whole(x: f64) -> Option<i64> {
    (x.abs() <= LATTICE_MAX as f64 && x.fract() == 0.0).then_some(x as i64)
}

impl Grid {
    /// The grid of the first `d` columns of the `n` rows of `features` (row-major, `stride`
    /// values per row), or `None` when they are not one (`n` below 2 or `d` zero included). One
    /// pass over the rows.
    pub(crate) fn of(features: &[f64], n: usize, stride: usize, d: usize) -> Option<Grid> {
        if d == 0 || n < 2 {
            return None;
        }
        let row = |r: usize| &features[r * stride..r * stride + d];
        let first = row(0);
        let mut values = vec![Vec::new(); d];
        let mut strides = vec![0; d];
        let mut step = 1usize;
        for c in (0..d).rev() {
            // column c's values, at the rows where the later columns are back at their first
            // values and the earlier ones have not moved yet
            let mut v = vec![first[c]];
            let mut r = step;
            while r < n && row(r)[..c] == first[..c] {
                let x = row(r)[c];
                // increasing (NaN fails)
                if x.partial_cmp(&v[v.len() - 1]) != Some(std::cmp::Ordering::Greater) {
                    return None;
                }
                v.push(x);
                r += step;
            }
            strides[c] = step;
            step = step.checked_mul(v.len())?;
            values[c] = v;
        }
        if step != n {
            return None;
        }
        // every row is the grid point of its index: run by run of the last column (an
        // odometer over the other columns' positions)
        let last = d - 1;
        let mut at = vec![0usize; last];
        let mut lead = vec![0.0; last];
        for run in 0..n / values[last].len() {
            for c in 0..last {
                lead[c] = values[c][at[c]];
            }
            let first = run * values[last].len();
            for (j, &v) in values[last].iter().enumerate() {
                let x = row(first + j);
                if x[last] != v || x[..last] != lead[..] {
                    return None;
                }
            }
            for c in (0..last).rev() {
                at[c] += 1;
                if at[c] < values[c].len() {
                    break;
                }
                at[c] = 0;
            }
        }
        Some(Grid { values, strides })
    }

    /// Call `f(r, d2)` for every row `r` whose squared distance `d2` to `centre` (one entry
    /// per column) is at most `r2`, in increasing `r`. `d2` is summed column by column from
    /// `0.0`, `((0.0 + t_0 t_0) + t_1 t_1) + ...` with `t_c = x_c - centre_c`, the order in
    /// which a scan of the rows sums it, so each row gets the same `d2` bit for bit. A partial
    /// sum above `r2` prunes the rows below it (adding a square never lowers a sum, rounded or
    /// not), and so does a position past the centre whose own term is too large.
    pub(crate) fn for_each_within(&self, centre: &[f64], r2: f64, mut f: impl FnMut(usize, f64)) {
        debug_assert_eq!(centre.len(), self.values.len());
        self.within(0, 0, 0.0, centre, r2, &mut f);
    }

    /// [`for_each_within`](Self::for_each_within) from column `c` on, the earlier columns fixed
    /// at the rows from `base` with the partial sum `partial`.
    fn within(
        &self,
        c: usize,
        base: usize,
        partial: f64,
        centre: &[f64],
        r2: f64,
        f: &mut impl FnMut(usize, f64),
    ) {
        let (values, stride, x) = (&self.values[c], self.strides[c], centre[c]);
        let last = c + 1 == self.values.len();
        for (p, &v) in values.iter().enumerate() {
            let t = v - x;
            let s = partial + t * t;
            if s <= r2 {
                let r = base + p * stride;
                if last {
                    f(r, s);
                } else {
                    self.within(c + 1, r, s, centre, r2, f);
                }
            } else if v > x {
                // the values increase: every later term is larger
                break;
            }
        }
    }

    /// The grid as an integer lattice: per column, its first value, when every column's values
    /// are consecutive whole numbers of magnitude at most [`LATTICE_MAX`] (the Garnets'
    /// coordinates `0, 1, ..., x_i - 1`), else `None`. On such a grid every squared distance
    /// to a whole-number centre of the same bound is a whole number summed exactly in `f64`,
    /// whatever the order, so [`for_each_run_within`](Self::for_each_run_within) can find the
    /// rows of a ball in integer arithmetic.
    pub(crate) fn lattice(&self) -> Option<Vec<i64>> {
        self.values
            .iter()
            .map(|v| {
                let first = whole(v[0])?;
                v.iter()
                    .enumerate()
                    .all(|(p, &x)| whole(x) == Some(first + p as i64))
                    .then_some(first)
            })
            .collect()
    }

    /// On a lattice grid (`first` from [`lattice`](Self::lattice)), the rows within squared
    /// distance `reach` of the whole-number point `centre`, as runs along the last column: for
    /// each run, `f(r, t, len, partial)` stands for the rows `r + k`, `k < len`, whose squared
    /// distance is `partial + (t + k)^2`. These are the rows, and the distances, of
    /// [`for_each_within`](Self::for_each_within) with any `r2` whose floor is `reach`: the
    /// distances are whole numbers summed exactly, so `d2 <= r2` exactly when `d2 <= reach`.
    /// Runs come in increasing `r`. `centre` and `reach` are within [`LATTICE_MAX`].
    pub(crate) fn for_each_run_within(
        &self,
        first: &[i64],
        centre: &[i64],
        reach: i64,
        mut f: impl FnMut(usize, i64, usize, i64),
    ) {
        debug_assert!((0..=LATTICE_MAX).contains(&reach));
        self.runs(0, 0, 0, first, centre, reach, &mut f);
    }

    /// [`for_each_run_within`](Self::for_each_run_within) from column `c` on, the earlier
    /// columns fixed at the rows from `base` with the squared distance `partial`.
    #[allow(clippy::too_many_arguments)]
    fn runs(
        &self,
        c: usize,
        base: usize,
        partial: i64,
        first: &[i64],
        centre: &[i64],
        reach: i64,
        f: &mut impl FnMut(usize, i64, usize, i64),
    ) {
        let len = self.values[c].len() as i64;
        // the centre's position in this column (possibly off the grid) and the widest offset
        // the remaining distance allows
        let q = centre[c] - first[c];
        let span = (reach - partial).isqrt();
        let (lo, hi) = ((q - span).max(0), (q + span).min(len - 1));
        if lo > hi {
            return;
        }
        if c + 1 == self.values.len() {
            // the last column's stride is 1
            f(base + lo as usize, lo - q, (hi - lo + 1) as usize, partial);
            return;
        }
        let stride = self.strides[c];
        for p in lo..=hi {
            let t = p - q;
            self.runs(
                c + 1,
                base + p as usize * stride,
                partial + t * t,
                first,
                centre,
                reach,
                f,
            );
        }
    }

    /// Call `f(r)` for the rows of the box `bounds` (`[lo, hi)` position ranges, two per
    /// column), each once; `index` is scratch of one entry per column.
    pub(crate) fn for_each_row(
        &self,
        bounds: &[usize],
        index: &mut [usize],
        mut f: impl FnMut(usize),
    ) {
        let d = self.values.len();
        if (0..d).any(|c| bounds[2 * c] >= bounds[2 * c + 1]) {
            return;
        }
        for c in 0..d {
            index[c] = bounds[2 * c];
        }
        let last = d - 1;
        let (lo, hi) = (bounds[2 * last], bounds[2 * last + 1]);
        loop {
            let base: usize = (0..last).map(|c| index[c] * self.strides[c]).sum();
            for r in base + lo..base + hi {
                f(r);
            }
            // the next combination of the other columns' positions
            let mut c = last;
            loop {
                if c == 0 {
                    return;
                }
                c -= 1;
                index[c] += 1;
                if index[c] < bounds[2 * c + 1] {
                    break;
                }
                index[c] = bounds[2 * c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The row-major grid of `values` (one list per column), `extra` constant columns after.
    fn grid_rows(values: &[Vec<f64>], extra: usize) -> Vec<f64> {
        let mut rows = vec![vec![]];
        for v in values {
            rows = rows
                .into_iter()
                .flat_map(|p: Vec<f64>| {
                    v.iter().map(move |&x| {
                        let mut q = p.clone();
                        q.push(x);
                        q
                    })
                })
                .collect();
        }
        rows.into_iter()
            .flat_map(|mut r| {
                r.extend(std::iter::repeat_n(7.0, extra));
                r
            })
            .collect()
    }

    #[test]
    fn grids_are_recognised_and_nothing_else() {
        let values = vec![vec![-1.5, 0.0, 2.0], vec![3.0], vec![0.25, 0.5, 4.0, 9.0]];
        let x = grid_rows(&values, 0);
        let grid = Grid::of(&x, 12, 3, 3).expect("a grid");
        assert_eq!(grid.values, values);
        assert_eq!(grid.strides, vec![4, 4, 1]);
        // the first two columns of wider rows
        let wide = grid_rows(&values[..2], 2);
        let g = Grid::of(&wide, 3, 4, 2).expect("a grid of two columns");
        assert_eq!(g.values, values[..2].to_vec());
        // not grids: a row missing, a row repeated, two rows swapped, a decreasing column, a
        // NaN, one row, no columns
        assert_eq!(Grid::of(&x[..33], 11, 3, 3), None);
        let mut repeated = x.clone();
        repeated.extend_from_slice(&x[33..]);
        assert_eq!(Grid::of(&repeated, 13, 3, 3), None);
        let mut swapped = x.clone();
        for i in 0..3 {
            swapped.swap(3 + i, 6 + i);
        }
        assert_eq!(Grid::of(&swapped, 12, 3, 3), None);
        let down = grid_rows(&[vec![2.0, 1.0], vec![0.0, 1.0]], 0);
        assert_eq!(Grid::of(&down, 4, 2, 2), None);
        let mut nan = x.clone();
        nan[7] = f64::NAN;
        assert_eq!(Grid::of(&nan, 12, 3, 3), None);
        assert_eq!(Grid::of(&x[..3], 1, 3, 3), None);
        assert_eq!(Grid::of(&x, 12, 3, 0), None);
    }

    #[test]
    fn a_ball_visits_the_rows_within_it_with_their_distances_bit_for_bit() {
        let values = vec![
            vec![-1.0, 0.0, 0.5, 2.0, 3.0],
            vec![0.0, 1.0, 2.0],
            vec![-2.0, 0.0, 0.1, 1.0],
        ];
        let x = grid_rows(&values, 0);
        let grid = Grid::of(&x, 60, 3, 3).unwrap();
        for (centre, r2) in [
            ([0.0, 1.0, 0.0], 1.5),
            ([0.3, -0.7, 0.1], 2.0),
            ([2.0, 2.0, 1.0], 0.0),
            ([9.0, 9.0, 9.0], 4.0),
            ([0.5, 1.0, 0.1], f64::INFINITY),
        ] {
            let mut seen = Vec::new();
            grid.for_each_within(&centre, r2, |r, d2| seen.push((r, d2.to_bits())));
            // every row, its distance summed in column order from 0.0
            let expected: Vec<(usize, u64)> = (0..60)
                .filter_map(|r| {
                    let mut d2 = 0.0;
                    for c in 0..3 {
                        let t = x[3 * r + c] - centre[c];
                        d2 += t * t;
                    }
                    (d2 <= r2).then_some((r, d2.to_bits()))
                })
                .collect();
            assert_eq!(seen, expected, "centre {centre:?}, r2 {r2}");
        }
        // a NaN centre is near nothing
        let mut none = 0;
        grid.for_each_within(&[f64::NAN, 0.0, 0.0], 10.0, |_, _| none += 1);
        assert_eq!(none, 0);
    }

    #[test]
    fn lattice_runs_are_the_rows_and_distances_of_the_ball() {
        // consecutive whole numbers from -2, 0 and 3: a lattice; centres on it, beside it and
        // far off it, reaches from 0 up; every run's rows and distances against the float ball
        let values = vec![
            (-2..3).map(f64::from).collect::<Vec<_>>(),
            (0..3).map(f64::from).collect(),
            (3..7).map(f64::from).collect(),
        ];
        let x = grid_rows(&values, 0);
        let grid = Grid::of(&x, 60, 3, 3).unwrap();
        let first = grid.lattice().expect("a lattice");
        assert_eq!(first, vec![-2, 0, 3]);
        for centre in [[0, 1, 4], [-2, 0, 3], [5, -1, 9], [30, 0, 0], [-4, 2, 6]] {
            for r2 in [0.0, 1.0, 2.5, 5.0, 9.99, 40.0] {
                let reach = f64::floor(r2) as i64;
                let mut seen = Vec::new();
                grid.for_each_run_within(&first, &centre, reach, |r, t, len, partial| {
                    for k in 0..len {
                        let t = t + k as i64;
                        seen.push((r + k, ((partial + t * t) as f64).to_bits()));
                    }
                });
                let float_centre = centre.map(|c| c as f64);
                let mut expected = Vec::new();
                grid.for_each_within(&float_centre, r2, |r, d2| expected.push((r, d2.to_bits())));
                assert_eq!(seen, expected, "centre {centre:?}, r2 {r2}");
            }
        }
        // the float ball of the far centre is empty; of the widest reach, not
        let mut all = 0;
        grid.for_each_run_within(&first, &[0, 1, 4], 100, |_, _, len, _| all += len);
        assert_eq!(all, 60, "a reach past the grid's diameter visits every row");
        // not lattices: a gap, a fraction, a value past the bound
        for bad in [
            vec![vec![0.0, 2.0], vec![0.0, 1.0]],
            vec![vec![0.5, 1.5], vec![0.0, 1.0]],
            vec![vec![0.0, 1.0], vec![2e6, 2e6 + 1.0]],
        ] {
            let x = grid_rows(&bad, 0);
            let grid = Grid::of(&x, 4, 2, 2).unwrap();
            assert_eq!(grid.lattice(), None, "{bad:?}");
        }
    }

    #[test]
    fn a_box_visits_each_of_its_rows_once() {
        let values = vec![
            vec![0.0, 1.0, 2.0],
            vec![0.0, 1.0],
            vec![0.0, 1.0, 2.0, 3.0],
        ];
        let x = grid_rows(&values, 0);
        let grid = Grid::of(&x, 24, 3, 3).unwrap();
        let mut index = vec![0; 3];
        let bounds = [1, 3, 0, 2, 1, 3];
        let mut seen = Vec::new();
        grid.for_each_row(&bounds, &mut index, |r| seen.push(r));
        let expected: Vec<usize> = (0..24)
            .filter(|&r| {
                let p = &x[3 * r..3 * r + 3];
                (1.0..=2.0).contains(&p[0]) && (1.0..=2.0).contains(&p[2])
            })
            .collect();
        assert_eq!(seen, expected);
        // an empty range visits nothing
        let mut none = 0;
        grid.for_each_row(&[1, 1, 0, 2, 0, 4], &mut index, |_| none += 1);
        assert_eq!(none, 0);
    }
}
