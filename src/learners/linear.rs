//! A linear least-squares weak learner: one ridge-regularised linear function of the state per action.
//!
//! [`LinearLeastSquares`] fits `k(x, a) = b_a + theta_a . x` to weighted rows by minimising
//!
//! ```text
//! 1/W sum_i w_i (y_i - b_{a_i} - theta_{a_i} . x_i)^2  +  ridge sum_a |theta_a|^2,   W = sum_i w_i
//! ```
//!
//! (the intercepts `b_a` are not penalised). The design is block-diagonal by action, so each
//! action is an independent ridge regression on its own rows: with `W_a`, `xbar_a`, `ybar_a` the
//! weight and weighted means of the rows of action `a`,
//!
//! ```text
//! (1/W sum_{i: a_i = a} w_i (x_i - xbar_a)(x_i - xbar_a)^T + ridge I) theta_a
//!     = 1/W sum_{i: a_i = a} w_i (x_i - xbar_a)(y_i - ybar_a),        b_a = ybar_a - theta_a . xbar_a,
//! ```
//!
//! solved by Cholesky (faer). Why per action: a single linear function of
//! `[state features, one-hot action, 1]` is additive in state and action, so its greedy policy
//! `argmax_a k(x, a)` would be the same in every state; and so would that of any sum of them.
//! Per-action functions let the policy depend on the state.
//!
//! `ridge > 0` makes every system positive definite (eigenvalues `>= ridge`), so a design that
//! is singular (fewer rows than features for an action, constant or collinear features) is
//! handled by the ridge. The solution is still checked: a failed factorisation, a non-finite
//! coefficient or a residual of the normal equations above `1e-8` of their scale is a
//! [`LearnerError::Singular`], never a silent wrong answer. An action without rows of positive
//! weight gets `k(x, a) = 0` (the ridge sets `theta_a = 0`; its intercept is undetermined and
//! set to 0).
//!
//! ## References
//! - A. E. Hoerl, R. W. Kennard. Ridge regression: biased estimation for nonorthogonal
//!   problems. *Technometrics* 12(1):55-67, 1970.
//! - T. Hastie, R. Tibshirani, J. Friedman. *The Elements of Statistical Learning*, 2nd ed.
//!   Springer, 2009. (Section 3.4.1: ridge regression with an unpenalised intercept.)

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use serde::{Deserialize, Serialize};

use super::{LearnerError, Rows, WeakLearner, WeakModel};
use crate::params::{ParamError, ParamGuard};

/// Ridge least squares with one linear function of the state per action: a regressor.
///
/// | parameter | default | requirement |
/// |---|---|---|
/// | `ridge` | `1e-3` | finite, `> 0`; relative to the weight-normalised squared error |
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LinearLeastSquares {
    /// The penalty on the slopes (not the intercepts). Default `1e-3`.
    pub ridge: f64,
}

impl Default for LinearLeastSquares {
    fn default() -> Self {
        LinearLeastSquares { ridge: 1e-3 }
    }
}

impl LinearLeastSquares {
    /// Set the ridge penalty.
    pub fn with_ridge(mut self, ridge: f64) -> Self {
        self.ridge = ridge;
        self
    }
}

impl ParamGuard for LinearLeastSquares {
    fn check(&self) -> Result<(), ParamError> {
        crate::params::positive("ridge", self.ridge)
    }
}

impl WeakLearner for LinearLeastSquares {
    type Model = LinearModel;

    fn is_classifier(&self) -> bool {
        false
    }

    fn fit(
        &self,
        rows: &Rows<'_>,
        _rng: &mut dyn rand::RngCore,
    ) -> Result<LinearModel, LearnerError> {
        self.check()?;
        rows.validate()?;
        let d = rows.features.ncols();
        let k = rows.num_actions;
        let total: f64 = rows.weights.iter().sum();
        let mut slopes = vec![0.0; k * d];
        let mut intercepts = vec![0.0; k];
        // The features, row-major and contiguous.
        let owned: Vec<f64>;
        let flat: &[f64] = match rows.features.as_slice() {
            Some(flat) => flat,
            None => {
                owned = rows.features.iter().copied().collect();
                &owned
            }
        };
        let row = |i: usize| &flat[i * d..(i + 1) * d];
        let mut by_action: Vec<Vec<usize>> = vec![Vec::new(); k];
        for i in 0..rows.len() {
            if rows.weights[i] > 0.0 {
                by_action[rows.actions[i]].push(i);
            }
        }
        for (a, members) in by_action.iter().enumerate() {
            if members.is_empty() {
                continue;
            }
            let wa: f64 = members.iter().map(|&i| rows.weights[i]).sum();
            let mut xbar = vec![0.0; d];
            let mut ybar = 0.0;
            for &i in members {
                let w = rows.weights[i] / wa;
                for (xb, x) in xbar.iter_mut().zip(row(i)) {
                    *xb += w * x;
                }
                ybar += w * rows.targets[i];
            }
            intercepts[a] = ybar;
            if d == 0 {
                continue;
            }
            // The lower triangle of the weighted Gram matrix of the centred features, row-major,
            // and the right-hand side.
            let mut lower = vec![0.0; d * d];
            let mut b = vec![0.0; d];
            let mut centred = vec![0.0; d];
            for &i in members {
                let w = rows.weights[i] / total;
                let dy = rows.targets[i] - ybar;
                for ((c, x), xb) in centred.iter_mut().zip(row(i)).zip(&xbar) {
                    *c = x - xb;
                }
                for (f, &xf) in centred.iter().enumerate() {
                    let wx = w * xf;
                    b[f] += wx * dy;
                    for (g, &xg) in lower[f * d..f * d + f + 1].iter_mut().zip(&centred) {
                        *g += wx * xg;
                    }
                }
            }
            let gram = Mat::<f64>::from_fn(d, d, |f, g| {
                let v = lower[f.max(g) * d + f.min(g)];
                if f == g { v + self.ridge } else { v }
            });
            let rhs = Mat::<f64>::from_fn(d, 1, |f, _| b[f]);
            let singular = |why: String| {
                LearnerError::Singular(format!(
                    "the ridge least-squares system of action {a} ({} rows, ridge {}): {why}",
                    members.len(),
                    self.ridge
                ))
            };
            let llt = gram
                .llt(Side::Lower)
                .map_err(|e| singular(format!("Cholesky failed ({e:?})")))?;
            let theta = llt.solve(&rhs);
            // Check the normal equations: a non-finite or inaccurate solution is an error.
            let (mut err, mut scale_a, mut scale_t, mut scale_r) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            for f in 0..d {
                let mut r = -rhs[(f, 0)];
                for g in 0..d {
                    r += gram[(f, g)] * theta[(g, 0)];
                    scale_a = scale_a.max(gram[(f, g)].abs());
                }
                err = err.max(r.abs());
                scale_t = scale_t.max(theta[(f, 0)].abs());
                scale_r = scale_r.max(rhs[(f, 0)].abs());
            }
            let scale = scale_a * scale_t + scale_r;
            if !(err.is_finite() && scale.is_finite() && err <= 1e-8 * scale) {
                return Err(singular(format!(
                    "the solution is inaccurate (residual {err:e}, scale {scale:e})"
                )));
            }
            for f in 0..d {
                slopes[a * d + f] = theta[(f, 0)];
                intercepts[a] -= theta[(f, 0)] * xbar[f];
            }
        }
        LinearModel::new(d, intercepts, slopes)
    }
}

/// A fitted [`LinearLeastSquares`]: `k(x, a) = intercepts[a] + slopes[a*d..(a+1)*d] . x`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LinearParts")]
pub struct LinearModel {
    num_features: usize,
    intercepts: Vec<f64>,
    slopes: Vec<f64>,
}

#[derive(Deserialize)]
struct LinearParts {
    num_features: usize,
    intercepts: Vec<f64>,
    slopes: Vec<f64>,
}

impl TryFrom<LinearParts> for LinearModel {
    type Error = LearnerError;
    fn try_from(p: LinearParts) -> Result<Self, LearnerError> {
        LinearModel::new(p.num_features, p.intercepts, p.slopes)
    }
}

impl LinearModel {
    /// A model from its parts: one intercept per action, and `num_features` slopes per action
    /// (action-major), all finite.
    pub fn new(
        num_features: usize,
        intercepts: Vec<f64>,
        slopes: Vec<f64>,
    ) -> Result<Self, LearnerError> {
        if slopes.len() != intercepts.len() * num_features {
            return Err(LearnerError::Model(format!(
                "{} slopes for {} actions x {num_features} features",
                slopes.len(),
                intercepts.len()
            )));
        }
        if let Some(v) = intercepts.iter().chain(&slopes).find(|v| !v.is_finite()) {
            return Err(LearnerError::Model(format!(
                "coefficient {v} is not finite"
            )));
        }
        Ok(LinearModel {
            num_features,
            intercepts,
            slopes,
        })
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.intercepts.len()
    }

    /// The intercept of each action.
    pub fn intercepts(&self) -> &[f64] {
        &self.intercepts
    }

    /// The slopes of action `a` (`None` if out of range).
    pub fn slopes(&self, a: usize) -> Option<&[f64]> {
        let d = self.num_features;
        self.slopes.get(a * d..(a + 1) * d)
    }
}

#[typetag::serde(name = "linear")]
impl WeakModel for LinearModel {
    /// NaN when `action` is out of range or `features` has the wrong length.
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        match (self.intercepts.get(action), self.slopes(action)) {
            (Some(b), Some(theta)) if features.len() == self.num_features => {
                b + theta.iter().zip(features).map(|(t, x)| t * x).sum::<f64>()
            }
            _ => f64::NAN,
        }
    }

    fn check(&self, num_actions: usize, feature_dim: usize) -> Result<(), String> {
        if self.num_actions() != num_actions || self.num_features != feature_dim {
            return Err(format!(
                "the linear model has {} actions and {} features, the task {num_actions} and {feature_dim}",
                self.num_actions(),
                self.num_features
            ));
        }
        Ok(())
    }
}
