//! Demonstrations: transitions, trajectories, and the datasets `D_E` and `D_P`.
//!
//! A [`Transition`] is one step `(s, a, s')` with its trajectory and step number. An apprentice
//! learns from [`Demonstrations`]: the expert transitions `D_E` and extra, non-expert transitions;
//! the dynamics dataset is `D_P = D_E + extra` (the paper requires `D_E` inside `D_P`; with no
//! extra transitions, `D_P = D_E`).

mod demos;

pub use demos::{parse_demos, read_demos, to_jsonl, write_demos, write_transition};

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use crate::mdp::Mdp;
use crate::policy::Policy;

/// One sampled step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Transition {
    /// The trajectory it belongs to.
    pub trajectory: usize,
    /// Its position in the trajectory, from 0.
    pub step: usize,
    /// The state `s`.
    pub state: usize,
    /// The action `a`.
    pub action: usize,
    /// The next state `s'`.
    pub next_state: usize,
}

/// An invalid dataset or demonstration file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DataError {
    /// A demonstration file that cannot be read or written.
    #[error(transparent)]
    Io(#[from] crate::base::IoError),
    /// A dataset that must not be empty is.
    #[error("{0} is empty")]
    Empty(String),
    /// A transition refers to a state or action that does not exist.
    #[error("{location}: {field} {value} is out of range (there are {count})")]
    OutOfRange {
        /// Where: `"transition 3"`, `"line 4"`.
        location: String,
        /// `"state"`, `"action"` or `"next_state"`.
        field: &'static str,
        /// The index found.
        value: usize,
        /// How many there are.
        count: usize,
    },
    /// A problem found in a file, with the file's name.
    #[error("{path}: {source}")]
    InFile {
        /// The file.
        path: String,
        /// The problem.
        source: Box<DataError>,
    },
    /// A line of a demonstration file that does not parse.
    #[error("line {line}: {message}")]
    Parse {
        /// The 1-based line number.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
}

/// Sample `count` trajectories of `length` steps under `policy`, each from a uniformly drawn
/// start state, numbering them from `first_id`.
///
/// Draw order (part of the reproducibility contract): for each trajectory, the start state, then
/// for each step the action, then the next state.
pub fn sample_trajectories<M: Mdp + ?Sized, P: Policy + ?Sized>(
    mdp: &M,
    policy: &P,
    count: usize,
    length: usize,
    first_id: usize,
    rng: &mut dyn RngCore,
) -> Vec<Transition> {
    // The callers check `count x length` against `limits::MAX_TRANSITIONS`; the capacity is
    // capped so that an unchecked call can never overflow it.
    let capacity = count
        .saturating_mul(length)
        .min(crate::limits::MAX_TRANSITIONS);
    let mut out = Vec::with_capacity(capacity);
    let _ = sample_trajectories_with(mdp, policy, count, length, first_id, rng, &mut |t| {
        out.push(t);
        Ok::<(), std::convert::Infallible>(())
    });
    out
}

/// [`sample_trajectories`] one transition at a time, handed to `sink` as it is drawn (the same
/// draws in the same order), so long streams are never held in memory; stops at the sink's first
/// error.
pub fn sample_trajectories_with<M: Mdp + ?Sized, P: Policy + ?Sized, E>(
    mdp: &M,
    policy: &P,
    count: usize,
    length: usize,
    first_id: usize,
    rng: &mut dyn RngCore,
    sink: &mut dyn FnMut(Transition) -> Result<(), E>,
) -> Result<(), E> {
    for k in 0..count {
        let mut state = rng.random_range(0..mdp.num_states());
        for step in 0..length {
            let action = policy.act(state, rng);
            let next_state = mdp.sample_next(state, action, rng);
            sink(Transition {
                trajectory: first_id.saturating_add(k),
                step,
                state,
                action,
                next_state,
            })?;
            state = next_state;
        }
    }
    Ok(())
}

/// What an apprentice learns from: the expert transitions `D_E` and extra transitions, with
/// `D_P = D_E + extra`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Demonstrations {
    expert: Vec<Transition>,
    extra: Vec<Transition>,
}

impl Demonstrations {
    /// Demonstrations from the expert's transitions and extra (non-expert) ones.
    ///
    /// Errors when `expert` is empty. Trajectory ids of `extra` should not collide with the
    /// expert's (algorithms that follow trajectories, like relative-entropy IRL, group by id
    /// within each part).
    pub fn new(expert: Vec<Transition>, extra: Vec<Transition>) -> Result<Self, DataError> {
        if expert.is_empty() {
            return Err(DataError::Empty("the expert dataset D_E".into()));
        }
        Ok(Demonstrations { expert, extra })
    }

    /// `D_E`.
    pub fn expert(&self) -> &[Transition] {
        &self.expert
    }

    /// The non-expert part of `D_P`.
    pub fn extra(&self) -> &[Transition] {
        &self.extra
    }

    /// `D_P = D_E + extra`, expert transitions first.
    pub fn dynamics(&self) -> impl Iterator<Item = &Transition> + Clone {
        self.expert.iter().chain(self.extra.iter())
    }

    /// `|D_P|`.
    pub fn num_dynamics(&self) -> usize {
        self.expert.len() + self.extra.len()
    }

    /// `Ok(())` when every state and action exists in an MDP of these sizes.
    pub fn validate(&self, num_states: usize, num_actions: usize) -> Result<(), DataError> {
        for (i, t) in self.dynamics().enumerate() {
            check_transition(t, num_states, num_actions, || format!("transition {i}"))?;
        }
        Ok(())
    }
}

/// `Ok(())` when `t`'s states and action exist; `location` names it in the error.
pub fn check_transition(
    t: &Transition,
    num_states: usize,
    num_actions: usize,
    location: impl Fn() -> String,
) -> Result<(), DataError> {
    for (field, value, count) in [
        ("state", t.state, num_states),
        ("action", t.action, num_actions),
        ("next_state", t.next_state, num_states),
    ] {
        if value >= count {
            return Err(DataError::OutOfRange {
                location: location(),
                field,
                value,
                count,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::{Duplicates, SparseMdp};
    use crate::policy::DeterministicPolicy;
    use crate::rng::seeded;

    fn chain() -> SparseMdp {
        // 0 -> 1 -> 2 -> 0 under action 0; action 1 stays.
        let mut b = crate::mdp::SparseMdpBuilder::new(3, 2, 0.9, Duplicates::Reject).unwrap();
        for s in 0..3 {
            b.push(0.0, &[((s + 1) % 3, 1.0)]).unwrap();
            b.push(0.0, &[(s, 1.0)]).unwrap();
        }
        b.finish(None).unwrap()
    }

    #[test]
    fn trajectories_follow_policy_and_dynamics() {
        let m = chain();
        let pi = DeterministicPolicy::new(vec![0, 0, 0], 2).unwrap();
        let d = sample_trajectories(&m, &pi, 4, 5, 10, &mut seeded(1));
        assert_eq!(d.len(), 20);
        for w in d.windows(2) {
            if w[0].trajectory == w[1].trajectory {
                assert_eq!(w[0].next_state, w[1].state);
                assert_eq!(w[0].step + 1, w[1].step);
            }
        }
        assert!(
            d.iter()
                .all(|t| t.next_state == (t.state + 1) % 3 && t.action == 0)
        );
        assert_eq!(d[0].trajectory, 10);
        assert_eq!(d[19].trajectory, 13);
        assert_eq!(d, sample_trajectories(&m, &pi, 4, 5, 10, &mut seeded(1)));
    }

    #[test]
    fn demonstrations_are_checked() {
        let t = Transition {
            trajectory: 0,
            step: 0,
            state: 1,
            action: 2,
            next_state: 0,
        };
        assert!(Demonstrations::new(vec![], vec![t]).is_err());
        let d = Demonstrations::new(vec![t], vec![]).unwrap();
        let e = d.validate(3, 2).unwrap_err();
        assert_eq!(
            e.to_string(),
            "transition 0: action 2 is out of range (there are 2)"
        );
        assert!(d.validate(3, 3).is_ok());
        assert_eq!(d.num_dynamics(), 1);
    }
}
