//! RCAL and boosted classification as [`Apprentice`]s, with flat, sweepable parameters.
//!
//! [`Rcal`] wraps the generic [`Booster`] for configuration-driven use: every part is chosen by
//! name in [`RcalParams`] (the weak learner, the margin, the regulariser, the step schedule), so
//! that [`build`](crate::registry::build), the command line and the experiments can set and sweep any
//! parameter by its name. Boosted classification (Ratliff et al. 2007) is the same code with
//! `lambda = 0` ([`Rcal::boosted`]).
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014.
//! - N. Ratliff, D. Bradley, J. A. Bagnell, J. Chestnutt. Boosting structured prediction for
//!   imitation learning. In *Advances in NIPS 19*, 2007.

use rand::RngCore;
use serde::{Deserialize, Serialize};

use std::fmt::Debug;
use std::sync::Arc;

use crate::boosting::{
    BoostError, BoostParams, Booster, Ensemble, Margin, Observer, PowerDecay, Regularizer, StepSize,
};
use crate::data::Demonstrations;
use crate::error::Result;
use crate::learners::{
    ActionEncoding, ClassificationTree, Criterion, LinearLeastSquares, RegressionTree, Stump,
    TabularLearner, TreeParams, WeakLearner,
};
use crate::mdp::Task;
use crate::model::{Apprentice, FittedModel};
use crate::params::{ParamError, ParamGuard};

/// The parameters of [`Rcal`], flat so that each is set and swept by its name.
///
/// | name | default | meaning |
/// |---|---|---|
/// | `lambda` | 0.1 | weight of the regulariser, `>= 0` |
/// | `rounds` | 30 | boosting rounds `T` (weak models), `>= 1` |
/// | `gamma` | `null`: the MDP's | discount of the empirical rewards, in `[0, 1)` |
/// | `margin` | `"unit"` | `"unit"` or `"zero"` |
/// | `regularizer` | `"reward-sparsity"` | `"reward-sparsity"` or `"none"` |
/// | `step_scale`, `step_exponent` | 1, 1 | steps `xi_i = step_scale / (i+1)^step_exponent` |
/// | `learner` | `"tree"` | `"tree"`, `"stump"`, `"regression-tree"`, `"linear"`, `"tabular"` |
/// | `max_depth` | `null`: no cap | trees: the maximum depth, `>= 1` |
/// | `min_samples_split` | `null`: 10 | trees: the fewest rows (by count) of a node that splits |
/// | `min_samples_leaf` | `null`: 1 | trees, stumps: the fewest rows of a leaf |
/// | `min_weight_fraction_leaf` | `null`: 0 | trees, stumps: the smallest fraction of the round's total row weight a leaf holds, in `[0, 0.5]` |
/// | `criterion` | `null`: gini (squared error for the regression tree) | trees, stumps: `"gini"`, `"entropy"`, `"squared_error"` |
/// | `action_encoding` | `null`: `"categorical"` | trees, stumps: `"categorical"`, `"onehot"`, `"ordinal"` |
/// | `merge_points` | `null`: `false` | classifiers (tree, stump): `false` trains on the paper's `D_C`, one row per point mass; `true` merges coincident masses into one row |
/// | `ridge` | `null`: `1e-3` | linear: the ridge penalty, `> 0` |
///
/// The learner options default to `null`, meaning the learner's own default (listed above, and
/// documented with each learner); [`Apprentice::parameters`] reports the values used. Unknown
/// names are refused (`deny_unknown_fields`), and so is an option the chosen learner does not
/// have (`max_depth` for `linear`, say).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RcalParams {
    /// The weight `lambda` of the regulariser. Default 0.1.
    pub lambda: f64,
    /// The number `T` of boosting rounds. Default 30.
    pub rounds: usize,
    /// The discount of the empirical rewards; `None` (default): the MDP's.
    pub gamma: Option<f64>,
    /// The margin, by its registry name. Default `"unit"`.
    pub margin: String,
    /// The regulariser, by its registry name. Default `"reward-sparsity"`.
    pub regularizer: String,
    /// The first step `xi_0`. Default 1.
    pub step_scale: f64,
    /// The decay exponent of the steps. Default 1 (`xi_i = 1/(i+1)`).
    pub step_exponent: f64,
    /// The weak learner, by its registry name. Default `"tree"`, the classification tree.
    pub learner: String,
    /// Trees: the maximum depth (`None`: no cap).
    pub max_depth: Option<usize>,
    /// Trees: the fewest rows a node needs to be split (`None`: the learner's default, 10).
    pub min_samples_split: Option<usize>,
    /// Trees and stumps: the fewest rows of a leaf (`None`: the learner's default, 1).
    pub min_samples_leaf: Option<usize>,
    /// Trees and stumps: the split criterion (`None`: the learner's default).
    pub criterion: Option<Criterion>,
    /// Trees and stumps: the smallest fraction of the total row weight of a leaf (`None`: 0).
    pub min_weight_fraction_leaf: Option<f64>,
    /// Trees and stumps: how the action enters the tree (`None`: categorical).
    pub action_encoding: Option<ActionEncoding>,
    /// Classifiers: merge coincident point masses into one row (`None`: `false`, the paper's
    /// literal `D_C`). Regressors always fit the merged cells (see [`crate::boosting`]).
    pub merge_points: Option<bool>,
    /// Linear: the ridge penalty (`None`: the learner's default).
    pub ridge: Option<f64>,
}

impl Default for RcalParams {
    fn default() -> Self {
        let b = BoostParams::default();
        let s = PowerDecay::default();
        RcalParams {
            lambda: b.lambda,
            rounds: b.rounds,
            gamma: b.gamma,
            margin: "unit".into(),
            regularizer: "reward-sparsity".into(),
            step_scale: s.scale,
            step_exponent: s.exponent,
            learner: "tree".into(),
            max_depth: None,
            min_samples_split: None,
            min_samples_leaf: None,
            criterion: None,
            min_weight_fraction_leaf: None,
            action_encoding: None,
            merge_points: None,
            ridge: None,
        }
    }
}

impl RcalParams {
    fn boost_params(&self) -> BoostParams {
        BoostParams {
            lambda: self.lambda,
            rounds: self.rounds,
            gamma: self.gamma,
            merge_points: self.merge_points.unwrap_or(false),
        }
    }

    /// `defaults` with the tree options that are set.
    fn tree_params(&self, defaults: TreeParams) -> TreeParams {
        let mut t = defaults;
        if self.max_depth.is_some() {
            t.max_depth = self.max_depth;
        }
        if let Some(n) = self.min_samples_split {
            t.min_samples_split = n;
        }
        if let Some(n) = self.min_samples_leaf {
            t.min_samples_leaf = n;
        }
        if let Some(f) = self.min_weight_fraction_leaf {
            t.min_weight_fraction_leaf = f;
        }
        if let Some(c) = self.criterion {
            t.criterion = c;
        }
        if let Some(e) = self.action_encoding {
            t.action_encoding = e;
        }
        t
    }
}

/// The built-in learners' options of [`RcalParams`] (`max_depth`, `min_samples_split`,
/// `min_samples_leaf`, `min_weight_fraction_leaf`, `criterion`, `action_encoding`, `ridge`):
/// `Ok(())` when none is set, else the first one set, refused for `learner`. (`merge_points` is
/// a booster option, checked by [`merge_points`] against the learner's kind.)
pub fn no_builtin_options(p: &RcalParams) -> Result<(), ParamError> {
    let refuse = |name: &str, value: String| {
        Err(ParamError::new(
            name,
            value,
            format!("does not apply to learner `{}`", p.learner),
        ))
    };
    if let Some(d) = p.max_depth {
        return refuse("max_depth", d.to_string());
    }
    if let Some(n) = p.min_samples_split {
        return refuse("min_samples_split", n.to_string());
    }
    if let Some(n) = p.min_samples_leaf {
        return refuse("min_samples_leaf", n.to_string());
    }
    if let Some(f) = p.min_weight_fraction_leaf {
        return refuse("min_weight_fraction_leaf", f.to_string());
    }
    if let Some(c) = p.criterion {
        return refuse("criterion", c.to_string());
    }
    if let Some(e) = p.action_encoding {
        return refuse("action_encoding", e.to_string());
    }
    if let Some(r) = p.ridge {
        return refuse("ridge", r.to_string());
    }
    Ok(())
}

/// The booster's `merge_points` as used with a learner that is a `classifier` or not: a
/// classifier reports the value used (`false`, the paper's literal `D_C`, when unset); a
/// regressor always fits the merged cells, so setting it there is refused and it reports `null`.
pub fn merge_points(p: &RcalParams, classifier: bool) -> Result<Option<bool>, ParamError> {
    match (classifier, p.merge_points) {
        (true, m) => Ok(Some(m.unwrap_or(false))),
        (false, None) => Ok(None),
        (false, Some(m)) => Err(ParamError::new(
            "merge_points",
            m,
            format!(
                "applies to classifiers only (learner `{}` here is a regressor, which always fits the merged cells)",
                p.learner
            ),
        )),
    }
}

/// The built-in weak learners, each as a function of [`RcalParams`] that makes the learner from
/// its options (refusing an option it does not have) and returns the parameters with the
/// options it uses filled in. The [`Registry`](crate::registry::Registry) names them.
pub mod builtin {
    use super::*;

    /// What a built-in learner entry makes.
    pub type Made = (Arc<dyn BoostLearner>, RcalParams);

    fn refuse_ridge(p: &RcalParams) -> Result<(), ParamError> {
        match p.ridge {
            Some(r) => Err(ParamError::new(
                "ridge",
                r,
                format!("does not apply to learner `{}`", p.learner),
            )),
            None => Ok(()),
        }
    }

    /// `p` with the tree options of `t` reported (`max_depth` and `min_samples_split` only for
    /// `grown` trees, not stumps) and `merge_points` resolved for the tree's kind.
    fn report_tree(
        p: &RcalParams,
        t: &TreeParams,
        grown: bool,
        classifier: bool,
    ) -> Result<RcalParams, ParamError> {
        let mut r = p.clone();
        if grown {
            r.max_depth = t.max_depth;
            r.min_samples_split = Some(t.min_samples_split);
        }
        r.min_samples_leaf = Some(t.min_samples_leaf);
        r.min_weight_fraction_leaf = Some(t.min_weight_fraction_leaf);
        r.criterion = Some(t.criterion);
        r.action_encoding = Some(t.action_encoding);
        r.merge_points = merge_points(p, classifier)?;
        Ok(r)
    }

    /// [`ClassificationTree`]: the paper's weighted CART classification tree.
    pub fn tree(p: &RcalParams) -> Result<Made, ParamError> {
        let t = ClassificationTree::default();
        let t = t.with_params(p.tree_params(t.params));
        t.check()?;
        refuse_ridge(p)?;
        let r = report_tree(p, &t.params, true, t.is_classifier())?;
        Ok((Arc::new(Typed(t)), r))
    }

    /// [`RegressionTree`]: a weighted CART regression tree.
    pub fn regression_tree(p: &RcalParams) -> Result<Made, ParamError> {
        let t = RegressionTree::default();
        let t = t.with_params(p.tree_params(t.params));
        t.check()?;
        refuse_ridge(p)?;
        let r = report_tree(p, &t.params, true, t.is_classifier())?;
        Ok((Arc::new(Typed(t)), r))
    }

    /// [`Stump`]: a depth-1 tree (a regressor with `criterion = squared_error`).
    pub fn stump(p: &RcalParams) -> Result<Made, ParamError> {
        let only = RcalParams {
            min_samples_leaf: None,
            min_weight_fraction_leaf: None,
            criterion: None,
            action_encoding: None,
            ..p.clone()
        };
        no_builtin_options(&only)?;
        let t = Stump::default();
        let t = t.with_params(p.tree_params(t.params));
        t.check()?;
        let r = report_tree(p, &t.params, false, t.is_classifier())?;
        Ok((Arc::new(Typed(t)), r))
    }

    /// [`LinearLeastSquares`]: ridge least squares, one linear function of the state per action.
    pub fn linear(p: &RcalParams) -> Result<Made, ParamError> {
        no_builtin_options(&RcalParams {
            ridge: None,
            ..p.clone()
        })?;
        let mut t = LinearLeastSquares::default();
        if let Some(r) = p.ridge {
            t = t.with_ridge(r);
        }
        t.check()?;
        let mut r = p.clone();
        r.ridge = Some(t.ridge);
        r.merge_points = merge_points(p, t.is_classifier())?;
        Ok((Arc::new(Typed(t)), r))
    }

    /// [`TabularLearner`] (regressor): one value per `(state, action)`, the exact projection.
    pub fn tabular(p: &RcalParams) -> Result<Made, ParamError> {
        no_builtin_options(p)?;
        let t = TabularLearner::regressor();
        let mut r = p.clone();
        r.merge_points = merge_points(p, t.is_classifier())?;
        Ok((Arc::new(Typed(t)), r))
    }
}

impl ParamGuard for RcalParams {
    /// The booster's numbers (`lambda`, `rounds`, `gamma`, the steps); the learner's options
    /// are checked when the registry makes the learner.
    fn check(&self) -> Result<(), ParamError> {
        self.boost_params().check()?;
        crate::params::positive("step_scale", self.step_scale)?;
        crate::params::non_negative("step_exponent", self.step_exponent)
    }
}

/// The parts of a booster other than its learner, type-erased (what [`BoostLearner::boost`]
/// runs the typed [`Booster`] with).
#[derive(Debug, Clone, Copy)]
pub struct Parts<'a> {
    /// The margin.
    pub margin: &'a dyn Margin,
    /// The regulariser.
    pub regularizer: &'a dyn Regularizer,
    /// The step schedule.
    pub steps: &'a dyn StepSize,
    /// `lambda`, `rounds`, `gamma`.
    pub params: BoostParams,
}

/// A weak learner chosen at run time: it runs the typed [`Booster`] around itself (so the
/// boosting loop stays monomorphic in the learner) with the other parts given as trait
/// objects.
pub trait BoostLearner: Send + Sync + Debug {
    /// Boost with this learner and `parts` on `demos`.
    fn boost(
        &self,
        parts: &Parts<'_>,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
        observer: &mut dyn Observer,
    ) -> Result<Ensemble, BoostError>;

    /// Whether the learner is a classifier ([`WeakLearner::is_classifier`]: the booster
    /// projects on signs, and `merge_points` applies).
    fn is_classifier(&self) -> bool;
}

/// Any [`WeakLearner`] as a [`BoostLearner`].
#[derive(Debug, Clone)]
pub struct Typed<L>(pub L);

impl<L: WeakLearner + Clone> BoostLearner for Typed<L> {
    fn boost(
        &self,
        parts: &Parts<'_>,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
        observer: &mut dyn Observer,
    ) -> Result<Ensemble, BoostError> {
        let booster = Booster {
            learner: self.0.clone(),
            margin: parts.margin,
            regularizer: parts.regularizer,
            steps: parts.steps,
            params: parts.params,
        };
        booster.fit_observed(task, demos, rng, observer)
    }

    fn is_classifier(&self) -> bool {
        self.0.is_classifier()
    }
}

/// RCAL (or boosted classification): the booster as an [`Apprentice`], its parts chosen by
/// name through the [`Registry`](crate::registry::Registry).
///
/// The run's random stream goes to the weak learner (the built-in learners draw nothing, so
/// with them the same data give the same model).
#[derive(Debug, Clone)]
pub struct Rcal {
    name: String,
    params: RcalParams,
    learner: Arc<dyn BoostLearner>,
    margin: Arc<dyn Margin>,
    regularizer: Arc<dyn Regularizer>,
    reported: serde_json::Value,
}

impl Rcal {
    /// The apprentice `name` (`"rcal"`, `"boosted"`, ...) from its parts: the parameters, the
    /// learner, margin and regulariser they name, and the parameters to report (the values
    /// used, with each part's options).
    pub fn from_parts(
        name: impl Into<String>,
        params: RcalParams,
        learner: Arc<dyn BoostLearner>,
        margin: Arc<dyn Margin>,
        regularizer: Arc<dyn Regularizer>,
        reported: serde_json::Value,
    ) -> Self {
        Rcal {
            name: name.into(),
            params,
            learner,
            margin,
            regularizer,
            reported,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &RcalParams {
        &self.params
    }

    /// Fit, the weak learner drawing from `rng`, reporting each boosting round to `observer`.
    pub fn fit_observed(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
        observer: &mut dyn Observer,
    ) -> Result<FittedModel> {
        let ensemble = self.boost(&self.params, task, demos, rng, observer)?;
        Ok(FittedModel::new(
            self.name.clone(),
            self.parameters(),
            task,
            Box::new(ensemble),
        ))
    }

    /// Boost with parameters `p` (this apprentice's, or with other `rounds`).
    fn boost(
        &self,
        p: &RcalParams,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
        observer: &mut dyn Observer,
    ) -> Result<Ensemble> {
        p.check()?;
        let steps = PowerDecay {
            scale: p.step_scale,
            exponent: p.step_exponent,
        };
        let parts = Parts {
            margin: &*self.margin,
            regularizer: &*self.regularizer,
            steps: &steps,
            params: p.boost_params(),
        };
        Ok(self.learner.boost(&parts, task, demos, rng, observer)?)
    }
}

impl Apprentice for Rcal {
    fn name(&self) -> &str {
        &self.name
    }

    fn parameters(&self) -> serde_json::Value {
        self.reported.clone()
    }

    fn fit(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
    ) -> Result<FittedModel> {
        self.fit_observed(task, demos, rng, &mut ())
    }

    /// `"rounds"`: the steps `xi_i` depend on the round index only, so the first `k` rounds of
    /// a fit are the `k`-round fit.
    fn prefix_key(&self) -> Option<&str> {
        Some("rounds")
    }

    /// One fit at the most rounds of `lengths`, cut after each length's rounds
    /// ([`Ensemble::prefixes`]: the prefixes share the weak models); each model reports its own
    /// `rounds`.
    fn fit_prefixes(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
        lengths: &[usize],
    ) -> Result<Vec<FittedModel>> {
        let with_rounds = |rounds| RcalParams {
            rounds,
            ..self.params.clone()
        };
        for &k in lengths {
            with_rounds(k).check()?;
        }
        let Some(&longest) = lengths.iter().max() else {
            return Ok(Vec::new());
        };
        let whole = self.boost(&with_rounds(longest), task, demos, rng, &mut ())?;
        Ok(whole
            .prefixes(lengths)
            .into_iter()
            .zip(lengths)
            .map(|(ensemble, &k)| {
                let mut parameters = self.reported.clone();
                if let Some(p) = parameters.as_object_mut() {
                    p.insert("rounds".into(), k.into());
                }
                FittedModel::new(self.name.clone(), parameters, task, Box::new(ensemble))
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Transition;
    use crate::mdp::{Duplicates, SparseMdp, SparseMdpBuilder};
    use crate::registry::build;
    use serde_json::json;

    fn obj(v: serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
        v.as_object().unwrap().clone()
    }

    /// A 5-state ring: action 0 moves on, action 1 stays; reward 1 in state 4.
    fn ring() -> SparseMdp {
        let mut b = SparseMdpBuilder::new(5, 2, 0.9, Duplicates::Reject).unwrap();
        for s in 0..5 {
            let r = if s == 4 { 1.0 } else { 0.0 };
            b.push(r, &[((s + 1) % 5, 1.0)]).unwrap();
            b.push(r, &[(s, 1.0)]).unwrap();
        }
        b.finish(None).unwrap()
    }

    fn ring_demos() -> Demonstrations {
        let tr = |step, state, action, next_state| Transition {
            trajectory: 0,
            step,
            state,
            action,
            next_state,
        };
        Demonstrations::new(
            vec![
                tr(0, 0, 0, 1),
                tr(1, 1, 0, 2),
                tr(2, 2, 0, 3),
                tr(3, 3, 0, 4),
                tr(4, 4, 1, 4),
            ],
            vec![tr(0, 2, 1, 2)],
        )
        .unwrap()
    }

    #[test]
    fn parameters_have_their_defaults_and_round_trip() {
        let a = build("rcal", &obj(json!({}))).unwrap();
        assert_eq!(a.name(), "rcal");
        let p = a.parameters();
        assert_eq!(p["lambda"], json!(0.1));
        assert_eq!(p["rounds"], json!(30));
        assert_eq!(p["gamma"], json!(null));
        assert_eq!(p["margin"], json!("unit"));
        assert_eq!(p["regularizer"], json!("reward-sparsity"));
        let again = build("rcal", p.as_object().unwrap()).unwrap();
        assert_eq!(again.parameters(), p);
        let b = build("boosted", &obj(json!({"rounds": 7}))).unwrap();
        assert_eq!(b.parameters()["lambda"], json!(0.0));
        assert_eq!(
            build("boosted", b.parameters().as_object().unwrap())
                .unwrap()
                .parameters(),
            b.parameters()
        );
    }

    #[test]
    fn bad_parameters_are_refused_by_name() {
        let err = |name: &str, v: serde_json::Value| build(name, &obj(v)).unwrap_err().to_string();
        assert_eq!(
            err("rcal", json!({"lambda": -1.0})),
            "invalid parameter `lambda` = -1: must be a finite number >= 0"
        );
        assert_eq!(
            err("rcal", json!({"rounds": 0})),
            "invalid parameter `rounds` = 0: must be at least 1"
        );
        let e = err("rcal", json!({"lambdaa": 1.0}));
        assert!(
            e.contains("parameter `lambdaa`") && e.contains("unknown field"),
            "{e}"
        );
        let e = err("rcal", json!({"rounds": -3}));
        assert!(e.contains("parameter `rounds` = -3"), "{e}");
        let e = err("rcal", json!({"margin": "huge"}));
        assert!(e.contains("parameter `margin` = \"huge\""), "{e}");
        let e = err("boosted", json!({"lambda": 0.3}));
        assert!(
            e.contains("`lambda` = 0.3: boosted classification is RCAL with lambda = 0"),
            "{e}"
        );
        let e = err("nope", json!({}));
        assert!(
            e.starts_with("unknown algorithm `nope` (known: rcal, boosted"),
            "{e}"
        );
        let e = err("rcal", json!({"step_scale": 0.0}));
        assert!(e.contains("`step_scale` = 0"), "{e}");
    }

    #[test]
    fn zero_lambda_rcal_is_boosted_and_models_reproduce_and_round_trip() {
        let mdp = ring();
        let task = Task::new(&mdp);
        let demos = ring_demos();
        let mut rng = crate::rng::seeded(0);
        let params = json!({"learner": "tabular", "rounds": 12});
        let boosted = build("boosted", &obj(params.clone())).unwrap();
        let mut p0 = obj(params.clone());
        p0.insert("lambda".into(), json!(0.0));
        let rcal0 = build("rcal", &p0).unwrap();
        let mb = boosted.fit(&task, &demos, &mut rng).unwrap();
        let m0 = rcal0.fit(&task, &demos, &mut rng).unwrap();
        assert_eq!(
            serde_json::to_string(&mb.scorer).unwrap(),
            serde_json::to_string(&m0.scorer).unwrap()
        );
        // same inputs (and any seed: RCAL draws nothing): byte-identical model JSON
        let rcal = build("rcal", &obj(params)).unwrap();
        let m1 = rcal.fit(&task, &demos, &mut crate::rng::seeded(1)).unwrap();
        let m2 = rcal.fit(&task, &demos, &mut crate::rng::seeded(2)).unwrap();
        let j1 = m1.to_json().unwrap();
        assert_eq!(j1, m2.to_json().unwrap());
        assert_ne!(j1, m0.to_json().unwrap());
        // save / load gives the same policy, and the policy imitates the expert on its states
        let back = FittedModel::from_json(&j1).unwrap();
        assert_eq!(back.to_json().unwrap(), j1);
        let policy = m1.policy(&task).unwrap();
        assert_eq!(back.policy(&task).unwrap(), policy);
        assert_eq!(policy.actions(), &[0, 0, 0, 0, 1]);
        assert_eq!(m1.algorithm, "rcal");
        assert_eq!(m1.parameters["rounds"], json!(12));
    }

    #[test]
    fn learner_options_apply_only_where_they_exist() {
        let err = |v: serde_json::Value| build("rcal", &obj(v)).unwrap_err().to_string();
        assert_eq!(
            err(json!({"learner": "linear", "max_depth": 3})),
            "invalid parameter `max_depth` = 3: does not apply to learner `linear`"
        );
        assert_eq!(
            err(json!({"ridge": 0.5})),
            "invalid parameter `ridge` = 0.5: does not apply to learner `tree`"
        );
        assert!(err(json!({"criterion": "squared_error"})).contains("`criterion`"));
        assert!(err(json!({"learner": "stump", "min_samples_split": 4})).contains("stump"));
        assert!(err(json!({"max_depth": 0})).contains("`max_depth` = 0"));
        assert!(err(json!({"learner": "forest"})).contains("parameter `learner` = \"forest\""));
        // resolved values are reported, and rebuild the same apprentice
        let p = build("rcal", &obj(json!({"max_depth": 3})))
            .unwrap()
            .parameters();
        assert_eq!(p["learner"], json!("tree"));
        assert_eq!(p["max_depth"], json!(3));
        assert_eq!(p["min_samples_split"], json!(10));
        assert_eq!(p["min_samples_leaf"], json!(1));
        assert_eq!(p["criterion"], json!("gini"));
        assert_eq!(p["ridge"], json!(null));
        assert_eq!(p["min_weight_fraction_leaf"], json!(0.0));
        assert_eq!(p["action_encoding"], json!("categorical"));
        assert_eq!(p["merge_points"], json!(false));
        // merge_points applies to classifiers only; the tree options to trees only
        assert!(
            err(json!({"learner": "regression-tree", "merge_points": true}))
                .contains("`merge_points` = true: applies to classifiers only")
        );
        assert!(err(json!({"learner": "linear", "action_encoding": "onehot"})).contains("linear"));
        assert!(err(json!({"min_weight_fraction_leaf": 0.7})).contains("[0, 0.5]"));
        assert!(err(json!({"action_encoding": "binary"})).contains("`action_encoding`"));
        let p = build(
            "rcal",
            &obj(json!({"learner": "stump", "action_encoding": "ordinal"})),
        )
        .unwrap()
        .parameters();
        assert_eq!(
            (&p["action_encoding"], &p["merge_points"], &p["max_depth"]),
            (&json!("ordinal"), &json!(false), &json!(null))
        );
        let p = build("rcal", &obj(json!({"learner": "regression-tree"})))
            .unwrap()
            .parameters();
        assert_eq!(p["merge_points"], json!(null));
        assert_eq!(p["criterion"], json!("squared_error"));
        let p = build("rcal", &obj(json!({"learner": "linear"})))
            .unwrap()
            .parameters();
        assert_eq!(p["ridge"], json!(1e-3));
        assert_eq!(
            build("rcal", p.as_object().unwrap()).unwrap().parameters(),
            p
        );
    }

    #[test]
    fn every_learner_boosts_and_its_model_round_trips() {
        let mdp = ring();
        let task = Task::new(&mdp);
        let demos = ring_demos();
        for learner in ["tree", "stump", "regression-tree", "linear", "tabular"] {
            let a = build("rcal", &obj(json!({"learner": learner, "rounds": 5}))).unwrap();
            let m = a.fit(&task, &demos, &mut crate::rng::seeded(0)).unwrap();
            let json = m.to_json().unwrap();
            let back = FittedModel::from_json(&json).unwrap();
            assert_eq!(back.to_json().unwrap(), json, "{learner}");
            assert_eq!(
                back.scores(&task).unwrap(),
                m.scores(&task).unwrap(),
                "{learner}"
            );
            assert!(json.contains("\"type\":\"ensemble\""), "{learner}");
        }
    }

    #[test]
    fn a_mixed_ensemble_built_from_parts_saves_and_loads() {
        use crate::boosting::Ensemble;
        use crate::learners::{Rows, WeakModel};
        let mdp = ring();
        let task = Task::new(&mdp);
        // rows: state features x = s, action 0 good (+1) on states 0..3, bad on 4
        let features = ndarray::Array2::from_shape_fn((10, 1), |(i, _)| (i % 5) as f64);
        let actions: Vec<usize> = (0..10).map(|i| i / 5).collect();
        let targets: Vec<f64> = (0..10)
            .map(|i| {
                if (i % 5 == 4) == (i / 5 == 0) {
                    -1.0
                } else {
                    1.0
                }
            })
            .collect();
        let rows = Rows {
            features: features.view(),
            actions: &actions,
            num_actions: 2,
            targets: &targets,
            weights: &[1.0; 10],
        };
        let tree = ClassificationTree::default()
            .with_min_samples_split(2)
            .fit(&rows, &mut crate::rng::seeded(0))
            .unwrap();
        let linear = LinearLeastSquares::default()
            .fit(&rows, &mut crate::rng::seeded(0))
            .unwrap();
        let table = TabularLearner::regressor()
            .fit(&rows, &mut crate::rng::seeded(0))
            .unwrap();
        // q(s, a) = -(1 k_tree + 0.5 k_linear + 0.25 k_table)
        let expected: Vec<f64> = (0..10)
            .map(|p| {
                let (x, a) = ([(p / 2) as f64], p % 2);
                -(tree.predict(&x, a) + 0.5 * linear.predict(&x, a) + 0.25 * table.predict(&x, a))
            })
            .collect();
        let terms: Vec<(f64, Box<dyn WeakModel>)> = vec![
            (1.0, Box::new(tree)),
            (0.5, Box::new(linear)),
            (0.25, Box::new(table)),
        ];
        let ensemble = Ensemble::new(2, 1, terms);
        let model = FittedModel::new("custom", json!({}), &task, Box::new(ensemble));
        let json = model.to_json().unwrap();
        for name in ["classification_tree", "linear", "tabular_cells"] {
            assert!(json.contains(&format!("\"type\":\"{name}\"")), "{name}");
        }
        let back = FittedModel::from_json(&json).unwrap();
        for (got, want) in model.scores(&task).unwrap().iter().zip(&expected) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert_eq!(back.scores(&task).unwrap(), model.scores(&task).unwrap());
    }
}
