//! Structured Garnets: random finite MDPs on a grid, whose actions lead to states close together.
//!
//! A Garnet (Archibald et al., 1995) is a randomly drawn MDP `Garnet(N_S, N_A, N_B)`; the
//! *structured* Garnets of the paper (section 5.2) put the states on a `d`-dimensional grid and
//! send each state-action pair to `N_B` distinct states scattered around a random centre, which
//! mimics a noisy discretised dynamical system. The exact construction is
//! `shared/spec/garnet.md`; the points the paper leaves open are marked (choice) there and below.
//!
//! ## Parameters ([`GarnetParams`]) and their defaults
//!
//! | draw | field | default (the paper's protocol) | allowed when fixed |
//! |---|---|---|---|
//! | dimensions `d` | `dims` | uniform in {2, ..., 5} | 2..=5 |
//! | grid sizes `x_i` | `sizes` | each uniform in {2, ..., 10} (choice: no dead dimension) | each 2..=10, length `d` |
//! | actions `N_A` | `actions` | uniform in {2, ..., 10} (choice) | 2..=10 |
//! | branching `N_B` | `branching` | uniform in {2, ..., 10}, once per Garnet (choice), capped at `N_S` | 2..=10 |
//! | spread `sigma` | `sigma` | 1.0 (choice) | finite, `>= 0` |
//! | centre spread | `centre_sigma` | none: the centre is uniform over the states (the paper) | finite, `>= 0`: the centre is drawn around the state |
//! | rewarded states | `rewarded_states` | `max(1, round(N_S / 10))` | 1..=`N_S` |
//! | discount | `gamma` | 0.99 | `[0, 1)` |
//!
//! ## Construction and draw order
//! `Garnet::new(params, seed)` is a pure function of its inputs: every draw comes from a
//! [`ChaCha8`](crate::rng::ChaCha8Rng) stream [`rng::stream`]`(seed, coordinates)`, integers by
//! `random_range` on `u64` ranges, uniforms by [`rng::open01_f64`] and normals by
//! [`rng::PortableNormal`] (only correctly rounded IEEE operations and pure-Rust `exp`/`log`),
//! so the same seed gives the same MDP, bit for bit, on any machine. Each draw has its own stream, so
//! fixing one parameter leaves the others as the seed would draw them:
//!
//! 1. `d` from stream `[0, 0]`; the sizes `x_1, ..., x_d` in order from stream `[0, 1]`; `N_A`
//!    from `[0, 2]`; `N_B` from `[0, 3]` (a fixed value draws nothing). `N_S = prod x_i`; a state
//!    is the vector `(s^1, ..., s^d)`, `0 <= s^i < x_i`, indexed row-major (the last coordinate
//!    varies fastest); its features are its coordinates as `f64`.
//! 2. For each state `s`, stream `[1, s]` serves its actions `a = 0, 1, ...` in order. For each
//!    `(s, a)`:
//!    - a centre `c` uniform over the states (independent of `s`); with `centre_sigma` set
//!      (local dynamics, not the paper's), `c^i = clip(round(s^i + centre_sigma n^i))` instead,
//!      `n^1, ..., n^d` standard normal drawn in coordinate order from the same stream;
//!    - `N_B` distinct successors: each candidate is `z^i = clip(round(c^i + sigma n^i))` with
//!      `n^1, ..., n^d` standard normal drawn in coordinate order, `round` half away from zero,
//!      clipped to `0..x_i`; a candidate already chosen is rejected. After
//!      [`REJECTIONS_PER_SUCCESSOR`]` * N_B` rejections, the rest are the nearest states to `c`
//!      not yet chosen (squared Euclidean distance on the coordinates, ties to the lowest index),
//!      which draws nothing;
//!    - probabilities: `N_B - 1` cut points uniform in `(0, 1)` ([`rng::open01_f64`]), sorted;
//!      the `N_B` gaps, in order, are the probabilities of the successors in the order they were
//!      chosen.
//! 3. The rewarded states from stream `[2]`: a partial Fisher-Yates shuffle of `0..N_S`
//!    (`swap(i, random_range(i..N_S))` for `i = 0, 1, ...`); the first `rewarded_states` entries
//!    get `R(s, a) = 1` for every action, every other state 0.
//!
//! The MDP is built directly in sparse form (at most `10^5` states x 10 actions x 10 successors
//! = `10^7` entries, about 120 MB), never through a dense or nested table.
//!
//! ## Design
//! [`Garnet`] owns its [`SparseMdp`] (reach it with [`Garnet::sparse`], or take it with
//! [`Garnet::into_sparse`]) next to what was drawn ([`GarnetShape`], the centres and the
//! rewarded states), and implements [`Mdp`] by delegation, so code generic over `Mdp` takes a
//! Garnet and a Highway alike, while the solvers, which need the sparse form, get it for free.
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. Section 5.2.
//! - T. Archibald, K. McKinnon, L. Thomas. On the generation of Markov decision processes.
//!   *Journal of the Operational Research Society* 46, 1995.

use ndarray::Array2;
use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use crate::mdp::{Duplicates, Mdp, MdpError, SparseMdp, SparseMdpBuilder};
use crate::params::{self, ParamError, ParamGuard};
use crate::rng::{self, PortableNormal};
use crate::solve::{self, PolicyIterationOptions, Solution, SolveError};

/// The allowed (and drawn) numbers of dimensions `d`.
pub const DIMS: std::ops::RangeInclusive<usize> = 2..=5;
/// The allowed (and drawn) grid sizes `x_i`.
pub const SIZES: std::ops::RangeInclusive<usize> = 2..=10;
/// The allowed (and drawn) numbers of actions `N_A`.
pub const ACTIONS: std::ops::RangeInclusive<usize> = 2..=10;
/// The allowed (and drawn) branching factors `N_B` (before the cap at `N_S`).
pub const BRANCHING: std::ops::RangeInclusive<usize> = 2..=10;
/// The default spread of the successors around their centre.
pub const DEFAULT_SIGMA: f64 = 1.0;
/// The default discount.
pub const DEFAULT_GAMMA: f64 = 0.99;
/// Rejected candidates allowed per successor (a pair may reject `REJECTIONS_PER_SUCCESSOR * N_B`
/// duplicate candidates before filling up with the nearest states).
pub const REJECTIONS_PER_SUCCESSOR: usize = 10;

/// Stream coordinates (see the module docs).
const STRUCTURE: u64 = 0;
const TRANSITIONS: u64 = 1;
const REWARDS: u64 = 2;

/// The parameters of a structured Garnet: each draw of the paper can be fixed or left random.
///
/// `None` means "draw it from the seed" (the paper's protocol); every default is in the
/// [module docs](self). Checked by [`ParamGuard::check`] when the Garnet is built.
///
/// ```
/// use rcal::env::{Garnet, GarnetParams};
/// let params = GarnetParams::default().dims(2).sizes(vec![4, 5]).actions(3);
/// let garnet = Garnet::new(&params, 7).unwrap();
/// assert_eq!(garnet.sparse().num_states(), 20);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GarnetParams {
    /// The number of dimensions `d`, in 2..=5. Default: drawn (or the length of `sizes`).
    pub dims: Option<usize>,
    /// The grid sizes `x_1, ..., x_d`, each in 2..=10. Default: drawn.
    pub sizes: Option<Vec<usize>>,
    /// The number of actions `N_A`, in 2..=10. Default: drawn.
    pub actions: Option<usize>,
    /// The branching factor `N_B`, in 2..=10, capped at `N_S`. Default: drawn.
    pub branching: Option<usize>,
    /// The spread of the successors around their centre, finite and `>= 0`. Default 1.0.
    pub sigma: f64,
    /// Local dynamics: the centre of `(s, a)` is `clip(round(s + centre_sigma n))`, `n` a
    /// standard `d`-dimensional normal, instead of a uniform state; finite and `>= 0` when set.
    /// Default `None` (the paper's uniform centres). Absent from the saved form when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre_sigma: Option<f64>,
    /// The number of rewarded states, in `1..=N_S`. Default: `max(1, round(N_S / 10))`.
    pub rewarded_states: Option<usize>,
    /// The discount, in `[0, 1)`. Default 0.99.
    pub gamma: f64,
}

impl Default for GarnetParams {
    /// Everything drawn, `sigma = 1`, `gamma = 0.99`: the paper's protocol.
    fn default() -> Self {
        GarnetParams {
            dims: None,
            sizes: None,
            actions: None,
            branching: None,
            sigma: DEFAULT_SIGMA,
            centre_sigma: None,
            rewarded_states: None,
            gamma: DEFAULT_GAMMA,
        }
    }
}

impl GarnetParams {
    /// Fix the number of dimensions `d`.
    pub fn dims(mut self, d: usize) -> Self {
        self.dims = Some(d);
        self
    }
    /// Fix the grid sizes (and so `d`).
    pub fn sizes(mut self, sizes: Vec<usize>) -> Self {
        self.sizes = Some(sizes);
        self
    }
    /// Fix the number of actions `N_A`.
    pub fn actions(mut self, n: usize) -> Self {
        self.actions = Some(n);
        self
    }
    /// Fix the branching factor `N_B`.
    pub fn branching(mut self, n: usize) -> Self {
        self.branching = Some(n);
        self
    }
    /// Set the spread `sigma`.
    pub fn sigma(mut self, sigma: f64) -> Self {
        self.sigma = sigma;
        self
    }
    /// Make the dynamics local: centres drawn around each state with spread `centre_sigma`.
    pub fn centre_sigma(mut self, centre_sigma: f64) -> Self {
        self.centre_sigma = Some(centre_sigma);
        self
    }
    /// Fix the number of rewarded states.
    pub fn rewarded_states(mut self, n: usize) -> Self {
        self.rewarded_states = Some(n);
        self
    }
    /// Set the discount.
    pub fn gamma(mut self, gamma: f64) -> Self {
        self.gamma = gamma;
        self
    }

    /// What `seed` draws for these parameters: the grid, `N_A`, `N_B` (capped), and the rest.
    ///
    /// Cheap (a handful of draws), so a caller can see the size of a Garnet before building it.
    /// Errors when a parameter is out of range, including `rewarded_states > N_S`.
    pub fn resolve(&self, seed: u64) -> Result<GarnetShape, ParamError> {
        self.check()?;
        let draw = |k: u64, range: &std::ops::RangeInclusive<usize>| {
            let mut r = rng::stream(seed, &[STRUCTURE, k]);
            draw_in(&mut r, range)
        };
        let d = match (&self.sizes, self.dims) {
            (Some(sizes), _) => sizes.len(),
            (None, Some(d)) => d,
            (None, None) => draw(0, &DIMS),
        };
        let sizes = match &self.sizes {
            Some(sizes) => sizes.clone(),
            None => {
                let mut r = rng::stream(seed, &[STRUCTURE, 1]);
                (0..d).map(|_| draw_in(&mut r, &SIZES)).collect()
            }
        };
        let num_states: usize = sizes.iter().product();
        let actions = self.actions.unwrap_or_else(|| draw(2, &ACTIONS));
        let branching = self
            .branching
            .unwrap_or_else(|| draw(3, &BRANCHING))
            .min(num_states);
        let rewarded_states = match self.rewarded_states {
            Some(n) if n > num_states => {
                return Err(ParamError::new(
                    "rewarded_states",
                    n,
                    format!("must be at most the number of states N_S = {num_states}"),
                ));
            }
            Some(n) => n,
            // max(1, round(N_S / 10)), rounding half away from zero, in integers
            None => ((num_states + 5) / 10).max(1),
        };
        Ok(GarnetShape {
            sizes,
            actions,
            branching,
            sigma: self.sigma,
            centre_sigma: self.centre_sigma,
            rewarded_states,
            gamma: self.gamma,
        })
    }
}

/// `clip(round(x), 0, max)` with `round` half away from zero, branch-free and without a libm
/// call.
///
/// A negative `x` rounds to 0 or below, so it clips to 0 like `x = 0`; for `x >= 0`,
/// `round(x) = trunc(x) + [x - trunc(x) >= 0.5]`, where the subtraction is exact. Clamping to
/// `[0, max + 1]` first keeps the truncation in range and changes nothing in the result.
#[inline]
fn clip_round(x: f64, max: usize) -> usize {
    let x = x.clamp(0.0, max as f64 + 1.0);
    let t = x as u64; // truncation
    let r = t + u64::from(x - t as f64 >= 0.5);
    (r as usize).min(max)
}

fn draw_in(r: &mut impl RngCore, range: &std::ops::RangeInclusive<usize>) -> usize {
    r.random_range(*range.start() as u64..=*range.end() as u64) as usize
}

fn check_range(
    name: &str,
    value: usize,
    range: &std::ops::RangeInclusive<usize>,
    what: &str,
) -> Result<(), ParamError> {
    if range.contains(&value) {
        Ok(())
    } else {
        Err(ParamError::new(
            name,
            value,
            format!("{what} must be in {}..={}", range.start(), range.end()),
        ))
    }
}

impl ParamGuard for GarnetParams {
    fn check(&self) -> Result<(), ParamError> {
        if let Some(d) = self.dims {
            check_range("dims", d, &DIMS, "the number of dimensions d")?;
        }
        if let Some(sizes) = &self.sizes {
            check_range(
                "sizes (its length)",
                sizes.len(),
                &DIMS,
                "the number of dimensions d",
            )?;
            if let Some(d) = self.dims
                && d != sizes.len()
            {
                return Err(ParamError::new(
                    "sizes",
                    format!("{sizes:?}"),
                    format!("gives {} dimensions but dims = {d}", sizes.len()),
                ));
            }
            for (i, &x) in sizes.iter().enumerate() {
                check_range(&format!("sizes[{i}]"), x, &SIZES, "a grid size")?;
            }
        }
        if let Some(n) = self.actions {
            check_range("actions", n, &ACTIONS, "the number of actions N_A")?;
        }
        if let Some(n) = self.branching {
            check_range("branching", n, &BRANCHING, "the branching factor N_B")?;
        }
        params::non_negative("sigma", self.sigma)?;
        if let Some(c) = self.centre_sigma {
            params::non_negative("centre_sigma", c)?;
        }
        if let Some(n) = self.rewarded_states {
            params::at_least_one("rewarded_states", n)?;
        }
        params::discount("gamma", self.gamma)
    }
}

/// What was drawn (or fixed) for one Garnet: everything but the transitions and the rewards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GarnetShape {
    /// The grid sizes `x_1, ..., x_d`.
    pub sizes: Vec<usize>,
    /// The number of actions `N_A`.
    pub actions: usize,
    /// The branching factor `N_B`, already capped at `N_S`.
    pub branching: usize,
    /// The spread of the successors around their centre.
    pub sigma: f64,
    /// The spread of the centres around their state (`None`: uniform centres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre_sigma: Option<f64>,
    /// The number of rewarded states.
    pub rewarded_states: usize,
    /// The discount.
    pub gamma: f64,
}

impl GarnetShape {
    /// The number of dimensions `d`.
    pub fn dims(&self) -> usize {
        self.sizes.len()
    }
    /// The number of states `N_S = prod x_i`.
    pub fn num_states(&self) -> usize {
        self.sizes.iter().product()
    }
}

/// The grid: sizes and row-major strides.
#[derive(Debug, Clone)]
struct Grid {
    sizes: Vec<usize>,
    strides: Vec<usize>,
}

impl Grid {
    fn new(sizes: &[usize]) -> Self {
        let mut strides = vec![1; sizes.len()];
        for i in (0..sizes.len().saturating_sub(1)).rev() {
            strides[i] = strides[i + 1] * sizes[i + 1];
        }
        Grid {
            sizes: sizes.to_vec(),
            strides,
        }
    }

    fn coords(&self, mut index: usize, out: &mut [usize]) {
        for (o, &st) in out.iter_mut().zip(&self.strides) {
            *o = index / st;
            index %= st;
        }
    }

    fn index(&self, coords: &[usize]) -> usize {
        coords.iter().zip(&self.strides).map(|(c, s)| c * s).sum()
    }

    /// Append to `chosen` the `need` states nearest to `centre` that are not in it yet
    /// (squared distance, ties to the lowest index), searching boxes of growing radius.
    fn fill_nearest(&self, centre: &[usize], chosen: &mut Vec<usize>, need: usize) {
        let d = self.sizes.len();
        let max_radius = self.sizes.iter().max().copied().unwrap_or(1);
        let mut candidates: Vec<(usize, usize)> = Vec::new();
        let mut z = vec![0usize; d];
        for radius in 1..=max_radius {
            let lo: Vec<usize> = centre.iter().map(|&c| c.saturating_sub(radius)).collect();
            let hi: Vec<usize> = centre
                .iter()
                .zip(&self.sizes)
                .map(|(&c, &x)| (c + radius).min(x - 1))
                .collect();
            let whole_grid =
                lo.iter().all(|&l| l == 0) && hi.iter().zip(&self.sizes).all(|(&h, &x)| h == x - 1);
            candidates.clear();
            z.copy_from_slice(&lo);
            'cells: loop {
                let dist: usize = z
                    .iter()
                    .zip(centre)
                    .map(|(&a, &b)| a.abs_diff(b).pow(2))
                    .sum();
                let idx = self.index(&z);
                // Every state within squared distance radius^2 lies in the box, so those are
                // exactly the nearest; beyond that only the whole grid is conclusive.
                if (whole_grid || dist <= radius * radius) && !chosen.contains(&idx) {
                    candidates.push((dist, idx));
                }
                // the next cell of the box, last coordinate fastest
                let mut i = d;
                loop {
                    if i == 0 {
                        break 'cells;
                    }
                    i -= 1;
                    if z[i] < hi[i] {
                        z[i] += 1;
                        break;
                    }
                    z[i] = lo[i];
                }
            }
            if candidates.len() >= need || whole_grid {
                candidates.sort_unstable();
                chosen.extend(candidates.iter().take(need).map(|&(_, idx)| idx));
                return;
            }
        }
    }
}

/// A structured Garnet: its sparse MDP and what was drawn to build it.
#[derive(Debug, Clone, PartialEq)]
pub struct Garnet {
    shape: GarnetShape,
    seed: u64,
    centres: Vec<u32>,
    rewarded: Vec<usize>,
    mdp: SparseMdp,
}

impl Garnet {
    /// Draw the Garnet of `params` and `seed` (see the [module docs](self) for the draw order).
    ///
    /// Errors when a parameter is out of range (the error names it and its allowed range).
    pub fn new(params: &GarnetParams, seed: u64) -> Result<Garnet, super::EnvError> {
        let shape = params.resolve(seed)?;
        let grid = Grid::new(&shape.sizes);
        let (ns, na, nb, d) = (
            shape.num_states(),
            shape.actions,
            shape.branching,
            shape.dims(),
        );

        // 3. rewards (drawn first in code, from their own stream)
        let mut order: Vec<u32> = (0..ns as u32).collect();
        let mut r = rng::stream(seed, &[REWARDS]);
        for i in 0..shape.rewarded_states {
            let j = r.random_range(i as u64..ns as u64) as usize;
            order.swap(i, j);
        }
        let mut rewarded: Vec<usize> = order[..shape.rewarded_states]
            .iter()
            .map(|&s| s as usize)
            .collect();
        rewarded.sort_unstable();
        let mut state_reward = vec![0.0; ns];
        for &s in &rewarded {
            state_reward[s] = 1.0;
        }
        drop(order);

        // 2. transitions
        let mut builder = SparseMdpBuilder::new(ns, na, shape.gamma, Duplicates::Reject)?;
        builder.reserve(ns * na * nb);
        let mut centres = Vec::with_capacity(ns * na);
        let mut c = vec![0usize; d];
        let mut z = vec![0usize; d];
        let mut own = vec![0usize; d];
        let mut chosen: Vec<usize> = Vec::with_capacity(nb);
        let mut cuts: Vec<f64> = Vec::with_capacity(nb + 1);
        let mut row: Vec<(usize, f64)> = Vec::with_capacity(nb);
        let budget = REJECTIONS_PER_SUCCESSOR * nb;
        let normal = PortableNormal::new();
        let maxc: Vec<usize> = shape.sizes.iter().map(|&x| x - 1).collect();
        for (s, &reward) in state_reward.iter().enumerate() {
            let mut r = rng::stream(seed, &[TRANSITIONS, s as u64]);
            if shape.centre_sigma.is_some() {
                grid.coords(s, &mut own);
            }
            for _a in 0..na {
                let centre = match shape.centre_sigma {
                    None => r.random_range(0..ns as u64) as usize,
                    Some(cs) => {
                        for i in 0..d {
                            let x = own[i] as f64 + cs * normal.sample(&mut r);
                            z[i] = clip_round(x, maxc[i]);
                        }
                        grid.index(&z)
                    }
                };
                centres.push(centre as u32);
                grid.coords(centre, &mut c);
                chosen.clear();
                let mut rejections = 0;
                while chosen.len() < nb && rejections < budget {
                    for i in 0..d {
                        let x = c[i] as f64 + shape.sigma * normal.sample(&mut r);
                        z[i] = clip_round(x, maxc[i]);
                    }
                    let idx = grid.index(&z);
                    if chosen.contains(&idx) {
                        rejections += 1;
                    } else {
                        chosen.push(idx);
                    }
                }
                if chosen.len() < nb {
                    let need = nb - chosen.len();
                    grid.fill_nearest(&c, &mut chosen, need);
                }
                cuts.clear();
                cuts.push(0.0);
                for _ in 1..nb {
                    cuts.push(rng::open01_f64(&mut r));
                }
                cuts[1..].sort_unstable_by(f64::total_cmp);
                cuts.push(1.0);
                row.clear();
                row.extend(
                    chosen
                        .iter()
                        .zip(cuts.windows(2))
                        .map(|(&n, w)| (n, w[1] - w[0])),
                );
                builder.push(reward, &row)?;
            }
        }
        let features = Array2::from_shape_fn((ns, d), |(s, i)| {
            (s / grid.strides[i] % grid.sizes[i]) as f64
        });
        let mdp = builder.finish(Some(features))?;
        Ok(Garnet {
            shape,
            seed,
            centres,
            rewarded,
            mdp,
        })
    }

    /// The sparse MDP.
    pub fn sparse(&self) -> &SparseMdp {
        &self.mdp
    }

    /// The sparse MDP, taken out of the Garnet.
    pub fn into_sparse(self) -> SparseMdp {
        self.mdp
    }

    /// What was drawn or fixed: sizes, `N_A`, `N_B`, `sigma`, rewarded-state count, `gamma`.
    pub fn shape(&self) -> &GarnetShape {
        &self.shape
    }

    /// The seed it was drawn from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The grid coordinates of `state`.
    pub fn coordinates(&self, state: usize) -> Result<Vec<usize>, MdpError> {
        self.mdp.check_state(state)?;
        let mut out = vec![0; self.shape.dims()];
        Grid::new(&self.shape.sizes).coords(state, &mut out);
        Ok(out)
    }

    /// The index of the state at grid coordinates `coords`.
    pub fn state_index(&self, coords: &[usize]) -> Result<usize, ParamError> {
        if coords.len() != self.shape.dims() {
            return Err(ParamError::new(
                "coords",
                format!("{coords:?}"),
                format!("must have d = {} coordinates", self.shape.dims()),
            ));
        }
        for (i, (&c, &x)) in coords.iter().zip(&self.shape.sizes).enumerate() {
            if c >= x {
                return Err(ParamError::new(
                    format!("coords[{i}]"),
                    c,
                    format!("must be below the grid size {x}"),
                ));
            }
        }
        Ok(Grid::new(&self.shape.sizes).index(coords))
    }

    /// The centre `c` drawn for `(state, action)`, around which its successors were drawn.
    pub fn centre(&self, state: usize, action: usize) -> Result<usize, MdpError> {
        self.mdp.check_state(state)?;
        self.mdp.check_action(action)?;
        Ok(self.centres[self.mdp.pair(state, action)] as usize)
    }

    /// The rewarded states (`R(s, a) = 1` for every action), in increasing order.
    pub fn rewarded_states(&self) -> &[usize] {
        &self.rewarded
    }

    /// The expert: policy iteration with the lowest-index tie rule.
    pub fn expert(&self) -> Result<Solution, SolveError> {
        solve::policy_iteration(&self.mdp, &PolicyIterationOptions::default())
    }
}

impl From<Garnet> for SparseMdp {
    fn from(g: Garnet) -> SparseMdp {
        g.mdp
    }
}

impl Mdp for Garnet {
    fn num_states(&self) -> usize {
        self.mdp.num_states()
    }
    fn num_actions(&self) -> usize {
        self.mdp.num_actions()
    }
    fn gamma(&self) -> f64 {
        self.mdp.gamma()
    }
    fn reward(&self, state: usize, action: usize) -> f64 {
        Mdp::reward(&self.mdp, state, action)
    }
    fn successors(&self, state: usize, action: usize, out: &mut Vec<(usize, f64)>) {
        self.mdp.successors(state, action, out)
    }
    fn state_features(&self, state: usize) -> Vec<f64> {
        self.mdp.state_features(state)
    }
    fn sample_next(&self, state: usize, action: usize, rng: &mut dyn RngCore) -> usize {
        self.mdp.sample_next(state, action, rng)
    }
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;
    use crate::solve::{ValueIterationOptions, value_iteration};

    fn sq_dist(a: &[usize], b: &[usize]) -> usize {
        a.iter().zip(b).map(|(&x, &y)| x.abs_diff(y).pow(2)).sum()
    }

    #[test]
    fn clip_round_is_round_half_away_then_clip() {
        for (x, expected) in [
            (2.5, 3),
            (2.4999999999999996, 2),
            (0.49999999999999994, 0),
            (-0.5, 0),
            (-0.49, 0),
            (-0.51, 0),
            (-7.2, 0),
            (0.5, 1),
            (1.5, 2),
            (3.5, 4),
            (4.49, 4),
            (4.5, 4), // clipped to max = 4
            (1e300, 4),
            (f64::INFINITY, 4),
            (f64::NEG_INFINITY, 0),
        ] {
            assert_eq!(clip_round(x, 4), expected, "{x}");
            assert_eq!(clip_round(x, 4), x.round().clamp(0.0, 4.0) as usize, "{x}");
        }
    }

    #[test]
    fn drawn_shapes_stay_in_range_over_many_seeds() {
        let params = GarnetParams::default();
        let mut dims_seen = [0usize; 6];
        let mut sizes_seen = [0usize; 11];
        let (mut actions_seen, mut branching_seen) = ([0usize; 11], [0usize; 11]);
        for seed in 0..2000 {
            let s = params.resolve(seed).unwrap();
            let d = s.dims();
            assert!(DIMS.contains(&d));
            dims_seen[d] += 1;
            for &x in &s.sizes {
                assert!(SIZES.contains(&x), "seed {seed}: size {x}");
                sizes_seen[x] += 1;
            }
            let ns = s.num_states();
            assert!((4..=100_000).contains(&ns));
            assert!(ACTIONS.contains(&s.actions));
            actions_seen[s.actions] += 1;
            // N_S >= 4 > ... no cap can bite with x_i >= 2 and d >= 2 unless N_B > N_S
            assert!(BRANCHING.contains(&s.branching) || s.branching == ns);
            assert!(s.branching <= ns);
            branching_seen[s.branching] += 1;
            // max(1, round(N_S / 10)), e.g. 4 -> 1, 15 -> 2, 25 -> 3, 100000 -> 10000
            let expected = ((ns as f64 / 10.0).round() as usize).max(1);
            assert_eq!(s.rewarded_states, expected);
            assert_eq!(s.sigma, 1.0);
            assert_eq!(s.gamma, 0.99);
        }
        // uniform draws: 2000 / 4 = 500 per d, 2000 / 9 ~ 222 per N_A (sd ~ 14): all well above 150
        assert!(dims_seen[2..].iter().all(|&n| n > 400), "{dims_seen:?}");
        assert!(sizes_seen[2..].iter().all(|&n| n > 500), "{sizes_seen:?}");
        assert!(
            actions_seen[2..].iter().all(|&n| n > 150),
            "{actions_seen:?}"
        );
        assert!(
            branching_seen[2..].iter().all(|&n| n > 150),
            "{branching_seen:?}"
        );
    }

    #[test]
    fn fixing_one_draw_keeps_the_others() {
        for seed in 0..50 {
            let free = GarnetParams::default().resolve(seed).unwrap();
            let fixed = GarnetParams::default().actions(7).resolve(seed).unwrap();
            assert_eq!(free.sizes, fixed.sizes);
            assert_eq!(free.branching.min(10), fixed.branching.min(10));
            assert_eq!(fixed.actions, 7);
            // fixing d keeps the prefix of the drawn sizes
            let d5 = GarnetParams::default().dims(5).resolve(seed).unwrap();
            assert_eq!(d5.sizes[..free.dims()], free.sizes[..]);
            assert_eq!(d5.actions, free.actions);
        }
    }

    #[test]
    fn invariants_over_many_seeds() {
        for seed in 0..40u64 {
            let d = 2 + (seed % 2) as usize; // random sizes, N_S <= 1000
            let params = GarnetParams::default().dims(d);
            let g = Garnet::new(&params, seed).unwrap();
            let shape = g.shape().clone();
            let m = g.sparse();
            assert_eq!(shape.dims(), d);
            assert_eq!(m.num_states(), shape.sizes.iter().product::<usize>());
            assert_eq!(m.num_actions(), shape.actions);
            assert_eq!(m.gamma(), 0.99);
            assert_eq!(m.feature_dim(), d);
            assert_eq!(m.num_transitions(), m.num_pairs() * shape.branching);
            for s in 0..m.num_states() {
                let coords = g.coordinates(s).unwrap();
                assert_eq!(g.state_index(&coords).unwrap(), s);
                let feats: Vec<f64> = coords.iter().map(|&c| c as f64).collect();
                assert_eq!(m.features().row(s).to_vec(), feats);
                for a in 0..m.num_actions() {
                    let (next, prob) = m.row(s, a);
                    assert_eq!(next.len(), shape.branching);
                    let mut sorted = next.to_vec();
                    sorted.sort_unstable();
                    sorted.dedup();
                    assert_eq!(sorted.len(), next.len(), "seed {seed}: duplicates");
                    assert!(prob.iter().all(|&p| p > 0.0 && p < 1.0));
                    assert_abs_diff_eq!(prob.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
                    let c = g.coordinates(g.centre(s, a).unwrap()).unwrap();
                    for &n in next {
                        let z = g.coordinates(n as usize).unwrap();
                        // |n| > 6 has probability 2e-9 per draw; fills are closer still
                        assert!(
                            z.iter().zip(&c).all(|(&x, &y)| x.abs_diff(y) <= 6),
                            "seed {seed}: successor {z:?} far from centre {c:?}"
                        );
                    }
                }
            }
            // rewards: 1 on exactly the rewarded states, for every action; 0 elsewhere
            let expected = ((m.num_states() as f64 / 10.0).round() as usize).max(1);
            assert_eq!(g.rewarded_states().len(), expected);
            let ones = m.rewards().iter().filter(|&&r| r == 1.0).count();
            assert_eq!(ones, expected * m.num_actions());
            assert!(m.rewards().iter().all(|&r| r == 0.0 || r == 1.0));
            for &s in g.rewarded_states() {
                assert!((0..m.num_actions()).all(|a| m.rewards()[m.pair(s, a)] == 1.0));
            }
        }
    }

    #[test]
    fn successors_cluster_around_their_centre() {
        // On a 10 x 10 grid, uniform successors would give E[(z^i - c^i)^2] = 2 var(U{0..9})
        // = 16.5 per coordinate; a rounded N(c, 1) gives about 1.08 (less with clipping, a
        // little more with the rejection of duplicates, and 10 distinct cells need some spread).
        let params = GarnetParams::default()
            .sizes(vec![10, 10])
            .branching(10)
            .actions(4);
        let g = Garnet::new(&params, 3).unwrap();
        let m = g.sparse();
        let (mut total, mut count) = (0usize, 0usize);
        for s in 0..m.num_states() {
            for a in 0..m.num_actions() {
                let c = g.coordinates(g.centre(s, a).unwrap()).unwrap();
                for &n in m.row(s, a).0 {
                    total += sq_dist(&g.coordinates(n as usize).unwrap(), &c);
                    count += 2;
                }
            }
        }
        let per_coordinate = total as f64 / count as f64;
        assert!(
            (0.8..3.0).contains(&per_coordinate),
            "mean squared offset per coordinate {per_coordinate}"
        );
        // a larger sigma spreads them further
        let wide = Garnet::new(&params.clone().sigma(3.0), 3).unwrap();
        let mut total_wide = 0usize;
        for p in 0..wide.sparse().num_pairs() {
            let c = wide.coordinates(wide.centres[p] as usize).unwrap();
            for &n in wide.sparse().pair_row(p).0 {
                total_wide += sq_dist(&wide.coordinates(n as usize).unwrap(), &c);
            }
        }
        assert!(total_wide as f64 > 2.0 * total as f64);
    }

    #[test]
    fn centre_sigma_draws_local_centres() {
        // The mean squared offset per coordinate between a pair's centre and its state: about
        // 16.5 for uniform centres on a 10 x 10 grid (2 var(U{0..9})), exactly 0 with
        // centre_sigma = 0 (the centre is the state), about centre_sigma^2 = 4 (less with
        // clipping at the edges) with centre_sigma = 2.
        let params = GarnetParams::default()
            .sizes(vec![10, 10])
            .branching(3)
            .actions(4);
        let offset = |p: &GarnetParams| {
            let g = Garnet::new(p, 5).unwrap();
            let (mut total, mut count) = (0usize, 0usize);
            for s in 0..g.sparse().num_states() {
                for a in 0..4 {
                    let c = g.coordinates(g.centre(s, a).unwrap()).unwrap();
                    total += sq_dist(&g.coordinates(s).unwrap(), &c);
                    count += 2;
                }
            }
            total as f64 / count as f64
        };
        let uniform = offset(&params);
        assert!((12.0..21.0).contains(&uniform), "{uniform}");
        assert_eq!(offset(&params.clone().centre_sigma(0.0)), 0.0);
        let local = offset(&params.clone().centre_sigma(2.0));
        assert!((2.0..4.5).contains(&local), "{local}");
        assert!(params.clone().centre_sigma(-1.0).check().is_err());
        // unset, it is left out of the saved form (configurations keep their ids)
        let saved = serde_json::to_value(&params).unwrap();
        assert!(saved.get("centre_sigma").is_none());
        let back: GarnetParams =
            serde_json::from_value(serde_json::to_value(params.clone().centre_sigma(2.0)).unwrap())
                .unwrap();
        assert_eq!(back.centre_sigma, Some(2.0));
    }

    #[test]
    fn fill_takes_the_nearest_states_ties_by_index() {
        // 5 x 5 grid, index 5 r + c. Around the corner (0, 0) = 0, not yet chosen {0}:
        // distance 1: (0,1) = 1, (1,0) = 5; distance 2: (1,1) = 6; distance 4: (0,2) = 2 and
        // (2,0) = 10, the tie going to 2.
        let grid = Grid::new(&[5, 5]);
        let mut chosen = vec![0];
        grid.fill_nearest(&[0, 0], &mut chosen, 4);
        assert_eq!(chosen, vec![0, 1, 5, 6, 2]);
        // Around the centre (2, 2) = 12 with 12 and 7 already chosen: 11, 13, 17 at distance 1,
        // then 6, 8, 16, 18 at distance 2.
        let mut chosen = vec![12, 7];
        grid.fill_nearest(&[2, 2], &mut chosen, 5);
        assert_eq!(chosen, vec![12, 7, 11, 13, 17, 6, 8]);
        // Asking for every remaining state of a 2 x 3 grid around (0, 0): all of them, nearest
        // first: 1 (d 1), 3 (d 1), 4 (d 2), 2 (d 4), 5 (d 5).
        let grid = Grid::new(&[2, 3]);
        let mut chosen = vec![0];
        grid.fill_nearest(&[0, 0], &mut chosen, 5);
        assert_eq!(chosen, vec![0, 1, 3, 4, 2, 5]);
    }

    #[test]
    fn sigma_zero_gives_the_centre_and_its_nearest_states() {
        // Every candidate is the centre itself, so after the rejections the remaining N_B - 1
        // successors are the nearest other states; compare with a brute-force sort.
        let params = GarnetParams::default()
            .sizes(vec![5, 4, 3])
            .branching(6)
            .actions(3)
            .sigma(0.0);
        let g = Garnet::new(&params, 9).unwrap();
        let m = g.sparse();
        for s in 0..m.num_states() {
            for a in 0..3 {
                let c = g.centre(s, a).unwrap();
                let cc = g.coordinates(c).unwrap();
                let mut others: Vec<(usize, usize)> = (0..m.num_states())
                    .filter(|&t| t != c)
                    .map(|t| (sq_dist(&g.coordinates(t).unwrap(), &cc), t))
                    .collect();
                others.sort_unstable();
                let mut expected = vec![c as u32];
                expected.extend(others.iter().take(5).map(|&(_, t)| t as u32));
                assert_eq!(m.row(s, a).0, &expected[..]);
            }
        }
    }

    #[test]
    fn tiny_grids_cap_the_branching() {
        let params = GarnetParams::default().sizes(vec![2, 2]).branching(10);
        let g = Garnet::new(&params, 1).unwrap();
        assert_eq!(g.shape().branching, 4);
        for p in 0..g.sparse().num_pairs() {
            let mut next = g.sparse().pair_row(p).0.to_vec();
            next.sort_unstable();
            assert_eq!(next, vec![0, 1, 2, 3]);
        }
        assert_eq!(g.rewarded_states().len(), 1); // max(1, round(0.4))
    }

    #[test]
    fn the_documented_draw_order_reproduces() {
        let params = GarnetParams::default().dims(3);
        let seed = 21;
        let g = Garnet::new(&params, seed).unwrap();
        let ns = g.sparse().num_states();
        // d fixed: the sizes come from stream [0, 1], in order
        let mut r = rng::stream(seed, &[0, 1]);
        let sizes: Vec<usize> = (0..3).map(|_| r.random_range(2u64..=10) as usize).collect();
        assert_eq!(g.shape().sizes, sizes);
        assert_eq!(
            g.shape().actions,
            rng::stream(seed, &[0, 2]).random_range(2u64..=10) as usize
        );
        // the first draw of state s's stream is the centre of (s, 0)
        for s in [0, ns / 2, ns - 1] {
            let c = rng::stream(seed, &[1, s as u64]).random_range(0..ns as u64) as usize;
            assert_eq!(g.centre(s, 0).unwrap(), c);
        }
        // the rewarded states: partial Fisher-Yates from stream [2]
        let mut order: Vec<usize> = (0..ns).collect();
        let mut r = rng::stream(seed, &[2]);
        let k = g.rewarded_states().len();
        for i in 0..k {
            let j = r.random_range(i as u64..ns as u64) as usize;
            order.swap(i, j);
        }
        let mut expected = order[..k].to_vec();
        expected.sort_unstable();
        assert_eq!(g.rewarded_states(), &expected[..]);
    }

    #[test]
    fn same_seed_same_garnet_different_seed_different() {
        let params = GarnetParams::default().dims(2);
        let a = Garnet::new(&params, 5).unwrap();
        let b = Garnet::new(&params, 5).unwrap();
        assert_eq!(a, b);
        // the same bytes through the file format, which reads back to the same MDP
        let text = crate::mdp::format::to_string(a.sparse());
        assert_eq!(text, crate::mdp::format::to_string(b.sparse()));
        assert_eq!(&crate::mdp::format::from_str(&text).unwrap(), a.sparse());
        let fixed = params.clone().sizes(vec![6, 7]).actions(3).branching(4);
        let x = Garnet::new(&fixed, 5).unwrap();
        let y = Garnet::new(&fixed, 6).unwrap();
        assert_eq!(x.sparse().num_states(), y.sparse().num_states());
        assert_ne!(x.sparse(), y.sparse());
        assert_ne!(
            crate::mdp::format::to_string(x.sparse()),
            crate::mdp::format::to_string(y.sparse())
        );
        assert_ne!(x.rewarded_states(), y.rewarded_states());
    }

    #[test]
    fn regression_pin_of_one_small_garnet() {
        // Pins the draw order across versions (values recorded from this implementation, which
        // the other tests check): a change here means old seeds stop reproducing.
        let params = GarnetParams::default()
            .sizes(vec![3, 4])
            .actions(2)
            .branching(3);
        let g = Garnet::new(&params, 0).unwrap();
        let (next, prob) = g.sparse().row(0, 0);
        assert_eq!(next, &[2, 11, 10]);
        assert_eq!(
            prob,
            &[0.1361141505717149, 0.7932196776023805, 0.07066617182590451]
        );
        let checksum: f64 = (0..g.sparse().num_pairs())
            .map(|p| {
                let (n, q) = g.sparse().pair_row(p);
                n.iter()
                    .zip(q)
                    .map(|(&n, &q)| (n + 1) as f64 * q)
                    .sum::<f64>()
                    * (p + 1) as f64
            })
            .sum();
        let centres: Vec<u32> = g.centres.clone();
        // centre of (0, 0) is 7 = (1, 3); its successors (0, 2), (2, 3), (2, 2) are adjacent
        assert_eq!(checksum, 2013.9533653358048);
        assert_eq!(
            centres,
            [
                7, 7, 10, 10, 2, 11, 5, 7, 10, 6, 2, 0, 7, 7, 6, 1, 9, 9, 1, 8, 8, 6, 9, 0
            ]
        );
        assert_eq!(g.rewarded_states(), &[7]);
    }

    #[test]
    fn out_of_range_parameters_are_refused_by_name() {
        let e = GarnetParams::default().dims(7).check().unwrap_err();
        assert_eq!(e.name, "dims");
        assert_eq!(
            e.to_string(),
            "invalid parameter `dims` = 7: the number of dimensions d must be in 2..=5"
        );
        assert!(matches!(
            Garnet::new(&GarnetParams::default().dims(7), 0),
            Err(super::super::EnvError::Param(_))
        ));
        let bad = [
            (GarnetParams::default().dims(1), "dims"),
            (GarnetParams::default().sizes(vec![3, 11]), "sizes[1]"),
            (GarnetParams::default().sizes(vec![1, 3]), "sizes[0]"),
            (
                GarnetParams::default().sizes(vec![2; 6]),
                "sizes (its length)",
            ),
            (GarnetParams::default().dims(3).sizes(vec![2, 2]), "sizes"),
            (GarnetParams::default().actions(1), "actions"),
            (GarnetParams::default().actions(11), "actions"),
            (GarnetParams::default().branching(1), "branching"),
            (GarnetParams::default().branching(11), "branching"),
            (GarnetParams::default().sigma(-1.0), "sigma"),
            (GarnetParams::default().sigma(f64::NAN), "sigma"),
            (GarnetParams::default().gamma(1.0), "gamma"),
            (
                GarnetParams::default().rewarded_states(0),
                "rewarded_states",
            ),
        ];
        for (p, name) in bad {
            assert_eq!(p.check().unwrap_err().name, name, "{p:?}");
        }
        let e = GarnetParams::default()
            .sizes(vec![2, 3])
            .rewarded_states(7)
            .resolve(0)
            .unwrap_err();
        assert_eq!(e.name, "rewarded_states");
        let g = Garnet::new(&GarnetParams::default().sizes(vec![2, 3]), 0).unwrap();
        assert!(g.coordinates(6).is_err());
        assert!(g.centre(0, 99).is_err());
        assert_eq!(g.state_index(&[1, 3]).unwrap_err().name, "coords[1]");
        assert!(g.state_index(&[1]).is_err());
    }

    #[test]
    fn expert_agrees_with_value_iteration() {
        let params = GarnetParams::default()
            .sizes(vec![5, 6])
            .actions(4)
            .branching(3);
        let g = Garnet::new(&params, 12).unwrap();
        let pi = g.expert().unwrap();
        let vi = value_iteration(g.sparse(), &ValueIterationOptions::default()).unwrap();
        assert_abs_diff_eq!(pi.values.as_slice(), vi.values.as_slice(), epsilon = 1e-6);
        // values are sums of discounted rewards in {0, 1}: within [0, 1 / (1 - gamma)]
        assert!(pi.values.iter().all(|&v| (0.0..=100.0 + 1e-9).contains(&v)));
        // rewarded states get at least their own reward
        for &s in g.rewarded_states() {
            assert!(pi.values[s] >= 1.0 - 1e-9);
        }
    }
}
