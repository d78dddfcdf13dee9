//! The RCAL objective `J_W` at the data points: its value and its subgradient point masses.
//!
//! Every quantity of the objective depends on the score function `q` only through its values at
//! the **data points**: the distinct states that appear in `D_E` and `D_P` (as a state or a next
//! state), with every action. [`DataPoints`] numbers them, [`PointScores`] is `q` there, and
//! [`Objective::evaluate`] returns `J`, `W`, `J_W` and, on request, the subgradient of `J_W` as
//! merged point masses ([`Subgradient`]).

use ndarray::{Array2, ArrayView2};

use super::{BoostError, Margin, Regularizer};
use crate::base::argmax_lowest;
use crate::data::{DataError, Demonstrations, Transition};
use crate::mdp::Task;

const NO_POINT: u32 = u32::MAX;

/// The distinct states of a dataset, numbered in order of first appearance.
///
/// The order is: for each transition of `D_E`, then of the non-expert part of `D_P`, its state,
/// then its next state. Point `p` is the state [`state(p)`](Self::state) with features
/// [`features(p)`](Self::features).
#[derive(Debug, Clone)]
pub struct DataPoints {
    states: Vec<usize>,
    lookup: Vec<u32>,
    features: Array2<f64>,
    num_actions: usize,
}

impl DataPoints {
    /// The data points of `demos` in `task` (the transitions must already be validated).
    pub fn new(task: &Task<'_>, demos: &Demonstrations) -> Self {
        let mut lookup = vec![NO_POINT; task.num_states()];
        let mut states = Vec::new();
        for t in demos.dynamics() {
            for s in [t.state, t.next_state] {
                if lookup[s] == NO_POINT {
                    lookup[s] = states.len() as u32;
                    states.push(s);
                }
            }
        }
        let all = task.features();
        let features =
            Array2::from_shape_fn((states.len(), all.ncols()), |(p, k)| all[[states[p], k]]);
        DataPoints {
            states,
            lookup,
            features,
            num_actions: task.num_actions(),
        }
    }

    /// The number of points (distinct states).
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// The state of point `p`.
    pub fn state(&self, p: usize) -> usize {
        self.states[p]
    }

    /// The point of `state`, if it is in the data.
    pub fn point(&self, state: usize) -> Option<usize> {
        match self.lookup.get(state) {
            Some(&p) if p != NO_POINT => Some(p as usize),
            _ => None,
        }
    }

    /// The features of point `p`.
    pub fn features(&self, p: usize) -> &[f64] {
        let dim = self.features.ncols();
        &self.features.as_slice().expect("standard layout")[p * dim..(p + 1) * dim]
    }

    /// The features of every point, one row per point.
    pub fn feature_rows(&self) -> ArrayView2<'_, f64> {
        self.features.view()
    }

    /// The length of a point's features.
    pub fn feature_dim(&self) -> usize {
        self.features.ncols()
    }
}

/// `q` at the data points: `values[p * num_actions + a] = q(state(p), a)`.
#[derive(Debug, Clone, Copy)]
pub struct PointScores<'a> {
    points: &'a DataPoints,
    values: &'a [f64],
}

impl<'a> PointScores<'a> {
    /// Scores `values` (point-major, `points.len() * num_actions` of them) at `points`.
    pub fn new(points: &'a DataPoints, values: &'a [f64]) -> Self {
        assert_eq!(values.len(), points.len() * points.num_actions());
        PointScores { points, values }
    }

    /// The data points.
    pub fn points(&self) -> &'a DataPoints {
        self.points
    }

    /// All values, point-major.
    pub fn values(&self) -> &'a [f64] {
        self.values
    }

    /// `q(state, a)` for every action, if `state` is in the data.
    pub fn state(&self, state: usize) -> Option<&'a [f64]> {
        self.points.point(state).map(|p| self.point(p))
    }

    /// `q(state(p), a)` for every action.
    pub fn point(&self, p: usize) -> &'a [f64] {
        let na = self.points.num_actions;
        &self.values[p * na..(p + 1) * na]
    }
}

/// A subgradient of `J_W` at the data points: one net signed weight per `(point, action)` cell.
///
/// Point masses that fall on the same cell are added (exact: the objective's first-order change
/// is linear in the values there). A cell is a training row when its net weight is not zero; a
/// weight within `1e-12` of the cell's total absolute mass counts as zero, so that masses that
/// cancel up to rounding (the `D_E` transitions repeated in `D_P`) leave no row behind.
///
/// Made with [`Subgradient::recording`], it also keeps every point mass as it was added, in
/// order ([`masses`](Subgradient::masses)): the rows of the paper's literal training set `D_C`.
#[derive(Debug, Clone)]
pub struct Subgradient {
    net: Vec<f64>,
    mass: Vec<f64>,
    num_actions: usize,
    /// Every `(cell, weight)` added, when recording.
    log: Option<Vec<(usize, f64)>>,
}

/// Relative size under which a cell's net weight counts as zero.
pub const CANCELLATION_TOLERANCE: f64 = 1e-12;

impl Subgradient {
    /// An empty (zero) subgradient over `num_points` points.
    pub fn new(num_points: usize, num_actions: usize) -> Self {
        Subgradient {
            net: vec![0.0; num_points * num_actions],
            mass: vec![0.0; num_points * num_actions],
            num_actions,
            log: None,
        }
    }

    /// An empty subgradient that also records each point mass (see
    /// [`masses`](Self::masses)).
    pub fn recording(num_points: usize, num_actions: usize) -> Self {
        Subgradient {
            log: Some(Vec::new()),
            ..Subgradient::new(num_points, num_actions)
        }
    }

    /// Set every weight to zero (and forget the recorded masses).
    pub fn clear(&mut self) {
        self.net.fill(0.0);
        self.mass.fill(0.0);
        if let Some(log) = &mut self.log {
            log.clear();
        }
    }

    #[inline]
    pub(super) fn add_cell(&mut self, cell: usize, weight: f64) {
        self.net[cell] += weight;
        self.mass[cell] += weight.abs();
        if let Some(log) = &mut self.log
            && weight != 0.0
        {
            log.push((cell, weight));
        }
    }

    /// The point masses added since the last [`clear`](Self::clear), one per mass of the
    /// paper's table (`algorithms.md`), in the order they were added, as `(point, action,
    /// signed weight)`; masses of weight 0 (`sgn(R_hat_j) = 0`, or `lambda = 0`) are left out.
    /// Empty unless made with [`recording`](Self::recording).
    pub fn masses(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        let na = self.num_actions;
        self.log
            .iter()
            .flatten()
            .map(move |&(c, w)| (c / na, c % na, w))
    }

    /// The net weight of `(point, action)` (0 for a cancelled cell).
    pub fn weight(&self, point: usize, action: usize) -> f64 {
        let c = point * self.num_actions + action;
        if self.net[c].abs() <= CANCELLATION_TOLERANCE * self.mass[c] {
            0.0
        } else {
            self.net[c]
        }
    }

    /// The non-zero cells, `(point, action, net weight)`, by point then action.
    pub fn rows(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        let na = self.num_actions;
        (0..self.net.len()).filter_map(move |c| {
            let w = self.weight(c / na, c % na);
            (w != 0.0).then_some((c / na, c % na, w))
        })
    }

    /// `<g, d>` for a direction `d` given at the data points (point-major, like [`PointScores`]).
    pub fn dot(&self, direction: &[f64]) -> f64 {
        assert_eq!(direction.len(), self.net.len());
        self.rows()
            .map(|(p, a, w)| w * direction[p * self.num_actions + a])
            .sum()
    }
}

/// What a [`Regularizer`] sees: the `D_P` transitions, `gamma`, and `q` at the data points, with
/// each transition's empirical reward and greedy next action precomputed.
#[derive(Debug, Clone, Copy)]
pub struct RegularizerContext<'a> {
    gamma: f64,
    transitions: &'a [Transition],
    rewards: &'a [f64],
    best_next: &'a [usize],
    scores: PointScores<'a>,
}

impl<'a> RegularizerContext<'a> {
    /// `N_P`, the number of `D_P` transitions.
    pub fn len(&self) -> usize {
        self.transitions.len()
    }

    /// Whether `D_P` is empty (it never is: `D_E` is inside it).
    pub fn is_empty(&self) -> bool {
        self.transitions.is_empty()
    }

    /// The discount factor of the empirical rewards.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The `D_P` transitions, expert ones first.
    pub fn transitions(&self) -> &'a [Transition] {
        self.transitions
    }

    /// `R_hat_j = q(s_j, a_j) - gamma max_b q(s'_j, b)`.
    pub fn empirical_reward(&self, j: usize) -> f64 {
        self.rewards[j]
    }

    /// Every `R_hat_j`.
    pub fn empirical_rewards(&self) -> &'a [f64] {
        self.rewards
    }

    /// `b*_j = argmax_b q(s'_j, b)`, ties to the lowest action.
    pub fn best_next_action(&self, j: usize) -> usize {
        self.best_next[j]
    }

    /// `q` at the data points (every state of every `D_P` transition, as state or next state).
    pub fn scores(&self) -> PointScores<'a> {
        self.scores
    }
}

/// Where a [`Regularizer`] puts its subgradient: point masses on `(state, action)` pairs of the
/// data, scaled by `lambda` as they are added.
#[derive(Debug)]
pub struct PointMasses<'a> {
    grad: &'a mut Subgradient,
    points: &'a DataPoints,
    links: &'a [Link],
    best_next: &'a [usize],
    gamma: f64,
    scale: f64,
    error: Option<String>,
}

impl PointMasses<'_> {
    /// Add `weight` (before the `lambda` scaling) at `(state, action)`.
    ///
    /// `state` must be a state of the data (a state or next state of some `D_P` transition) and
    /// `weight` finite; otherwise the fit stops with an error naming them.
    pub fn add(&mut self, state: usize, action: usize, weight: f64) {
        if self.error.is_some() {
            return;
        }
        let na = self.points.num_actions;
        match self.points.point(state) {
            _ if action >= na => {
                self.error = Some(format!(
                    "point mass on action {action}, which is out of range (num_actions = {na})"
                ))
            }
            _ if !weight.is_finite() => {
                self.error = Some(format!(
                    "point mass {weight} on state {state}, action {action} is not finite"
                ))
            }
            Some(p) => self.grad.add_cell(p * na + action, self.scale * weight),
            None => {
                self.error = Some(format!(
                    "point mass on state {state}, which is not a state of the data"
                ))
            }
        }
    }

    /// Add `c` times the subgradient of `R_hat_j` with respect to `q`: `+c` at `(s_j, a_j)` and
    /// `-gamma c` at `(s'_j, b*_j)`.
    ///
    /// A regulariser `W = sum_j f(R_hat_j)` pushes `add_reward(j, f'(R_hat_j))` for every `j`.
    pub fn add_reward(&mut self, j: usize, c: f64) {
        if !c.is_finite() {
            if self.error.is_none() {
                self.error = Some(format!(
                    "coefficient {c} of transition {j}'s reward is not finite"
                ));
            }
            return;
        }
        let na = self.points.num_actions;
        let l = self.links[j];
        self.grad
            .add_cell(l.point as usize * na + l.action as usize, self.scale * c);
        let next = l.next as usize * na + self.best_next[j];
        self.grad.add_cell(next, -self.gamma * self.scale * c);
    }
}

/// The objective's parts at one `q`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// The large-margin term `J(q) = 1/N_E sum_i [max_a (q(s_i,a) + l(s_i,a_i,a)) - q(s_i,a_i)]`.
    pub objective: f64,
    /// The regulariser `W(q)` (before the `lambda` factor).
    pub regularization: f64,
    /// `J_W(q) = J(q) + lambda W(q)`.
    pub regularized_objective: f64,
    /// The fraction of `D_E` transitions whose action is the greedy one, `argmax_a q(s_i, a)`
    /// (ties to the lowest action).
    pub expert_accuracy: f64,
}

#[derive(Debug, Clone, Copy)]
struct Link {
    point: u32,
    action: u32,
    next: u32,
}

/// `J_W` on a dataset: the data points, the margin, the regulariser, `lambda` and `gamma`.
#[derive(Debug)]
pub struct Objective<'a, M: ?Sized, R: ?Sized> {
    points: DataPoints,
    transitions: Vec<Transition>,
    links: Vec<Link>,
    num_expert: usize,
    lambda: f64,
    gamma: f64,
    margin: &'a M,
    regularizer: &'a R,
}

impl<'a, M: Margin + ?Sized, R: Regularizer + ?Sized> Objective<'a, M, R> {
    /// The objective of `demos` in `task` with these parts.
    ///
    /// Checks the demonstrations against the task's sizes; `lambda` and `gamma` are taken as
    /// given (the booster checks them).
    pub fn new(
        task: &Task<'_>,
        demos: &Demonstrations,
        margin: &'a M,
        regularizer: &'a R,
        lambda: f64,
        gamma: f64,
    ) -> Result<Self, BoostError> {
        demos.validate(task.num_states(), task.num_actions())?;
        if demos.expert().is_empty() {
            return Err(DataError::Empty("the expert dataset D_E".into()).into());
        }
        let points = DataPoints::new(task, demos);
        let transitions: Vec<Transition> = demos.dynamics().copied().collect();
        let links = transitions
            .iter()
            .map(|t| Link {
                point: points.point(t.state).expect("a data point") as u32,
                action: t.action as u32,
                next: points.point(t.next_state).expect("a data point") as u32,
            })
            .collect();
        Ok(Objective {
            points,
            transitions,
            links,
            num_expert: demos.expert().len(),
            lambda,
            gamma,
            margin,
            regularizer,
        })
    }

    /// The data points.
    pub fn points(&self) -> &DataPoints {
        &self.points
    }

    /// `N_E`.
    pub fn num_expert(&self) -> usize {
        self.num_expert
    }

    /// `N_P`.
    pub fn num_dynamics(&self) -> usize {
        self.transitions.len()
    }

    /// `lambda`.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// The discount factor of the empirical rewards.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The objective at `q` (point-major values at the data points, see [`PointScores`]) and, when
    /// `grad` is given, a subgradient of `J_W` **added** into it (clear it first).
    ///
    /// The subgradient is the paper's: `+1/N_E` at `(s_i, a*_i)` and `-1/N_E` at `(s_i, a_i)` for
    /// every expert transition, with `a*_i = argmax_a q(s_i,a) + l(s_i,a_i,a)`, plus `lambda` times
    /// the regulariser's point masses. Every argmax breaks ties to the lowest action.
    pub fn evaluate(&self, q: &[f64], grad: Option<&mut Subgradient>) -> Result<Stats, BoostError> {
        let na = self.points.num_actions;
        if q.len() != self.points.len() * na {
            return Err(BoostError::Other(format!(
                "{} scores given for {} data points x {na} actions",
                q.len(),
                self.points.len()
            )));
        }
        let scores = PointScores::new(&self.points, q);
        // max_b q(p, b) and its argmax (ties low) once per data point, shared by every transition
        let mut best = Vec::with_capacity(self.points.len());
        let mut max = Vec::with_capacity(self.points.len());
        for row in q.chunks_exact(na) {
            best.push(argmax_lowest(row));
            max.push(row.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        }
        let mut grad = grad;
        let inv_ne = 1.0 / self.num_expert as f64;
        let mut buf = vec![0.0; na];
        let (mut sum, mut correct) = (0.0, 0usize);
        for (t, l) in self.transitions[..self.num_expert].iter().zip(&self.links) {
            let (p, ae) = (l.point as usize, l.action as usize);
            let row = scores.point(p);
            for (a, b) in buf.iter_mut().enumerate() {
                let m = self.margin.margin(t.state, ae, a);
                if !m.is_finite() {
                    return Err(BoostError::Other(format!(
                        "the margin l(state {}, expert action {ae}, action {a}) = {m} is not finite",
                        t.state
                    )));
                }
                *b = row[a] + m;
            }
            let max = buf.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            sum += max - row[ae];
            if best[p] == ae {
                correct += 1;
            }
            if let Some(g) = grad.as_deref_mut() {
                let star = argmax_lowest(&buf);
                g.add_cell(p * na + star, inv_ne);
                g.add_cell(p * na + ae, -inv_ne);
            }
        }
        let objective = sum * inv_ne;

        let mut rewards = Vec::with_capacity(self.links.len());
        let mut best_next = Vec::with_capacity(self.links.len());
        for l in &self.links {
            let next = l.next as usize;
            best_next.push(best[next]);
            rewards
                .push(scores.point(l.point as usize)[l.action as usize] - self.gamma * max[next]);
        }
        let ctx = RegularizerContext {
            gamma: self.gamma,
            transitions: &self.transitions,
            rewards: &rewards,
            best_next: &best_next,
            scores,
        };
        let regularization = self.regularizer.value(&ctx);
        if !regularization.is_finite() {
            return Err(BoostError::Other(format!(
                "the regulariser's value {regularization} is not finite"
            )));
        }
        if let Some(g) = grad {
            let mut masses = PointMasses {
                grad: g,
                points: &self.points,
                links: &self.links,
                best_next: &best_next,
                gamma: self.gamma,
                scale: self.lambda,
                error: None,
            };
            self.regularizer.subgradient(&ctx, &mut masses);
            if let Some(e) = masses.error {
                return Err(BoostError::Other(format!(
                    "the regulariser's subgradient: {e}"
                )));
            }
        }
        Ok(Stats {
            objective,
            regularization,
            regularized_objective: objective + self.lambda * regularization,
            expert_accuracy: correct as f64 * inv_ne,
        })
    }
}
