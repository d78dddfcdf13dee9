//! A Python estimator (scikit-learn's `fit(X, y, sample_weight=...)` / `predict(X)`) as rcal's
//! `WeakLearner`.
//!
//! Each round the booster calls [`PyLearner::fit`] with the round's rows; it clones the
//! estimator (`sklearn.base.clone`, or `copy.deepcopy` without scikit-learn), fits the clone on
//! `X = [state features, encoded action]`, `y` (the targets: `+-1` for a classifier) and
//! `sample_weight`, then predicts once on every `(state, action)` of the task, so that the
//! booster's and the final policy's evaluations are table look-ups rather than Python calls. A
//! state whose features are not in the table (a model used on another MDP) calls `predict`.
//!
//! An estimator with a `random_state` parameter left at `None` gets one each round, drawn from
//! the random stream the booster hands to [`WeakLearner::fit`] (the fit's
//! `rcal::rng::seeded(seed)`), so a fit is reproducible.
//!
//! The booster reaches the estimator through rcal's registry: [`PythonLearner`] is registered as
//! the weak learner `"python"`. A registered learner is made from JSON options, and a live Python
//! object is not JSON, so its one option `estimator` is a handle: [`lend`] puts the estimator's
//! [`PyLearner`] in a process-wide table for the length of one fit, and deserialising
//! `{"estimator": handle}` looks it up there.
//!
//! A fitted model holds Python objects, so it cannot be saved as JSON: serialising one fails
//! with a message saying so.

use std::collections::HashMap;
use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, LazyLock, Mutex};

use ndarray::{Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::RngCore;

use rcal::learners::{LearnerError, Rows, WeakLearner, WeakModel};

/// How the action enters the Python estimator's input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionEncoding {
    /// One column per action, 1 for the row's action and 0 for the others (the default).
    OneHot,
    /// One column holding the action's index (rcal's trees call this `ordinal` too).
    Ordinal,
}

impl ActionEncoding {
    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "onehot" => Ok(ActionEncoding::OneHot),
            "ordinal" => Ok(ActionEncoding::Ordinal),
            "categorical" => Err(
                "invalid parameter `action_encoding` = \"categorical\": applies to rcal's own trees only; a Python learner sees the action as \"onehot\" or \"ordinal\"".into(),
            ),
            other => Err(format!(
                "invalid parameter `action_encoding` = \"{other}\": a Python learner takes \"onehot\" or \"ordinal\""
            )),
        }
    }

    fn width(self, num_actions: usize) -> usize {
        match self {
            ActionEncoding::OneHot => num_actions,
            ActionEncoding::Ordinal => 1,
        }
    }

    /// The estimator's input rows for `features` (one row each) with `actions`.
    fn encode(
        self,
        features: ArrayView2<'_, f64>,
        actions: &[usize],
        num_actions: usize,
    ) -> Array2<f64> {
        let (n, d) = features.dim();
        let w = self.width(num_actions);
        let mut x = Array2::zeros((n, d + w));
        for (i, &a) in actions.iter().enumerate() {
            let mut row = x.row_mut(i);
            for j in 0..d {
                row[j] = features[[i, j]];
            }
            match self {
                ActionEncoding::OneHot => row[d + a] = 1.0,
                ActionEncoding::Ordinal => row[d] = a as f64,
            }
        }
        x
    }
}

/// The task's states: their features, for the look-up table of every fitted model.
struct StateTable {
    num_actions: usize,
    /// A state's feature bits -> its row (the first state with these features).
    rows: HashMap<Vec<u64>, usize>,
    /// `[features, encoded action]` of every `(state, action)`, row `s * num_actions + a`.
    inputs: Py<PyArray2<f64>>,
}

fn bits(features: &[f64]) -> Vec<u64> {
    features.iter().map(|x| x.to_bits()).collect()
}

/// A Python estimator as a weak learner.
pub struct PyLearner {
    estimator: Py<PyAny>,
    clone: Py<PyAny>,
    classifier: bool,
    encoding: ActionEncoding,
    table: Arc<StateTable>,
    /// The first Python exception raised by the estimator (re-raised after the fit).
    pub error: Arc<Mutex<Option<PyErr>>>,
}

impl fmt::Debug for PyLearner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PyLearner")
            .field("classifier", &self.classifier)
            .field("encoding", &self.encoding)
            .finish_non_exhaustive()
    }
}

impl PyLearner {
    /// The learner of `estimator` for a task whose states have `features`.
    pub fn new(
        py: Python<'_>,
        estimator: &Bound<'_, PyAny>,
        encoding: ActionEncoding,
        features: ArrayView2<'_, f64>,
        num_actions: usize,
    ) -> PyResult<Self> {
        for method in ["fit", "predict"] {
            if !estimator.hasattr(method)? {
                return Err(crate::value_error(format!(
                    "the learner {} has no `{method}` method (a weak learner is an estimator with \
                     fit(X, y, sample_weight=...) and predict(X))",
                    estimator.repr()?
                )));
            }
        }
        let (clone, classifier) = match py.import("sklearn.base") {
            Ok(base) => {
                let is_regressor: bool =
                    base.call_method1("is_regressor", (estimator,))?.extract()?;
                (base.getattr("clone")?, !is_regressor)
            }
            Err(_) => (py.import("copy")?.getattr("deepcopy")?, true),
        };
        let ns = features.nrows();
        let mut rows = HashMap::with_capacity(ns);
        for s in 0..ns {
            let row = features.row(s).to_vec();
            rows.entry(bits(&row)).or_insert(s);
        }
        let pair_features =
            Array2::from_shape_fn((ns * num_actions, features.ncols()), |(p, j)| {
                features[[p / num_actions, j]]
            });
        let actions: Vec<usize> = (0..ns * num_actions).map(|p| p % num_actions).collect();
        let inputs = encoding
            .encode(pair_features.view(), &actions, num_actions)
            .into_pyarray(py)
            .unbind();
        Ok(PyLearner {
            estimator: estimator.clone().unbind(),
            clone: clone.unbind(),
            classifier,
            encoding,
            table: Arc::new(StateTable {
                num_actions,
                rows,
                inputs,
            }),
            error: Arc::new(Mutex::new(None)),
        })
    }

    fn fail(&self, e: PyErr) -> LearnerError {
        let message = format!("the Python learner raised {e}");
        let mut slot = self.error.lock().expect("no poisoning");
        if slot.is_none() {
            *slot = Some(e);
        }
        LearnerError::Model(message)
    }

    fn fit_py(
        &self,
        py: Python<'_>,
        rows: &Rows<'_>,
        rng: &mut dyn RngCore,
    ) -> PyResult<Result<PyModel, LearnerError>> {
        let x = self
            .encoding
            .encode(rows.features, rows.actions, rows.num_actions)
            .into_pyarray(py);
        let y = rows.targets.to_vec().into_pyarray(py);
        let w = rows.weights.to_vec().into_pyarray(py);
        let est = self.clone.bind(py).call1((self.estimator.bind(py),))?;
        if est.hasattr("get_params")? {
            let params = est.call_method1("get_params", (false,))?;
            if params.contains("random_state")? && params.get_item("random_state")?.is_none() {
                let state = rng.next_u32();
                let kwargs = PyDict::new(py);
                kwargs.set_item("random_state", state)?;
                est.call_method("set_params", (), Some(&kwargs))?;
            }
        }
        let kwargs = PyDict::new(py);
        kwargs.set_item("sample_weight", w)?;
        est.call_method("fit", (x, y), Some(&kwargs))?;
        let predicted = est.call_method1("predict", (self.table.inputs.bind(py),))?;
        let values = predictions(&predicted, self.table.inputs.bind(py).shape()[0])?;
        if self.classifier
            && let Some(&v) = values.iter().find(|&&v| v != 1.0 && v != -1.0)
        {
            return Ok(Err(LearnerError::Model(format!(
                "the Python classifier's predict returned {v}; a weak classifier must predict -1 or +1 \
                 (it is fitted on targets -1 and +1)"
            ))));
        }
        Ok(Ok(PyModel {
            estimator: est.unbind(),
            values: Arc::new(values),
            table: self.table.clone(),
            encoding: self.encoding,
        }))
    }
}

/// A `predict` result as floats, checked to hold `n` values.
fn predictions(predicted: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    let np = predicted.py().import("numpy")?;
    let arr = np.call_method1("ascontiguousarray", (predicted, "float64"))?;
    let arr = arr.call_method1("reshape", (-1,))?;
    let arr: PyReadonlyArray1<'_, f64> = arr.extract()?;
    let values = arr.as_slice()?.to_vec();
    if values.len() != n {
        return Err(crate::value_error(format!(
            "the Python learner's predict returned {} values for {n} rows",
            values.len()
        )));
    }
    Ok(values)
}

impl WeakLearner for PyLearner {
    type Model = PyModel;

    fn is_classifier(&self) -> bool {
        self.classifier
    }

    fn fit(&self, rows: &Rows<'_>, rng: &mut dyn RngCore) -> Result<PyModel, LearnerError> {
        rows.validate()?;
        Python::attach(|py| match self.fit_py(py, rows, rng) {
            Ok(result) => result,
            Err(e) => Err(self.fail(e)),
        })
    }
}

/// The Python learners lent to a fit, by handle.
static LENT: LazyLock<Mutex<HashMap<u64, Arc<PyLearner>>>> =
    LazyLock::new(|| Mutex::new(HashMap::new()));

/// The next handle (0 is never lent: it is the default of [`PythonLearner`]).
static NEXT_HANDLE: AtomicU64 = AtomicU64::new(1);

/// A learner lent to the registry under [`Lent::handle`], until dropped.
pub struct Lent {
    handle: u64,
}

impl Lent {
    /// The handle, the option `estimator` of the registry's learner `"python"`.
    pub fn handle(&self) -> u64 {
        self.handle
    }
}

impl Drop for Lent {
    fn drop(&mut self) {
        LENT.lock().expect("no poisoning").remove(&self.handle);
    }
}

/// Lend `learner` to the registry's learner `"python"` for as long as the returned guard lives.
pub fn lend(learner: Arc<PyLearner>) -> Lent {
    let handle = NEXT_HANDLE.fetch_add(1, Ordering::Relaxed);
    LENT.lock().expect("no poisoning").insert(handle, learner);
    Lent { handle }
}

/// The weak learner `"python"` of the package's registry: a Python estimator lent by [`lend`],
/// named by its handle (its one option, `estimator`). Without one (the default, handle 0) it
/// cannot be made: the Python estimators set it from their `learner=` argument.
#[derive(Debug, Clone, Default)]
pub struct PythonLearner {
    handle: u64,
    learner: Option<Arc<PyLearner>>,
}

/// What `"python"`'s options hold.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PythonOptions {
    #[serde(default)]
    estimator: u64,
}

impl serde::Serialize for PythonLearner {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        PythonOptions {
            estimator: self.handle,
        }
        .serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for PythonLearner {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let handle = PythonOptions::deserialize(d)?.estimator;
        match LENT.lock().expect("no poisoning").get(&handle) {
            Some(l) => Ok(PythonLearner {
                handle,
                learner: Some(l.clone()),
            }),
            None => Err(serde::de::Error::custom(
                "the learner \"python\" is a Python estimator: pass the estimator itself as \
                 `learner=` (an object with fit(X, y, sample_weight=...) and predict(X))",
            )),
        }
    }
}

impl WeakLearner for PythonLearner {
    type Model = PyModel;

    fn is_classifier(&self) -> bool {
        self.learner.as_ref().is_none_or(|l| l.classifier)
    }

    fn fit(&self, rows: &Rows<'_>, rng: &mut dyn RngCore) -> Result<PyModel, LearnerError> {
        match &self.learner {
            Some(l) => l.fit(rows, rng),
            None => Err(LearnerError::Model(
                "the learner \"python\" has no estimator".into(),
            )),
        }
    }
}

/// A fitted Python estimator: `k(x, a)`, looked up in the table of the task's states.
pub struct PyModel {
    estimator: Py<PyAny>,
    values: Arc<Vec<f64>>,
    table: Arc<StateTable>,
    encoding: ActionEncoding,
}

impl fmt::Debug for PyModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PyModel").finish_non_exhaustive()
    }
}

impl PyModel {
    /// `predict` on `features` with every action, in Python (a state not in the table).
    fn predict_py(&self, features: &[f64], out: &mut [f64]) {
        let na = out.len();
        let result = Python::attach(|py| -> PyResult<Vec<f64>> {
            let f = ArrayView2::from_shape((1, features.len()), features).expect("one row");
            let rows = ndarray::Array2::from_shape_fn((na, features.len()), |(_, j)| f[[0, j]]);
            let actions: Vec<usize> = (0..na).collect();
            let x = self
                .encoding
                .encode(rows.view(), &actions, na)
                .into_pyarray(py);
            let predicted = self.estimator.bind(py).call_method1("predict", (x,))?;
            predictions(&predicted, na)
        });
        match result {
            Ok(v) => out.copy_from_slice(&v),
            Err(_) => out.fill(f64::NAN),
        }
    }
}

#[typetag::serde(name = "python")]
impl WeakModel for PyModel {
    fn predict(&self, features: &[f64], action: usize) -> f64 {
        let mut out = vec![0.0; self.table.num_actions];
        self.predict_actions(features, &mut out);
        out.get(action).copied().unwrap_or(f64::NAN)
    }

    fn predict_actions(&self, features: &[f64], out: &mut [f64]) {
        let na = self.table.num_actions;
        match self.table.rows.get(&bits(features)) {
            Some(&s) if out.len() == na => out.copy_from_slice(&self.values[s * na..(s + 1) * na]),
            _ if out.len() == na => self.predict_py(features, out),
            _ => out.fill(f64::NAN),
        }
    }
}

/// The message of an attempt to save a model fitted with a Python learner.
pub const UNSAVEABLE: &str = "a model fitted with a Python weak learner cannot be saved as JSON \
     (its weak models are Python objects); use one of rcal's learners (learner=\"tree\", ...) to save it, \
     or pickle the estimator it was fitted with and refit";

impl serde::Serialize for PyModel {
    fn serialize<S: serde::Serializer>(&self, _: S) -> Result<S::Ok, S::Error> {
        Err(serde::ser::Error::custom(UNSAVEABLE))
    }
}

impl<'de> serde::Deserialize<'de> for PyModel {
    fn deserialize<D: serde::Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
        Err(serde::de::Error::custom(
            "the model holds weak models of a Python learner (type \"python\"), which are never saved",
        ))
    }
}
