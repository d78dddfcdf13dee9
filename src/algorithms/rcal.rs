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
    BoostError, BoostParams, Booster, Ensemble, Margin, PowerDecay, Regularizer, RoundObserver,
    StepSize,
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
/// | `steps` | `"power-decay"` | the step schedule, by its registry name |
/// | `step_scale`, `step_exponent` | 1, 1 | `power-decay`: steps `xi_i = step_scale / (i+1)^step_exponent` |
/// | `learner` | `"tree"` | `"tree"`, `"stump"`, `"regression-tree"`, `"linear"`, `"tabular"` |
/// | `max_depth` | `null`: no cap | trees: the maximum depth, `>= 1` |
/// | `min_samples_split` | `null`: 10 | trees: the fewest rows (by count) of a node that splits |
/// | `min_samples_leaf` | `null`: 1 | trees, stumps: the fewest rows of a leaf |
/// | `min_weight_fraction_leaf` | `null`: 0 | trees, stumps: the smallest fraction of the round's total row weight a leaf holds, in `[0, 0.5]` |
/// | `criterion` | `null`: gini (squared error for the regression tree) | trees, stumps: `"gini"`, `"entropy"`, `"squared-error"` |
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
    /// The step schedule, by its registry name. Default `"power-decay"` (its options are
    /// `step_scale` and `step_exponent`). Not serialised when it is the default, so the
    /// parameters saved with the default schedule keep their bytes.
    #[serde(skip_serializing_if = "is_power_decay")]
    pub steps: String,
    /// `power-decay`: the first step `xi_0`. Default 1.
    pub step_scale: f64,
    /// `power-decay`: the decay exponent of the steps. Default 1 (`xi_i = 1/(i+1)`).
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
            steps: POWER_DECAY.into(),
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

/// The registry name of the default step schedule, [`PowerDecay`] with `step_scale` and
/// `step_exponent` of [`RcalParams`] as its options.
pub const POWER_DECAY: &str = "power-decay";

/// Whether `name` is the default schedule's (then `steps` is not serialised).
fn is_power_decay(name: &str) -> bool {
    name == POWER_DECAY
}

impl RcalParams {
    /// The default schedule, [`PowerDecay`], with this `step_scale` and `step_exponent`.
    pub fn power_decay(&self) -> PowerDecay {
        PowerDecay {
            scale: self.step_scale,
            exponent: self.step_exponent,
        }
    }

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

/// The built-in learners' options of [`RcalParams`] with their values, `None` when unset.
fn builtin_options(p: &RcalParams) -> [(&'static str, Option<String>); 7] {
    let text = |v: &dyn ToString| v.to_string();
    [
        ("max_depth", p.max_depth.as_ref().map(|v| text(v))),
        (
            "min_samples_split",
            p.min_samples_split.as_ref().map(|v| text(v)),
        ),
        (
            "min_samples_leaf",
            p.min_samples_leaf.as_ref().map(|v| text(v)),
        ),
        (
            "min_weight_fraction_leaf",
            p.min_weight_fraction_leaf.as_ref().map(|v| text(v)),
        ),
        ("criterion", p.criterion.as_ref().map(|v| text(v))),
        (
            "action_encoding",
            p.action_encoding.as_ref().map(|v| text(v)),
        ),
        ("ridge", p.ridge.as_ref().map(|v| text(v))),
    ]
}

/// The first built-in learner option of `p` that is set and not in `allowed`, refused for
/// `p.learner`; `Ok(())` when there is none.
fn refuse_options_except(p: &RcalParams, allowed: &[&str]) -> Result<(), ParamError> {
    let first = builtin_options(p).into_iter().find_map(|(name, value)| {
        value
            .filter(|_| !allowed.contains(&name))
            .map(|v| (name, v))
    });
    match first {
        Some((name, value)) => Err(ParamError::new(
            name,
            value,
            format!("does not apply to learner `{}`", p.learner),
        )),
        None => Ok(()),
    }
}

/// The built-in learners' options of [`RcalParams`] (`max_depth`, `min_samples_split`,
/// `min_samples_leaf`, `min_weight_fraction_leaf`, `criterion`, `action_encoding`, `ridge`):
/// `Ok(())` when none is set, else the first one set, refused for `learner`. (`merge_points` is
/// a booster option, checked by [`merge_points`] against the learner's kind.)
pub fn no_builtin_options(p: &RcalParams) -> Result<(), ParamError> {
    refuse_options_except(p, &[])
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

    /// The options of the grown trees (every built-in option but `ridge`).
    const TREE_OPTIONS: &[&str] = &[
        "max_depth",
        "min_samples_split",
        "min_samples_leaf",
        "min_weight_fraction_leaf",
        "criterion",
        "action_encoding",
    ];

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

    /// A grown tree (`t` with `p`'s tree options) or a stump (`grown = false`), checked and
    /// reported.
    fn tree_learner<T>(p: &RcalParams, t: T, grown: bool) -> Result<Made, ParamError>
    where
        T: WeakLearner + ParamGuard + Clone + TreeLearner + 'static,
    {
        let allowed = if grown {
            TREE_OPTIONS
        } else {
            &TREE_OPTIONS[2..]
        };
        refuse_options_except(p, allowed)?;
        let defaults = t.tree_params();
        let t = t.with_tree_params(p.tree_params(defaults));
        t.check()?;
        let r = report_tree(p, &t.tree_params(), grown, t.is_classifier())?;
        Ok((Arc::new(Typed(t)), r))
    }

    /// The tree learners' shared options, read and set.
    trait TreeLearner: Sized {
        fn tree_params(&self) -> TreeParams;
        fn with_tree_params(self, t: TreeParams) -> Self;
    }

    macro_rules! tree_learner {
        ($($t:ty),*) => {$(
            impl TreeLearner for $t {
                fn tree_params(&self) -> TreeParams {
                    self.params
                }
                fn with_tree_params(self, t: TreeParams) -> Self {
                    self.with_params(t)
                }
            }
        )*};
    }
    tree_learner!(ClassificationTree, RegressionTree, Stump);

    /// [`ClassificationTree`]: the paper's weighted CART classification tree.
    pub fn tree(p: &RcalParams) -> Result<Made, ParamError> {
        tree_learner(p, ClassificationTree::default(), true)
    }

    /// [`RegressionTree`]: a weighted CART regression tree.
    pub fn regression_tree(p: &RcalParams) -> Result<Made, ParamError> {
        tree_learner(p, RegressionTree::default(), true)
    }

    /// [`Stump`]: a depth-1 tree (a regressor with `criterion = squared-error`).
    pub fn stump(p: &RcalParams) -> Result<Made, ParamError> {
        tree_learner(p, Stump::default(), false)
    }

    /// [`LinearLeastSquares`]: ridge least squares, one linear function of the state per action.
    pub fn linear(p: &RcalParams) -> Result<Made, ParamError> {
        refuse_options_except(p, &["ridge"])?;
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
        observer: &mut dyn RoundObserver,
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
        observer: &mut dyn RoundObserver,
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
    steps: Arc<dyn StepSize>,
    reported: serde_json::Value,
}

impl Rcal {
    /// The apprentice `name` (`"rcal"`, `"boosted"`, ...) from its parts: the parameters, the
    /// learner, margin, regulariser and step schedule they name, and the parameters to report
    /// (the values used, with each part's options).
    pub fn from_parts(
        name: impl Into<String>,
        params: RcalParams,
        learner: Arc<dyn BoostLearner>,
        margin: Arc<dyn Margin>,
        regularizer: Arc<dyn Regularizer>,
        steps: Arc<dyn StepSize>,
        reported: serde_json::Value,
    ) -> Self {
        Rcal {
            name: name.into(),
            params,
            learner,
            margin,
            regularizer,
            steps,
            reported,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &RcalParams {
        &self.params
    }

    /// The reported parameters as a fitted model saves them: without `steps` when it is the
    /// default `power-decay`, so that models keep the bytes they had before schedules were
    /// chosen by name.
    fn saved_parameters(&self) -> serde_json::Value {
        let mut parameters = self.reported.clone();
        if let Some(p) = parameters.as_object_mut()
            && p.get("steps").and_then(|v| v.as_str()) == Some(POWER_DECAY)
        {
            p.remove("steps");
        }
        parameters
    }

    /// Fit, the weak learner drawing from `rng`, reporting each boosting round to `observer`.
    pub fn fit_observed(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
        observer: &mut dyn RoundObserver,
    ) -> Result<FittedModel> {
        let ensemble = self.boost(&self.params, task, demos, rng, observer)?;
        Ok(FittedModel::new(
            self.name.clone(),
            self.saved_parameters(),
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
        observer: &mut dyn RoundObserver,
    ) -> Result<Ensemble> {
        p.check()?;
        let parts = Parts {
            margin: &*self.margin,
            regularizer: &*self.regularizer,
            steps: &*self.steps,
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
                let mut parameters = self.saved_parameters();
                if let Some(p) = parameters.as_object_mut() {
                    p.insert("rounds".into(), k.into());
                }
                FittedModel::new(self.name.clone(), parameters, task, Box::new(ensemble))
            })
            .collect())
    }
}
