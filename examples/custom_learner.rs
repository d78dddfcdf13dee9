//! A new weak learner, defined outside the crate: a weighted nearest-centroid classifier.
//!
//! For each action `a`, the learner keeps the weighted centroid of the state features of the
//! rows labelled `+1` and of those labelled `-1`; `k(x, a)` is the label of the nearer centroid
//! (`-1` on a tie or when action `a` had no rows). It is a classifier in the sense of
//! [`Rows`]: it fits the signs of the targets, weighted.
//!
//! Everything a weak learner needs is here: the learner (`WeakLearner`), its fitted model
//! (`WeakModel`, serialisable under its own typetag name so saved ensembles can hold it), and
//! the input checks (`Rows::validate`).
//!
//! Registered under the name `nearest-centroid`, it goes through every door the built-ins use:
//! this example is the full `rcal` command with it inside (`fit`, `evaluate`, `experiment`,
//! sweeps), e.g.
//!
//! `cargo run --release --example custom_learner -- experiment highway --set learner=nearest-centroid --he 20,50`

use std::process::ExitCode;

use rcal::learners::{LearnerError, Rows, WeakLearner, WeakModel};
use rcal::registry::Registry;
use serde::{Deserialize, Serialize};

// ---------------------------------------------------------------------------------------------
// 1. The learner and its model.

/// Nearest weighted centroid, per action (no options: a unit struct).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct NearestCentroid;

/// One centroid per (action, label): `centroids[a][0]` for `-1`, `[1]` for `+1`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NearestCentroidModel {
    centroids: Vec<[Option<Vec<f64>>; 2]>,
}

fn distance2(x: &[f64], c: &[f64]) -> f64 {
    x.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum()
}

#[typetag::serde(name = "nearest_centroid")]
impl WeakModel for NearestCentroidModel {
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        match self.centroids.get(action) {
            Some([Some(neg), Some(pos)]) if distance2(features, pos) < distance2(features, neg) => {
                1.0
            }
            Some([None, Some(_)]) => 1.0,
            _ => -1.0,
        }
    }

    fn check(&self, num_actions: usize, _feature_dim: usize) -> Result<(), String> {
        (self.centroids.len() == num_actions)
            .then_some(())
            .ok_or_else(|| format!("fitted on {} actions", self.centroids.len()))
    }
}

impl WeakLearner for NearestCentroid {
    type Model = NearestCentroidModel;

    fn is_classifier(&self) -> bool {
        true
    }

    fn fit(
        &self,
        rows: &Rows<'_>,
        _rng: &mut dyn rand::RngCore,
    ) -> Result<NearestCentroidModel, LearnerError> {
        rows.validate()?; // lengths, NaN, negative weights, actions in range, something to fit
        let d = rows.features.ncols();
        // Weighted sums of features and weights per (action, label).
        let mut sums = vec![[(vec![0.0; d], 0.0), (vec![0.0; d], 0.0)]; rows.num_actions];
        for i in 0..rows.len() {
            let (t, w) = (rows.targets[i], rows.weights[i]);
            if t == 0.0 || w == 0.0 {
                continue; // no information
            }
            let (sum, weight) = &mut sums[rows.actions[i]][usize::from(t > 0.0)];
            for (s, x) in sum.iter_mut().zip(rows.features.row(i)) {
                *s += w * x;
            }
            *weight += w;
        }
        let centroid = |(sum, weight): (Vec<f64>, f64)| {
            (weight > 0.0).then(|| sum.iter().map(|s| s / weight).collect())
        };
        let centroids = sums
            .into_iter()
            .map(|[neg, pos]| [centroid(neg), centroid(pos)])
            .collect();
        Ok(NearestCentroidModel { centroids })
    }
}

// ---------------------------------------------------------------------------------------------
// 2. The full `rcal` command with it inside.

/// `rcal` with `nearest-centroid` among the weak learners, e.g.
/// `cargo run --release --example custom_learner -- experiment highway --set learner=nearest-centroid --he 20,50`.
fn main() -> ExitCode {
    let mut registry = Registry::builtin();
    registry.learner::<NearestCentroid>("nearest-centroid");
    rcal::cli::main(registry)
}
