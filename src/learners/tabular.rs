//! The tabular weak learner: one value per `(state, action)` cell.
//!
//! Its inputs are the state's features, which must identify the state (as the state index does,
//! the default features of a tabular MDP file); each distinct feature vector is a cell. A
//! regressor fits each cell by the weighted mean of its targets; a classifier by the sign of its
//! weighted target signs (`sgn(0) = 0`). Cells without rows are 0. On merged boosting rows (one
//! row per cell) the projection is exact: the booster then runs plain subgradient descent on the
//! table of `q`, which makes it the learner of choice for small tabular problems and for checking
//! the booster against finite differences.

use std::cmp::Ordering;

use serde::{Deserialize, Serialize};

use super::{LearnerError, Rows, WeakLearner, WeakModel};

/// The tabular learner (see the module docs). Default: a regressor.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TabularLearner {
    /// Fit signs (outputs in `{-1, 0, +1}`) rather than weighted means. Default `false`.
    pub classifier: bool,
}

impl TabularLearner {
    /// The regressor: each cell's weighted mean target.
    pub fn regressor() -> Self {
        TabularLearner { classifier: false }
    }

    /// The classifier: each cell's weighted majority sign.
    pub fn classifier() -> Self {
        TabularLearner { classifier: true }
    }
}

/// A fitted table: for each distinct feature vector, one value per action (0 elsewhere).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TabularModel {
    /// The number of actions of each entry.
    pub num_actions: usize,
    /// `(features, values by action)`, sorted by features (lexicographic, `f64::total_cmp`).
    pub entries: Vec<(Vec<f64>, Vec<f64>)>,
}

fn compare(a: &[f64], b: &[f64]) -> Ordering {
    for (x, y) in a.iter().zip(b) {
        // +0.0 turns -0.0 into +0.0, so the two zeros are one cell
        match (x + 0.0).total_cmp(&(y + 0.0)) {
            Ordering::Equal => {}
            o => return o,
        }
    }
    a.len().cmp(&b.len())
}

impl TabularModel {
    fn find(&self, features: &[f64]) -> Option<&[f64]> {
        self.entries
            .binary_search_by(|(f, _)| compare(f, features))
            .ok()
            .map(|i| self.entries[i].1.as_slice())
    }
}

#[typetag::serde(name = "tabular_cells")]
impl WeakModel for TabularModel {
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        self.find(features)
            .and_then(|v| v.get(action).copied())
            .unwrap_or(0.0)
    }

    fn check(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        if self.num_actions != num_actions {
            return Err(format!(
                "a table over {} actions used with {num_actions}",
                self.num_actions
            ));
        }
        for (i, (f, v)) in self.entries.iter().enumerate() {
            if f.len() != feature_dim || v.len() != num_actions {
                return Err(format!(
                    "entry {i} has {} features and {} values; expected {feature_dim} and {num_actions}",
                    f.len(),
                    v.len()
                ));
            }
            if let Some(x) = f.iter().chain(v).find(|x| !x.is_finite()) {
                return Err(format!("entry {i} holds {x} (not finite)"));
            }
            if i > 0 && compare(&self.entries[i - 1].0, f) != Ordering::Less {
                return Err(format!(
                    "entry {i} is out of order (entries are sorted by features)"
                ));
            }
        }
        Ok(())
    }

    fn predict_actions(&self, features: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        if let Some(v) = self.find(features) {
            for (o, x) in out.iter_mut().zip(v) {
                *o = *x;
            }
        }
    }
}

impl WeakLearner for TabularLearner {
    type Model = TabularModel;

    fn is_classifier(&self) -> bool {
        self.classifier
    }

    fn fit(
        &self,
        rows: &Rows<'_>,
        _rng: &mut dyn rand::RngCore,
    ) -> Result<TabularModel, LearnerError> {
        rows.validate()?;
        let na = rows.num_actions;
        let mut order: Vec<usize> = (0..rows.len()).collect();
        let f = |i: usize| rows.features.row(i).to_vec();
        order.sort_by(|&i, &j| compare(&f(i), &f(j)));
        let mut entries: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        // per cell of the current feature vector: (sum w * target, sum w)
        let mut acc = vec![(0.0, 0.0); na];
        let flush = |key: Vec<f64>, acc: &mut [(f64, f64)], entries: &mut Vec<_>| {
            let values = acc
                .iter()
                .map(|&(num, den): &(f64, f64)| {
                    if den > 0.0 {
                        if self.classifier { sgn(num) } else { num / den }
                    } else {
                        0.0
                    }
                })
                .collect();
            entries.push((key, values));
            acc.fill((0.0, 0.0));
        };
        let mut current: Option<Vec<f64>> = None;
        for &i in &order {
            let key: Vec<f64> = f(i).iter().map(|x| x + 0.0).collect();
            if current
                .as_ref()
                .is_some_and(|c| compare(c, &key) != Ordering::Equal)
            {
                flush(current.take().expect("some"), &mut acc, &mut entries);
            }
            current.get_or_insert(key);
            let (w, t) = (rows.weights[i], rows.targets[i]);
            let t = if self.classifier { sgn(t) } else { t };
            let cell = &mut acc[rows.actions[i]];
            cell.0 += w * t;
            cell.1 += w;
        }
        if let Some(c) = current {
            flush(c, &mut acc, &mut entries);
        }
        Ok(TabularModel {
            num_actions: na,
            entries,
        })
    }
}

fn sgn(x: f64) -> f64 {
    crate::base::sign(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn cells_are_weighted_means_or_signs() {
        // state (1.0): action 0 has targets 2 (w 1) and -1 (w 2): mean (2 - 2) / 3 = 0,
        // sign sum = 1*1 + 2*(-1) = -1 -> -1. State (0.0), action 1: target 3 (w 1).
        let features = array![[1.0], [0.0], [1.0], [-0.0]];
        let rows = Rows {
            features: features.view(),
            actions: &[0, 1, 0, 1],
            num_actions: 2,
            targets: &[2.0, 3.0, -1.0, 5.0],
            weights: &[1.0, 1.0, 2.0, 3.0],
        };
        let m = TabularLearner::regressor()
            .fit(&rows, &mut crate::rng::seeded(0))
            .unwrap();
        assert_eq!(m.predict(&[1.0], 0), 0.0);
        // -0.0 and 0.0 are one cell: (3 * 1 + 5 * 3) / 4 = 4.5
        assert_eq!(m.predict(&[0.0], 1), 4.5);
        assert_eq!(m.predict(&[0.0], 0), 0.0);
        assert_eq!(m.predict(&[7.0], 0), 0.0);
        let c = TabularLearner::classifier()
            .fit(&rows, &mut crate::rng::seeded(0))
            .unwrap();
        assert_eq!(c.predict(&[1.0], 0), -1.0);
        assert_eq!(c.predict(&[-0.0], 1), 1.0);
        let mut out = [9.0; 2];
        c.predict_actions(&[1.0], &mut out);
        assert_eq!(out, [-1.0, 0.0]);
        let boxed: Box<dyn WeakModel> = Box::new(m.clone());
        let back: Box<dyn WeakModel> =
            serde_json::from_str(&serde_json::to_string(&boxed).unwrap()).unwrap();
        assert_eq!(back.predict(&[0.0], 1), 4.5);
    }
}
