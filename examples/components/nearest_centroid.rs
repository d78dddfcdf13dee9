//! The weighted nearest-centroid weak learner of `examples/custom_learner.rs` (shared with
//! `tests/registry.rs`, which includes this file).
//!
//! For each action `a`, the learner keeps the weighted centroid of the state features of the
//! rows labelled `+1` and of those labelled `-1`; `k(x, a)` is the label of the nearer centroid
//! (`-1` on a tie or when action `a` had no rows). It is a classifier in the sense of
//! [`Rows`]: it fits the signs of the targets, weighted. Its one option, `p`, is the exponent of
//! the distance.

use rcal::learners::{LearnerError, Rows, WeakLearner, WeakModel};
use serde::{Deserialize, Serialize};

/// Nearest weighted centroid, per action, by the Minkowski distance of exponent `p`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NearestCentroid {
    /// The exponent `p >= 1` of the distance `(sum_k |x_k - c_k|^p)^(1/p)`. Default 2
    /// (Euclidean).
    pub p: f64,
}

impl Default for NearestCentroid {
    fn default() -> Self {
        NearestCentroid { p: 2.0 }
    }
}

/// One centroid per (action, label): `centroids[a][0]` for `-1`, `[1]` for `+1`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NearestCentroidModel {
    p: f64,
    centroids: Vec<[Option<Vec<f64>>; 2]>,
}

/// `sum_k |x_k - c_k|^p`, which orders the centroids as the distance does.
fn distance_p(x: &[f64], c: &[f64], p: f64) -> f64 {
    if p == 2.0 {
        x.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum()
    } else {
        x.iter().zip(c).map(|(a, b)| (a - b).abs().powf(p)).sum()
    }
}

#[typetag::serde(name = "nearest_centroid")]
impl WeakModel for NearestCentroidModel {
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        match self.centroids.get(action) {
            Some([Some(neg), Some(pos)])
                if distance_p(features, pos, self.p) < distance_p(features, neg, self.p) =>
            {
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
        if !(self.p >= 1.0 && self.p.is_finite()) {
            let why = "must be a finite number >= 1";
            return Err(rcal::params::ParamError::new("p", self.p, why).into());
        }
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
        Ok(NearestCentroidModel {
            p: self.p,
            centroids,
        })
    }
}
