//! The stable, branch-free partition of a node's rows (growth and batch prediction).

/// Stable partition of `rows` (left first); returns the number of left rows.
#[inline]
pub(super) fn stable_partition(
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
    fn partition_is_stable() {
        let mut rows = vec![5, 2, 8, 1, 9, 4];
        let mut scratch = Vec::new();
        let n = stable_partition(&mut rows, &mut scratch, |i| i % 2 == 0);
        assert_eq!((n, rows), (3, vec![2, 8, 4, 5, 1, 9]));
    }
}
