//! Random unstructured MDPs: the classic Garnet, for tests and benchmarks.
//!
//! [`random_sparse`] draws a "Garnet" in its original, unstructured form (Archibald et al.,
//! 1995; Bhatnagar et al., 2009): every `(s, a)` gets `branching` **distinct** successors drawn
//! uniformly among all states, with random probabilities, and a reward uniform in `[0, 1)`. It
//! has no topology and no sparse reward: it is a solver workload, not the paper's benchmark.
//! The structured Garnets of the paper (section 5.2, `garnet.md`) are built in `rcal::env`.
//!
//! ## References
//! - T. W. Archibald, K. I. M. McKinnon, L. C. Thomas. On the generation of Markov decision
//!   processes. *Journal of the Operational Research Society* 46, 1995.
//! - S. Bhatnagar, R. S. Sutton, M. Ghavamzadeh, M. Lee. Natural actor-critic algorithms.
//!   *Automatica* 45(11), 2009.

use rand::Rng;

use super::{Duplicates, MdpError, SparseMdp, SparseMdpBuilder};
use crate::rng;

/// A classic (unstructured) Garnet: `num_states` states, `num_actions` actions, `branching`
/// distinct successors per `(s, a)`, discount `gamma`, drawn from `seed`.
///
/// For each state `s` and action `a` in order, from one ChaCha stream (`rng::seeded(seed)`):
/// 1. the successors: `branching` distinct states uniformly without replacement (Floyd's
///    algorithm), listed in increasing order;
/// 2. the probabilities: `branching - 1` cut points uniform in `[0, 1)`, sorted; the gaps between
///    0, the cut points and 1 are the probabilities of the successors in order;
/// 3. the reward `R(s, a)`, uniform in `[0, 1)`.
///
/// State features are the default (the state index). A pure function of its arguments.
///
/// Errors when a size is zero, `branching > num_states`, or `gamma` is outside `[0, 1)`.
pub fn random_sparse(
    num_states: usize,
    num_actions: usize,
    branching: usize,
    gamma: f64,
    seed: u64,
) -> Result<SparseMdp, MdpError> {
    let mut builder = SparseMdpBuilder::new(num_states, num_actions, gamma, Duplicates::Reject)?;
    if branching == 0 || branching > num_states {
        return Err(MdpError::Size {
            field: "branching".into(),
            value: branching,
            reason: format!("must be between 1 and num_states = {num_states}"),
        });
    }
    builder.reserve((num_states * num_actions).saturating_mul(branching));
    let mut rng = rng::seeded(seed);
    // mark[s] == pair + 1 when s is already a successor of the current pair.
    let mut mark = vec![0usize; num_states];
    let mut chosen = Vec::with_capacity(branching);
    let mut cuts = Vec::with_capacity(branching);
    let mut row = Vec::with_capacity(branching);
    for pair in 0..num_states * num_actions {
        let stamp = pair + 1;
        chosen.clear();
        for j in num_states - branching..num_states {
            let t = rng.random_range(0..=j);
            let pick = if mark[t] == stamp { j } else { t };
            mark[pick] = stamp;
            chosen.push(pick);
        }
        chosen.sort_unstable();
        cuts.clear();
        cuts.extend((1..branching).map(|_| rng.random::<f64>()));
        cuts.sort_unstable_by(f64::total_cmp);
        cuts.push(1.0);
        row.clear();
        let mut previous = 0.0;
        for (&s, &c) in chosen.iter().zip(&cuts) {
            row.push((s, c - previous));
            previous = c;
        }
        builder.push(rng.random::<f64>(), &row)?;
    }
    builder.finish(None)
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    #[test]
    fn garnet_has_distinct_successors_and_valid_rows() {
        let m = random_sparse(50, 3, 7, 0.9, 11).unwrap();
        assert_eq!(m.num_transitions(), 50 * 3 * 7);
        for p in 0..m.num_pairs() {
            let (next, prob) = m.pair_row(p);
            assert!(next.windows(2).all(|w| w[0] < w[1]), "sorted, distinct");
            assert!(prob.iter().all(|&x| x >= 0.0));
            assert_abs_diff_eq!(prob.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
        }
        assert!(m.rewards().iter().all(|&r| (0.0..1.0).contains(&r)));
        assert_eq!(m, random_sparse(50, 3, 7, 0.9, 11).unwrap());
        assert_ne!(m, random_sparse(50, 3, 7, 0.9, 12).unwrap());
    }

    #[test]
    fn full_branching_lists_every_state() {
        // branching = num_states: Floyd's algorithm must pick each state exactly once.
        let m = random_sparse(6, 2, 6, 0.5, 3).unwrap();
        for p in 0..m.num_pairs() {
            assert_eq!(m.pair_row(p).0, &[0, 1, 2, 3, 4, 5]);
        }
    }

    #[test]
    fn successors_are_uniform() {
        // 4000 pairs x 2 successors of 10 states: each state is picked with probability 2/10,
        // 800 times in expectation, std sqrt(4000 * 0.2 * 0.8) ~ 25.
        let m = random_sparse(10, 400, 2, 0.5, 5).unwrap();
        let mut counts = [0usize; 10];
        for p in 0..m.num_pairs() {
            for &n in m.pair_row(p).0 {
                counts[n as usize] += 1;
            }
        }
        assert!(counts.iter().all(|&c| c.abs_diff(800) < 125), "{counts:?}");
    }

    #[test]
    fn bad_arguments_are_rejected() {
        assert!(matches!(
            random_sparse(5, 2, 6, 0.9, 0),
            Err(MdpError::Size { .. })
        ));
        assert!(random_sparse(5, 2, 0, 0.9, 0).is_err());
        assert!(random_sparse(0, 2, 1, 0.9, 0).is_err());
        assert_eq!(
            random_sparse(5, 2, 1, 1.0, 0).unwrap_err(),
            MdpError::Gamma(1.0)
        );
    }
}
