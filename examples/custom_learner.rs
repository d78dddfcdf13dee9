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
//! Run with `cargo run --release --example custom_learner`.

use ndarray::array;
use rcal::learners::{LearnerError, Rows, WeakLearner, WeakModel};
use serde::{Deserialize, Serialize};

// ---------------------------------------------------------------------------------------------
// 1. The learner and its model.

/// Nearest weighted centroid, per action.
#[derive(Debug, Clone, Copy, Default)]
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

    fn fit(&self, rows: &Rows<'_>, _rng: &mut dyn rand::RngCore) -> Result<NearestCentroidModel, LearnerError> {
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
// 2. Use it.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Six rows of a two-feature, two-action problem: action 0 is good on the left (x0 small),
    // action 1 on the right.
    let features = array![
        [0.0, 1.0],
        [1.0, 0.0],
        [4.0, 1.0],
        [5.0, 0.0],
        [0.0, 0.0],
        [5.0, 1.0]
    ];
    let actions = [0, 0, 0, 1, 1, 1];
    let targets = [1.0, 1.0, -1.0, 1.0, -1.0, 1.0];
    let weights = [1.0, 1.0, 2.0, 1.0, 1.0, 0.5];
    let rows = Rows {
        features: features.view(),
        actions: &actions,
        num_actions: 2,
        targets: &targets,
        weights: &weights,
    };

    let model = NearestCentroid.fit(&rows, &mut rcal::rng::seeded(0))?;
    println!("k(x, a) of the fitted nearest-centroid learner:");
    for x in [[0.5, 0.5], [2.4, 0.5], [4.5, 0.5]] {
        let k: Vec<f64> = (0..2).map(|a| model.predict(&x, a)).collect();
        println!("  x = {x:?}: k(x, 0) = {:+}, k(x, 1) = {:+}", k[0], k[1]);
    }

    // Saved and loaded through the trait object, as a saved ensemble stores it.
    let boxed: Box<dyn WeakModel> = Box::new(model);
    let json = serde_json::to_string(&boxed)?;
    println!("saved: {json}");
    let loaded: Box<dyn WeakModel> = serde_json::from_str(&json)?;
    assert_eq!(
        loaded.predict(&[4.5, 0.5], 1),
        boxed.predict(&[4.5, 0.5], 1)
    );

    // 3. Boosting it: the booster is generic over `WeakLearner`, so `NearestCentroid` plugs in
    //    wherever `ClassificationTree` does. RCAL (lambda 0.1, 30 rounds) on the Highway with 5
    //    expert trajectories of length 50, scored by the paper's criterion T (0 is the expert).
    let mdp = rcal::env::Highway::new(0.99)?.sparse();
    let task = rcal::algorithms::Task::new(&mdp);
    let evaluator = rcal::evaluation::Evaluator::new(&mdp)?;
    let expert = rcal::policy::DeterministicPolicy::new(evaluator.expert().policy.clone(), 5)?;
    let mut rng = rcal::rng::seeded(3);
    let demos = rcal::data::Demonstrations::new(
        rcal::data::sample_trajectories(&mdp, &expert, 5, 50, 0, &mut rng),
        vec![],
    )?;
    for (name, ensemble) in [
        (
            "nearest centroid",
            rcal::boosting::Booster::new(NearestCentroid).fit(&task, &demos, &mut rcal::rng::seeded(0))?,
        ),
        (
            "classification tree",
            rcal::boosting::Booster::new(rcal::learners::ClassificationTree::default())
                .fit(&task, &demos, &mut rcal::rng::seeded(0))?,
        ),
    ] {
        let model = rcal::algorithms::FittedModel::new(
            "rcal",
            serde_json::json!({"learner": name}),
            &task,
            Box::new(ensemble),
        );
        let t = evaluator.criterion(model.policy(&task)?.actions())?;
        println!("RCAL boosting the {name}: T = {t:.3}");
    }
    Ok(())
}
