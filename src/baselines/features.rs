//! Linear features: state-action features `phi(s, a)` and state features `psi(s)`, stored sparsely.
//!
//! A feature map yields, for one input, its few non-zero entries as `(index, value)` pairs. The
//! built-in maps:
//!
//! | type | map | dimension |
//! |---|---|---|
//! | [`OneHotPairs`] | `phi(s, a) = e_{s * N_A + a}` | `N_S * N_A` |
//! | [`OneHotStates`] | `psi(s) = e_s` | `N_S` |
//! | [`PerAction`] | `phi(s, a) = psi(s) (x) e_a` (any state map times the action indicator) | `N_A * dim(psi)` |
//! | [`GaussianPairs`] | `phi_j(s, a) = exp(-||x(s) - x_j||^2) [a == a_j]` over an ALD dictionary | centres kept |
//! | [`GaussianStates`] | `psi_j(s) = exp(-||x(s) - x_j||^2)` over an ALD dictionary of states | centres kept |
//!
//! `x(s)` are the state features of the task ([`Task::features`](crate::mdp::Task)).
//! Gaussian values below a cutoff (default [`DEFAULT_CUTOFF`] `= 1e-12`) are dropped: the map
//! only returns the centres within squared distance `-ln(cutoff)` (27.6) of the state, so on a
//! grid a feature vector has a few non-zeros and the LSTDQ matrices stay sparse where the grid
//! is large. The dictionaries are built by [`ald`](super::ald).
//!
//! Every map is object-safe and serialisable under a registered name (typetag), so a fitted
//! linear model ([`LinearScorer`](super::LinearScorer)) saves its features with its weights.

use std::fmt::Debug;

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use crate::grid::{Grid, LATTICE_MAX, whole};

/// Gaussian feature values below this are dropped (relative to the kernel's maximum, 1).
pub const DEFAULT_CUTOFF: f64 = 1e-12;

/// A state-action feature map `phi(s, a)`.
///
/// Implementations must be pure: the same input gives the same entries, in the same order.
#[typetag::serde(tag = "type")]
pub trait Features: Send + Sync + Debug {
    /// The number of features (the length of a weight vector).
    fn dim(&self) -> usize;

    /// Append the non-zero entries of `phi(state, action)` to `out`, each index `< dim()` at most
    /// once. `features` are the state's features.
    fn phi(&self, state: usize, features: &[f64], action: usize, out: &mut Vec<(usize, f64)>);

    /// `weights . phi(state, action)`, summed as [`sparse_dot`] of [`phi`](Self::phi) sums it
    /// (the default does exactly that; a map may compute the same sum without building the
    /// entries). `weights` has [`dim`](Self::dim) entries.
    fn dot(&self, state: usize, features: &[f64], action: usize, weights: &[f64]) -> f64 {
        let mut buf = Vec::new();
        self.phi(state, features, action, &mut buf);
        sparse_dot(&buf, weights)
    }

    /// `out[a] = weights . phi(state, a)` for every action `a < out.len()`, each summed as
    /// [`sparse_dot`] of [`phi`](Self::phi) sums it (the default does exactly that; a map may
    /// compute the same sums without building the entries). `weights` has [`dim`](Self::dim)
    /// entries.
    fn dots(&self, state: usize, features: &[f64], weights: &[f64], out: &mut [f64]) {
        let mut buf = Vec::new();
        for (a, o) in out.iter_mut().enumerate() {
            buf.clear();
            self.phi(state, features, a, &mut buf);
            *o = sparse_dot(&buf, weights);
        }
    }

    /// [`dots`](Self::dots) at every state `s` (row `s` of `state_features`):
    /// `out[s * num_actions + a]`, with `out.len() == state_features.nrows() * num_actions`.
    /// The default calls `dots` state by state; a map may score several states at once, each
    /// sum in the same order.
    fn dots_all(&self, state_features: ArrayView2<'_, f64>, weights: &[f64], out: &mut [f64]) {
        let na = (out.len() / state_features.nrows().max(1)).max(1);
        let mut chunks = out.chunks_mut(na);
        crate::base::for_each_row(state_features, |s, x| {
            if let Some(chunk) = chunks.next() {
                self.dots(s, x, weights, chunk);
            }
        });
    }

    /// `Ok(())` when the map can be applied to a task of these sizes, else what disagrees.
    fn check(
        &self,
        num_states: usize,
        num_actions: usize,
        feature_dim: usize,
    ) -> Result<(), String>;
}

/// A state feature map `psi(s)`.
#[typetag::serde(tag = "type")]
pub trait StateFeatures: Send + Sync + Debug {
    /// The number of features.
    fn dim(&self) -> usize;

    /// Append the non-zero entries of `psi(state)` to `out`, each index `< dim()` at most once.
    fn psi(&self, state: usize, features: &[f64], out: &mut Vec<(usize, f64)>);

    /// `weights . psi(state)`, summed as [`sparse_dot`] of [`psi`](Self::psi) sums it (the
    /// default does exactly that; a map may compute the same sum without building the
    /// entries). `weights` has [`dim`](Self::dim) entries.
    fn dot(&self, state: usize, features: &[f64], weights: &[f64]) -> f64 {
        let mut buf = Vec::new();
        self.psi(state, features, &mut buf);
        sparse_dot(&buf, weights)
    }

    /// `Ok(())` when the map can be applied to a task of these sizes, else what disagrees.
    fn check(&self, num_states: usize, feature_dim: usize) -> Result<(), String>;
}

/// `sum_i w[i] x_i` over sparse entries, in their order, from `-0.0`, the neutral element of
/// addition (so an empty sum is `-0.0`, and a sum of zeros is `-0.0` only when every term is).
#[inline]
pub fn sparse_dot(entries: &[(usize, f64)], w: &[f64]) -> f64 {
    entries
        .iter()
        .fold(SPARSE_DOT_ZERO, |sum, &(i, v)| sum + v * w[i])
}

/// [`sparse_dot`] of `L` entry lists at once, bit for bit: each sum keeps its own order, and
/// the `L` chains of additions interleave (one chain waits on each of its additions; independent
/// chains keep the adder busy).
#[inline]
pub fn sparse_dots<const L: usize>(lists: [&[(usize, f64)]; L], w: &[f64]) -> [f64; L] {
    let n = lists.iter().map(|l| l.len()).min().unwrap_or(0);
    let heads = lists.map(|l| &l[..n]);
    let mut sums = [SPARSE_DOT_ZERO; L];
    for i in 0..n {
        for (sum, head) in sums.iter_mut().zip(&heads) {
            let (j, v) = head[i];
            *sum += v * w[j];
        }
    }
    for (sum, list) in sums.iter_mut().zip(&lists) {
        for &(j, v) in &list[n..] {
            *sum += v * w[j];
        }
    }
    sums
}

/// `out[i] = sparse_dot(list(i), w)` for every `i < out.len()`, bit for bit, four sums at a
/// time ([`sparse_dots`]).
pub fn sparse_dots_into<'a>(
    list: impl Fn(usize) -> &'a [(usize, f64)],
    w: &[f64],
    out: &mut [f64],
) {
    let mut chunks = out.chunks_exact_mut(4);
    let mut at = 0;
    for chunk in &mut chunks {
        let lists = [list(at), list(at + 1), list(at + 2), list(at + 3)];
        chunk.copy_from_slice(&sparse_dots(lists, w));
        at += 4;
    }
    for (i, o) in chunks.into_remainder().iter_mut().enumerate() {
        *o = sparse_dot(list(at + i), w);
    }
}

/// The start of the sums of [`sparse_dot`]: `-0.0`, the neutral element of addition (as in the
/// standard library's `Sum` for `f64`), so an empty or all-zero sum keeps the sign of its terms.
const SPARSE_DOT_ZERO: f64 = -0.0;

fn check_states(what: &str, expected: usize, num_states: usize) -> Result<(), String> {
    if expected == num_states {
        Ok(())
    } else {
        Err(format!(
            "{what} features were built for {expected} states; the task has {num_states}"
        ))
    }
}

fn check_actions(what: &str, expected: usize, num_actions: usize) -> Result<(), String> {
    if expected == num_actions {
        Ok(())
    } else {
        Err(format!(
            "{what} features were built for {expected} actions; the task has {num_actions}"
        ))
    }
}

/// One-hot state-action features: `phi(s, a) = e_{s * N_A + a}`, a table of `N_S * N_A` weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OneHotPairs {
    /// `N_S`.
    pub num_states: usize,
    /// `N_A`.
    pub num_actions: usize,
}

#[typetag::serde(name = "one_hot_pairs")]
impl Features for OneHotPairs {
    fn dim(&self) -> usize {
        self.num_states * self.num_actions
    }
    fn phi(&self, state: usize, _: &[f64], action: usize, out: &mut Vec<(usize, f64)>) {
        out.push((state * self.num_actions + action, 1.0));
    }
    fn check(&self, num_states: usize, num_actions: usize, _: usize) -> Result<(), String> {
        check_states("one-hot", self.num_states, num_states)?;
        check_actions("one-hot", self.num_actions, num_actions)
    }
}

/// One-hot state features: `psi(s) = e_s`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OneHotStates {
    /// `N_S`.
    pub num_states: usize,
}

#[typetag::serde(name = "one_hot_states")]
impl StateFeatures for OneHotStates {
    fn dim(&self) -> usize {
        self.num_states
    }
    fn psi(&self, state: usize, _: &[f64], out: &mut Vec<(usize, f64)>) {
        out.push((state, 1.0));
    }
    fn check(&self, num_states: usize, _: usize) -> Result<(), String> {
        check_states("one-hot state", self.num_states, num_states)
    }
}

/// State features times the action indicator: `phi(s, a) = psi(s) (x) e_a`, feature
/// `a * dim(psi) + i` being `psi_i(s) [a == a']`. With [`OneHotStates`] this is one-hot `(s, a)`
/// (indexed action-major, unlike [`OneHotPairs`]).
#[derive(Debug, Serialize, Deserialize)]
pub struct PerAction {
    /// `psi`.
    pub state: Box<dyn StateFeatures>,
    /// `N_A`.
    pub num_actions: usize,
}

#[typetag::serde(name = "per_action")]
impl Features for PerAction {
    fn dim(&self) -> usize {
        self.state.dim() * self.num_actions
    }
    fn phi(&self, state: usize, features: &[f64], action: usize, out: &mut Vec<(usize, f64)>) {
        let start = out.len();
        self.state.psi(state, features, out);
        let shift = action * self.state.dim();
        for e in &mut out[start..] {
            e.0 += shift;
        }
    }
    fn check(&self, num_states: usize, num_actions: usize, dim: usize) -> Result<(), String> {
        check_actions("per-action", self.num_actions, num_actions)?;
        self.state.check(num_states, dim)
    }
}

/// Gaussian centres grouped by action (or one group for state features), with the kernel
/// cutoff.
///
/// Features are numbered group by group (every centre of group 0, then group 1, ...), in the
/// order they were added within a group, so that the features of one action are contiguous.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawDictionary", into = "RawDictionary")]
pub struct Dictionary {
    state_dim: usize,
    cutoff: f64,
    /// `-ln(cutoff)`, or infinity for a zero cutoff.
    radius2: f64,
    /// Per group: the coordinates of its centres, contiguous, row-major.
    coords: Vec<Vec<f64>>,
    /// Per group: the number of centres.
    counts: Vec<usize>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDictionary {
    state_dim: usize,
    num_groups: usize,
    cutoff: f64,
    /// The centres in feature order.
    centres: Vec<Vec<f64>>,
    /// The group of each centre.
    groups: Vec<usize>,
}

impl TryFrom<RawDictionary> for Dictionary {
    type Error = String;
    fn try_from(r: RawDictionary) -> Result<Self, String> {
        if r.groups.len() != r.centres.len() {
            return Err(format!(
                "{} centres but {} groups",
                r.centres.len(),
                r.groups.len()
            ));
        }
        if r.groups.windows(2).any(|w| w[1] < w[0]) {
            return Err("centres must be listed group by group".into());
        }
        let mut d = Dictionary::new(r.state_dim, r.num_groups, r.cutoff)?;
        for (x, g) in r.centres.iter().zip(r.groups) {
            d.push(g, x)?;
        }
        Ok(d)
    }
}

impl From<Dictionary> for RawDictionary {
    fn from(d: Dictionary) -> Self {
        let mut centres = Vec::with_capacity(d.len());
        let mut groups = Vec::with_capacity(d.len());
        for j in 0..d.len() {
            let (x, g) = d.centre(j);
            centres.push(x.to_vec());
            groups.push(g);
        }
        RawDictionary {
            state_dim: d.state_dim,
            num_groups: d.counts.len(),
            cutoff: d.cutoff,
            centres,
            groups,
        }
    }
}

impl Dictionary {
    /// An empty dictionary for states of `state_dim` features, in `num_groups` groups.
    pub fn new(state_dim: usize, num_groups: usize, cutoff: f64) -> Result<Self, String> {
        if !(cutoff.is_finite() && (0.0..1.0).contains(&cutoff)) {
            return Err(format!("the kernel cutoff {cutoff} must be in [0, 1)"));
        }
        if num_groups == 0 {
            return Err("a dictionary needs at least one group".into());
        }
        Ok(Dictionary {
            state_dim,
            cutoff,
            radius2: if cutoff > 0.0 {
                -cutoff.ln()
            } else {
                f64::INFINITY
            },
            coords: vec![Vec::new(); num_groups],
            counts: vec![0; num_groups],
        })
    }

    /// Add a centre `x` to `group`, after the group's other centres. (The feature indices of
    /// the centres of later groups shift by one.)
    pub fn push(&mut self, group: usize, x: &[f64]) -> Result<(), String> {
        if group >= self.counts.len() {
            return Err(format!(
                "group {group} is out of range (there are {})",
                self.counts.len()
            ));
        }
        if x.len() != self.state_dim {
            return Err(format!(
                "a centre has {} coordinates, expected {}",
                x.len(),
                self.state_dim
            ));
        }
        if let Some(v) = x.iter().find(|v| !v.is_finite()) {
            return Err(format!("a centre coordinate is {v} (not finite)"));
        }
        self.coords[group].extend_from_slice(x);
        self.counts[group] += 1;
        Ok(())
    }

    /// The number of centres.
    pub fn len(&self) -> usize {
        self.counts.iter().sum()
    }

    /// Whether there are no centres.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The number of centres in `group`.
    pub fn group_len(&self, group: usize) -> usize {
        self.counts[group]
    }

    /// The feature index of the first centre of `group`.
    pub fn group_offset(&self, group: usize) -> usize {
        self.counts[..group].iter().sum()
    }

    /// The number of groups.
    pub fn num_groups(&self) -> usize {
        self.counts.len()
    }

    /// The length of a centre.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    /// The kernel cutoff.
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// The coordinates and group of the centre of feature `j < len()`.
    pub fn centre(&self, j: usize) -> (&[f64], usize) {
        let d = self.state_dim;
        let mut k = j;
        for (g, &n) in self.counts.iter().enumerate() {
            if k < n {
                return (&self.coords[g][k * d..(k + 1) * d], g);
            }
            k -= n;
        }
        panic!("centre {j} is out of range (there are {})", self.len());
    }

    /// Append `(position in the group, kernel value)` for the centres of `group` within the
    /// cutoff of `x`, in order.
    pub fn group_kernels(&self, group: usize, x: &[f64], out: &mut Vec<(usize, f64)>) {
        self.for_each_kernel(group, &[x], |_, k, v| out.push((k, v)));
    }

    /// `sum_k w[k] k(x, c_k)` over the centres `c_k` of `group` within the cutoff of `x` (`w`
    /// indexed by position in the group), summed in order: bit for bit
    /// [`sparse_dot`] of [`group_kernels`](Self::group_kernels), without building the entries.
    pub fn group_dot(&self, group: usize, x: &[f64], w: &[f64]) -> f64 {
        let [sum] = self.group_dots(group, &[x], w);
        sum
    }

    /// [`group_dot`](Self::group_dot) at `L` points at once, bit for bit: each point's sum
    /// keeps its own order, and the `L` chains of additions interleave.
    pub fn group_dots<const L: usize>(
        &self,
        group: usize,
        xs: &[&[f64]; L],
        w: &[f64],
    ) -> [f64; L] {
        let mut sums = [SPARSE_DOT_ZERO; L];
        self.for_each_kernel(group, xs, |l, k, v| sums[l] += v * w[k]);
        sums
    }

    /// [`group_dot`](Self::group_dot) when every weight of the group is zero (`+0.0` or
    /// `-0.0`), bit for bit, found by a scan that stops at the first centre that decides it:
    /// each term `k(x, c) w` is a zero of the weight's sign (`k >= 0` is finite), so the sum
    /// from `-0.0` stays `-0.0` unless a centre within the cutoff has the weight `+0.0`, which
    /// makes it `+0.0` for good.
    pub fn group_zero_dot(&self, group: usize, x: &[f64], w: &[f64]) -> f64 {
        debug_assert!(w[..self.counts[group]].iter().all(|v| *v == 0.0));
        let d = self.state_dim;
        if x.len() != d {
            return self.group_dot(group, x, w);
        }
        let coords = &self.coords[group];
        let near = |k: &usize| {
            squared_distance_within(x, &coords[k * d..(k + 1) * d], self.radius2) <= self.radius2
        };
        let mut positive = (0..self.counts[group]).filter(|&k| w[k].is_sign_positive());
        if positive.any(|k| near(&k)) {
            0.0
        } else {
            SPARSE_DOT_ZERO
        }
    }

    /// [`group_dot`](Self::group_dot) at every row `r` of `grid` (rows of
    /// [`state_dim`](Self::state_dim) features), bit for bit, into `out[r * stride]`: centre
    /// by centre in order, each adding its term to the rows within its cutoff (found by
    /// [`Grid::for_each_within`], with the same squared distances), so each row's sum takes
    /// the same terms in the same order as a scan of every centre, at the cost of the rows
    /// near each centre only.
    pub(crate) fn group_dots_grid(
        &self,
        group: usize,
        grid: &Grid,
        w: &[f64],
        out: &mut [f64],
        stride: usize,
    ) {
        let d = self.state_dim;
        debug_assert_eq!(grid.values.len(), d);
        let rows: usize = grid.values.iter().map(Vec::len).product();
        // the sums in a contiguous buffer (a tenth of `out`'s span with ten actions), copied
        // out at the end
        let mut sums = vec![SPARSE_DOT_ZERO; rows];
        let table = &*NEG_EXP;
        // a lattice grid (the Garnets'): whole-number centres find their rows in integer
        // arithmetic, and read `k(x, c) w` from a table of the whole distances
        let lattice = grid.lattice();
        let reach = self.radius2.floor();
        let reach = (reach <= LATTICE_MAX as f64).then_some(reach as i64);
        let mut centre = vec![0i64; d];
        let mut terms = Vec::new();
        for (c, &wk) in self.coords[group].chunks_exact(d).zip(w) {
            if let (Some(first), Some(reach)) = (&lattice, reach)
                && c.iter()
                    .zip(&mut centre)
                    .all(|(&x, q)| whole(x).map(|v| *q = v).is_some())
            {
                // the term `neg_exp(d2) * wk` of every whole distance `d2 <= reach`: the
                // product the general path computes, so the same bits
                terms.clear();
                terms.extend((0..=reach).map(|j| neg_exp(j as f64, table) * wk));
                grid.for_each_run_within(first, &centre, reach, |r, t, len, partial| {
                    for (k, sum) in sums[r..r + len].iter_mut().enumerate() {
                        let t = t + k as i64;
                        *sum += terms[(partial + t * t) as usize];
                    }
                });
            } else {
                grid.for_each_within(c, self.radius2, |r, d2| {
                    sums[r] += neg_exp(d2, table) * wk;
                });
            }
        }
        for (r, sum) in sums.into_iter().enumerate() {
            out[r * stride] = sum;
        }
    }

    /// Call `f(l, position in the group, kernel value)` for the centres of `group` within the
    /// cutoff of each point `xs[l]`: each point sees its centres in order (the calls of
    /// different points interleave, a block of centres at a time).
    #[inline]
    fn for_each_kernel<const L: usize>(
        &self,
        group: usize,
        xs: &[&[f64]; L],
        f: impl FnMut(usize, usize, f64),
    ) {
        self.kernels_of(&self.coords[group], self.counts[group], xs, f);
    }

    /// The kernel value `k(x, c_k)` of the centre `k` of `group` when it is within the cutoff
    /// of `x`, bit for bit the value [`group_kernels`](Self::group_kernels) gives it. `k` is
    /// below [`group_len`](Self::group_len).
    pub(crate) fn kernel(&self, group: usize, x: &[f64], k: usize) -> Option<f64> {
        let d = self.state_dim;
        let mut value = None;
        self.kernels_of(
            &self.coords[group][k * d..(k + 1) * d],
            1,
            &[x],
            |_, _, v| value = Some(v),
        );
        value
    }

    /// [`for_each_kernel`](Self::for_each_kernel) over the `count` centres of `coords`.
    #[inline]
    fn kernels_of<const L: usize>(
        &self,
        coords: &[f64],
        count: usize,
        xs: &[&[f64]; L],
        mut f: impl FnMut(usize, usize, f64),
    ) {
        let d = self.state_dim;
        let r2 = self.radius2;
        if d == 0 {
            for k in 0..count {
                (0..L).for_each(|l| f(l, k, 1.0));
            }
            return;
        }
        let table = &*NEG_EXP;
        // the Garnets have 2 to 5 state features: a loop of known length, without branches
        let f = &mut f;
        match (d, xs.iter().all(|x| x.len() == d)) {
            (1, true) => kernels_of_fixed_dim::<1, L>(coords, xs, r2, table, f),
            (2, true) => kernels_of_fixed_dim::<2, L>(coords, xs, r2, table, f),
            (3, true) => kernels_of_fixed_dim::<3, L>(coords, xs, r2, table, f),
            (4, true) => kernels_of_fixed_dim::<4, L>(coords, xs, r2, table, f),
            (5, true) => kernels_of_fixed_dim::<5, L>(coords, xs, r2, table, f),
            (6, true) => kernels_of_fixed_dim::<6, L>(coords, xs, r2, table, f),
            _ => {
                for (k, c) in coords.chunks_exact(d).enumerate() {
                    for (l, x) in xs.iter().enumerate() {
                        let d2 = squared_distance_within(x, c, r2);
                        if d2 <= r2 {
                            f(l, k, neg_exp(d2, table));
                        }
                    }
                }
            }
        }
    }

    /// Append `(feature index, kernel value)` for the centres of `group` within the cutoff of
    /// `x`, in increasing index.
    pub fn features_of(&self, group: usize, x: &[f64], out: &mut Vec<(usize, f64)>) {
        let start = out.len();
        self.group_kernels(group, x, out);
        let offset = self.group_offset(group);
        for e in &mut out[start..] {
            e.0 += offset;
        }
    }

    fn check_dim(&self, feature_dim: usize) -> Result<(), String> {
        if feature_dim == self.state_dim {
            Ok(())
        } else {
            Err(format!(
                "Gaussian features were built on states of {} features; the task's states have {feature_dim}",
                self.state_dim
            ))
        }
    }
}

/// The length of the table of `exp(-k)` for whole `k`.
const NEG_EXP_LEN: usize = 32;

/// `exp(-k)` for `k = 0, 1, ..., NEG_EXP_LEN - 1`, computed by the same `f64::exp`.
static NEG_EXP: std::sync::LazyLock<[f64; NEG_EXP_LEN]> =
    std::sync::LazyLock::new(|| std::array::from_fn(|k| (-(k as f64)).exp()));

/// `exp(-d2)`, read from `table` when `d2` is a whole number below [`NEG_EXP_LEN`] (on grid
/// states, such as the Garnets', every squared distance is one): the table holds `exp` of the
/// same argument, so the value is the same bit for bit.
#[inline]
fn neg_exp(d2: f64, table: &[f64; NEG_EXP_LEN]) -> f64 {
    // `d2 >= 0`; below the table's length `d2 as u32` truncates it, so `d2` is whole exactly
    // when that integer converts back to `d2` (two casts, not a call to `trunc`; `u32`, whose
    // conversion to `f64` is one instruction)
    if d2 < NEG_EXP_LEN as f64 {
        let k = d2 as u32;
        if f64::from(k) == d2 {
            return table[k as usize];
        }
    }
    (-d2).exp()
}

/// `Dictionary::for_each_kernel` for centres of `D` coordinates (every `xs[l].len() == D`).
/// The squared distance is summed in the same order as [`squared_distance_within`], in full: a
/// centre it keeps has the same distance bit for bit, and a centre whose partial sum exceeded
/// `r2` has a full sum above it too.
#[inline]
fn kernels_of_fixed_dim<const D: usize, const L: usize>(
    coords: &[f64],
    xs: &[&[f64]; L],
    r2: f64,
    table: &[f64; NEG_EXP_LEN],
    f: &mut impl FnMut(usize, usize, f64),
) {
    let xs: [[f64; D]; L] = std::array::from_fn(|l| std::array::from_fn(|i| xs[l][i]));
    let distance = |x: &[f64; D], c: &[f64]| {
        let mut d2 = 0.0;
        for i in 0..D {
            let t = x[i] - c[i];
            d2 += t * t;
        }
        d2
    };
    // a block of centres at a time: their distances without a branch, then the ones within
    // reach, in order (one hard-to-predict branch per block, not per centre)
    let blocks = coords.chunks_exact(D * KERNEL_BLOCK);
    let tail = blocks.remainder();
    let mut k0 = 0;
    for block in blocks {
        for (l, x) in xs.iter().enumerate() {
            let d2: [f64; KERNEL_BLOCK] =
                std::array::from_fn(|j| distance(x, &block[j * D..(j + 1) * D]));
            let mut near = 0u32;
            for (j, &v) in d2.iter().enumerate() {
                near |= u32::from(v <= r2) << j;
            }
            while near != 0 {
                let j = near.trailing_zeros() as usize;
                near &= near - 1;
                f(l, k0 + j, neg_exp(d2[j], table));
            }
        }
        k0 += KERNEL_BLOCK;
    }
    for (k, c) in tail.chunks_exact(D).enumerate() {
        for (l, x) in xs.iter().enumerate() {
            let d2 = distance(x, c);
            if d2 <= r2 {
                f(l, k0 + k, neg_exp(d2, table));
            }
        }
    }
}

/// The centres whose distances [`kernels_of_fixed_dim`] computes together.
const KERNEL_BLOCK: usize = 8;

/// The number of states [`GaussianPairs::dots_all`] scores at once.
const DOT_LANES: usize = 4;

/// `||x - c||^2`, or any value above `bound` as soon as the partial sum exceeds it.
#[inline]
fn squared_distance_within(x: &[f64], c: &[f64], bound: f64) -> f64 {
    let mut d2 = 0.0;
    for (a, b) in x.iter().zip(c) {
        let t = a - b;
        d2 += t * t;
        if d2 > bound {
            return d2;
        }
    }
    d2
}

/// Gaussian state-action features over a dictionary of `(x_j, a_j)` centres:
/// `phi_j(s, a) = exp(-||x(s) - x_j||^2) [a == a_j]`, values below the cutoff dropped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaussianPairs {
    /// The centres, one group per action.
    pub dictionary: Dictionary,
}

#[typetag::serde(name = "gaussian_pairs")]
impl Features for GaussianPairs {
    fn dim(&self) -> usize {
        self.dictionary.len()
    }
    fn phi(&self, _: usize, features: &[f64], action: usize, out: &mut Vec<(usize, f64)>) {
        self.dictionary.features_of(action, features, out);
    }
    fn dot(&self, _: usize, features: &[f64], action: usize, weights: &[f64]) -> f64 {
        let offset = self.dictionary.group_offset(action);
        self.dictionary
            .group_dot(action, features, &weights[offset..])
    }
    fn dots(&self, s: usize, features: &[f64], weights: &[f64], out: &mut [f64]) {
        for (a, o) in out.iter_mut().enumerate() {
            *o = self.dot(s, features, a, weights);
        }
    }
    /// Grid states (every combination of the coordinates' values, in row-major order: the
    /// Garnets') by [`Dictionary::group_dots_grid`], other states four at a time; a group whose
    /// weights are all zero (the weights of a zero reward) by [`Dictionary::group_zero_dot`].
    /// Bit for bit the sums of [`dots`](Features::dots).
    fn dots_all(&self, state_features: ArrayView2<'_, f64>, weights: &[f64], out: &mut [f64]) {
        let n = state_features.nrows();
        let na = out.len() / n.max(1);
        let d = state_features.ncols();
        // the rows, contiguous (a copy only when the view is not in standard layout)
        let x = state_features.as_standard_layout();
        let x = x.as_slice().expect("a standard-layout array is one slice");
        let row = |s: usize| &x[s * d..(s + 1) * d];
        let offsets: Vec<usize> = (0..na).map(|a| self.dictionary.group_offset(a)).collect();
        let zero: Vec<bool> = (0..na)
            .map(|a| {
                let group = &weights[offsets[a]..offsets[a] + self.dictionary.group_len(a)];
                group.iter().all(|w| *w == 0.0)
            })
            .collect();
        // Grid states (the Garnets'): each centre visits the states within its cutoff
        if d == self.dictionary.state_dim()
            && let Some(grid) = Grid::of(x, n, d, d)
        {
            for (a, &offset) in offsets.iter().enumerate() {
                let w = &weights[offset..];
                if zero[a] {
                    for s in 0..n {
                        out[s * na + a] = self.dictionary.group_zero_dot(a, row(s), w);
                    }
                } else {
                    self.dictionary
                        .group_dots_grid(a, &grid, w, &mut out[a..], na);
                }
            }
            return;
        }
        let mut s = 0;
        while s + DOT_LANES <= n {
            let xs: [&[f64]; DOT_LANES] = std::array::from_fn(|l| row(s + l));
            for (a, &offset) in offsets.iter().enumerate() {
                let w = &weights[offset..];
                let sums = if zero[a] {
                    xs.map(|x| self.dictionary.group_zero_dot(a, x, w))
                } else {
                    self.dictionary.group_dots(a, &xs, w)
                };
                for (l, v) in sums.into_iter().enumerate() {
                    out[(s + l) * na + a] = v;
                }
            }
            s += DOT_LANES;
        }
        for s in s..n {
            for (a, &offset) in offsets.iter().enumerate() {
                let w = &weights[offset..];
                out[s * na + a] = if zero[a] {
                    self.dictionary.group_zero_dot(a, row(s), w)
                } else {
                    self.dictionary.group_dot(a, row(s), w)
                };
            }
        }
    }
    fn check(&self, _: usize, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        check_actions("Gaussian", self.dictionary.num_groups(), num_actions)?;
        self.dictionary.check_dim(feature_dim)
    }
}

/// Gaussian state features over a dictionary of state centres:
/// `psi_j(s) = exp(-||x(s) - x_j||^2)`, values below the cutoff dropped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaussianStates {
    /// The centres, in one group.
    pub dictionary: Dictionary,
}

#[typetag::serde(name = "gaussian_states")]
impl StateFeatures for GaussianStates {
    fn dim(&self) -> usize {
        self.dictionary.len()
    }
    fn psi(&self, _: usize, features: &[f64], out: &mut Vec<(usize, f64)>) {
        self.dictionary.features_of(0, features, out);
    }
    fn dot(&self, _: usize, features: &[f64], weights: &[f64]) -> f64 {
        self.dictionary.group_dot(0, features, weights)
    }
    fn check(&self, _: usize, feature_dim: usize) -> Result<(), String> {
        if self.dictionary.num_groups() != 1 {
            return Err("Gaussian state features need a one-group dictionary".into());
        }
        self.dictionary.check_dim(feature_dim)
    }
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    /// `dots_all` at every row of `states` against `dots` state by state, bit for bit, with
    /// `na` actions (`context` names the case).
    fn assert_dots_all_are_dots(
        features: &GaussianPairs,
        states: &ndarray::Array2<f64>,
        weights: &[f64],
        na: usize,
        context: &str,
    ) {
        let n = states.nrows();
        let mut all = vec![f64::NAN; n * na];
        features.dots_all(states.view(), weights, &mut all);
        for s in 0..n {
            let mut one = vec![0.0; na];
            features.dots(s, states.row(s).as_slice().unwrap(), weights, &mut one);
            for a in 0..na {
                assert_eq!(
                    all[s * na + a].to_bits(),
                    one[a].to_bits(),
                    "{context}, s = {s}, a = {a}"
                );
            }
        }
    }

    fn phi_of(f: &dyn Features, s: usize, x: &[f64], a: usize) -> Vec<(usize, f64)> {
        let mut out = Vec::new();
        f.phi(s, x, a, &mut out);
        out
    }

    #[test]
    fn one_hot_and_per_action_index_pairs() {
        let f = OneHotPairs {
            num_states: 4,
            num_actions: 3,
        };
        assert_eq!(f.dim(), 12);
        assert_eq!(phi_of(&f, 2, &[], 1), vec![(7, 1.0)]);
        let g = PerAction {
            state: Box::new(OneHotStates { num_states: 4 }),
            num_actions: 3,
        };
        assert_eq!(g.dim(), 12);
        // action-major: a * 4 + s
        assert_eq!(phi_of(&g, 2, &[], 1), vec![(6, 1.0)]);
        assert!(g.check(4, 3, 1).is_ok());
        assert!(g.check(5, 3, 1).is_err());
        assert!(f.check(4, 2, 1).is_err());
    }

    #[test]
    fn the_exp_table_gives_exp_bit_for_bit() {
        let table = &*NEG_EXP;
        for k in 0..40 {
            for frac in [0.0, 0.25, 0.5, 1e-9] {
                let d2 = k as f64 + frac;
                assert_eq!(neg_exp(d2, table).to_bits(), (-d2).exp().to_bits(), "{d2}");
            }
        }
        assert_eq!(table[2], (-2.0f64).exp());
    }

    #[test]
    fn fixed_dimension_kernels_match_the_direct_formula() {
        // every dimension, whole and fractional coordinates, centres inside and beyond the
        // cutoff: the same entries as exp(-||x - c||^2) summed coordinate by coordinate
        for d in 1..=7 {
            let mut dict = Dictionary::new(d, 1, 1e-12).unwrap();
            // 43 centres: blocks of 8 and a tail
            let centres: Vec<Vec<f64>> = (0..43)
                .map(|j| {
                    (0..d)
                        .map(|i| ((j * 7 + i * 3) % 11) as f64 * 0.75)
                        .collect()
                })
                .collect();
            for c in &centres {
                dict.push(0, c).unwrap();
            }
            let x: Vec<f64> = centres[3].iter().map(|v| v + 0.25).collect();
            let mut got = Vec::new();
            dict.group_kernels(0, &x, &mut got);
            let expected: Vec<(usize, f64)> = centres
                .iter()
                .enumerate()
                .filter_map(|(k, c)| {
                    let d2: f64 = x.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum();
                    (d2 <= -(1e-12f64).ln()).then(|| (k, (-d2).exp()))
                })
                .collect();
            assert!(
                !expected.is_empty() && expected.len() < centres.len(),
                "d = {d}"
            );
            assert_eq!(got, expected, "d = {d}");
        }
    }

    #[test]
    fn interleaved_sparse_dots_are_sparse_dots_bit_for_bit() {
        use rand::Rng;
        let mut rng = crate::rng::seeded(7);
        // weights of mixed magnitudes and signed zeros, so that the order of the additions shows
        let w: Vec<f64> = (0..50)
            .map(|i| match i % 7 {
                0 => 0.0,
                1 => -0.0,
                _ => rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-8..8)),
            })
            .collect();
        let lists: Vec<Vec<(usize, f64)>> = (0..23)
            .map(|k| {
                // lengths 0 to 40 (the chains' common part and their tails), indices repeated
                (0..(k * 7) % 41)
                    .map(|_| (rng.random_range(0..50), rng.random_range(-2.0..2.0)))
                    .collect()
            })
            .collect();
        let expected: Vec<u64> = lists.iter().map(|l| sparse_dot(l, &w).to_bits()).collect();
        for n in [0, 1, 3, 4, 5, 8, 23] {
            let mut out = vec![f64::NAN; n];
            sparse_dots_into(|i| &lists[i], &w, &mut out);
            let bits: Vec<u64> = out.iter().map(|v| v.to_bits()).collect();
            assert_eq!(bits, expected[..n], "{n} sums");
        }
        let [a, b, c] = sparse_dots([&lists[5], &[], &lists[9]], &w);
        assert_eq!(a.to_bits(), expected[5]);
        assert_eq!(b.to_bits(), (-0.0f64).to_bits(), "an empty sum is -0.0");
        assert_eq!(c.to_bits(), expected[9]);
        // an independent value: 2 * 0.5 + 1 * 0.25 + 3 * (-0.125)
        let w2 = [0.5, 0.25, -0.125];
        let [d] = sparse_dots([&[(0, 2.0), (1, 1.0), (2, 3.0)]], &w2);
        assert_eq!(d, 0.875);
    }

    #[test]
    fn gaussian_dots_are_the_sparse_dots_of_phi_bit_for_bit() {
        // two groups of grid centres, weights of both signs and zeros: `dots` (no entries
        // built) against the default method (phi, then sparse_dot), compared bit for bit
        for d in [2, 3, 7] {
            let mut dict = Dictionary::new(d, 2, 1e-12).unwrap();
            for j in 0..60 {
                let c: Vec<f64> = (0..d).map(|i| ((j * 5 + i * 3) % 9) as f64).collect();
                dict.push(j % 2, &c).unwrap();
            }
            let features = GaussianPairs { dictionary: dict };
            let weights: Vec<f64> = (0..60usize)
                .map(|j| match j % 5 {
                    0 => 0.0,
                    1 => -0.0,
                    k => (k as f64 - 2.7) * 1.3f64.powi(j as i32 % 7),
                })
                .collect();
            // every state of a small grid (7 rows: one batch of 4 and 3 alone), all at once
            let states = ndarray::Array2::from_shape_fn((7, d), |(s, i)| ((s * 3 + i) % 5) as f64);
            assert_dots_all_are_dots(&features, &states, &weights, 2, &format!("d = {d}"));
            for x in [
                vec![0.0; d],
                vec![3.0; d],
                (0..d).map(|i| i as f64 * 0.5).collect(),
            ] {
                let mut fast = [0.0; 2];
                features.dots(0, &x, &weights, &mut fast);
                for (a, got) in fast.iter().enumerate() {
                    let mut phi = Vec::new();
                    features.phi(0, &x, a, &mut phi);
                    let expected = sparse_dot(&phi, &weights);
                    assert_eq!(
                        got.to_bits(),
                        expected.to_bits(),
                        "d = {d}, x = {x:?}, a = {a}"
                    );
                }
            }
        }
    }

    #[test]
    fn gaussian_state_dots_are_the_sparse_dots_of_psi_bit_for_bit() {
        // `StateFeatures::dot` of Gaussian states (no entries built) against the default
        // method (psi, then sparse_dot), at points near some centres and far from all
        for d in [2, 4] {
            let mut dict = Dictionary::new(d, 1, 1e-12).unwrap();
            for j in 0..30 {
                let c: Vec<f64> = (0..d).map(|i| ((j * 5 + i * 3) % 7) as f64).collect();
                dict.push(0, &c).unwrap();
            }
            let psi = GaussianStates { dictionary: dict };
            let weights: Vec<f64> = (0..30usize)
                .map(|j| match j % 4 {
                    0 => -0.0,
                    k => (k as f64 - 1.6) * 1.7f64.powi(j as i32 % 5),
                })
                .collect();
            for x in [vec![0.0; d], vec![2.5; d], vec![40.0; d]] {
                let mut entries = Vec::new();
                psi.psi(0, &x, &mut entries);
                let expected = sparse_dot(&entries, &weights);
                let got = psi.dot(0, &x, &weights);
                assert_eq!(got.to_bits(), expected.to_bits(), "d = {d}, x = {x:?}");
            }
        }
    }

    #[test]
    fn grid_states_are_scored_centre_by_centre_bit_for_bit() {
        // every state of a grid (the Garnets' states), centres on and off it, weights of both
        // signs with zeros, and a group of zero weights: `dots_all` (by the centres' balls)
        // against `dots` state by state, bit for bit, at three cutoffs; the whole-number grids and
        // centres take the lattice path, the others the float one
        for (d, width, step) in [(1, 12, 1.0), (2, 6, 1.0), (3, 5, 0.5), (5, 3, 1.0)] {
            for cutoff in [1e-12, 1e-3, 0.0] {
                let mut dict = Dictionary::new(d, 3, cutoff).unwrap();
                for j in 0..40 {
                    let c: Vec<f64> = (0..d)
                        .map(|i| {
                            ((j * 7 + i * 3) % (width + 2)) as f64 * step - 0.75 * (j % 2) as f64
                        })
                        .collect();
                    dict.push(j % 3, &c).unwrap();
                }
                let features = GaussianPairs { dictionary: dict };
                let offset2 = features.dictionary.group_offset(2);
                let weights: Vec<f64> = (0..40usize)
                    .map(|j| match (j >= offset2, j % 5) {
                        (true, k) => {
                            if k % 2 == 0 {
                                -0.0
                            } else {
                                0.0
                            }
                        }
                        (false, 0) => 0.0,
                        (false, 1) => -0.0,
                        (false, k) => (k as f64 - 2.7) * 1.3f64.powi(j as i32 % 7),
                    })
                    .collect();
                let n = width.pow(d as u32);
                // whole-number grids start at -1 (a lattice away from the origin)
                let origin = if step == 1.0 { -1.0 } else { 0.0 };
                let states = ndarray::Array2::from_shape_fn((n, d), |(s, i)| {
                    ((s / width.pow((d - 1 - i) as u32)) % width) as f64 * step + origin
                });
                let flat = states.as_slice().unwrap();
                let grid = Grid::of(flat, n, d, d).expect("a grid");
                assert_eq!(grid.lattice().is_some(), step == 1.0, "d = {d}: a lattice");
                let context = format!("d = {d}, cutoff = {cutoff}");
                assert_dots_all_are_dots(&features, &states, &weights, 3, &context);
            }
        }
    }

    #[test]
    fn zero_weights_give_the_signed_zeros_of_the_sparse_dots() {
        // all +0, all -0, and mixed signs; states within the cutoff of some centres, and far
        // from every centre (the sum from -0.0 stays -0.0)
        let d = 3;
        let mut dict = Dictionary::new(d, 2, 1e-12).unwrap();
        for j in 0..40 {
            let c: Vec<f64> = (0..d).map(|i| ((j * 7 + i * 2) % 9) as f64).collect();
            dict.push(j % 2, &c).unwrap();
        }
        let features = GaussianPairs { dictionary: dict };
        let patterns: [fn(usize) -> f64; 3] =
            [|_| 0.0, |_| -0.0, |j| if j % 3 == 0 { 0.0 } else { -0.0 }];
        let states = ndarray::Array2::from_shape_fn((9, d), |(s, i)| match s {
            0..=5 => ((s * 2 + i) % 9) as f64,
            _ => 100.0 + (s + i) as f64,
        });
        let mut signs = std::collections::HashSet::new();
        for pattern in patterns {
            let weights: Vec<f64> = (0..40).map(pattern).collect();
            let mut all = vec![1.0; 9 * 2];
            features.dots_all(states.view(), &weights, &mut all);
            for s in 0..9 {
                for a in 0..2 {
                    let mut phi = Vec::new();
                    features.phi(s, states.row(s).as_slice().unwrap(), a, &mut phi);
                    let expected = sparse_dot(&phi, &weights);
                    let got = all[s * 2 + a];
                    assert_eq!(got.to_bits(), expected.to_bits(), "s = {s}, a = {a}");
                    signs.insert(got.to_bits());
                }
            }
        }
        // both zeros occur, so the test tells them apart
        assert_eq!(signs.len(), 2);
    }

    #[test]
    fn gaussian_values_and_cutoff() {
        let mut d = Dictionary::new(2, 2, 1e-12).unwrap();
        d.push(0, &[0.0, 0.0]).unwrap();
        d.push(1, &[1.0, 0.0]).unwrap();
        d.push(0, &[3.0, 4.0]).unwrap(); // ||.||^2 = 25 from the origin: e^-25 = 1.4e-11, kept
        d.push(0, &[6.0, 0.0]).unwrap(); // 36 > 27.6: dropped at the origin
        let f = GaussianPairs { dictionary: d };
        assert_eq!(f.dim(), 4);
        // numbering group by group: action 0's centres are 0, 1, 2; action 1's is 3
        assert_eq!(f.dictionary.centre(3), (&[1.0, 0.0][..], 1));
        assert_eq!(f.dictionary.centre(1), (&[3.0, 4.0][..], 0));
        let e = phi_of(&f, 0, &[0.0, 0.0], 0);
        assert_eq!(e.len(), 2);
        assert_eq!(e[0], (0, 1.0));
        assert_eq!(e[1].0, 1);
        assert_abs_diff_eq!(e[1].1, (-25.0f64).exp(), epsilon = 1e-24);
        // action 1 sees only the centre of action 1: exp(-(1 + 1)) from (0, 1)
        let e = phi_of(&f, 0, &[0.0, 1.0], 1);
        assert_eq!(e, vec![(3, (-2.0f64).exp())]);
        // a zero cutoff keeps everything
        let mut d = Dictionary::new(1, 1, 0.0).unwrap();
        d.push(0, &[0.0]).unwrap();
        let s = GaussianStates { dictionary: d };
        let mut out = Vec::new();
        s.psi(0, &[10.0], &mut out);
        assert_eq!(out, vec![(0, (-100.0f64).exp())]);
    }

    #[test]
    fn features_round_trip_through_typetag() {
        let mut d = Dictionary::new(2, 3, 1e-12).unwrap();
        d.push(2, &[1.0, 2.0]).unwrap();
        d.push(0, &[0.5, 2.0]).unwrap();
        let maps: Vec<Box<dyn Features>> = vec![
            Box::new(GaussianPairs { dictionary: d }),
            Box::new(OneHotPairs {
                num_states: 3,
                num_actions: 2,
            }),
            Box::new(PerAction {
                state: Box::new(OneHotStates { num_states: 3 }),
                num_actions: 2,
            }),
        ];
        for f in maps {
            let text = serde_json::to_string(&f).unwrap();
            let back: Box<dyn Features> = serde_json::from_str(&text).unwrap();
            assert_eq!(serde_json::to_string(&back).unwrap(), text);
            for a in 0..2 {
                assert_eq!(
                    phi_of(&*f, 1, &[0.5, 1.0], a),
                    phi_of(&*back, 1, &[0.5, 1.0], a)
                );
            }
        }
        let mut d = Dictionary::new(1, 1, 1e-12).unwrap();
        d.push(0, &[4.0]).unwrap();
        let s: Box<dyn StateFeatures> = Box::new(GaussianStates { dictionary: d });
        let text = serde_json::to_string(&s).unwrap();
        let back: Box<dyn StateFeatures> = serde_json::from_str(&text).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), text);
        // a malformed dictionary is refused, not accepted half-built
        let bad = r#"{"type":"gaussian_pairs","dictionary":{"state_dim":2,"num_groups":1,"cutoff":1e-12,"centres":[[1.0]],"groups":[0]}}"#;
        assert!(serde_json::from_str::<Box<dyn Features>>(bad).is_err());
    }
}
