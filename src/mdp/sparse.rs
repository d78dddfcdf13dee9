//! The compressed sparse row form of a finite MDP.

use ndarray::Array2;
use serde::{Deserialize, Serialize};

use super::{Mdp, MdpError};

/// What to do with a successor listed twice for one `(s, a)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Duplicates {
    /// Refuse the MDP with [`MdpError::DuplicateSuccessor`] (the file format's rule).
    Reject,
    /// Add the probabilities into the first occurrence (the rule for [`SparseMdp::from_mdp`], as
    /// a grid world that bumps into a wall naturally lists its own state twice).
    Merge,
}

/// Tolerance on the sum of one `(s, a)`'s transition probabilities.
pub const PROBABILITY_TOLERANCE: f64 = 1e-9;

/// A finite MDP in compressed sparse row form.
///
/// State-action pairs are numbered `pair = s * num_actions + a`; the successors of pair `p` are
/// `next[offsets[p]..offsets[p + 1]]` with probabilities `prob[..]` in the same positions, in the
/// order they were given. Memory is linear in the number of transitions; no `N x N` matrix is
/// ever formed. Every constructor validates, so a `SparseMdp` is always well formed.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseMdp {
    num_states: usize,
    num_actions: usize,
    gamma: f64,
    rewards: Vec<f64>,
    offsets: Vec<usize>,
    next: Vec<u32>,
    prob: Vec<f64>,
    features: Array2<f64>,
}

/// Builds a [`SparseMdp`] one state-action pair at a time, validating as it goes.
///
/// Pairs must be pushed in order: `(0, 0), (0, 1), ..., (1, 0), ...`. Used by
/// [`SparseMdp::from_mdp`] and by the file loader, so both apply the same rules.
#[derive(Debug)]
pub struct SparseMdpBuilder {
    mdp: SparseMdp,
    duplicates: Duplicates,
    /// For long rows: `seen[s] = pair + 1` when state `s` is already a successor of `pair`,
    /// at position `slot[s]` of the row. Allocated on the first long row.
    seen: Vec<usize>,
    slot: Vec<u32>,
}

/// Rows longer than this find duplicates through the `seen` table instead of a linear scan.
const SHORT_ROW: usize = 16;

impl SparseMdpBuilder {
    /// A builder for an MDP of the given sizes.
    ///
    /// Errors when a size is zero, when `num_states` does not fit the `u32` successor indices,
    /// or when `gamma` is outside `[0, 1)`.
    pub fn new(
        num_states: usize,
        num_actions: usize,
        gamma: f64,
        duplicates: Duplicates,
    ) -> Result<Self, MdpError> {
        if num_states == 0 || num_states > u32::MAX as usize {
            return Err(MdpError::Size {
                field: "num_states".into(),
                value: num_states,
                reason: format!("must be between 1 and {}", u32::MAX),
            });
        }
        if num_actions == 0 {
            return Err(MdpError::Size {
                field: "num_actions".into(),
                value: num_actions,
                reason: "must be at least 1".into(),
            });
        }
        if !(gamma.is_finite() && (0.0..1.0).contains(&gamma)) {
            return Err(MdpError::Gamma(gamma));
        }
        let pairs = num_states
            .checked_mul(num_actions)
            .ok_or_else(|| MdpError::Size {
                field: "num_states * num_actions".into(),
                value: num_states,
                reason: "overflows".into(),
            })?;
        // Bounded up-front reservation: sizes may come from an untrusted file, and the vectors
        // grow as pairs are actually pushed.
        let reserve = pairs.min(1 << 22);
        let mut offsets = Vec::with_capacity(reserve + 1);
        offsets.push(0);
        Ok(SparseMdpBuilder {
            mdp: SparseMdp {
                num_states,
                num_actions,
                gamma,
                rewards: Vec::with_capacity(reserve),
                offsets,
                next: Vec::new(),
                prob: Vec::new(),
                features: Array2::zeros((0, 0)),
            },
            duplicates,
            seen: Vec::new(),
            slot: Vec::new(),
        })
    }

    /// The `(num_states, num_actions)` of the MDP being built.
    pub fn sizes(&self) -> (usize, usize) {
        (self.mdp.num_states, self.mdp.num_actions)
    }

    /// Reserve room for `additional` successor entries.
    pub fn reserve(&mut self, additional: usize) {
        self.mdp.next.reserve(additional);
        self.mdp.prob.reserve(additional);
    }

    /// The `(state, action)` of the next pair to push.
    pub fn next_pair(&self) -> (usize, usize) {
        let p = self.mdp.rewards.len();
        (p / self.mdp.num_actions, p % self.mdp.num_actions)
    }

    /// Push the next pair's reward and successors.
    pub fn push(&mut self, reward: f64, successors: &[(usize, f64)]) -> Result<(), MdpError> {
        let (state, action) = self.next_pair();
        if state >= self.mdp.num_states {
            return Err(MdpError::Format(format!(
                "more than num_states * num_actions = {} pairs pushed",
                self.mdp.rewards.len()
            )));
        }
        if !reward.is_finite() {
            return Err(MdpError::BadReward {
                state,
                action,
                value: reward,
            });
        }
        if successors.is_empty() {
            return Err(MdpError::NoSuccessors { state, action });
        }
        let start = self.mdp.next.len();
        let mut sum = 0.0;
        for &(next, probability) in successors {
            if next >= self.mdp.num_states {
                return Err(self.rollback(
                    start,
                    MdpError::SuccessorOutOfRange {
                        state,
                        action,
                        next: next as i128,
                        num_states: self.mdp.num_states,
                    },
                ));
            }
            if !(probability.is_finite() && probability >= 0.0) {
                return Err(self.rollback(
                    start,
                    MdpError::BadProbability {
                        state,
                        action,
                        next,
                        probability,
                    },
                ));
            }
            sum += probability;
            let earlier = if successors.len() <= SHORT_ROW {
                self.mdp.next[start..]
                    .iter()
                    .position(|&n| n as usize == next)
            } else {
                if self.seen.is_empty() {
                    self.seen = vec![0; self.mdp.num_states];
                    self.slot = vec![0; self.mdp.num_states];
                }
                let stamp = self.mdp.rewards.len() + 1;
                if self.seen[next] == stamp {
                    Some(self.slot[next] as usize)
                } else {
                    self.seen[next] = stamp;
                    self.slot[next] = (self.mdp.next.len() - start) as u32;
                    None
                }
            };
            match earlier {
                Some(k) if self.duplicates == Duplicates::Merge => {
                    self.mdp.prob[start + k] += probability;
                }
                Some(_) => {
                    return Err(self.rollback(
                        start,
                        MdpError::DuplicateSuccessor {
                            state,
                            action,
                            next,
                        },
                    ));
                }
                None => {
                    self.mdp.next.push(next as u32);
                    self.mdp.prob.push(probability);
                }
            }
        }
        if (sum - 1.0).abs() > PROBABILITY_TOLERANCE {
            return Err(self.rollback(start, MdpError::ProbabilitySum { state, action, sum }));
        }
        self.mdp.rewards.push(reward);
        self.mdp.offsets.push(self.mdp.next.len());
        Ok(())
    }

    fn rollback(&mut self, start: usize, e: MdpError) -> MdpError {
        if !self.seen.is_empty() {
            for &n in &self.mdp.next[start..] {
                self.seen[n as usize] = 0;
            }
        }
        self.mdp.next.truncate(start);
        self.mdp.prob.truncate(start);
        e
    }

    /// Finish with the given state features (`num_states` rows), or the state index as the only
    /// feature when `None`.
    pub fn finish(mut self, features: Option<Array2<f64>>) -> Result<SparseMdp, MdpError> {
        let pairs = self.mdp.num_states * self.mdp.num_actions;
        if self.mdp.rewards.len() != pairs {
            let (state, action) = self.next_pair();
            return Err(MdpError::Format(format!(
                "only {} of {pairs} state-action pairs given (next missing: state {state}, action {action})",
                self.mdp.rewards.len()
            )));
        }
        let features = match features {
            Some(f) => {
                if f.nrows() != self.mdp.num_states {
                    return Err(MdpError::Length {
                        field: "state_features".into(),
                        found: f.nrows(),
                        expected: self.mdp.num_states,
                    });
                }
                if let Some(((state, index), &value)) =
                    f.indexed_iter().find(|(_, v)| !v.is_finite())
                {
                    return Err(MdpError::BadFeature {
                        state,
                        index,
                        value,
                    });
                }
                f
            }
            None => Array2::from_shape_fn((self.mdp.num_states, 1), |(s, _)| s as f64),
        };
        self.mdp.features = features;
        Ok(self.mdp)
    }
}

impl SparseMdp {
    /// Convert any [`Mdp`] into sparse form, validating everything it returns.
    ///
    /// Successors listed twice for one `(s, a)` are merged ([`Duplicates::Merge`]).
    pub fn from_mdp<M: Mdp + ?Sized>(mdp: &M) -> Result<Self, MdpError> {
        let (ns, na) = (mdp.num_states(), mdp.num_actions());
        let mut builder = SparseMdpBuilder::new(ns, na, mdp.gamma(), Duplicates::Merge)?;
        let mut out = Vec::new();
        for s in 0..ns {
            for a in 0..na {
                out.clear();
                mdp.successors(s, a, &mut out);
                builder.push(mdp.reward(s, a), &out)?;
            }
        }
        let first = mdp.state_features(0);
        let dim = first.len();
        let mut features = Array2::zeros((ns, dim));
        for s in 0..ns {
            let row = if s == 0 {
                first.clone()
            } else {
                mdp.state_features(s)
            };
            if row.len() != dim {
                return Err(MdpError::FeatureLength {
                    state: s,
                    found: row.len(),
                    expected: dim,
                });
            }
            features.row_mut(s).assign(&ndarray::ArrayView1::from(&row));
        }
        builder.finish(Some(features))
    }

    /// The number of states.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// The discount factor.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The number of state-action pairs, `num_states * num_actions`.
    pub fn num_pairs(&self) -> usize {
        self.rewards.len()
    }

    /// The index of pair `(state, action)`: `state * num_actions + action`.
    #[inline]
    pub fn pair(&self, state: usize, action: usize) -> usize {
        state * self.num_actions + action
    }

    /// The total number of stored transitions (successor entries).
    pub fn num_transitions(&self) -> usize {
        self.next.len()
    }

    /// The rewards of every pair, indexed by [`pair`](Self::pair).
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// The successors of `(state, action)` and their probabilities, in the order given.
    #[inline]
    pub fn row(&self, state: usize, action: usize) -> (&[u32], &[f64]) {
        self.pair_row(self.pair(state, action))
    }

    /// The successors of pair `pair` and their probabilities.
    #[inline]
    pub fn pair_row(&self, pair: usize) -> (&[u32], &[f64]) {
        let (lo, hi) = (self.offsets[pair], self.offsets[pair + 1]);
        (&self.next[lo..hi], &self.prob[lo..hi])
    }

    /// `sum_{s'} P(s' | pair) v(s')`.
    #[inline]
    pub fn expect(&self, pair: usize, v: &[f64]) -> f64 {
        let (next, prob) = self.pair_row(pair);
        next.iter()
            .zip(prob)
            .map(|(&n, &p)| p * v[n as usize])
            .sum()
    }

    /// The state features, one row per state.
    pub fn features(&self) -> &Array2<f64> {
        &self.features
    }

    /// The length of a state's feature vector.
    pub fn feature_dim(&self) -> usize {
        self.features.ncols()
    }

    /// The same dynamics and features with another reward (`num_pairs` values, by pair).
    pub fn with_rewards(&self, rewards: Vec<f64>) -> Result<SparseMdp, MdpError> {
        if rewards.len() != self.num_pairs() {
            return Err(MdpError::Length {
                field: "rewards".into(),
                found: rewards.len(),
                expected: self.num_pairs(),
            });
        }
        if let Some((p, &value)) = rewards.iter().enumerate().find(|(_, r)| !r.is_finite()) {
            return Err(MdpError::BadReward {
                state: p / self.num_actions,
                action: p % self.num_actions,
                value,
            });
        }
        Ok(SparseMdp {
            rewards,
            ..self.clone()
        })
    }

    /// The same MDP with another discount factor.
    pub fn with_gamma(&self, gamma: f64) -> Result<SparseMdp, MdpError> {
        if !(gamma.is_finite() && (0.0..1.0).contains(&gamma)) {
            return Err(MdpError::Gamma(gamma));
        }
        Ok(SparseMdp {
            gamma,
            ..self.clone()
        })
    }

    /// `Ok(())` if `state` is a state of this MDP.
    pub fn check_state(&self, state: usize) -> Result<(), MdpError> {
        if state < self.num_states {
            Ok(())
        } else {
            Err(MdpError::Index {
                what: "state",
                index: state,
                count: self.num_states,
            })
        }
    }

    /// `Ok(())` if `action` is an action of this MDP.
    pub fn check_action(&self, action: usize) -> Result<(), MdpError> {
        if action < self.num_actions {
            Ok(())
        } else {
            Err(MdpError::Index {
                what: "action",
                index: action,
                count: self.num_actions,
            })
        }
    }
}

impl Mdp for SparseMdp {
    fn num_states(&self) -> usize {
        self.num_states
    }
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    fn gamma(&self) -> f64 {
        self.gamma
    }
    fn reward(&self, state: usize, action: usize) -> f64 {
        self.rewards[self.pair(state, action)]
    }
    fn successors(&self, state: usize, action: usize, out: &mut Vec<(usize, f64)>) {
        let (next, prob) = self.row(state, action);
        out.extend(next.iter().zip(prob).map(|(&n, &p)| (n as usize, p)));
    }
    fn state_features(&self, state: usize) -> Vec<f64> {
        self.features.row(state).to_vec()
    }
    fn sample_next(&self, state: usize, action: usize, rng: &mut dyn rand::RngCore) -> usize {
        let (next, prob) = self.row(state, action);
        let u: f64 = rand::Rng::random(rng);
        let mut acc = 0.0;
        for (&n, &p) in next.iter().zip(prob) {
            acc += p;
            if u < acc {
                return n as usize;
            }
        }
        // Rounding left the sum just below 1: the last successor with positive mass.
        let k = prob
            .iter()
            .rposition(|&p| p > 0.0)
            .unwrap_or(prob.len() - 1);
        next[k] as usize
    }
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    /// A two-state loop: 0 -> 1 -> 0 under either action, reward 1 in state 0.
    struct Loop;
    impl Mdp for Loop {
        fn num_states(&self) -> usize {
            2
        }
        fn num_actions(&self) -> usize {
            2
        }
        fn gamma(&self) -> f64 {
            0.5
        }
        fn reward(&self, s: usize, _a: usize) -> f64 {
            if s == 0 { 1.0 } else { 0.0 }
        }
        fn successors(&self, s: usize, a: usize, out: &mut Vec<(usize, f64)>) {
            if a == 0 {
                out.push((1 - s, 1.0));
            } else {
                // the same successor twice: merged by from_mdp
                out.push((1 - s, 0.25));
                out.push((1 - s, 0.75));
            }
        }
    }

    #[test]
    fn from_mdp_merges_duplicates_and_keeps_rows() {
        let m = SparseMdp::from_mdp(&Loop).unwrap();
        assert_eq!(m.num_pairs(), 4);
        assert_eq!(m.num_transitions(), 4);
        assert_eq!(m.row(0, 1), (&[1u32][..], &[1.0][..]));
        assert_eq!(m.rewards(), &[1.0, 1.0, 0.0, 0.0]);
        assert_eq!(m.features().row(1).to_vec(), vec![1.0]);
        assert_eq!(m.expect(m.pair(1, 0), &[3.0, 5.0]), 3.0);
    }

    #[test]
    fn builder_rejects_and_names_the_pair() {
        let mut b = SparseMdpBuilder::new(2, 1, 0.9, Duplicates::Reject).unwrap();
        b.push(0.0, &[(0, 1.0)]).unwrap();
        let e = b.push(0.0, &[(1, 0.5), (1, 0.5)]).unwrap_err();
        assert_eq!(
            e,
            MdpError::DuplicateSuccessor {
                state: 1,
                action: 0,
                next: 1
            }
        );
        let e = b.push(0.0, &[(1, 0.5), (0, 0.4)]).unwrap_err();
        assert!(matches!(
            e,
            MdpError::ProbabilitySum {
                state: 1,
                action: 0,
                ..
            }
        ));
        let e = b.push(f64::NAN, &[(1, 1.0)]).unwrap_err();
        assert!(matches!(
            e,
            MdpError::BadReward {
                state: 1,
                action: 0,
                ..
            }
        ));
        let e = b.push(0.0, &[(2, 1.0)]).unwrap_err();
        assert!(matches!(
            e,
            MdpError::SuccessorOutOfRange {
                state: 1,
                next: 2,
                ..
            }
        ));
        let e = b.push(0.0, &[(0, -0.5), (1, 1.5)]).unwrap_err();
        assert!(matches!(
            e,
            MdpError::BadProbability {
                state: 1,
                next: 0,
                ..
            }
        ));
        // failures left nothing behind: the pair can still be pushed correctly
        b.push(0.0, &[(0, 1.0)]).unwrap();
        let m = b.finish(None).unwrap();
        assert_eq!(m.num_transitions(), 2);
    }

    #[test]
    fn long_rows_find_duplicates_too() {
        // Rows longer than SHORT_ROW use the `seen` table: same rules as short rows.
        let n = 40;
        let uniform: Vec<(usize, f64)> = (0..n).map(|s| (s, 1.0 / n as f64)).collect();
        let mut dup = uniform.clone();
        dup[30] = (7, dup[30].1); // state 7 twice, state 30 missing
        let mut b = SparseMdpBuilder::new(n, 2, 0.9, Duplicates::Reject).unwrap();
        b.push(0.0, &uniform).unwrap();
        assert_eq!(
            b.push(0.0, &dup).unwrap_err(),
            MdpError::DuplicateSuccessor {
                state: 0,
                action: 1,
                next: 7
            }
        );
        // the failed push left no stale marks: the same row is accepted without the duplicate
        b.push(0.0, &uniform).unwrap();
        assert_eq!(b.next_pair(), (1, 0));

        let mut b = SparseMdpBuilder::new(n, 1, 0.9, Duplicates::Merge).unwrap();
        b.push(0.0, &dup).unwrap();
        for _ in 1..n {
            b.push(0.0, &uniform).unwrap();
        }
        let m = b.finish(None).unwrap();
        let (next, prob) = m.row(0, 0);
        assert_eq!(next.len(), n - 1);
        assert_eq!(next[7], 7);
        assert_eq!(prob[7], 2.0 / n as f64);
        assert!(!next.contains(&30));
        assert_eq!(m.row(1, 0).0.len(), n);
    }

    #[test]
    fn builder_rejects_bad_sizes_and_gamma() {
        assert!(SparseMdpBuilder::new(0, 1, 0.9, Duplicates::Reject).is_err());
        assert!(SparseMdpBuilder::new(1, 0, 0.9, Duplicates::Reject).is_err());
        assert_eq!(
            SparseMdpBuilder::new(1, 1, 1.0, Duplicates::Reject).unwrap_err(),
            MdpError::Gamma(1.0)
        );
        let b = SparseMdpBuilder::new(2, 1, 0.9, Duplicates::Reject).unwrap();
        assert!(matches!(b.finish(None), Err(MdpError::Format(_))));
    }

    #[test]
    fn sampling_follows_the_probabilities() {
        use crate::rng::seeded;
        let mut b = SparseMdpBuilder::new(3, 1, 0.9, Duplicates::Reject).unwrap();
        b.push(0.0, &[(1, 0.25), (2, 0.75)]).unwrap();
        b.push(0.0, &[(1, 1.0)]).unwrap();
        b.push(0.0, &[(2, 1.0)]).unwrap();
        let m = b.finish(None).unwrap();
        let mut rng = seeded(3);
        let n = 20_000;
        let twos = (0..n)
            .filter(|_| m.sample_next(0, 0, &mut rng) == 2)
            .count();
        let frac = twos as f64 / n as f64;
        // binomial std = sqrt(0.75 * 0.25 / 20000) ~ 0.003
        assert_abs_diff_eq!(frac, 0.75, epsilon = 0.015);
    }
}
