//! The Highway: a driving MDP with 729 states and 5 actions, the paper's first benchmark.
//!
//! The controlled car drives on a three-lane road, always faster than the single traffic car,
//! which scrolls down the screen at a rate set by the controlled car's speed; when it has passed,
//! a new one appears at the top in a uniformly drawn lane. The reward favours speed and punishes
//! collisions and driving off the road. This is the exact model of `shared/spec/highway.md`, the
//! one of the SCIRL and CSI papers (Klein et al.), checked against their published expert value
//! (7.74 at `gamma = 0.9`, averaged over the states).
//!
//! ## State
//! A state is `s = (v, xb, yr, xr)`, a [`HighwayState`]:
//!
//! | field | values | meaning |
//! |---|---|---|
//! | `v`  | 0, 1, 2 | speed of the controlled car: slow, medium, fast |
//! | `xb` | 0..=8 | horizontal position of the controlled car, in half car widths; 0 and 8 are off the road, 1 and 7 partly on the shoulder; lane centres are 2, 4, 6 |
//! | `yr` | 0..=8 | vertical position of the traffic car, in half car lengths: 0 far ahead, 8 half-way past; 6, 7, 8 overlap the controlled car |
//! | `xr` | 0, 1, 2 | lane of the traffic car (left, middle, right) |
//!
//! Canonical index ([`HighwayState::index`]): `xr + 3 yr + 27 xb + 243 v`, so `|S| = 729`.
//! State features ([`Mdp::state_features`]): `(v, xb, yr, xr)` as `f64`.
//!
//! ## Actions
//! [`Action`], in this order (the index breaks ties):
//!
//! | index | action | effect on the controlled car |
//! |---|---|---|
//! | 0 | noop | nothing |
//! | 1 | accelerate | `v' = min(v + 1, 2)` |
//! | 2 | decelerate | `v' = max(v - 1, 0)` |
//! | 3 | left | `xb' = max(xb - 1, 0)` |
//! | 4 | right | `xb' = min(xb + 1, 8)` |
//!
//! ## Dynamics
//! The traffic car moves along the ladder of the **current** speed: `L(0) = [0, 1, ..., 8]`,
//! `L(1) = [1, 3, 5, 7]`, `L(2) = [1, 4, 7]`. If a rung is above `yr`, `yr'` is the smallest such
//! rung and `xr' = xr` (probability 1); otherwise a new car appears at `yr' = L(v)[0]` in a lane
//! drawn uniformly (probability 1/3 each, the only randomness). The action's `(v', xb')` applies
//! in the same step. No terminal states; every `(s, a)` has 1 or 3 successors.
//!
//! ## Reward
//! State-only, the first rule that applies: collision `-1` (`yr` in {6, 7, 8} and `xb` in the
//! traffic lane's cells: lane 0 {1, 2, 3}, lane 1 {3, 4, 5}, lane 2 {5, 6, 7}); off-road `-0.5`
//! (`xb` in {0, 1, 7, 8}); fast `+1` (`v = 2`); otherwise 0.
//!
//! ## Expert
//! [`Highway::expert`]: policy iteration with exact evaluation, then the lowest-index action among
//! those within `1e-9 max(1, |max_a Q*|)` of the best ([`crate::solve::argmax_lowest`]).
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. Section 5.1.
//! - E. Klein, M. Geist, B. Piot, O. Pietquin. Inverse reinforcement learning through structured
//!   classification. In *Advances in NIPS*, 2012.
//! - E. Klein, B. Piot, M. Geist, O. Pietquin. A cascaded supervised learning approach to inverse
//!   reinforcement learning. In *Proc. of ECML/PKDD*, 2013.

use std::fmt;

use crate::mdp::{Mdp, MdpError, SparseMdp};
use crate::params::{self, ParamError};
use crate::solve::{self, PolicyIterationOptions, Solution, SolveError};

/// Number of speeds `v`.
pub const SPEEDS: usize = 3;
/// Number of horizontal positions `xb` of the controlled car.
pub const POSITIONS: usize = 9;
/// Number of vertical positions `yr` of the traffic car.
pub const TRAFFIC_ROWS: usize = 9;
/// Number of lanes `xr` of the traffic car.
pub const LANES: usize = 3;
/// `|S| = 3 * 9 * 9 * 3 = 729`.
pub const NUM_STATES: usize = SPEEDS * POSITIONS * TRAFFIC_ROWS * LANES;
/// `|A| = 5`.
pub const NUM_ACTIONS: usize = 5;
/// The discount of the paper's experiments, [`Highway::default`]'s.
pub const DEFAULT_GAMMA: f64 = 0.99;

/// The rungs the traffic car moves along, by the controlled car's current speed.
const LADDERS: [&[u8]; SPEEDS] = [&[0, 1, 2, 3, 4, 5, 6, 7, 8], &[1, 3, 5, 7], &[1, 4, 7]];

/// A Highway state `(v, xb, yr, xr)`; see the [module docs](self) for the meaning of each field.
///
/// Fields are private so that every value is a valid state: build one with [`HighwayState::new`]
/// (checked) or [`HighwayState::from_index`] (checked).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct HighwayState {
    v: u8,
    xb: u8,
    yr: u8,
    xr: u8,
}

impl HighwayState {
    /// The state `(v, xb, yr, xr)`; errors name the field out of range
    /// (`v < 3`, `xb < 9`, `yr < 9`, `xr < 3`).
    pub fn new(v: usize, xb: usize, yr: usize, xr: usize) -> Result<Self, ParamError> {
        for (name, value, count) in [
            ("v", v, SPEEDS),
            ("xb", xb, POSITIONS),
            ("yr", yr, TRAFFIC_ROWS),
            ("xr", xr, LANES),
        ] {
            if value >= count {
                return Err(ParamError::new(
                    name,
                    value,
                    format!("must be in 0..={}", count - 1),
                ));
            }
        }
        Ok(HighwayState {
            v: v as u8,
            xb: xb as u8,
            yr: yr as u8,
            xr: xr as u8,
        })
    }

    /// The state of canonical index `index`; errors when `index >= 729`.
    pub fn from_index(index: usize) -> Result<Self, MdpError> {
        if index >= NUM_STATES {
            return Err(MdpError::Index {
                what: "state",
                index,
                count: NUM_STATES,
            });
        }
        Ok(Self::decode(index))
    }

    /// Decode an index known to be in range.
    fn decode(index: usize) -> Self {
        HighwayState {
            xr: (index % LANES) as u8,
            yr: (index / LANES % TRAFFIC_ROWS) as u8,
            xb: (index / (LANES * TRAFFIC_ROWS) % POSITIONS) as u8,
            v: (index / (LANES * TRAFFIC_ROWS * POSITIONS)) as u8,
        }
    }

    /// The canonical index `xr + 3 yr + 27 xb + 243 v`, in `0..729`.
    pub fn index(&self) -> usize {
        self.xr as usize + 3 * self.yr as usize + 27 * self.xb as usize + 243 * self.v as usize
    }

    /// Every state, in index order.
    pub fn all() -> impl Iterator<Item = HighwayState> {
        (0..NUM_STATES).map(Self::decode)
    }

    /// The speed `v` of the controlled car, 0 (slow) to 2 (fast).
    pub fn v(&self) -> usize {
        self.v as usize
    }

    /// The horizontal position `xb` of the controlled car, 0 to 8.
    pub fn xb(&self) -> usize {
        self.xb as usize
    }

    /// The vertical position `yr` of the traffic car, 0 (far ahead) to 8.
    pub fn yr(&self) -> usize {
        self.yr as usize
    }

    /// The lane `xr` of the traffic car, 0 (left) to 2 (right).
    pub fn xr(&self) -> usize {
        self.xr as usize
    }

    /// Whether the controlled car overlaps the traffic car (the collision rule).
    pub fn is_collision(&self) -> bool {
        // lane k covers the cells 2k + 1 ..= 2k + 3
        let lo = 2 * self.xr + 1;
        self.yr >= 6 && (lo..=lo + 2).contains(&self.xb)
    }

    /// Whether the controlled car is (partly) off the road: `xb` in {0, 1, 7, 8}.
    pub fn is_off_road(&self) -> bool {
        matches!(self.xb, 0 | 1 | 7 | 8)
    }

    /// The reward of this state (the same for every action): `-1` collision, else `-0.5`
    /// off-road, else `+1` fast, else 0.
    pub fn reward(&self) -> f64 {
        if self.is_collision() {
            -1.0
        } else if self.is_off_road() {
            -0.5
        } else if self.v == 2 {
            1.0
        } else {
            0.0
        }
    }

    /// The successors of taking `action` here, with their probabilities: one state with
    /// probability 1, or three states (the new traffic car's lanes 0, 1, 2) with 1/3 each.
    pub fn successors(&self, action: Action) -> Vec<(HighwayState, f64)> {
        let mut out = Vec::with_capacity(LANES);
        self.push_successors(action, |s, p| out.push((s, p)));
        out
    }

    fn push_successors(&self, action: Action, mut push: impl FnMut(HighwayState, f64)) {
        let (mut v, mut xb) = (self.v, self.xb);
        match action {
            Action::Noop => {}
            Action::Accelerate => v = (v + 1).min(2),
            Action::Decelerate => v = v.saturating_sub(1),
            Action::Left => xb = xb.saturating_sub(1),
            Action::Right => xb = (xb + 1).min(8),
        }
        // the traffic moves by the current speed, before the action changes it
        let ladder = LADDERS[self.v as usize];
        match ladder.iter().find(|&&rung| rung > self.yr) {
            Some(&yr) => push(
                HighwayState {
                    v,
                    xb,
                    yr,
                    xr: self.xr,
                },
                1.0,
            ),
            None => {
                for xr in 0..LANES as u8 {
                    push(
                        HighwayState {
                            v,
                            xb,
                            yr: ladder[0],
                            xr,
                        },
                        1.0 / 3.0,
                    );
                }
            }
        }
    }

    /// The state features `(v, xb, yr, xr)` as `f64`.
    pub fn features(&self) -> [f64; 4] {
        [self.v, self.xb, self.yr, self.xr].map(f64::from)
    }
}

impl fmt::Display for HighwayState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "(v={}, xb={}, yr={}, xr={})",
            self.v, self.xb, self.yr, self.xr
        )
    }
}

/// A Highway action, in the fixed order of its index (the tie-breaking order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Action {
    /// 0: keep speed and position.
    Noop = 0,
    /// 1: `v' = min(v + 1, 2)`.
    Accelerate = 1,
    /// 2: `v' = max(v - 1, 0)`.
    Decelerate = 2,
    /// 3: `xb' = max(xb - 1, 0)`.
    Left = 3,
    /// 4: `xb' = min(xb + 1, 8)`.
    Right = 4,
}

impl Action {
    /// Every action, in index order.
    pub const ALL: [Action; NUM_ACTIONS] = [
        Action::Noop,
        Action::Accelerate,
        Action::Decelerate,
        Action::Left,
        Action::Right,
    ];

    /// The action's index, 0 to 4.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The action of index `index`; errors when `index >= 5`.
    pub fn from_index(index: usize) -> Result<Self, MdpError> {
        Self::ALL.get(index).copied().ok_or(MdpError::Index {
            what: "action",
            index,
            count: NUM_ACTIONS,
        })
    }

    /// The action's name: `noop`, `accelerate`, `decelerate`, `left`, `right`.
    pub fn name(self) -> &'static str {
        match self {
            Action::Noop => "noop",
            Action::Accelerate => "accelerate",
            Action::Decelerate => "decelerate",
            Action::Left => "left",
            Action::Right => "right",
        }
    }
}

impl From<Action> for usize {
    fn from(a: Action) -> usize {
        a.index()
    }
}

impl TryFrom<usize> for Action {
    type Error = MdpError;
    fn try_from(index: usize) -> Result<Self, MdpError> {
        Action::from_index(index)
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The Highway MDP; only the discount is a parameter (default [`DEFAULT_GAMMA`] = 0.99).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Highway {
    gamma: f64,
}

impl Default for Highway {
    /// The Highway of the paper's experiments, `gamma = 0.99`.
    fn default() -> Self {
        Highway {
            gamma: DEFAULT_GAMMA,
        }
    }
}

impl Highway {
    /// The Highway with discount `gamma`; errors unless `gamma` is in `[0, 1)`.
    pub fn new(gamma: f64) -> Result<Self, ParamError> {
        params::discount("gamma", gamma)?;
        Ok(Highway { gamma })
    }

    /// The sparse tabular form: 729 states, 5 actions, 4,995 transitions, the features
    /// `(v, xb, yr, xr)`.
    pub fn sparse(&self) -> SparseMdp {
        SparseMdp::from_mdp(self)
            .expect("the Highway is a valid MDP: gamma is checked at construction")
    }

    /// The expert: policy iteration on [`Highway::sparse`] with the lowest-index tie rule.
    pub fn expert(&self) -> Result<Solution, SolveError> {
        solve::policy_iteration(&self.sparse(), &PolicyIterationOptions::default())
    }
}

impl Mdp for Highway {
    fn num_states(&self) -> usize {
        NUM_STATES
    }
    fn num_actions(&self) -> usize {
        NUM_ACTIONS
    }
    fn gamma(&self) -> f64 {
        self.gamma
    }
    fn reward(&self, state: usize, _action: usize) -> f64 {
        HighwayState::decode(state).reward()
    }
    fn successors(&self, state: usize, action: usize, out: &mut Vec<(usize, f64)>) {
        HighwayState::decode(state)
            .push_successors(Action::ALL[action], |s, p| out.push((s.index(), p)));
    }
    fn state_features(&self, state: usize) -> Vec<f64> {
        HighwayState::decode(state).features().to_vec()
    }
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;
    use crate::evaluation::mean;

    fn st(v: usize, xb: usize, yr: usize, xr: usize) -> HighwayState {
        HighwayState::new(v, xb, yr, xr).unwrap()
    }

    #[test]
    fn published_expert_value_at_gamma_0_9() {
        // CSI paper (Klein et al., ECML 2013): 7.74, printed to two decimals.
        let expert = Highway::new(0.9).unwrap().expert().unwrap();
        let m = mean(&expert.values);
        assert_abs_diff_eq!(m, 7.74, epsilon = 0.005);
    }

    #[test]
    fn index_round_trip_over_all_states() {
        let mut seen = 0;
        for i in 0..NUM_STATES {
            let s = HighwayState::from_index(i).unwrap();
            assert_eq!(s.index(), i);
            assert_eq!(HighwayState::new(s.v(), s.xb(), s.yr(), s.xr()).unwrap(), s);
            seen += 1;
        }
        assert_eq!(seen, 729);
        assert_eq!(HighwayState::all().count(), 729);
        // idx = xr + 3 yr + 27 xb + 243 v: (2, 8, 8, 2) is the last state, (1, 2, 3, 1) is
        // 1 + 9 + 54 + 243 = 307.
        assert_eq!(st(2, 8, 8, 2).index(), 728);
        assert_eq!(st(1, 2, 3, 1).index(), 307);
    }

    #[test]
    fn out_of_range_is_an_error() {
        assert_eq!(
            HighwayState::from_index(729).unwrap_err(),
            MdpError::Index {
                what: "state",
                index: 729,
                count: 729
            }
        );
        let e = HighwayState::new(0, 9, 0, 0).unwrap_err();
        assert_eq!(e.name, "xb");
        assert!(HighwayState::new(3, 0, 0, 0).is_err());
        assert!(HighwayState::new(0, 0, 9, 0).is_err());
        assert!(HighwayState::new(0, 0, 0, 3).is_err());
        assert!(Action::from_index(5).is_err());
        assert!(Highway::new(1.0).is_err());
        assert!(Highway::new(f64::NAN).is_err());
        assert!(Highway::new(-0.1).is_err());
    }

    #[test]
    fn action_order_is_fixed() {
        for (i, a) in Action::ALL.iter().enumerate() {
            assert_eq!(a.index(), i);
            assert_eq!(Action::try_from(i).unwrap(), *a);
        }
        assert_eq!(Action::from_index(3).unwrap(), Action::Left);
        assert_eq!(Action::Right.name(), "right");
    }

    #[test]
    fn reward_rules_case_by_case() {
        // collision: yr in {6,7,8}, xb in the lane's cells (lane 0: 1..=3, 1: 3..=5, 2: 5..=7)
        assert_eq!(st(2, 2, 6, 0).reward(), -1.0); // fast, centred in lane 0, overlapping
        assert_eq!(st(0, 3, 8, 0).reward(), -1.0); // cell 3 belongs to lane 0 ...
        assert_eq!(st(0, 3, 7, 1).reward(), -1.0); // ... and to lane 1
        assert_eq!(st(1, 5, 6, 2).reward(), -1.0); // cell 5: lanes 1 and 2
        assert_eq!(st(1, 5, 6, 1).reward(), -1.0);
        // collision beats off-road: xb = 1 is on the shoulder and in lane 0's cells
        assert_eq!(st(2, 1, 7, 0).reward(), -1.0);
        assert_eq!(st(2, 7, 8, 2).reward(), -1.0);
        // not a collision: yr = 5 is not overlapping; xb = 4 is not in lane 0 or 2
        assert_eq!(st(2, 2, 5, 0).reward(), 1.0);
        assert_eq!(st(2, 4, 8, 0).reward(), 1.0);
        assert_eq!(st(2, 4, 8, 2).reward(), 1.0);
        assert_eq!(st(0, 4, 8, 2).reward(), 0.0);
        // off-road: xb in {0,1,7,8}, whatever the speed; xb = 0 and 8 never collide
        assert_eq!(st(2, 0, 7, 0).reward(), -0.5);
        assert_eq!(st(2, 8, 7, 2).reward(), -0.5);
        assert_eq!(st(0, 1, 0, 0).reward(), -0.5);
        assert_eq!(st(1, 7, 3, 2).reward(), -0.5);
        assert_eq!(st(2, 1, 7, 1).reward(), -0.5);
        // fast on the road: +1; slower: 0
        assert_eq!(st(2, 6, 0, 0).reward(), 1.0);
        assert_eq!(st(1, 6, 0, 0).reward(), 0.0);
        assert_eq!(st(0, 2, 2, 0).reward(), 0.0);
        // the MDP's reward ignores the action
        let h = Highway::default();
        for a in 0..NUM_ACTIONS {
            assert_eq!(h.reward(st(2, 2, 6, 0).index(), a), -1.0);
        }
    }

    #[test]
    fn dynamics_worked_by_hand() {
        // slow (ladder 0..=8): the traffic car moves one row; accelerate changes v only for the
        // next state, the traffic moved by the current speed.
        assert_eq!(
            st(0, 4, 3, 1).successors(Action::Accelerate),
            vec![(st(1, 4, 4, 1), 1.0)]
        );
        // medium (ladder 1,3,5,7): from yr = 3 the next rung above is 5; from yr = 0 it is 1
        assert_eq!(
            st(1, 4, 3, 1).successors(Action::Left),
            vec![(st(1, 3, 5, 1), 1.0)]
        );
        assert_eq!(
            st(1, 4, 0, 2).successors(Action::Noop),
            vec![(st(1, 4, 1, 2), 1.0)]
        );
        // fast (ladder 1,4,7): from yr = 4 to 7, decelerating
        assert_eq!(
            st(2, 4, 4, 0).successors(Action::Decelerate),
            vec![(st(1, 4, 7, 0), 1.0)]
        );
        // fast from yr = 7: no rung above, a new car at L(2)[0] = 1 in a uniform lane
        let third = 1.0 / 3.0;
        assert_eq!(
            st(2, 4, 7, 0).successors(Action::Right),
            vec![
                (st(2, 5, 1, 0), third),
                (st(2, 5, 1, 1), third),
                (st(2, 5, 1, 2), third)
            ]
        );
        // slow from yr = 8: the new car appears at L(0)[0] = 0
        assert_eq!(
            st(0, 2, 8, 2).successors(Action::Decelerate),
            vec![
                (st(0, 2, 0, 0), third),
                (st(0, 2, 0, 1), third),
                (st(0, 2, 0, 2), third)
            ]
        );
        // medium from yr = 7 and yr = 8: passed, new car at 1
        assert_eq!(st(1, 4, 7, 1).successors(Action::Noop).len(), 3);
        assert_eq!(st(1, 4, 8, 1).successors(Action::Noop)[0].0, st(1, 4, 1, 0));
        // medium from yr = 6: next rung 7
        assert_eq!(
            st(1, 4, 6, 1).successors(Action::Noop),
            vec![(st(1, 4, 7, 1), 1.0)]
        );
        // clamps at the edges of speed and position
        assert_eq!(
            st(2, 8, 0, 0).successors(Action::Accelerate),
            vec![(st(2, 8, 1, 0), 1.0)]
        );
        assert_eq!(
            st(2, 8, 0, 0).successors(Action::Right),
            vec![(st(2, 8, 1, 0), 1.0)]
        );
        assert_eq!(
            st(0, 0, 0, 0).successors(Action::Left),
            vec![(st(0, 0, 1, 0), 1.0)]
        );
        assert_eq!(
            st(0, 0, 0, 0).successors(Action::Decelerate),
            vec![(st(0, 0, 1, 0), 1.0)]
        );
        // collisions change nothing in the dynamics
        assert_eq!(
            st(0, 2, 6, 0).successors(Action::Noop),
            vec![(st(0, 2, 7, 0), 1.0)]
        );
    }

    #[test]
    fn every_pair_has_one_or_three_successors() {
        let m = Highway::default().sparse();
        let (mut ones, mut threes) = (0, 0);
        for s in 0..NUM_STATES {
            for a in 0..NUM_ACTIONS {
                let (next, prob) = m.row(s, a);
                match next.len() {
                    1 => ones += 1,
                    3 => threes += 1,
                    n => panic!("state {s}, action {a}: {n} successors"),
                }
                assert_abs_diff_eq!(prob.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            }
        }
        // The car is passed when yr is at or above the ladder's last rung: yr = 8 when slow,
        // yr in {7, 8} otherwise. Per speed 81 (xb, xr) combinations x 5 actions:
        // slow 1 row, medium 2 rows, fast 2 rows => 5 rows x 27 x 5 = 675 branching pairs.
        assert_eq!(threes, 675);
        assert_eq!(ones, 729 * 5 - 675);
        assert_eq!(m.num_transitions(), ones + 3 * threes);
        assert_eq!(m.features().row(307).to_vec(), vec![1.0, 2.0, 3.0, 1.0]);
    }

    #[test]
    fn uniform_policy_value_matches_plain_iteration() {
        // Independent of GMRES: iterate v <- r_pi + gamma P_pi v (a gamma-contraction) from 0;
        // after k sweeps the error is at most gamma^k max|r| / (1 - gamma) = 0.9^400 * 10 ~ 5e-18.
        let m = Highway::new(0.9).unwrap().sparse();
        let w = crate::solve::uniform_weights(&m);
        let exact = crate::solve::evaluate_stochastic_policy(&m, &w, &Default::default()).unwrap();
        let mut v = vec![0.0; NUM_STATES];
        for _ in 0..400 {
            v = (0..NUM_STATES)
                .map(|s| {
                    (0..NUM_ACTIONS)
                        .map(|a| {
                            let p = m.pair(s, a);
                            0.2 * (m.rewards()[p] + 0.9 * m.expect(p, &v))
                        })
                        .sum()
                })
                .collect();
        }
        assert_abs_diff_eq!(exact.as_slice(), v.as_slice(), epsilon = 1e-8);
        // the random driver is worse than the expert everywhere
        let expert = Highway::new(0.9).unwrap().expert().unwrap();
        assert!(expert.values.iter().zip(&exact).all(|(e, r)| e >= r));
    }

    #[test]
    fn expert_breaks_ties_to_the_lowest_action() {
        // With a fast car far from traffic and centred in lane 1 (v=2, xb=4, yr=0, xr=0), noop and
        // accelerate lead to the same next state; the expert must choose noop (index 0).
        let expert = Highway::new(0.9).unwrap().expert().unwrap();
        assert_eq!(expert.policy[st(2, 4, 0, 0).index()], Action::Noop.index());
    }
}
