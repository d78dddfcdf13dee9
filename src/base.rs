//! The vocabulary every layer shares: the tie rule, the sign, rows as slices, and file errors.
//!
//! Every argmax over actions in rcal (the expert by policy iteration, the greedy policy of a
//! score, the booster's `a*_i` and `b*_j`) breaks ties to the lowest index with
//! [`argmax_lowest`], and every sign is [`sign`] (`sgn(0) = 0`). [`IoError`] is the I/O variant
//! of each area's error (an MDP file, a demonstration file), so that the low layers return their
//! own errors and still name the file.

/// Call `f(r, row)` for every row `r` of `rows`, in order, each row as one slice: read in place
/// when the view is in standard layout (row-major, contiguous), else from one row-major copy of
/// the view. The per-row models (a scorer, a weak model, a feature map) take their state
/// features as slices.
pub(crate) fn for_each_row(rows: ndarray::ArrayView2<'_, f64>, mut f: impl FnMut(usize, &[f64])) {
    let d = rows.ncols();
    if d == 0 {
        (0..rows.nrows()).for_each(|r| f(r, &[]));
        return;
    }
    let x = rows.as_standard_layout();
    let flat = x.as_slice().expect("a standard-layout array is one slice");
    for (r, row) in flat.chunks_exact(d).enumerate() {
        f(r, row);
    }
}

/// Relative tolerance of the tie rule: `1e-9 * max(1, |max|)`.
pub const TIE_TOLERANCE: f64 = 1e-9;

/// The index of the largest value, ties (within `1e-9 * max(1, |max|)`) to the lowest index.
///
/// NaN values are never chosen unless every value is NaN (then 0). Panics on an empty slice.
///
/// ```
/// assert_eq!(rcal::base::argmax_lowest(&[1.0, 3.0, 3.0]), 1);
/// ```
pub fn argmax_lowest(values: &[f64]) -> usize {
    let max = values
        .iter()
        .copied()
        .filter(|v| !v.is_nan())
        .fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY && values.iter().all(|v| v.is_nan()) {
        return 0;
    }
    let tol = TIE_TOLERANCE * max.abs().max(1.0);
    values.iter().position(|&v| v >= max - tol).unwrap_or(0)
}

/// The index of the largest value, ties to the lowest index within
/// `1e-9 * max(1, min(|max|, scale))`: [`argmax_lowest`] with the size of the values capped at
/// `scale`. The solvers pass [`tie_scale`](crate::solve::tie_scale), the spread of the MDP's values, so that a large
/// common offset of the values (rewards `1e9` and `1e9 + 1`) never widens the tolerance enough
/// to tie a suboptimal action.
pub fn argmax_lowest_scaled(values: &[f64], scale: f64) -> usize {
    let max = values
        .iter()
        .copied()
        .filter(|v| !v.is_nan())
        .fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY && values.iter().all(|v| v.is_nan()) {
        return 0;
    }
    let tol = tie_tolerance(max, scale);
    values.iter().position(|&v| v >= max - tol).unwrap_or(0)
}

/// `1e-9 * max(1, min(|value|, scale))`.
pub fn tie_tolerance(value: f64, scale: f64) -> f64 {
    TIE_TOLERANCE * value.abs().min(scale).max(1.0)
}

/// `sgn(x)`, with `sgn(0) = 0` (and `sgn(NaN) = 0`).
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// A file that could not be read or written: its path, the kind of failure and the system's
/// message (comparable and clonable, unlike [`std::io::Error`], so that the area errors holding
/// it stay so).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct IoError {
    /// The file.
    pub path: String,
    /// What kind of failure.
    pub kind: std::io::ErrorKind,
    /// The system's message.
    pub message: String,
}

impl IoError {
    /// The error of `source` on `path`.
    pub fn new(path: impl AsRef<std::path::Path>, source: &std::io::Error) -> Self {
        IoError {
            path: path.as_ref().display().to_string(),
            kind: source.kind(),
            message: source.to_string(),
        }
    }

    /// The error on `path` whose one-line message `text` names the path first (`"{path}: ..."`,
    /// the form of the area errors): the message is kept without that prefix, so that the
    /// error displays as `text` again.
    pub(crate) fn from_message(path: String, kind: std::io::ErrorKind, text: String) -> Self {
        let message = text
            .strip_prefix(&format!("{path}: "))
            .unwrap_or(&text)
            .to_string();
        IoError {
            path,
            kind,
            message,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ties_go_low_and_sign_of_zero_is_zero() {
        assert_eq!(argmax_lowest(&[2.0, 2.0 + 1e-12, 1.0]), 0);
        assert_eq!(argmax_lowest(&[f64::NAN, 1.0]), 1);
        assert_eq!(argmax_lowest(&[f64::NAN, f64::NAN]), 0);
        assert_eq!(sign(-0.0), 0.0);
        assert_eq!(sign(-3.0), -1.0);
        assert_eq!(sign(f64::NAN), 0.0);
    }

    #[test]
    fn io_errors_name_the_file() {
        let e = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = IoError::new("a/b.json", &e);
        assert_eq!(e.to_string(), "a/b.json: no such file");
        assert_eq!(e.kind, std::io::ErrorKind::NotFound);
    }
}
