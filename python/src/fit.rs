//! Algorithms by name and parameters, and fitted models.
//!
//! The one place that maps the Python estimators onto rcal's algorithms, all through one
//! [`Registry`] ([`registry()`]: rcal's built-ins and the weak learner `"python"`):
//! `apprentice()` (by name and a flat JSON object of parameters, as `rcal fit --set` and the
//! experiments do) and `boost_python()` (the booster around a Python weak learner).

use std::path::PathBuf;
use std::sync::{Arc, LazyLock};

use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use serde_json::{Map, Value};

use rcal::boosting::{Round, RoundObserver, Stats};
use rcal::data::{Demonstrations, Transition};
use rcal::mdp::Task;
use rcal::model::{Apprentice, FittedModel};
use rcal::registry::Registry;

use crate::learner::{ActionEncoding, PyLearner, PythonLearner, UNSAVEABLE, lend};
use crate::mdp::{PyMdp, int_array};
use crate::{to_py, value_error};

/// A fitted model: a score function `q(s, a)` with the algorithm and parameters it was fitted
/// with, saved in the JSON of `rcal fit`.
#[pyclass(name = "Model", module = "rcal", frozen)]
pub struct PyFitted {
    model: Arc<FittedModel>,
    python_learner: bool,
}

fn task_scores(py: Python<'_>, model: &Arc<FittedModel>, mdp: &PyMdp) -> PyResult<Vec<f64>> {
    let (model, mdp) = (model.clone(), mdp.mdp.clone());
    py.detach(move || model.scores(&Task::new(&mdp)))
        .map_err(to_py)
}

#[pymethods]
impl PyFitted {
    /// The algorithm's name (`"rcal"`, `"boosted"`, ...).
    #[getter]
    fn algorithm(&self) -> &str {
        &self.model.algorithm
    }

    /// The parameters, as JSON text.
    #[getter]
    fn parameters_json(&self) -> String {
        self.model.parameters.to_string()
    }

    /// The number of states of the MDP it was fitted on.
    #[getter]
    fn num_states(&self) -> usize {
        self.model.num_states
    }

    /// The number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.model.num_actions
    }

    /// The length of the state features it reads.
    #[getter]
    fn feature_dim(&self) -> usize {
        self.model.feature_dim
    }

    /// Whether its weak models are Python objects (it then cannot be saved).
    #[getter]
    fn python_learner(&self) -> bool {
        self.python_learner
    }

    /// `q(s, a)` on every pair of `mdp` (an MDP of the sizes it was fitted on), shape
    /// `(num_states, num_actions)`.
    fn scores<'py>(&self, py: Python<'py>, mdp: &PyMdp) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = task_scores(py, &self.model, mdp)?;
        let na = self.model.num_actions;
        Ok(ndarray::Array2::from_shape_vec((q.len() / na, na), q)
            .expect("pairs")
            .into_pyarray(py))
    }

    /// The greedy policy on `mdp`, ties to the lowest action.
    fn policy<'py>(&self, py: Python<'py>, mdp: &PyMdp) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let (model, m) = (self.model.clone(), mdp.mdp.clone());
        let policy = py
            .detach(move || model.policy(&Task::new(&m)))
            .map_err(to_py)?;
        let actions: Vec<i64> = policy.actions().iter().map(|&a| a as i64).collect();
        Ok(actions.into_pyarray(py))
    }

    /// The model as JSON text (the bytes `save` writes and `rcal fit -o` would write).
    fn to_json(&self) -> PyResult<String> {
        if self.python_learner {
            return Err(value_error(UNSAVEABLE));
        }
        self.model.to_json().map_err(to_py)
    }

    /// Write the model to `path` as JSON.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        if self.python_learner {
            return Err(value_error(UNSAVEABLE));
        }
        let model = self.model.clone();
        py.detach(move || model.save(&path)).map_err(to_py)
    }

    /// A model from JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<PyFitted> {
        FittedModel::from_json(text)
            .map(|m| PyFitted {
                model: Arc::new(m),
                python_learner: false,
            })
            .map_err(to_py)
    }

    /// Read a model saved by `save` or `rcal fit`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyFitted> {
        py.detach(move || FittedModel::load(&path))
            .map(|m| PyFitted {
                model: Arc::new(m),
                python_learner: false,
            })
            .map_err(to_py)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let from_json = slf.get_type().getattr("from_json")?;
        Ok((from_json, (slf.get().to_json()?,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(algorithm={:?}, num_states={}, num_actions={}, feature_dim={})",
            self.model.algorithm,
            self.model.num_states,
            self.model.num_actions,
            self.model.feature_dim
        )
    }
}

/// Transitions from the tuple `(trajectory, step, states, actions, next_states)` of integer
/// arrays of one length.
fn transitions(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Transition>> {
    let tuple = obj.cast::<PyTuple>()?;
    if tuple.len() != 5 {
        return Err(value_error(format!("{what}: expected 5 arrays")));
    }
    let names = ["trajectory", "step", "states", "actions", "next_states"];
    let mut cols = Vec::with_capacity(5);
    for (i, name) in names.iter().enumerate() {
        let a = int_array(&tuple.get_item(i)?, &format!("{what}: `{name}`"))?;
        let v = a.as_array();
        if v.ndim() != 1 {
            return Err(value_error(format!(
                "{what}: `{name}` must be one-dimensional"
            )));
        }
        cols.push(v.iter().copied().collect::<Vec<i64>>());
    }
    let n = cols[2].len();
    for (name, c) in names.iter().zip(&cols) {
        if c.len() != n {
            return Err(value_error(format!(
                "{what}: `{name}` has {} entries, `states` has {n}",
                c.len()
            )));
        }
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        for (name, c) in names.iter().zip(&cols) {
            if c[i] < 0 {
                return Err(value_error(format!(
                    "{what}, transition {i}: `{name}` = {} is negative",
                    c[i]
                )));
            }
        }
        out.push(Transition {
            trajectory: cols[0][i] as usize,
            step: cols[1][i] as usize,
            state: cols[2][i] as usize,
            action: cols[3][i] as usize,
            next_state: cols[4][i] as usize,
        });
    }
    Ok(out)
}

/// Counts the boosting rounds and hands each to an optional Python callback.
struct Rounds {
    count: usize,
    callback: Option<Py<PyAny>>,
    error: Option<PyErr>,
}

impl Rounds {
    fn report(&mut self, round: Option<&Round<'_>>, s: &Stats) {
        let Some(cb) = &self.callback else { return };
        if self.error.is_some() {
            return;
        }
        let result = Python::attach(|py| -> PyResult<()> {
            let d = PyDict::new(py);
            d.set_item("round", round.map(|r| r.round))?;
            d.set_item("step", round.map(|r| r.step))?;
            d.set_item("rows", round.map(|r| r.rows))?;
            d.set_item("j", s.objective)?;
            d.set_item("w", s.regularization)?;
            d.set_item("j_w", s.regularized_objective)?;
            d.set_item("accuracy", s.expert_accuracy)?;
            cb.bind(py).call1((d,))?;
            Ok(())
        });
        if let Err(e) = result {
            self.error = Some(e);
        }
    }
}

impl RoundObserver for Rounds {
    fn start(&mut self, stats: &Stats) {
        self.report(None, stats);
    }
    fn round(&mut self, round: &Round<'_>) {
        self.count += 1;
        self.report(Some(round), &round.stats);
    }
}

/// The options of rcal's own learners, which a Python learner does not take.
const LEARNER_OPTIONS: [&str; 5] = [
    "max_depth",
    "min_samples_split",
    "min_samples_leaf",
    "criterion",
    "ridge",
];

/// The package's registry: rcal's built-ins, and [`PythonLearner`] as the weak learner
/// `"python"`.
pub(crate) fn registry() -> &'static Registry {
    static REGISTRY: LazyLock<Registry> = LazyLock::new(|| {
        let mut r = Registry::builtin();
        r.learner::<PythonLearner>("python");
        r
    });
    &REGISTRY
}

/// The apprentice `name` with `overrides` (the registry's entry point).
fn apprentice(name: &str, overrides: &Map<String, Value>) -> rcal::Result<Box<dyn Apprentice>> {
    registry().build(name, overrides)
}

/// RCAL or boosted classification around a Python weak learner.
#[allow(clippy::too_many_arguments)]
fn boost_python(
    py: Python<'_>,
    name: &str,
    mut overrides: Map<String, Value>,
    estimator: &Bound<'_, PyAny>,
    encoding: ActionEncoding,
    mdp: &PyMdp,
    demos: Demonstrations,
    seed: u64,
    rounds: &mut Rounds,
) -> PyResult<FittedModel> {
    for key in LEARNER_OPTIONS {
        match overrides.remove(key) {
            None | Some(Value::Null) => {}
            Some(v) => {
                return Err(value_error(format!(
                    "invalid parameter `{key}` = {v}: does not apply to a Python learner (set it on the estimator)"
                )));
            }
        }
    }
    let m = mdp.mdp.clone();
    let learner = Arc::new(PyLearner::new(
        py,
        estimator,
        encoding,
        m.features().view(),
        m.num_actions(),
    )?);
    let error = learner.error.clone();
    let lent = lend(learner);
    overrides.insert("learner".into(), Value::from("python"));
    overrides.insert("estimator".into(), Value::from(lent.handle()));
    let booster = registry().rcal(name, &overrides).map_err(to_py)?;
    let fitted = py.detach(|| {
        let mut rng = rcal::rng::seeded(seed);
        booster.fit_observed(&Task::new(&m), &demos, &mut rng, rounds)
    });
    drop(lent);
    if let Some(e) = error.lock().expect("no poisoning").take() {
        return Err(e);
    }
    let mut model = fitted.map_err(to_py)?;
    if let Some(obj) = model.parameters.as_object_mut() {
        obj.insert(
            "estimator".into(),
            Value::from(estimator.repr()?.to_string()),
        );
    }
    Ok(model)
}

/// Fit `algorithm` with `parameters` (JSON text of a flat object) on `expert` (`D_E`) and the
/// optional `extra` transitions (`D_P = D_E + extra`); `seed` seeds the algorithm's random
/// stream. Returns the model and, for the boosters, the number of rounds run.
#[pyfunction]
#[pyo3(signature = (algorithm, parameters, mdp, expert, extra, seed, learner = None, action_encoding = "onehot", callback = None))]
#[allow(clippy::too_many_arguments)]
fn fit(
    py: Python<'_>,
    algorithm: &str,
    parameters: &str,
    mdp: &PyMdp,
    expert: &Bound<'_, PyAny>,
    extra: Option<&Bound<'_, PyAny>>,
    seed: u64,
    learner: Option<&Bound<'_, PyAny>>,
    action_encoding: &str,
    callback: Option<&Bound<'_, PyAny>>,
) -> PyResult<(PyFitted, Option<usize>)> {
    let overrides: Map<String, Value> = serde_json::from_str(parameters)
        .map_err(|e| value_error(format!("parameters of algorithm `{algorithm}`: {e}")))?;
    let expert = transitions(expert, "expert")?;
    let extra = match extra {
        Some(e) => transitions(e, "dynamics")?,
        None => Vec::new(),
    };
    let demos = Demonstrations::new(expert, extra).map_err(|e| to_py(e.into()))?;
    let (ns, na) = (mdp.mdp.num_states(), mdp.mdp.num_actions());
    demos.validate(ns, na).map_err(|e| to_py(e.into()))?;
    let booster = matches!(algorithm, "rcal" | "boosted");
    let mut rounds = Rounds {
        count: 0,
        callback: callback.map(|c| c.clone().unbind()),
        error: None,
    };
    let model = match learner {
        Some(estimator) => {
            if !booster {
                return Err(value_error(format!(
                    "a Python learner applies to rcal and boosted only, not to `{algorithm}`"
                )));
            }
            let encoding = ActionEncoding::parse(action_encoding).map_err(value_error)?;
            let model = boost_python(
                py,
                algorithm,
                overrides,
                estimator,
                encoding,
                mdp,
                demos,
                seed,
                &mut rounds,
            )?;
            (model, true)
        }
        None if booster => {
            let rcal = registry().rcal(algorithm, &overrides).map_err(to_py)?;
            let m = mdp.mdp.clone();
            let model = py
                .detach(|| {
                    let mut rng = rcal::rng::seeded(seed);
                    rcal.fit_observed(&Task::new(&m), &demos, &mut rng, &mut rounds)
                })
                .map_err(to_py)?;
            (model, false)
        }
        None => {
            if callback.is_some() {
                return Err(value_error(format!(
                    "a round callback applies to rcal and boosted only, not to `{algorithm}`"
                )));
            }
            let a = apprentice(algorithm, &overrides).map_err(to_py)?;
            let m = mdp.mdp.clone();
            let model = py
                .detach(move || {
                    let mut rng = rcal::rng::seeded(seed);
                    a.fit(&Task::new(&m), &demos, &mut rng)
                })
                .map_err(to_py)?;
            (model, false)
        }
    };
    if let Some(e) = rounds.error.take() {
        return Err(e);
    }
    let (model, python_learner) = model;
    Ok((
        PyFitted {
            model: Arc::new(model),
            python_learner,
        },
        booster.then_some(rounds.count),
    ))
}

/// The parameters of `algorithm` with its defaults (JSON text), as its fitted models record them.
#[pyfunction]
fn default_parameters(algorithm: &str) -> PyResult<String> {
    let a = apprentice(algorithm, &Map::new()).map_err(to_py)?;
    Ok(a.parameters().to_string())
}

/// Check `parameters` (JSON text of a flat object) for `algorithm` without fitting: a
/// `ValueError` names the first bad one.
#[pyfunction]
fn check_parameters(algorithm: &str, parameters: &str) -> PyResult<()> {
    let overrides: Map<String, Value> = serde_json::from_str(parameters)
        .map_err(|e| value_error(format!("parameters of algorithm `{algorithm}`: {e}")))?;
    apprentice(algorithm, &overrides).map(|_| ()).map_err(to_py)
}

/// Time `repeats` fits of `algorithm` in Rust alone (the data converted once, before timing):
/// each fit and its greedy policy over every state, in seconds. The baseline of
/// `python/bench/fit_highway.py`.
#[pyfunction]
#[pyo3(signature = (algorithm, parameters, mdp, expert, extra, repeats))]
fn time_fit(
    py: Python<'_>,
    algorithm: &str,
    parameters: &str,
    mdp: &PyMdp,
    expert: &Bound<'_, PyAny>,
    extra: Option<&Bound<'_, PyAny>>,
    repeats: usize,
) -> PyResult<Vec<f64>> {
    let overrides: Map<String, Value> = serde_json::from_str(parameters)
        .map_err(|e| value_error(format!("parameters of algorithm `{algorithm}`: {e}")))?;
    let expert = transitions(expert, "expert")?;
    let extra = match extra {
        Some(e) => transitions(e, "dynamics")?,
        None => Vec::new(),
    };
    let demos = Demonstrations::new(expert, extra).map_err(|e| to_py(e.into()))?;
    let a = apprentice(algorithm, &overrides).map_err(to_py)?;
    let m = mdp.mdp.clone();
    py.detach(move || {
        let task = Task::new(&m);
        (0..repeats)
            .map(|_| {
                let start = std::time::Instant::now();
                let model = a.fit(&task, &demos, &mut rcal::rng::seeded(0))?;
                std::hint::black_box(model.policy(&task)?);
                Ok(start.elapsed().as_secs_f64())
            })
            .collect::<rcal::Result<Vec<f64>>>()
    })
    .map_err(to_py)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFitted>()?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(default_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(check_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(time_fit, m)?)?;
    m.add("ALGORITHMS", registry().apprentices())?;
    Ok(())
}
