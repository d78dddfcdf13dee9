//! Approximate linear dependency (ALD): a sparse dictionary of Gaussian centres.
//!
//! The kernel is `k((x, a), (x', a')) = exp(-||x - x'||^2) [a == a']` on state features `x`.
//! Points are scanned in order; a point is kept when the residual of its projection, in the
//! kernel's feature space, on the span of the points kept so far exceeds `nu`:
//!
//! ```text
//! delta(x) = k(x, x) - k_D(x)^T K_D^{-1} k_D(x) > nu
//! ```
//!
//! The kernel is block diagonal in the action, so each action keeps its own dictionary. Instead
//! of Engel et al.'s recursive update of `K_D^{-1}`, each block keeps the Cholesky factor `L` of
//! `K_D` and grows it by one row per kept point: with `c = L^{-1} k_D(x)` (one forward
//! substitution), `delta = 1 - ||c||^2`, and the new row is `[c^T, sqrt(delta)]`. This costs the
//! same `O(|D|^2)` per point, is better conditioned than updating an inverse, and since every
//! kept point has `delta > nu` the diagonal of `L` stays above `sqrt(nu)`. Kernel values below
//! the cutoff ([`DEFAULT_CUTOFF`]) are zero, and the forward
//! substitution starts at the first centre within reach.
//!
//! ## Points on the integer lattice
//! On distinct points of `Z^d` (the Garnets' states), every residual is at least
//! `theta^d - tail`, where `theta = sum_{k in Z} (-1)^k e^{-k^2} = 0.30062...` is the minimum of the
//! symbol of the one-dimensional kernel `exp(-(i - j)^2)` on the integers: the kernel matrix of
//! any finite set of lattice points is a principal submatrix of the product of `d` such Laurent
//! operators, so its smallest eigenvalue is at least `theta^d`; the residual of a point is the
//! Schur complement of its diagonal entry, at least the smallest eigenvalue of the kernel
//! matrix of the kept points and that point; and the values the cutoff drops change that
//! eigenvalue by at most their largest row sum, the kernel's `tail` over the lattice points
//! beyond the cutoff. For `d <= 5` and a cutoff of at most `1e-9` the tail is below `1e-5`
//! (a test counts it), so with `nu < theta^d / 2` (the default `1e-3` for `d <= 5`:
//! `theta^5 = 0.00246`) every point is kept with a margin of at least `1.2e-3`, far above the
//! rounding of the substitutions (about `1e-10` for the kernel's condition number, at most
//! `7,100` for `d = 5`). [`ald_pairs`] and [`ald_states`] then keep every point without
//! running the scan (`keeps_every_point`): the same dictionary, bit for bit, since it holds
//! the points themselves in order.
//!
//! ## References
//! - Y. Engel, S. Mannor, R. Meir. The kernel recursive least-squares algorithm.
//!   *IEEE Transactions on Signal Processing* 52(8), 2004.

use std::collections::HashSet;

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use super::BaselineError;
use super::features::{DEFAULT_CUTOFF, Dictionary, GaussianPairs, GaussianStates};
use crate::data::Demonstrations;
use crate::error::Result;
use crate::grid::whole;
use crate::params::{ParamError, ParamGuard};

/// Parameters of the ALD scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AldParams {
    /// Keep a point when its projection residual exceeds `nu`, in `[0, 1)`. Default `1e-3`.
    pub nu: f64,
    /// Kernel values below `cutoff` count as 0, in `[0, 1)`. Default `1e-12`.
    pub cutoff: f64,
}

impl Default for AldParams {
    fn default() -> Self {
        AldParams {
            nu: 1e-3,
            cutoff: DEFAULT_CUTOFF,
        }
    }
}

impl ParamGuard for AldParams {
    fn check(&self) -> Result<(), ParamError> {
        for (name, v) in [("nu", self.nu), ("cutoff", self.cutoff)] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return Err(ParamError::new(
                    name,
                    crate::limits::number(v),
                    "must be in [0, 1)",
                ));
            }
        }
        Ok(())
    }
}

/// The incremental ALD scan: offer points one at a time, then take the dictionary.
#[derive(Debug, Clone)]
pub struct Ald {
    dictionary: Dictionary,
    nu: f64,
    /// Per group: the Cholesky factor of the kept points' kernel matrix, packed by rows
    /// (row `i` holds `i + 1` entries from offset `i (i + 1) / 2`).
    factors: Vec<Vec<f64>>,
    kernels: Vec<(usize, f64)>,
    dense: Vec<f64>,
    solved: Vec<f64>,
}

impl Ald {
    /// A scan over states of `state_dim` features in `num_groups` groups (actions).
    pub fn new(state_dim: usize, num_groups: usize, params: &AldParams) -> Result<Self> {
        params.check()?;
        let dictionary = Dictionary::new(state_dim, num_groups, params.cutoff)
            .map_err(BaselineError::Features)?;
        Ok(Ald {
            dictionary,
            nu: params.nu,
            factors: vec![Vec::new(); num_groups],
            kernels: Vec::new(),
            dense: Vec::new(),
            solved: Vec::new(),
        })
    }

    /// The residual `delta(x)` of `x` in `group` against the points kept so far; leaves
    /// `c = L^{-1} k_D(x)` in `self.solved`.
    fn solve(&mut self, group: usize, x: &[f64]) -> f64 {
        let n = self.dictionary.group_len(group);
        self.kernels.clear();
        self.dictionary.group_kernels(group, x, &mut self.kernels);
        self.dense.clear();
        self.dense.resize(n, 0.0);
        self.solved.clear();
        self.solved.resize(n, 0.0);
        let Some(&(first, _)) = self.kernels.first() else {
            return 1.0;
        };
        for &(k, v) in &self.kernels {
            self.dense[k] = v;
        }
        let mut norm2 = 0.0;
        forward_rows(
            &self.factors[group],
            &self.dense,
            &mut self.solved,
            first,
            first..n,
            &mut norm2,
        );
        1.0 - norm2
    }

    /// The residual of `x`'s projection on the span of the kept points of `group`.
    pub fn residual(&mut self, group: usize, x: &[f64]) -> Result<f64> {
        self.check_point(group, x)?;
        Ok(self.solve(group, x))
    }

    fn check_point(&self, group: usize, x: &[f64]) -> Result<()> {
        if group >= self.factors.len() {
            return Err(BaselineError::Features(format!(
                "ALD: group {group} is out of range (there are {})",
                self.factors.len()
            ))
            .into());
        }
        if x.len() != self.dictionary.state_dim() {
            return Err(BaselineError::Features(format!(
                "ALD: a point has {} features, expected {}",
                x.len(),
                self.dictionary.state_dim()
            ))
            .into());
        }
        if let Some(v) = x.iter().find(|v| !v.is_finite()) {
            return Err(BaselineError::Features(format!(
                "ALD: a state feature is {v} (not finite)"
            ))
            .into());
        }
        Ok(())
    }

    /// Offer `x` in `group`: keep it when its residual exceeds `nu`. Returns the residual and
    /// whether it was kept.
    pub fn offer(&mut self, group: usize, x: &[f64]) -> Result<(f64, bool)> {
        self.check_point(group, x)?;
        let delta = self.solve(group, x);
        if delta > self.nu {
            self.dictionary
                .push(group, x)
                .map_err(BaselineError::Features)?;
            let l = &mut self.factors[group];
            l.extend_from_slice(&self.solved);
            l.push(delta.sqrt());
            Ok((delta, true))
        } else {
            Ok((delta, false))
        }
    }

    /// Offer `points` of `group` in order: the same as [`offer`](Self::offer) on each in turn,
    /// bit for bit (the same points kept, the same factor), a batch of points at a time.
    /// Returns how many were kept.
    ///
    /// A point's residual is a forward substitution against the factor of the kept points,
    /// whose additions form one dependency chain per point; the points of a batch, substituted
    /// together, keep one chain each in flight, each summing its own terms in the same order as
    /// [`offer`](Self::offer). A point kept inside a batch adds one row to the factor, which the
    /// later points of the batch take in at once, as a lone offer would. A batch holds
    /// [`BATCH`] points, or [`WIDE_BATCH`] on a CPU with AVX-512 (checked at run time), whose
    /// vector registers hold 8 of the chains each: separate multiplications and additions in
    /// either case, so the results do not depend on the CPU.
    pub fn offer_all(&mut self, group: usize, points: &[Vec<f64>]) -> Result<usize> {
        for x in points {
            self.check_point(group, x)?;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { self.offer_wide(group, points) };
        }
        self.offer_batches::<BATCH>(group, points)
    }

    /// [`offer_batches`](Self::offer_batches) of [`WIDE_BATCH`] points, compiled for AVX-512.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn offer_wide(&mut self, group: usize, points: &[Vec<f64>]) -> Result<usize> {
        self.offer_batches::<WIDE_BATCH>(group, points)
    }

    /// [`offer_all`](Self::offer_all) of checked points, `B` points a batch.
    #[inline(always)]
    fn offer_batches<const B: usize>(
        &mut self,
        group: usize,
        points: &[Vec<f64>],
    ) -> Result<usize> {
        let mut kept = 0;
        // the lanes' `c = L^{-1} k_D(x)`, interleaved: entry `c` of lane `p` at `c * B + p`
        let mut sol = Vec::new();
        for batch in points.chunks(B) {
            let base = self.dictionary.group_len(group);
            let mut lanes: Vec<Lane> = batch
                .iter()
                .map(|x| {
                    self.kernels.clear();
                    self.dictionary.group_kernels(group, x, &mut self.kernels);
                    Lane::new(&self.kernels, base)
                })
                .collect();
            sol.clear();
            sol.resize((base + batch.len()) * B, 0.0);
            substitute::<B>(&self.factors[group], &mut lanes, &mut sol, 0..base);
            for p in 0..batch.len() {
                let n = self.dictionary.group_len(group);
                let delta = lanes[p].residual();
                if delta <= self.nu {
                    continue;
                }
                self.dictionary
                    .push(group, &batch[p])
                    .map_err(BaselineError::Features)?;
                let l = &mut self.factors[group];
                l.extend((0..n).map(|c| sol[c * B + p]));
                l.push(delta.sqrt());
                kept += 1;
                // the later points meet the new centre `n`: its kernel value, then row `n`
                for (lane, x) in lanes[p + 1..].iter_mut().zip(&batch[p + 1..]) {
                    let v = self.dictionary.kernel(group, x, n);
                    lane.dense.push(v.unwrap_or(0.0));
                    if lane.first.is_none() && v.is_some() {
                        lane.first = Some(n);
                    }
                }
                substitute_row::<B>(
                    &self.factors[group],
                    &mut lanes[p + 1..],
                    p + 1,
                    &mut sol,
                    n,
                );
            }
        }
        Ok(kept)
    }

    /// The number of points kept so far.
    pub fn len(&self) -> usize {
        self.dictionary.len()
    }

    /// Whether no point was kept yet.
    pub fn is_empty(&self) -> bool {
        self.dictionary.is_empty()
    }

    /// The kept centres.
    pub fn finish(self) -> Dictionary {
        self.dictionary
    }
}

/// Points substituted together by [`Ald::offer_all`].
pub const BATCH: usize = 8;

/// Points substituted together by [`Ald::offer_all`] on a CPU with AVX-512: four vector
/// registers of chains.
pub const WIDE_BATCH: usize = 32;

/// One point of a batch of [`Ald::offer_all`]: what [`Ald::solve`] keeps for it, but its
/// `c = L^{-1} k_D(x)`, which the batch keeps interleaved.
struct Lane {
    /// The kernel values against the kept points (0 below the cutoff).
    dense: Vec<f64>,
    /// The index of its first non-zero kernel value (`None`: none yet, the residual is 1).
    first: Option<usize>,
    /// `||c||^2` so far, summed in row order from `first`.
    norm2: f64,
}

impl Lane {
    /// A lane with the kernel values `kernels` (sparse, increasing) against `n` kept points.
    fn new(kernels: &[(usize, f64)], n: usize) -> Self {
        let mut dense = vec![0.0; n];
        for &(k, v) in kernels {
            dense[k] = v;
        }
        Lane {
            dense,
            first: kernels.first().map(|k| k.0),
            norm2: 0.0,
        }
    }

    /// `1 - ||c||^2`, or 1 with no non-zero kernel value (what [`Ald::solve`] returns).
    fn residual(&self) -> f64 {
        match self.first {
            Some(_) => 1.0 - self.norm2,
            None => 1.0,
        }
    }
}

/// Rows `rows` of the forward substitution `L c = k` (packed factor `l`, `k` = `dense`) of a
/// point whose first non-zero kernel value is at `first`: `c_i = (k_i - sum_{j = first}^{i-1}
/// L_ij c_j) / L_ii`, each sum in increasing `j`, written to `solved` and `c_i^2` added to
/// `norm2` in row order.
fn forward_rows(
    l: &[f64],
    dense: &[f64],
    solved: &mut [f64],
    first: usize,
    rows: std::ops::Range<usize>,
    norm2: &mut f64,
) {
    for i in rows {
        let row = &l[i * (i + 1) / 2..(i + 1) * (i + 2) / 2];
        let dot: f64 = row[first..i]
            .iter()
            .zip(&solved[first..i])
            .map(|(a, b)| a * b)
            .sum();
        let c = (dense[i] - dot) / row[i];
        solved[i] = c;
        *norm2 += c * c;
    }
}

/// The forward substitution of [`Ald::solve`] over rows `rows` of the packed factor `l` for
/// every lane, into the interleaved solutions `sol` (lane `p`'s entry `c` at `c * B + p`),
/// the lanes' sums interleaved: lane `p`'s dot product at row `i` adds the terms `c =
/// first_p..i` in increasing `c`, as `Ald::solve` does. The terms below `first_p` that the
/// shared loop also visits are products with `sol = 0`, exact zeros, which change a sum only
/// when every term is zero, and then only the sign of that zero, which no result sees
/// (`k - (+-0) = k`).
#[inline(always)]
fn substitute<const B: usize>(
    l: &[f64],
    lanes: &mut [Lane],
    sol: &mut [f64],
    rows: std::ops::Range<usize>,
) {
    for i in rows {
        substitute_row::<B>(l, lanes, 0, sol, i);
    }
}

/// Row `i` of [`substitute`] for the lanes `lanes`, the lanes `from..` of the batch (all of
/// them, or those after a point the batch just kept).
#[inline(always)]
fn substitute_row<const B: usize>(
    l: &[f64],
    lanes: &mut [Lane],
    from: usize,
    sol: &mut [f64],
    i: usize,
) {
    let Some(lo) = lanes.iter().filter_map(|p| p.first).min() else {
        return;
    };
    if i < lo {
        return;
    }
    let row = &l[i * (i + 1) / 2..(i + 1) * (i + 2) / 2];
    // `Sum for f64` starts from -0.0
    let mut acc = [-0.0f64; B];
    for (c, &r) in row.iter().enumerate().take(i).skip(lo) {
        let s: &[f64; B] = sol[c * B..(c + 1) * B].try_into().expect("B entries a row");
        for p in 0..B {
            acc[p] += r * s[p];
        }
    }
    for (k, lane) in lanes.iter_mut().enumerate() {
        let p = from + k;
        if lane.first.is_some_and(|f| i >= f) {
            let c = (lane.dense[i] - acc[p]) / row[i];
            sol[i * B + p] = c;
            lane.norm2 += c * c;
        }
    }
}

fn row(features: &ArrayView2<'_, f64>, s: usize) -> Vec<f64> {
    features.row(s).to_vec()
}

/// A lower bound of `theta = sum_{k in Z} (-1)^k e^{-k^2} = 0.3006258...`, the smallest value of
/// the symbol of the kernel `exp(-(i - j)^2)` on the integers (see the module's docs).
pub(crate) const LATTICE_THETA: f64 = 0.3006;

/// The largest state dimension for which [`keeps_every_point`] applies (the cutoff's tail is
/// bounded for these).
pub(crate) const LATTICE_MAX_DIM: usize = 5;

/// The largest cutoff for which [`keeps_every_point`] applies.
pub(crate) const LATTICE_MAX_CUTOFF: f64 = 1e-9;

/// Whether the ALD scan with `params`, from an empty dictionary, keeps every point of every
/// group of `groups` (the points of each group in scan order, `d` coordinates each), proven
/// without running it: `d` is 1 to [`LATTICE_MAX_DIM`], the cutoff at most
/// [`LATTICE_MAX_CUTOFF`], `nu` below half of [`LATTICE_THETA`]`^d`, and the points of each
/// group distinct points of the integer lattice (see the module's docs). `false` says nothing:
/// the scan decides.
pub(crate) fn keeps_every_point(groups: &[Vec<Vec<f64>>], d: usize, params: &AldParams) -> bool {
    // (written so that a NaN parameter is not covered)
    let covered = (1..=LATTICE_MAX_DIM).contains(&d)
        && params.cutoff <= LATTICE_MAX_CUTOFF
        && params.nu < 0.5 * LATTICE_THETA.powi(d as i32);
    if !covered {
        return false;
    }
    groups.iter().all(|points| {
        let mut seen = HashSet::with_capacity(points.len());
        points.iter().all(|x| {
            x.len() == d
                && x.iter()
                    .map(|&v| whole(v))
                    .collect::<Option<Vec<i64>>>()
                    .is_some_and(|p| seen.insert(p))
        })
    })
}

/// The dictionary of a fresh `ald` that keeps every point of `groups` (group `g`'s points in
/// order): what offering them would give when [`keeps_every_point`] holds.
fn keep_every_point(ald: Ald, groups: &[Vec<Vec<f64>>]) -> Result<Dictionary> {
    debug_assert!(ald.is_empty());
    let mut dictionary = ald.finish();
    for (g, points) in groups.iter().enumerate() {
        for x in points {
            dictionary.push(g, x).map_err(BaselineError::Features)?;
        }
    }
    Ok(dictionary)
}

/// The Gaussian state-action features of the ALD dictionary over the de-duplicated
/// `(s_j, a_j)` of `D_P`, scanned in order (expert transitions first).
///
/// The actions' dictionaries are independent, so each action's points are offered together
/// ([`Ald::offer_all`]), in their order in `D_P`: the same dictionary as offering every point
/// in turn, bit for bit. Distinct points of the integer lattice (the Garnets' states, with
/// `d <= 5` and the default `nu` and cutoff) are all kept, provably, without the scan (see the
/// module's docs).
pub fn ald_pairs(
    features: ArrayView2<'_, f64>,
    num_actions: usize,
    demos: &Demonstrations,
    params: &AldParams,
) -> Result<GaussianPairs> {
    let mut ald = Ald::new(features.ncols(), num_actions, params)?;
    let mut seen = HashSet::new();
    let mut by_action = vec![Vec::new(); num_actions];
    for t in demos.dynamics() {
        if seen.insert((t.state, t.action)) {
            match by_action.get_mut(t.action) {
                Some(points) => points.push(row(&features, t.state)),
                // the error of an action out of range
                None => {
                    ald.offer(t.action, &row(&features, t.state))?;
                }
            }
        }
    }
    if keeps_every_point(&by_action, features.ncols(), params) {
        return Ok(GaussianPairs {
            dictionary: keep_every_point(ald, &by_action)?,
        });
    }
    for (a, points) in by_action.iter().enumerate() {
        ald.offer_all(a, points)?;
    }
    Ok(GaussianPairs {
        dictionary: ald.finish(),
    })
}

/// The Gaussian state features of the ALD dictionary over the de-duplicated states `s_j` of
/// `D_P`, scanned in order (the same kernel without the action; on the integer lattice, every
/// point kept without the scan, as in [`ald_pairs`]).
pub fn ald_states(
    features: ArrayView2<'_, f64>,
    demos: &Demonstrations,
    params: &AldParams,
) -> Result<GaussianStates> {
    let mut ald = Ald::new(features.ncols(), 1, params)?;
    let mut seen = HashSet::new();
    let points: Vec<Vec<f64>> = demos
        .dynamics()
        .filter(|t| seen.insert(t.state))
        .map(|t| row(&features, t.state))
        .collect();
    let groups = [points];
    if keeps_every_point(&groups, features.ncols(), params) {
        return Ok(GaussianStates {
            dictionary: keep_every_point(ald, &groups)?,
        });
    }
    ald.offer_all(0, &groups[0])?;
    Ok(GaussianStates {
        dictionary: ald.finish(),
    })
}

#[cfg(test)]
mod tests {
    use approx::{abs_diff_eq, assert_abs_diff_eq};

    use super::*;
    use crate::rng::seeded;
    use faer::Mat;
    use faer::prelude::Solve;
    use rand::Rng;

    /// Random points on a small 3-d grid of spacing 0.3 (so that neighbours are strongly
    /// correlated: exp(-0.09) = 0.91), with actions in {0, 1}.
    fn points(n: usize, seed: u64) -> Vec<(usize, Vec<f64>)> {
        let mut rng = seeded(seed);
        let mut seen = HashSet::new();
        let mut out = Vec::new();
        while out.len() < n {
            let x: Vec<i64> = (0..3).map(|_| rng.random_range(0..6)).collect();
            let a = rng.random_range(0..2usize);
            if seen.insert((x.clone(), a)) {
                out.push((a, x.into_iter().map(|v| 0.3 * v as f64).collect()));
            }
        }
        out
    }

    /// `1 - k^T K^{-1} k` against the kept centres of `group`, by a dense LU solve of the full
    /// (untruncated) kernel matrix: independent of the incremental factor.
    fn dense_residual(d: &Dictionary, group: usize, x: &[f64]) -> f64 {
        let kept: Vec<&[f64]> = (0..d.len())
            .map(|j| d.centre(j))
            .filter(|&(_, g)| g == group)
            .map(|(c, _)| c)
            .collect();
        if kept.is_empty() {
            return 1.0;
        }
        let k = |a: &[f64], b: &[f64]| {
            (-a.iter().zip(b).map(|(u, v)| (u - v) * (u - v)).sum::<f64>()).exp()
        };
        let m = kept.len();
        let kmat = Mat::from_fn(m, m, |i, j| k(kept[i], kept[j]));
        let kx = Mat::from_fn(m, 1, |i, _| k(kept[i], x));
        let sol = kmat.partial_piv_lu().solve(&kx);
        1.0 - (0..m).map(|i| kx[(i, 0)] * sol[(i, 0)]).sum::<f64>()
    }

    /// `offer_all` against one `offer` at a time, bit for bit: the same points kept, the same
    /// factor (every bit), on point sets with close neighbours (long substitutions), far points
    /// (no kernel value above the cutoff: residual 1), repeats, and batches that keep several
    /// points.
    #[test]
    fn offering_in_batches_is_offering_one_at_a_time_bit_for_bit() {
        let mut rng = seeded(11);
        for (case, (n, spacing, nu)) in [
            (200, 0.3, 1e-3),
            (300, 1.0, 1e-3),
            (150, 2.5, 1e-6),
            (120, 0.2, 0.3),
            (40, 7.0, 1e-3),
            (3, 0.5, 1e-3),
        ]
        .into_iter()
        .enumerate()
        {
            let params = AldParams { nu, cutoff: 1e-12 };
            let points: Vec<Vec<f64>> = (0..n)
                .map(|_| {
                    (0..2)
                        .map(|_| spacing * rng.random_range(0..12) as f64)
                        .collect()
                })
                .collect();
            let mut one = Ald::new(2, 1, &params).unwrap();
            let mut kept_one = 0;
            for x in &points {
                kept_one += usize::from(one.offer(0, x).unwrap().1);
            }
            assert!(
                kept_one > 1 && kept_one < n || n < 10,
                "case {case}: {kept_one} of {n}"
            );
            let bits = |a: &Ald| a.factors[0].iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            // this CPU's batches, then both batch sizes whatever the CPU
            type Offer = fn(&mut Ald, &[Vec<f64>]) -> usize;
            let batched: [Offer; 3] = [
                |a, p| a.offer_all(0, p).unwrap(),
                |a, p| a.offer_batches::<BATCH>(0, p).unwrap(),
                |a, p| a.offer_batches::<WIDE_BATCH>(0, p).unwrap(),
            ];
            for (way, offer) in batched.iter().enumerate() {
                let mut all = Ald::new(2, 1, &params).unwrap();
                let kept_all = offer(&mut all, &points);
                assert_eq!(kept_all, kept_one, "case {case}, way {way}");
                assert_eq!(bits(&all), bits(&one), "case {case}, way {way}");
                assert_eq!(all.finish(), one.dictionary, "case {case}, way {way}");
            }
        }
        // a bad point is refused before any is offered
        let mut ald = Ald::new(2, 1, &AldParams::default()).unwrap();
        let e = ald
            .offer_all(0, &[vec![0.0, 0.0], vec![f64::NAN, 0.0]])
            .unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
        assert!(ald.is_empty());
    }

    /// `theta = sum_k (-1)^k e^{-k^2}` from its series.
    fn theta() -> f64 {
        (-30i32..=30)
            .map(|k| f64::from(if k % 2 == 0 { 1 } else { -1 }) * (-f64::from(k * k)).exp())
            .sum()
    }

    /// The constants of the lattice argument: `LATTICE_THETA` just below `theta`, and the
    /// kernel's tail beyond the largest cutoff (the sum of `exp(-||k||^2)` over the points `k`
    /// of `Z^d` whose value is below it), counted point by point, below `1e-5` for every
    /// dimension covered, against the margin `theta^d / 2` of at least `1.2e-3`.
    #[test]
    fn the_lattice_bound_constants_hold() {
        let t = theta();
        assert!((0.300625..0.300626).contains(&t), "{t}");
        assert!(LATTICE_THETA < t && t - LATTICE_THETA < 1e-4);
        let limit = -LATTICE_MAX_CUTOFF.ln();
        for d in 1..=LATTICE_MAX_DIM {
            // counts[r]: the points of Z^d with ||k||^2 = r, up to r = 200 (e^-200 is nothing)
            let top = 200usize;
            let mut counts = vec![0u64; top + 1];
            counts[0] = 1;
            for _ in 0..d {
                let mut next = vec![0u64; top + 1];
                for (r, &c) in counts.iter().enumerate().filter(|e| *e.1 > 0) {
                    for k in -15i64..=15 {
                        let r2 = r + (k * k) as usize;
                        if r2 <= top {
                            next[r2] += c;
                        }
                    }
                }
                counts = next;
            }
            let tail: f64 = counts
                .iter()
                .enumerate()
                .filter(|&(r, _)| r as f64 > limit)
                .map(|(r, &c)| c as f64 * (-(r as f64)).exp())
                .sum();
            let margin = 0.5 * LATTICE_THETA.powi(d as i32);
            assert!(tail < 1e-5, "d = {d}: tail {tail:e}");
            assert!(margin - tail > 1.2e-3, "d = {d}: margin {margin:e}");
            // the default nu is covered
            assert!(AldParams::default().nu < margin, "d = {d}");
        }
    }

    /// On distinct lattice points (a full block of the lattice, the densest set, and points
    /// drawn in a box), the scan keeps every point with every residual at least `theta^d` less
    /// the tail, as the module's bound says; `keeps_every_point` holds, and keeping every point
    /// gives the scan's dictionary. Off the lattice, with a repeated point, past the dimension,
    /// the cutoff or `nu` it does not hold; and on a grid of spacing 0.3, where the scan drops
    /// points, it does not hold either.
    #[test]
    fn distinct_lattice_points_are_all_kept() {
        let mut rng = seeded(19);
        let t = theta();
        let params = AldParams::default();
        for d in 1..=LATTICE_MAX_DIM {
            let width: usize = [60, 12, 6, 4, 3][d - 1];
            let block: Vec<Vec<f64>> = (0..width.pow(d as u32))
                .map(|r| {
                    (0..d)
                        .map(|i| ((r / width.pow(i as u32)) % width) as f64 - 1.0)
                        .collect()
                })
                .collect();
            let mut seen = HashSet::new();
            let mut drawn = Vec::new();
            while drawn.len() < 150.min(10usize.pow(d as u32) / 2) {
                let x: Vec<i64> = (0..d).map(|_| rng.random_range(0..10)).collect();
                if seen.insert(x.clone()) {
                    drawn.push(x.into_iter().map(|v| v as f64).collect::<Vec<f64>>());
                }
            }
            let groups = vec![block, drawn];
            assert!(keeps_every_point(&groups, d, &params), "d = {d}");
            let mut scan = Ald::new(d, 2, &params).unwrap();
            let mut lowest = f64::INFINITY;
            for (g, points) in groups.iter().enumerate() {
                for x in points {
                    let (delta, kept) = scan.offer(g, x).unwrap();
                    assert!(kept, "d = {d}, group {g}, {x:?}: {delta}");
                    lowest = lowest.min(delta);
                }
            }
            assert!(lowest >= t.powi(d as i32) - 1e-5, "d = {d}: {lowest}");
            let direct = keep_every_point(Ald::new(d, 2, &params).unwrap(), &groups).unwrap();
            assert_eq!(direct, scan.finish(), "d = {d}");
        }
        let lattice = vec![vec![vec![0.0, 1.0], vec![1.0, 1.0], vec![2.0, 0.0]]];
        assert!(keeps_every_point(&lattice, 2, &params));
        let mut fraction = lattice.clone();
        fraction[0][1][0] = 0.5;
        let mut repeated = lattice.clone();
        repeated[0].push(vec![0.0, 1.0]);
        for (case, groups, d, p) in [
            ("a fraction", fraction, 2, params),
            ("a repeated point", repeated, 2, params),
            ("a sixth dimension", vec![vec![vec![0.0; 6]]], 6, params),
            (
                "a cutoff of 1e-6",
                lattice.clone(),
                2,
                AldParams {
                    cutoff: 1e-6,
                    ..params
                },
            ),
            (
                "nu = theta^2 / 2",
                lattice.clone(),
                2,
                AldParams {
                    nu: 0.5 * t * t,
                    ..params
                },
            ),
        ] {
            assert!(!keeps_every_point(&groups, d, &p), "{case}");
        }
        let close: Vec<Vec<f64>> = points(200, 3).into_iter().map(|(_, x)| x).collect();
        let mut scan = Ald::new(3, 1, &params).unwrap();
        assert!(
            scan.offer_all(0, &close).unwrap() < close.len(),
            "the scan drops points"
        );
        assert!(!keeps_every_point(&[close], 3, &params));
    }

    /// `ald_pairs` (each action's points together) against one offer at a time in the order
    /// of `D_P`: the same dictionary; an action out of range is refused by name.
    #[test]
    fn pair_features_are_those_of_offering_each_point_in_turn() {
        use crate::data::Transition;
        let mut rng = seeded(5);
        // 60 states on a 2-d grid of spacing 0.5, repeated (state, action) pairs included
        let features = ndarray::Array2::from_shape_fn((60, 2), |(s, i)| {
            0.5 * if i == 0 { s / 10 } else { s % 10 } as f64
        });
        let transition = |i: usize, state: usize, action: usize| Transition {
            trajectory: i,
            step: 0,
            state,
            action,
            next_state: (state + 1) % 60,
        };
        let expert: Vec<Transition> = (0..40)
            .map(|i| transition(i, rng.random_range(0..60), rng.random_range(0..3)))
            .collect();
        let extra: Vec<Transition> = (0..150)
            .map(|i| transition(40 + i, rng.random_range(0..60), rng.random_range(0..3)))
            .collect();
        let demos = Demonstrations::new(expert, extra).unwrap();
        let params = AldParams::default();
        let got = ald_pairs(features.view(), 3, &demos, &params).unwrap();
        let mut one = Ald::new(2, 3, &params).unwrap();
        let mut seen = HashSet::new();
        for t in demos.dynamics() {
            if seen.insert((t.state, t.action)) {
                one.offer(t.action, features.row(t.state).as_slice().unwrap())
                    .unwrap();
            }
        }
        let expected = one.finish();
        assert!((0..3).all(|a| expected.group_len(a) > 5), "{expected:?}");
        assert_eq!(got.dictionary, expected);
        let e = ald_pairs(features.view(), 2, &demos, &params).unwrap_err();
        assert!(e.to_string().contains("group 2 is out of range"), "{e}");
    }

    #[test]
    fn nu_zero_keeps_every_point_and_more_nu_keeps_fewer() {
        let pts = points(120, 4);
        let mut kept = Vec::new();
        for nu in [0.0, 1e-3, 1e-2, 0.1, 0.5] {
            let mut ald = Ald::new(3, 2, &AldParams { nu, cutoff: 1e-12 }).unwrap();
            for (a, x) in &pts {
                ald.offer(*a, x).unwrap();
            }
            kept.push(ald.len());
        }
        assert_eq!(kept[0], 120, "{kept:?}");
        assert!(kept.windows(2).all(|w| w[1] <= w[0]), "{kept:?}");
        assert!(kept[4] < kept[1], "{kept:?}");
    }

    #[test]
    fn kept_set_spans_the_rest_within_nu() {
        // 4 x 4 grid of spacing 0.5 in 2-d, one action: neighbours (kernel exp(-0.25) = 0.78)
        // make many points nearly dependent at nu = 0.1. (On a unit grid exp(-1) = 0.37 and
        // nearly every point is kept.)
        let nu = 0.1;
        let mut ald = Ald::new(2, 1, &AldParams { nu, cutoff: 1e-12 }).unwrap();
        let mut residuals = Vec::new();
        let grid: Vec<Vec<f64>> = (0..16)
            .map(|i| vec![0.5 * (i % 4) as f64, 0.5 * (i / 4) as f64])
            .collect();
        for x in &grid {
            residuals.push(ald.offer(0, x).unwrap());
        }
        let d = ald.finish();
        assert!(d.len() < 16 && d.len() > 1, "{}", d.len());
        for (x, &(r_scan, kept)) in grid.iter().zip(&residuals) {
            let r = dense_residual(&d, 0, x);
            // the incremental residual at scan time matches a dense solve on the centres kept
            // before it (checked at the end: a superset can only lower it)
            assert!(r <= r_scan + 1e-9, "{r} > {r_scan}");
            if kept {
                assert!(
                    abs_diff_eq!(r, 0.0, epsilon = 1e-9),
                    "a kept centre has residual {r}"
                );
            } else {
                assert!(r <= nu + 1e-12, "residual {r} > nu");
                assert!(r_scan <= nu);
            }
        }
    }

    #[test]
    fn incremental_residual_matches_a_dense_solve() {
        let pts = points(60, 9);
        let mut ald = Ald::new(
            3,
            2,
            &AldParams {
                nu: 1e-3,
                cutoff: 0.0,
            },
        )
        .unwrap();
        for (a, x) in &pts[..40] {
            ald.offer(*a, x).unwrap();
        }
        for (a, x) in &pts[40..] {
            let r = ald.residual(*a, x).unwrap();
            let snapshot = ald.clone().finish();
            let r_dense = dense_residual(&snapshot, *a, x);
            assert_abs_diff_eq!(r, r_dense, epsilon = 1e-9);
        }
    }

    #[test]
    fn bad_points_and_parameters_are_errors() {
        assert!(
            Ald::new(
                2,
                1,
                &AldParams {
                    nu: 1.0,
                    cutoff: 0.0
                }
            )
            .is_err()
        );
        assert!(
            Ald::new(
                2,
                1,
                &AldParams {
                    nu: f64::NAN,
                    cutoff: 0.0
                }
            )
            .is_err()
        );
        let mut ald = Ald::new(2, 1, &AldParams::default()).unwrap();
        assert!(ald.offer(1, &[0.0, 0.0]).is_err());
        assert!(ald.offer(0, &[0.0]).is_err());
        assert!(ald.offer(0, &[0.0, f64::NAN]).is_err());
        assert!(ald.is_empty());
    }
}
