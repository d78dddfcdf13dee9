//! Functional-gradient boosting of the RCAL objective (the paper's Algorithm 2).
//!
//! [`Booster`] minimises, over score functions `q(s, a)`,
//!
//! ```text
//! J_W(q) = 1/N_E sum_i [ max_a ( q(s_i, a) + l(s_i, a_i, a) ) - q(s_i, a_i) ]  +  lambda W(q)
//! ```
//!
//! by projected subgradient descent in function space: `q_0 = 0`; at round `i` the subgradient
//! of `J_W` at the data points (a sum of point masses, see [`Objective::evaluate`]) is projected
//! on the weak learner's class, and `q_{i+1} = q_i - xi_i k_i`. It is generic over four small
//! traits, each easy to implement outside the crate:
//!
//! | part | trait | built-ins (default first) |
//! |---|---|---|
//! | weak learner | [`WeakLearner`] | the learners in [`crate::learners`] |
//! | margin `l(s, a_E, a)` | [`Margin`] | [`UnitMargin`], [`ZeroMargin`] |
//! | regulariser `W(q)` | [`Regularizer`] | [`RewardSparsity`], [`NoRegularizer`] |
//! | steps `xi_i` | [`StepSize`] | [`Harmonic`] (`1/(i+1)`), [`Constant`], [`PowerDecay`] |
//!
//! Parameters ([`BoostParams`], checked at fit): `lambda = 0.1`, `rounds = 30`, `gamma` = the
//! MDP's. Boosted classification (Ratliff et al.) is the same booster with `lambda = 0`.
//!
//! ## The projection
//! The subgradient's point masses become the learner's rows, with the state's features and the
//! action as inputs, every weight scaled by `N_E` (so `w_E = 1`, `w_P = lambda N_E / N_P`, as in
//! the paper):
//!
//! - a **classifier** ([`WeakLearner::is_classifier`]) gets, by default (`merge_points = false`),
//!   the paper's training set `D_C` literally: **one row per point mass** of the table in
//!   `algorithms.md` (two per expert transition, two per `D_P` transition whose `sgn(R_hat_j)` is
//!   not 0), with target the sign of the mass and weight `N_E |mass|`, in the order the masses
//!   are added (expert transitions, then `D_P`). Repeated visits are separate rows, so a tree's
//!   count-based stopping rule (`min_samples_split = 10`) counts them as the paper's does. With
//!   `merge_points = true` the masses that fall on one `(state, action)` cell are merged into one
//!   row of net signed weight `g` (target `sgn(g)`, weight `N_E |g|`; cells whose masses cancel
//!   are dropped): the same `<k, g>` for every `k`, but far fewer rows. Either way `k` is in
//!   `{-1, +1}`: the paper's choice, maximising `<k, g>` over the class;
//! - a **regressor** always gets the merged cells (`merge_points` does not apply: one row per
//!   mass would divide each cell's value by its number of masses), target `N_E g` and weight 1:
//!   an (unweighted) least-squares fit of the
//!   subgradient's values at the data points, the `L2` projection. The factor `N_E` makes a step
//!   mean the same as with a classifier: a cell holding one expert mass (`g = +-1/N_E`) has
//!   target `+-1`, the value a classifier would give it, so the same `xi_i` moves `q` there by
//!   about `xi_i` either way.
//!
//! Every round's rows lie on the data points: the booster asks the learner for one
//! [`RoundFitter`](crate::learners::RoundFitter) per fit
//! ([`WeakLearner::round_fitter`]), which fits each round's [`PointRows`] (the built-in trees
//! encode the points' features once; any other learner gets each round's features gathered,
//! as [`WeakLearner::fit`] needs them).
//!
//! ## Tie rules and caching
//! Every argmax (`a*_i`, `b*_j`, the final policy) breaks ties to the lowest action index
//! ([`argmax_lowest`](crate::solve::argmax_lowest)), and `sgn(0) = 0`: at `q_0 = 0` every
//! empirical reward is 0, so the reward-sparsity term adds nothing in round 0, and `a*_i` is the
//! lowest action other than `a_i` (all of them tie). `q` is cached at the data points and updated
//! with each new weak model only, never re-evaluated from the whole ensemble. The fitted
//! [`Ensemble`] keeps that cache: its scores over a task's states copy it at the data points
//! (the same sums, bit for bit) and walk the trees at the other states only (a saved and loaded
//! ensemble walks every state, with the same results).
//!
//! ## Progress
//! The library never prints; attach a [`RoundObserver`] to [`Booster::fit_observed`] to see `J`,
//! `W`, `J_W` and the expert-action accuracy on `D_E` after every round.
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014.
//! - N. Ratliff, D. Bradley, J. A. Bagnell, J. Chestnutt. Boosting structured prediction for
//!   imitation learning. In *Advances in NIPS 19*, 2007.
//! - L. Mason, J. Baxter, P. Bartlett, M. Frean. Boosting algorithms as gradient descent. In
//!   *Advances in NIPS 12*, 2000.
//! - J. H. Friedman. Greedy function approximation: a gradient boosting machine. *Annals of
//!   Statistics* 29(5), 2001.

mod ensemble;
mod margin;
mod objective;
mod regularizer;
mod steps;

pub use ensemble::{Ensemble, SharedModel};
pub use margin::{Margin, UnitMargin, ZeroMargin};
pub use objective::{
    CANCELLATION_TOLERANCE, DataPoints, Objective, PointMasses, PointScores, RegularizerContext,
    Stats, Subgradient,
};
pub use regularizer::{NoRegularizer, Regularizer, RewardSparsity, sign};
pub use steps::{Constant, Harmonic, PowerDecay, StepSize};

use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::data::{DataError, Demonstrations};
use crate::learners::{LearnerError, PointRows, WeakLearner, WeakModel};
use crate::mdp::Task;
use crate::params::{ParamError, ParamGuard};

/// A boosting run failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BoostError {
    /// An invalid parameter.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Demonstrations that do not fit the task.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The weak learner refused the rows of a round.
    #[error("round {round}: the weak learner failed: {source}")]
    Learner {
        /// The round, from 0.
        round: usize,
        /// Why.
        source: LearnerError,
    },
    /// A step `xi_i` that is not finite and `> 0`.
    #[error("round {round}: step {step} is invalid (steps must be finite and > 0)")]
    Step {
        /// The round.
        round: usize,
        /// The step.
        step: f64,
    },
    /// A weak model returned a non-finite value.
    #[error("round {round}: the weak model's value at state {state}, action {action} is {value}")]
    Model {
        /// The round.
        round: usize,
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// The value.
        value: f64,
    },
    /// A margin, regulariser or size problem, with its message.
    #[error("{0}")]
    Other(String),
}

/// The booster's numeric parameters.
///
/// | field | default | range |
/// |---|---|---|
/// | `lambda` | 0.1 | finite, `>= 0` (0: boosted classification) |
/// | `rounds` | 30 | `>= 1` |
/// | `gamma` | `None`: the MDP's discount | `[0, 1)` |
/// | `merge_points` | `false`: the paper's `D_C`, one row per point mass | classifiers only (see [the projection](self#the-projection)) |
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoostParams {
    /// The weight `lambda` of the regulariser. Default 0.1.
    pub lambda: f64,
    /// The number `T` of boosting rounds (weak models). Default 30.
    pub rounds: usize,
    /// The discount of the empirical rewards; `None` (the default) takes the MDP's.
    pub gamma: Option<f64>,
    /// A classifier's rows: `false` (default) one per point mass (the paper's literal `D_C`),
    /// `true` one per `(state, action)` cell with the masses' net weight.
    pub merge_points: bool,
}

impl Default for BoostParams {
    fn default() -> Self {
        BoostParams {
            lambda: 0.1,
            rounds: 30,
            gamma: None,
            merge_points: false,
        }
    }
}

impl ParamGuard for BoostParams {
    fn check(&self) -> Result<(), ParamError> {
        crate::params::non_negative("lambda", self.lambda)?;
        crate::params::count_at_most("rounds", self.rounds, crate::limits::MAX_ROUNDS)?;
        if let Some(g) = self.gamma {
            crate::params::discount("gamma", g)?;
        }
        Ok(())
    }
}

/// What a [`RoundObserver`] sees after each round.
#[derive(Debug, Clone, Copy)]
pub struct Round<'a> {
    /// The round `i`, from 0.
    pub round: usize,
    /// Its step `xi_i`.
    pub step: f64,
    /// The number of training rows the weak learner got (point masses, or non-zero merged
    /// cells with `merge_points`).
    pub rows: usize,
    /// The objective at `q_{i+1}`.
    pub stats: Stats,
    /// `q_{i+1}` at the data points.
    pub scores: PointScores<'a>,
}

/// Watches a boosting run. Every hook has a default that does nothing.
pub trait RoundObserver {
    /// Called once before the first round, with the objective at `q_0 = 0`.
    fn start(&mut self, stats: &Stats) {
        let _ = stats;
    }
    /// Called after each round.
    fn round(&mut self, round: &Round<'_>) {
        let _ = round;
    }
    /// Called when the run stops before `rounds` because the subgradient vanished at every data
    /// point (a stationary point: every further weak model would be zero), with the round that
    /// was not run.
    fn stationary(&mut self, round: usize) {
        let _ = round;
    }
}

/// The observer that watches nothing.
impl RoundObserver for () {}

/// The old name of [`RoundObserver`] (the experiments' observer is
/// [`RunObserver`](crate::experiments::RunObserver)): an `impl Observer` still works, as a
/// [`RoundObserver`].
#[deprecated(since = "0.1.0", note = "renamed `RoundObserver`")]
pub trait Observer {
    /// See [`RoundObserver::start`].
    fn start(&mut self, stats: &Stats) {
        let _ = stats;
    }
    /// See [`RoundObserver::round`].
    fn round(&mut self, round: &Round<'_>) {
        let _ = round;
    }
    /// See [`RoundObserver::stationary`].
    fn stationary(&mut self, round: usize) {
        let _ = round;
    }
}

#[allow(deprecated)]
impl<T: Observer + ?Sized> RoundObserver for T {
    fn start(&mut self, stats: &Stats) {
        Observer::start(self, stats)
    }
    fn round(&mut self, round: &Round<'_>) {
        Observer::round(self, round)
    }
    fn stationary(&mut self, round: usize) {
        Observer::stationary(self, round)
    }
}

/// An observer that records the objective at `q_0` and after every round.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct History {
    /// `stats[0]` at `q_0`, `stats[i + 1]` after round `i`.
    pub stats: Vec<Stats>,
    /// The number of training rows of each round.
    pub rows: Vec<usize>,
    /// The round at which the run stopped early, if it did.
    pub stationary: Option<usize>,
}

impl RoundObserver for History {
    fn start(&mut self, stats: &Stats) {
        self.stats.push(*stats);
    }
    fn round(&mut self, round: &Round<'_>) {
        self.stats.push(round.stats);
        self.rows.push(round.rows);
    }
    fn stationary(&mut self, round: usize) {
        self.stationary = Some(round);
    }
}

/// The functional-gradient booster of `J_W` (Algorithm 2), generic over its parts.
///
/// ```no_run
/// # use rcal::boosting::{Booster, RewardSparsity, Harmonic, UnitMargin};
/// # fn demo<L: rcal::learners::WeakLearner>(learner: L, task: &rcal::mdp::Task<'_>,
/// #         demos: &rcal::data::Demonstrations) -> Result<(), rcal::boosting::BoostError> {
/// let booster = Booster::new(learner).lambda(0.1).rounds(30); // the paper's defaults
/// let ensemble = booster.fit(task, demos, &mut rcal::rng::seeded(0))?;
/// let policy = ensemble.policy(task); // greedy in q_T, ties to the lowest action
/// # Ok(()) }
/// ```
///
/// A booster is also an [`Apprentice`](crate::model::Apprentice) (when its parts serialise, for
/// the parameters it reports), so the experiments and user code can run it like any algorithm.
#[derive(Debug, Clone)]
pub struct Booster<L, M = UnitMargin, R = RewardSparsity, S = Harmonic> {
    /// The weak learner.
    pub learner: L,
    /// The margin.
    pub margin: M,
    /// The regulariser.
    pub regularizer: R,
    /// The step-size schedule.
    pub steps: S,
    /// `lambda`, `rounds`, `gamma`.
    pub params: BoostParams,
}

impl<L: WeakLearner> Booster<L> {
    /// RCAL with the paper's parts and defaults around `learner`: unit margin, reward sparsity,
    /// `xi_i = 1/(i+1)`, `lambda = 0.1`, 30 rounds, the MDP's `gamma`.
    pub fn new(learner: L) -> Self {
        Booster {
            learner,
            margin: UnitMargin,
            regularizer: RewardSparsity,
            steps: Harmonic,
            params: BoostParams::default(),
        }
    }
}

impl<L, M, R, S> Booster<L, M, R, S>
where
    L: WeakLearner,
    M: Margin,
    R: Regularizer,
    S: StepSize,
{
    /// Set `lambda`.
    pub fn lambda(mut self, lambda: f64) -> Self {
        self.params.lambda = lambda;
        self
    }

    /// Set the number of rounds.
    pub fn rounds(mut self, rounds: usize) -> Self {
        self.params.rounds = rounds;
        self
    }

    /// Set the discount of the empirical rewards (`None`: the MDP's).
    pub fn gamma(mut self, gamma: Option<f64>) -> Self {
        self.params.gamma = gamma;
        self
    }

    /// Merge coincident point masses into one row (`true`), or train a classifier on one row per
    /// point mass, the paper's `D_C` (`false`, the default).
    pub fn merge_points(mut self, merge: bool) -> Self {
        self.params.merge_points = merge;
        self
    }

    /// Replace the margin.
    pub fn with_margin<M2: Margin>(self, margin: M2) -> Booster<L, M2, R, S> {
        Booster {
            learner: self.learner,
            margin,
            regularizer: self.regularizer,
            steps: self.steps,
            params: self.params,
        }
    }

    /// Replace the regulariser.
    pub fn with_regularizer<R2: Regularizer>(self, regularizer: R2) -> Booster<L, M, R2, S> {
        Booster {
            learner: self.learner,
            margin: self.margin,
            regularizer,
            steps: self.steps,
            params: self.params,
        }
    }

    /// Replace the step-size schedule.
    pub fn with_steps<S2: StepSize>(self, steps: S2) -> Booster<L, M, R, S2> {
        Booster {
            learner: self.learner,
            margin: self.margin,
            regularizer: self.regularizer,
            steps,
            params: self.params,
        }
    }

    /// Replace the weak learner.
    pub fn with_learner<L2: WeakLearner>(self, learner: L2) -> Booster<L2, M, R, S> {
        Booster {
            learner,
            margin: self.margin,
            regularizer: self.regularizer,
            steps: self.steps,
            params: self.params,
        }
    }

    /// Boost on `demos` in `task`, the weak learner drawing from `rng` (the run's random
    /// stream); see [`fit_observed`](Self::fit_observed).
    pub fn fit(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
    ) -> Result<Ensemble, BoostError> {
        self.fit_observed(task, demos, rng, &mut ())
    }

    /// Boost on `demos` in `task`, reporting each round to `observer`.
    ///
    /// Checks the parameters and the demonstrations first (nothing is fitted on bad input). Runs
    /// `rounds` rounds, or fewer if the subgradient vanishes at every data point (then every
    /// further weak model would be zero; the observer's `stationary` hook is called).
    pub fn fit_observed(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
        observer: &mut dyn RoundObserver,
    ) -> Result<Ensemble, BoostError> {
        self.params.check()?;
        let gamma = self.params.gamma.unwrap_or(task.gamma());
        let objective = Objective::new(
            task,
            demos,
            &self.margin,
            &self.regularizer,
            self.params.lambda,
            gamma,
        )?;
        let points = objective.points();
        let (np, na, dim) = (points.len(), task.num_actions(), task.feature_dim());
        let ne = objective.num_expert() as f64;
        let classifier = self.learner.is_classifier();
        // The paper's D_C: one row per point mass (classifiers, unless merging is asked for).
        let literal = classifier && !self.params.merge_points;

        let mut q = vec![0.0; np * na];
        let mut grad = if literal {
            Subgradient::recording(np, na)
        } else {
            Subgradient::new(np, na)
        };
        let stats = objective.evaluate(&q, Some(&mut grad))?;
        observer.start(&stats);

        let mut terms: Vec<(f64, Box<dyn WeakModel>)> = Vec::with_capacity(self.params.rounds);
        // Every round's rows lie on the data points: the learner may prepare them once.
        let mut fitter = self.learner.round_fitter(points.feature_rows());
        let (mut point, mut actions, mut targets, mut weights) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut k_all = vec![0.0; np * na];
        for round in 0..self.params.rounds {
            let step = self.steps.step(round);
            if !(step.is_finite() && step > 0.0) {
                return Err(BoostError::Step { round, step });
            }
            point.clear();
            actions.clear();
            targets.clear();
            weights.clear();
            // A stationary point (the net subgradient vanishes at every cell) stops the run in
            // either mode.
            if grad.rows().next().is_none() {
                observer.stationary(round);
                break;
            }
            if literal {
                for (p, a, g) in grad.masses() {
                    point.push(p);
                    actions.push(a);
                    targets.push(sign(g));
                    weights.push(ne * g.abs());
                }
            } else {
                for (p, a, g) in grad.rows() {
                    point.push(p);
                    actions.push(a);
                    if classifier {
                        targets.push(sign(g));
                        weights.push(ne * g.abs());
                    } else {
                        targets.push(ne * g);
                        weights.push(1.0);
                    }
                }
            }
            let rows = PointRows {
                point: &point,
                actions: &actions,
                num_actions: na,
                targets: &targets,
                weights: &weights,
            };
            let model = fitter
                .fit(&rows, rng)
                .map_err(|source| BoostError::Learner { round, source })?;
            // Every point at once: the trees walk their rows down together.
            model.predict_rows(points.feature_rows(), &mut k_all);
            for (c, (qa, &k)) in q.iter_mut().zip(&k_all).enumerate() {
                if !k.is_finite() {
                    return Err(BoostError::Model {
                        round,
                        state: points.state(c / na),
                        action: c % na,
                        value: k,
                    });
                }
                *qa -= step * k;
            }
            terms.push((step, Box::new(model)));
            grad.clear();
            let last = round + 1 == self.params.rounds;
            let stats = objective.evaluate(&q, (!last).then_some(&mut grad))?;
            observer.round(&Round {
                round,
                step,
                rows: actions.len(),
                stats,
                scores: PointScores::new(points, &q),
            });
        }
        // q at the data points is the ensemble's there (every term, added in order): the final
        // policy need not walk the trees at those states again.
        Ok(Ensemble::new(na, dim, terms).with_point_scores(
            &(0..np).map(|p| points.state(p)).collect::<Vec<_>>(),
            points.feature_rows(),
            &q,
        ))
    }
}

/// The booster as an algorithm: `name()` is `"rcal"` (`"boosted"` when `lambda = 0`), the
/// parameters are `lambda`, `rounds`, `gamma` and each part serialised under `learner`, `margin`,
/// `regularizer`, `steps`.
impl<L, M, R, S> crate::model::Apprentice for Booster<L, M, R, S>
where
    L: WeakLearner + Serialize,
    M: Margin + Serialize,
    R: Regularizer + Serialize,
    S: StepSize + Serialize,
{
    fn name(&self) -> &str {
        if self.params.lambda == 0.0 {
            "boosted"
        } else {
            "rcal"
        }
    }

    fn parameters(&self) -> serde_json::Value {
        let part = |v: Result<serde_json::Value, serde_json::Error>| v.unwrap_or_default();
        serde_json::json!({
            "lambda": self.params.lambda,
            "rounds": self.params.rounds,
            "gamma": self.params.gamma,
            "learner": part(serde_json::to_value(&self.learner)),
            "margin": part(serde_json::to_value(&self.margin)),
            "regularizer": part(serde_json::to_value(&self.regularizer)),
            "steps": part(serde_json::to_value(&self.steps)),
        })
    }

    fn fit(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
    ) -> crate::Result<crate::model::FittedModel> {
        let ensemble = Booster::fit(self, task, demos, rng)?;
        Ok(crate::model::FittedModel::new(
            crate::model::Apprentice::name(self),
            crate::model::Apprentice::parameters(self),
            task,
            Box::new(ensemble),
        ))
    }
}

#[cfg(test)]
mod tests;
