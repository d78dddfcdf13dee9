//! The plain classification-tree baseline: one multi-class CART tree of the expert's actions.
//!
//! Fits [`MultiClassTree`] on `D_E` (inputs: the state's features; label: the expert's action),
//! ignoring `D_P`'s extra transitions; the learned policy is the leaf's majority action (ties to
//! the lowest action). The paper's "standard classification tree" on the Garnets.
//!
//! ## References
//! - L. Breiman, J. H. Friedman, R. A. Olshen, C. J. Stone. *Classification and Regression
//!   Trees*. Wadsworth, 1984.
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. Section 5.

use ndarray::Array2;
use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::data::Demonstrations;
use crate::error::Result;
use crate::learners::{Criterion, MultiClassTree};
use crate::mdp::Task;
use crate::model::{Apprentice, FittedModel, parse_params};
use crate::params::{ParamError, ParamGuard};

/// The parameters of [`TreeClassifier`] (those of [`MultiClassTree`]).
///
/// | name | default | meaning |
/// |---|---|---|
/// | `max_depth` | `null`: no cap | the maximum depth, `>= 1` |
/// | `min_samples_split` | 10 | the fewest rows (by count) of a node that splits, `>= 2` |
/// | `min_samples_leaf` | 1 | the fewest rows of a leaf, `>= 1` |
/// | `criterion` | `"gini"` | `"gini"` or `"entropy"` |
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TreeParams {
    /// The maximum depth (`None`: no cap). Default `None`.
    pub max_depth: Option<usize>,
    /// The fewest rows a node needs to be split. Default 10.
    pub min_samples_split: usize,
    /// The fewest rows of a leaf. Default 1.
    pub min_samples_leaf: usize,
    /// The split criterion. Default gini.
    pub criterion: Criterion,
}

impl Default for TreeParams {
    fn default() -> Self {
        let t = MultiClassTree::default();
        TreeParams {
            max_depth: t.max_depth,
            min_samples_split: t.min_samples_split,
            min_samples_leaf: t.min_samples_leaf,
            criterion: t.criterion,
        }
    }
}

impl TreeParams {
    fn tree(&self) -> MultiClassTree {
        MultiClassTree::default()
            .with_max_depth(self.max_depth)
            .with_min_samples_split(self.min_samples_split)
            .with_min_samples_leaf(self.min_samples_leaf)
            .with_criterion(self.criterion)
    }
}

impl ParamGuard for TreeParams {
    fn check(&self) -> Result<(), ParamError> {
        self.tree().check()
    }
}

/// The classification-tree baseline as an [`Apprentice`] (`name()` is `"tree"`).
///
/// Deterministic: the run's random stream is not used.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeClassifier {
    params: TreeParams,
}

impl TreeClassifier {
    /// The baseline with these parameters.
    pub fn new(params: TreeParams) -> Self {
        TreeClassifier { params }
    }

    /// The baseline from `overrides` of [`TreeParams`].
    pub fn from_overrides(overrides: &serde_json::Map<String, serde_json::Value>) -> Result<Self> {
        let params: TreeParams = parse_params("tree", overrides)?;
        params.check()?;
        Ok(TreeClassifier { params })
    }

    /// The parameters.
    pub fn params(&self) -> &TreeParams {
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
        let expert = demos.expert();
        let all = task.features();
        let features = Array2::from_shape_fn((expert.len(), all.ncols()), |(i, k)| {
            all[[expert[i].state, k]]
        });
        let labels: Vec<usize> = expert.iter().map(|t| t.action).collect();
        let model = self
            .params
            .tree()
            .fit(features.view(), &labels, task.num_actions(), None)?;
        Ok(FittedModel::new(
            "tree",
            self.parameters(),
            task,
            Box::new(model),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Transition;
    use crate::mdp::{Duplicates, SparseMdpBuilder};
    use crate::registry::build;
    use serde_json::json;

    #[test]
    fn the_tree_learns_the_expert_labels_and_round_trips() {
        // 6 states on a line, features = index; the expert goes right (1) on 0..=2, left (0) on
        // 3..=5. D_E holds each state twice; the extra (non-expert) transitions are ignored.
        let mut b = SparseMdpBuilder::new(6, 2, 0.9, Duplicates::Reject).unwrap();
        for s in 0..6usize {
            b.push(0.0, &[(s.saturating_sub(1), 1.0)]).unwrap();
            b.push(0.0, &[((s + 1).min(5), 1.0)]).unwrap();
        }
        let mdp = b.finish(None).unwrap();
        let task = Task::new(&mdp);
        let t = |state: usize, action: usize| Transition {
            trajectory: 0,
            step: 0,
            state,
            action,
            next_state: state,
        };
        let expert: Vec<_> = (0..12).map(|i| t(i % 6, usize::from(i % 6 < 3))).collect();
        let extra = vec![t(0, 0), t(1, 0), t(2, 0)];
        let demos = Demonstrations::new(expert, extra).unwrap();
        let a = build(
            "tree",
            &json!({"min_samples_split": 2}).as_object().unwrap().clone(),
        )
        .unwrap();
        assert_eq!(a.name(), "tree");
        assert_eq!(a.parameters()["criterion"], json!("gini"));
        let m = a.fit(&task, &demos, &mut crate::rng::seeded(0)).unwrap();
        assert_eq!(m.policy(&task).unwrap().actions(), &[1, 1, 1, 0, 0, 0]);
        let back = FittedModel::from_json(&m.to_json().unwrap()).unwrap();
        assert_eq!(back.to_json().unwrap(), m.to_json().unwrap());
        assert_eq!(back.policy(&task).unwrap(), m.policy(&task).unwrap());

        let e = build("tree", &json!({"depth": 2}).as_object().unwrap().clone()).unwrap_err();
        assert!(e.to_string().contains("parameter `depth`"), "{e}");
        let e = build(
            "tree",
            &json!({"min_samples_split": 1}).as_object().unwrap().clone(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("`min_samples_split` = 1"), "{e}");
    }
}
