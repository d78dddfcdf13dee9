//! A random LSTDQ problem with Gaussian features, and its matrix from the definition, for the
//! solvers' tests.

use faer::Mat;
use ndarray::Array2;
use rand::Rng;

use super::Sample;
use super::lstdq::System;
use crate::baselines::features::{Dictionary, GaussianPairs};
use crate::rng::seeded;

/// The problem's number of actions.
pub(super) const NUM_ACTIONS: usize = 3;

/// 300 states on a 2-d grid of spacing 0.5 (so that many centres are within the kernel's
/// reach), Gaussian features on 60 centres per action, and 700 random samples.
pub(super) fn problem(seed: u64) -> (Array2<f64>, GaussianPairs, Vec<Sample>) {
    problem_reaching(seed, 300)
}

/// [`problem`] with the next states drawn among the first `reach` states only (fewer distinct
/// next states than features when `reach` is small).
pub(super) fn problem_reaching(
    seed: u64,
    reach: usize,
) -> (Array2<f64>, GaussianPairs, Vec<Sample>) {
    let mut rng = seeded(seed);
    let x = Array2::from_shape_fn((300, 2), |(s, i)| {
        0.5 * if i == 0 {
            (s % 20) as f64
        } else {
            (s / 20) as f64
        }
    });
    let mut d = Dictionary::new(2, NUM_ACTIONS, 1e-12).unwrap();
    for a in 0..NUM_ACTIONS {
        for _ in 0..60 {
            let s = rng.random_range(0..300);
            d.push(a, &x.row(s).to_vec()).unwrap();
        }
    }
    let samples = (0..700)
        .map(|_| Sample {
            state: rng.random_range(0..300),
            action: rng.random_range(0..NUM_ACTIONS),
            next_state: rng.random_range(0..reach),
            reward: rng.random_range(-1.0..1.0),
        })
        .collect();
    (x, GaussianPairs { dictionary: d }, samples)
}

/// The first centre of action 0 given twice: with `ridge = 0`, two equal columns in the first
/// block of `Phi^T Phi`.
pub(super) fn duplicate_first_centre(phi: &mut GaussianPairs) {
    let c0 = phi.dictionary.centre(0).0.to_vec();
    phi.dictionary.push(0, &c0).unwrap();
}

/// A random greedy action per next state, then `steps` policies each changing the action of
/// about 5% of the next states; every policy is given per sample.
pub(super) fn policies(sys: &System, steps: usize, seed: u64) -> Vec<Vec<usize>> {
    let mut rng = seeded(seed);
    let mut greedy: Vec<usize> = (0..sys.num_slots)
        .map(|_| rng.random_range(0..NUM_ACTIONS))
        .collect();
    let mut out = Vec::new();
    for _ in 0..=steps {
        out.push(sys.slots.iter().map(|&k| greedy[k]).collect());
        for g in &mut greedy {
            if rng.random_bool(0.05) {
                *g = (*g + rng.random_range(1..NUM_ACTIONS)) % NUM_ACTIONS;
            }
        }
    }
    out
}

/// `M = ridge I + sum_j phi_j (phi_j - gamma phi'_j)^T`, dense, from its definition.
pub(super) fn dense_m(sys: &System, policy: &[usize], ridge: f64, gamma: f64) -> Mat<f64> {
    let mut a = Mat::<f64>::zeros(sys.m, sys.m);
    for (j, phi) in sys.phi.iter().enumerate() {
        let next = &sys.next[sys.slots[j] * NUM_ACTIONS + policy[j]];
        for &(p, vp) in phi {
            for &(q, vq) in phi {
                a[(p, q)] += vp * vq;
            }
            for &(q, vq) in next {
                a[(p, q)] -= gamma * vp * vq;
            }
        }
    }
    for i in 0..sys.m {
        a[(i, i)] += ridge;
    }
    a
}
