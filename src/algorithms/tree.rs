//! The plain classification-tree baseline: one multi-class CART tree of the expert's actions.
//!
//! Fits [`MultiClassTree`] on `D_E` (inputs: the state's features; label: the expert's action;
//! one row per transition, so its count-based stopping rules count repeated visits as the
//! booster's literal `D_C` does), ignoring `D_P`'s extra transitions; the learned policy is the leaf's majority action (ties to
//! the lowest action). The paper's "standard classification tree" on the Garnets.
//!
//! ## References
//! - L. Breiman, J. H. Friedman, R. A. Olshen, C. J. Stone. *Classification and Regression
//!   Trees*. Wadsworth, 1984.
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. Section 5.

use ndarray::Array2;
use rand::RngCore;
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::Value;

use crate::data::Demonstrations;
use crate::error::Result;
use crate::learners::{MultiClassTree, TreeParams};
use crate::mdp::Task;
use crate::model::{Apprentice, FittedModel, parse_params};
use crate::params::{ParamError, ParamGuard};

/// The parameters of [`TreeClassifier`]: the shared tree options ([`TreeParams`], but for
/// `action_encoding`: the baseline has no action input) and `merge_points`.
///
/// | name | default | meaning |
/// |---|---|---|
/// | `max_depth` | `null`: no cap | the maximum depth, `>= 1` |
/// | `min_samples_split` | 10 | the fewest rows (by count) of a node that splits, `>= 2` |
/// | `min_samples_leaf` | 1 | the fewest rows of a leaf, `>= 1` |
/// | `min_weight_fraction_leaf` | 0 | the smallest fraction of the total weight a leaf holds, in `[0, 0.5]` |
/// | `criterion` | `"gini"` | `"gini"` or `"entropy"` |
/// | `merge_points` | `false` | `false`: one row per transition of `D_E` (repeated visits counted, as the booster's `D_C` counts them); `true`: one row per distinct `(state, action)`, weighted by its count |
///
/// Saved and read as one flat object; unknown names (`action_encoding` among them) are refused.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TreeClassifierParams {
    /// The tree's options (`action_encoding` stays categorical).
    pub tree: TreeParams,
    /// Merge repeated `(state, action)` rows into one weighted row. Default `false`.
    pub merge_points: bool,
}

impl Serialize for TreeClassifierParams {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = match serde_json::to_value(self.tree).map_err(serde::ser::Error::custom)? {
            Value::Object(m) => m,
            _ => unreachable!("the tree options are an object"),
        };
        map.remove("action_encoding");
        map.insert("merge_points".into(), Value::Bool(self.merge_points));
        map.serialize(s)
    }
}

impl<'de> Deserialize<'de> for TreeClassifierParams {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let mut map = serde_json::Map::<String, Value>::deserialize(d)?;
        if map.contains_key("action_encoding") {
            return Err(D::Error::custom(
                "unknown field `action_encoding` (the tree baseline has no action input)",
            ));
        }
        let merge_points = match map.remove("merge_points") {
            None => false,
            Some(v) => bool::deserialize(v).map_err(D::Error::custom)?,
        };
        let tree = TreeParams::deserialize(Value::Object(map)).map_err(D::Error::custom)?;
        Ok(TreeClassifierParams { tree, merge_points })
    }
}

impl TreeClassifierParams {
    fn tree(&self) -> MultiClassTree {
        MultiClassTree::default().with_params(self.tree)
    }
}

impl ParamGuard for TreeClassifierParams {
    fn check(&self) -> Result<(), ParamError> {
        self.tree().check()
    }
}

/// The classification-tree baseline as an [`Apprentice`] (`name()` is `"tree"`).
///
/// Deterministic: the run's random stream is not used.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeClassifier {
    params: TreeClassifierParams,
}

impl TreeClassifier {
    /// The baseline with these parameters.
    pub fn new(params: TreeClassifierParams) -> Self {
        TreeClassifier { params }
    }

    /// The baseline from `overrides` of [`TreeClassifierParams`].
    pub fn from_overrides(overrides: &serde_json::Map<String, serde_json::Value>) -> Result<Self> {
        let params: TreeClassifierParams = parse_params("tree", overrides)?;
        params.check()?;
        Ok(TreeClassifier { params })
    }

    /// The parameters.
    pub fn params(&self) -> &TreeClassifierParams {
        &self.params
    }
}

impl Apprentice for TreeClassifier {
    fn name(&self) -> &str {
        "tree"
    }

    fn parameters(&self) -> serde_json::Value {
        serde_json::to_value(self.params).expect("parameters serialise")
    }

    fn fit(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        _rng: &mut dyn RngCore,
    ) -> Result<FittedModel> {
        self.params.check()?;
        demos.validate(task.num_states(), task.num_actions())?;
        let (pairs, weights) = expert_rows(demos, self.params.merge_points);
        let all = task.features();
        let features =
            Array2::from_shape_fn((pairs.len(), all.ncols()), |(i, k)| all[[pairs[i].0, k]]);
        let labels: Vec<usize> = pairs.iter().map(|p| p.1).collect();
        let model = self.params.tree().fit(
            features.view(),
            &labels,
            task.num_actions(),
            weights.as_deref(),
        )?;
        Ok(FittedModel::new(
            "tree",
            self.parameters(),
            task,
            Box::new(model),
        ))
    }
}

/// The `(state, action)` rows of `D_E`: one per transition (no weights), or with `merge`, one
/// per distinct pair in order of first appearance, weighted by its count.
fn expert_rows(demos: &Demonstrations, merge: bool) -> (Vec<(usize, usize)>, Option<Vec<f64>>) {
    let pairs = demos.expert().iter().map(|t| (t.state, t.action));
    if !merge {
        return (pairs.collect(), None);
    }
    let mut index = std::collections::HashMap::new();
    let (mut rows, mut weights) = (Vec::new(), Vec::new());
    for p in pairs {
        let i = *index.entry(p).or_insert_with(|| {
            rows.push(p);
            weights.push(0.0);
            rows.len() - 1
        });
        weights[i] += 1.0;
    }
    (rows, Some(weights))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Transition;

    #[test]
    fn merged_rows_count_each_point_once() {
        // D_E: state 0 with action 1 three times, state 1 with action 0 once.
        let t = |state: usize, action: usize| Transition {
            trajectory: 0,
            step: 0,
            state,
            action,
            next_state: 0,
        };
        let demos = Demonstrations::new(vec![t(0, 1), t(0, 1), t(0, 1), t(1, 0)], vec![]).unwrap();
        let (rows, weights) = expert_rows(&demos, true);
        assert_eq!(rows, vec![(0, 1), (1, 0)]);
        assert_eq!(weights, Some(vec![3.0, 1.0]));
        let (rows, weights) = expert_rows(&demos, false);
        assert_eq!(rows, vec![(0, 1), (0, 1), (0, 1), (1, 0)]);
        assert_eq!(weights, None);
    }
}
