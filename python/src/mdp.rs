//! MDPs: `TabularMDP` over `rcal::mdp::SparseMdp`, the built-in environments, solving, sampling
//! and the criterion `T`.

use std::sync::{Arc, OnceLock};

use ndarray::{Array2, ArrayViewD};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyString;

use rcal::data::{Transition, sample_trajectories};
use rcal::env::{Garnet, GarnetParams, Highway};
use rcal::evaluation::Evaluator;
use rcal::mdp::{Duplicates, MdpError, SparseMdp, SparseMdpBuilder, format};
use rcal::policy::{DeterministicPolicy, UniformPolicy};
use rcal::solve::{self, Solution, ValueIterationOptions};

use crate::{to_py, value_error};

/// A finite, discounted MDP in sparse tabular form (states `0..num_states`, actions
/// `0..num_actions`).
///
/// `TabularMDP(transitions, rewards, gamma, state_features=None)`:
///
/// - `transitions`: a dense array of shape `(S, A, S)`, `transitions[s, a, s']` = `P(s' | s, a)`
///   (the non-zero entries are the successors), or a `scipy.sparse` matrix of shape `(S * A, S)`
///   whose row `s * A + a` holds the successors of `(s, a)` (converted with `tocsr()`; its stored
///   entries are the successors, and a row that lists a successor twice is refused);
/// - `rewards`: an array of shape `(S, A)`, `rewards[s, a]` = `R(s, a)`;
/// - `gamma`: the discount, in `[0, 1)`;
/// - `state_features`: what learners see of each state, shape `(S, d)` (or `(S,)`); default the
///   state index.
///
/// It is validated as the `rcal-mdp/1` file format is, with the same messages (a `ValueError`
/// naming the state, the action and the field); nothing is partially built.
#[pyclass(name = "TabularMDP", module = "rcal", frozen)]
pub struct PyMdp {
    pub(crate) mdp: Arc<SparseMdp>,
    expert: OnceLock<Arc<Solution>>,
}

impl PyMdp {
    pub(crate) fn wrap(mdp: SparseMdp) -> Self {
        PyMdp {
            mdp: Arc::new(mdp),
            expert: OnceLock::new(),
        }
    }

    /// The expert (policy iteration, ties to the lowest action), solved once.
    pub(crate) fn expert(&self, py: Python<'_>) -> PyResult<Arc<Solution>> {
        if let Some(e) = self.expert.get() {
            return Ok(e.clone());
        }
        let mdp = self.mdp.clone();
        let solution = py
            .detach(move || solve::policy_iteration(&mdp, &Default::default()))
            .map_err(|e| to_py(e.into()))?;
        Ok(self.expert.get_or_init(|| Arc::new(solution)).clone())
    }
}

/// `(indptr, indices, data)` of a CSR matrix.
type CsrArrays<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
);

/// `(values, policy)`.
type ValuesPolicy<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<i64>>);

/// A float64 array of any shape from an array-like.
fn float_array<'py>(obj: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("ascontiguousarray", (obj, "float64"))?;
    arr.extract::<PyReadonlyArrayDyn<'py, f64>>()
}

/// An int64 array of any shape from an array-like of integers (floats and booleans refused).
pub(crate) fn int_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<PyReadonlyArrayDyn<'py, i64>> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("asarray", (obj,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    let empty = arr.getattr("size")?.extract::<usize>()? == 0;
    if !(kind == "i" || kind == "u" || empty) {
        return Err(value_error(format!(
            "{what} must be integers (got an array of dtype {})",
            arr.getattr("dtype")?.str()?
        )));
    }
    let arr = np.call_method1("ascontiguousarray", (arr, "int64"))?;
    arr.extract::<PyReadonlyArrayDyn<'py, i64>>()
}

fn shape_text(shape: &[usize]) -> String {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    }
}

fn mdp_error(e: MdpError) -> PyErr {
    to_py(e.into())
}

/// The successors of each pair, as the rows of a CSR matrix.
struct Csr<'a> {
    indptr: &'a [i64],
    indices: &'a [i64],
    data: &'a [f64],
}

fn build_mdp(
    dense: Option<ArrayViewD<'_, f64>>,
    csr: Option<(Csr<'_>, (usize, usize))>,
    rewards: ArrayViewD<'_, f64>,
    gamma: f64,
    features: Option<Array2<f64>>,
) -> Result<SparseMdp, MdpError> {
    let (ns, na) = match (&dense, &csr) {
        (Some(t), _) => {
            if t.ndim() != 3 {
                return Err(MdpError::Format(format!(
                    "a dense `transitions` array must have shape (num_states, num_actions, num_states); got {}",
                    shape_text(t.shape())
                )));
            }
            if t.shape()[2] != t.shape()[0] {
                return Err(MdpError::Shape {
                    state: Some(0),
                    field: "transitions[0][0]".into(),
                    found: t.shape()[2],
                    expected: t.shape()[0],
                    size: "num_states",
                });
            }
            (t.shape()[0], t.shape()[1])
        }
        (None, Some((_, (rows, cols)))) => {
            if *cols == 0 || rows % cols != 0 || *rows == 0 {
                return Err(MdpError::Format(format!(
                    "a sparse `transitions` matrix must have shape (num_states * num_actions, num_states); got ({rows}, {cols})"
                )));
            }
            (*cols, rows / cols)
        }
        (None, None) => unreachable!("one of the two forms is given"),
    };
    let mut builder = SparseMdpBuilder::new(ns, na, gamma, Duplicates::Reject)?;
    if rewards.ndim() != 2 {
        return Err(MdpError::Format(format!(
            "`rewards` must be an array of shape (num_states, num_actions) = ({ns}, {na}); got {}",
            shape_text(rewards.shape())
        )));
    }
    if rewards.shape()[0] != ns {
        return Err(MdpError::Shape {
            state: None,
            field: "rewards".into(),
            found: rewards.shape()[0],
            expected: ns,
            size: "num_states",
        });
    }
    if rewards.shape()[1] != na {
        return Err(MdpError::Shape {
            state: Some(0),
            field: "rewards[0]".into(),
            found: rewards.shape()[1],
            expected: na,
            size: "num_actions",
        });
    }
    let mut succ: Vec<(usize, f64)> = Vec::new();
    for s in 0..ns {
        for a in 0..na {
            succ.clear();
            if let Some(t) = &dense {
                for n in 0..ns {
                    let p = t[[s, a, n]];
                    if p != 0.0 {
                        succ.push((n, p));
                    }
                }
            } else if let Some((m, _)) = &csr {
                let row = s * na + a;
                let (lo, hi) = (m.indptr[row] as usize, m.indptr[row + 1] as usize);
                for k in lo..hi {
                    let n = m.indices[k];
                    if n < 0 || n as usize >= ns {
                        return Err(MdpError::SuccessorOutOfRange {
                            state: s,
                            action: a,
                            next: n as i128,
                            num_states: ns,
                        });
                    }
                    succ.push((n as usize, m.data[k]));
                }
            }
            builder.push(rewards[[s, a]], &succ)?;
        }
    }
    builder.finish(features)
}

fn features_array(obj: &Bound<'_, PyAny>, ns: usize) -> PyResult<Array2<f64>> {
    let f = float_array(obj)?;
    let f = f.as_array();
    let f = match f.ndim() {
        1 => f
            .to_owned()
            .into_shape_with_order((f.len(), 1))
            .expect("a column"),
        2 => f.to_owned().into_dimensionality().expect("two dimensions"),
        _ => {
            return Err(mdp_error(MdpError::Format(format!(
                "`state_features` must be an array of shape (num_states, d); got {}",
                shape_text(f.shape())
            ))));
        }
    };
    if f.nrows() != ns {
        return Err(mdp_error(MdpError::Shape {
            state: None,
            field: "state_features".into(),
            found: f.nrows(),
            expected: ns,
            size: "num_states",
        }));
    }
    Ok(f)
}

/// A deterministic policy (one action per state) from an array-like of integers.
pub(crate) fn policy_from(
    obj: &Bound<'_, PyAny>,
    mdp: &SparseMdp,
) -> PyResult<DeterministicPolicy> {
    let arr = int_array(obj, "a policy")?;
    let arr = arr.as_array();
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    if arr.ndim() != 1 || arr.len() != ns {
        return Err(value_error(format!(
            "a policy must give one action per state: shape ({ns},), got {}",
            shape_text(arr.shape())
        )));
    }
    let mut actions = Vec::with_capacity(ns);
    for (s, &a) in arr.iter().enumerate() {
        if a < 0 {
            return Err(value_error(format!(
                "state {s}: action {a} is out of range (num_actions = {na})"
            )));
        }
        actions.push(a as usize);
    }
    DeterministicPolicy::new(actions, na).map_err(|e| to_py(e.into()))
}

#[pymethods]
impl PyMdp {
    #[new]
    #[pyo3(signature = (transitions, rewards, gamma, state_features=None))]
    fn new(
        py: Python<'_>,
        transitions: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        gamma: f64,
        state_features: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let rewards = float_array(rewards)?;
        let sparse = transitions.hasattr("tocsr")?;
        let mdp = if sparse {
            let np = py.import("numpy")?;
            let m = transitions.call_method0("tocsr")?;
            let (rows, cols): (usize, usize) = m.getattr("shape")?.extract()?;
            let as64 = |name: &str, dtype: &str| -> PyResult<Bound<'_, PyAny>> {
                np.call_method1("ascontiguousarray", (m.getattr(name)?, dtype))
            };
            let indptr: PyReadonlyArrayDyn<'_, i64> = as64("indptr", "int64")?.extract()?;
            let indices: PyReadonlyArrayDyn<'_, i64> = as64("indices", "int64")?.extract()?;
            let data: PyReadonlyArrayDyn<'_, f64> = as64("data", "float64")?.extract()?;
            let ns = cols;
            let features = state_features.map(|f| features_array(f, ns)).transpose()?;
            let csr = Csr {
                indptr: indptr.as_slice()?,
                indices: indices.as_slice()?,
                data: data.as_slice()?,
            };
            build_mdp(
                None,
                Some((csr, (rows, cols))),
                rewards.as_array(),
                gamma,
                features,
            )
        } else {
            let t = float_array(transitions)?;
            let ns = t.as_array().shape().first().copied().unwrap_or(0);
            let features = state_features.map(|f| features_array(f, ns)).transpose()?;
            build_mdp(
                Some(t.as_array()),
                None,
                rewards.as_array(),
                gamma,
                features,
            )
        };
        mdp.map(PyMdp::wrap).map_err(mdp_error)
    }

    /// The number of states.
    #[getter]
    fn num_states(&self) -> usize {
        self.mdp.num_states()
    }

    /// The number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.mdp.num_actions()
    }

    /// The discount factor.
    #[getter]
    fn gamma(&self) -> f64 {
        self.mdp.gamma()
    }

    /// The number of stored transitions (successor entries) over every pair.
    #[getter]
    fn num_transitions(&self) -> usize {
        self.mdp.num_transitions()
    }

    /// The rewards, shape `(num_states, num_actions)` (a copy).
    #[getter]
    fn rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let (ns, na) = (self.mdp.num_states(), self.mdp.num_actions());
        Array2::from_shape_vec((ns, na), self.mdp.rewards().to_vec())
            .expect("num_states x num_actions rewards")
            .into_pyarray(py)
    }

    /// The state features, shape `(num_states, d)` (a copy).
    #[getter]
    fn state_features<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.mdp.features().clone().into_pyarray(py)
    }

    /// The transitions as the three arrays of a CSR matrix of shape `(S * A, S)`:
    /// `(indptr, indices, data)` (see `to_scipy`, in Python).
    fn csr_arrays<'py>(&self, py: Python<'py>) -> CsrArrays<'py> {
        let m = &self.mdp;
        let mut indptr = Vec::with_capacity(m.num_pairs() + 1);
        let mut indices = Vec::with_capacity(m.num_transitions());
        let mut data = Vec::with_capacity(m.num_transitions());
        indptr.push(0i64);
        for p in 0..m.num_pairs() {
            let (next, prob) = m.pair_row(p);
            indices.extend(next.iter().map(|&n| n as i64));
            data.extend_from_slice(prob);
            indptr.push(indices.len() as i64);
        }
        (
            indptr.into_pyarray(py),
            indices.into_pyarray(py),
            data.into_pyarray(py),
        )
    }

    /// The transitions as a `scipy.sparse.csr_matrix` of shape `(S * A, S)` (row `s * A + a`
    /// holds `P(. | s, a)`), the form the constructor accepts. Needs scipy.
    fn to_scipy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sparse = py.import("scipy.sparse")?;
        let (indptr, indices, data) = self.csr_arrays(py);
        let shape = (self.mdp.num_pairs(), self.mdp.num_states());
        let kwargs = pyo3::types::PyDict::new(py);
        kwargs.set_item("shape", shape)?;
        sparse.call_method("csr_matrix", ((data, indices, indptr),), Some(&kwargs))
    }

    /// The transitions as a dense array of shape `(S, A, S)` (for small MDPs).
    fn to_dense<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let m = &self.mdp;
        let (ns, na) = (m.num_states(), m.num_actions());
        if ns.saturating_mul(ns).saturating_mul(na) > 1 << 28 {
            return Err(value_error(format!(
                "a dense ({ns}, {na}, {ns}) array is too large; use to_scipy()"
            )));
        }
        let mut out = ndarray::Array3::<f64>::zeros((ns, na, ns));
        for s in 0..ns {
            for a in 0..na {
                let (next, prob) = m.row(s, a);
                for (&n, &p) in next.iter().zip(prob) {
                    out[[s, a, n as usize]] = p;
                }
            }
        }
        Ok(out.into_pyarray(py))
    }

    /// Solve the MDP: `(values, policy)`, the optimal values `V*` and the lowest-index optimal
    /// policy, as numpy arrays.
    ///
    /// `method="pi"` (default): policy iteration with exact (GMRES) evaluation, solved once and
    /// cached; `method="vi"`: value iteration to `tol` (default `1e-9`, the bound on the greedy
    /// policy's loss of value).
    #[pyo3(signature = (method = "pi", tol = None))]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        method: &str,
        tol: Option<f64>,
    ) -> PyResult<ValuesPolicy<'py>> {
        let solution = match method {
            "pi" => {
                if tol.is_some() {
                    return Err(value_error(
                        "`tol` applies to value iteration (method=\"vi\") only",
                    ));
                }
                (*self.expert(py)?).clone()
            }
            "vi" => {
                let mut options = ValueIterationOptions::default();
                if let Some(t) = tol {
                    options.tolerance = t;
                }
                let mdp = self.mdp.clone();
                py.detach(move || solve::value_iteration(&mdp, &options))
                    .map_err(|e| to_py(e.into()))?
            }
            m => {
                return Err(value_error(format!("unknown method `{m}` (known: pi, vi)")));
            }
        };
        let policy: Vec<i64> = solution.policy.iter().map(|&a| a as i64).collect();
        Ok((solution.values.into_pyarray(py), policy.into_pyarray(py)))
    }

    /// The values `V^pi` of a deterministic policy (one action per state), exactly (GMRES).
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        policy: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let policy = policy_from(policy, &self.mdp)?;
        let mdp = self.mdp.clone();
        let values = py
            .detach(move || solve::evaluate_policy(&mdp, policy.actions(), &Default::default()))
            .map_err(|e| to_py(e.into()))?;
        Ok(values.into_pyarray(py))
    }

    /// The same MDP with other rewards, shape `(num_states, num_actions)`.
    fn with_rewards(&self, rewards: &Bound<'_, PyAny>) -> PyResult<PyMdp> {
        let r = float_array(rewards)?;
        let r = r.as_array();
        let (ns, na) = (self.mdp.num_states(), self.mdp.num_actions());
        if r.shape() != [ns, na] {
            return Err(value_error(format!(
                "`rewards` must have shape ({ns}, {na}); got {}",
                shape_text(r.shape())
            )));
        }
        let r: Vec<f64> = r.iter().copied().collect();
        self.mdp.with_rewards(r).map(PyMdp::wrap).map_err(mdp_error)
    }

    /// The MDP in the `rcal-mdp/1` JSON format (the bytes `save` writes).
    fn to_json(&self) -> String {
        format::to_string(&self.mdp)
    }

    /// An MDP from `rcal-mdp/1` JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<PyMdp> {
        format::from_str(text).map(PyMdp::wrap).map_err(mdp_error)
    }

    /// Write the MDP to `path` in the `rcal-mdp/1` format (atomically).
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        let mdp = self.mdp.clone();
        py.detach(move || format::save(&mdp, &path))
            .map_err(mdp_error)
    }

    /// Read an MDP file in the `rcal-mdp/1` format.
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<PyMdp> {
        py.detach(move || format::load(&path))
            .map(PyMdp::wrap)
            .map_err(mdp_error)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let from_json = slf.get_type().getattr("from_json")?;
        Ok((from_json, (slf.get().to_json(),)))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        match other.cast::<PyMdp>() {
            Ok(o) => *o.get().mdp == *self.mdp,
            Err(_) => false,
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "TabularMDP(num_states={}, num_actions={}, gamma={}, num_transitions={}, feature_dim={})",
            self.mdp.num_states(),
            self.mdp.num_actions(),
            self.mdp.gamma(),
            self.mdp.num_transitions(),
            self.mdp.feature_dim()
        )
    }
}

/// The Highway of the paper (729 states, 5 actions; features `(v, xb, yr, xr)`), discount
/// `gamma` (default 0.99).
#[pyfunction(name = "Highway")]
#[pyo3(signature = (gamma = 0.99))]
fn highway(gamma: f64) -> PyResult<PyMdp> {
    let h = Highway::new(gamma).map_err(|e| to_py(e.into()))?;
    Ok(PyMdp::wrap(h.sparse()))
}

/// A structured Garnet drawn from `seed`; every draw not fixed by a keyword is drawn from the
/// seed, as in the paper: `dims` (2..=5), `sizes` (a list, each 2..=10), `actions` (2..=10),
/// `branching` (2..=10), `sigma` (default 1.0), `rewarded_states`, `gamma` (default 0.99),
/// `centre_sigma` (default `None`: the paper's uniform centres; a spread for local dynamics).
/// Features are the grid coordinates. The same seed and keywords give the MDP of
/// `rcal env export garnet --seed SEED ...`.
#[pyfunction(name = "Garnet")]
#[pyo3(signature = (seed, *, gamma = 0.99, dims = None, sizes = None, actions = None, branching = None, sigma = 1.0, rewarded_states = None, centre_sigma = None))]
#[allow(clippy::too_many_arguments)]
fn garnet(
    py: Python<'_>,
    seed: u64,
    gamma: f64,
    dims: Option<usize>,
    sizes: Option<Vec<usize>>,
    actions: Option<usize>,
    branching: Option<usize>,
    sigma: f64,
    rewarded_states: Option<usize>,
    centre_sigma: Option<f64>,
) -> PyResult<PyMdp> {
    let params = GarnetParams {
        dims,
        sizes,
        actions,
        branching,
        sigma,
        rewarded_states,
        gamma,
        centre_sigma,
    };
    py.detach(move || Garnet::new(&params, seed))
        .map(|g| PyMdp::wrap(g.into_sparse()))
        .map_err(|e| to_py(e.into()))
}

/// Sample trajectories: `(trajectory, step, states, actions, next_states)`, int64 arrays.
///
/// `policy` is `"expert"` (the MDP's optimal policy), `"uniform"` (the uniform random policy)
/// or one action per state. Each trajectory starts from a uniformly drawn state; the draws are
/// those of `rcal demos` with the same seed (trajectories numbered from `first_id`).
#[pyfunction]
#[pyo3(signature = (mdp, policy, n_trajectories, length, seed, first_id = 0))]
#[allow(clippy::type_complexity)]
fn sample_arrays<'py>(
    py: Python<'py>,
    mdp: &PyMdp,
    policy: &Bound<'py, PyAny>,
    n_trajectories: usize,
    length: usize,
    seed: u64,
    first_id: usize,
) -> PyResult<[Bound<'py, PyArray1<i64>>; 5]> {
    enum Pi {
        Uniform(UniformPolicy),
        Table(DeterministicPolicy),
    }
    let na = mdp.mdp.num_actions();
    let pi = if let Ok(name) = policy.cast::<PyString>() {
        match name.extract::<String>()?.as_str() {
            "uniform" | "random" => Pi::Uniform(UniformPolicy { num_actions: na }),
            "expert" => {
                let e = mdp.expert(py)?;
                Pi::Table(
                    DeterministicPolicy::new(e.policy.clone(), na).map_err(|e| to_py(e.into()))?,
                )
            }
            other => {
                return Err(value_error(format!(
                    "unknown policy `{other}` (known: expert, uniform; or one action per state)"
                )));
            }
        }
    } else {
        Pi::Table(policy_from(policy, &mdp.mdp)?)
    };
    let m = mdp.mdp.clone();
    let transitions: Vec<Transition> = py.detach(move || {
        let mut rng = rcal::rng::seeded(seed);
        match &pi {
            Pi::Uniform(p) => {
                sample_trajectories(&*m, p, n_trajectories, length, first_id, &mut rng)
            }
            Pi::Table(p) => sample_trajectories(&*m, p, n_trajectories, length, first_id, &mut rng),
        }
    });
    let col = |f: fn(&Transition) -> usize| -> Bound<'py, PyArray1<i64>> {
        transitions
            .iter()
            .map(|t| f(t) as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    };
    Ok([
        col(|t| t.trajectory),
        col(|t| t.step),
        col(|t| t.state),
        col(|t| t.action),
        col(|t| t.next_state),
    ])
}

/// The criterion `T` of a deterministic policy: `(E[V*] - E[V^pi]) / E[V*]`, the relative loss
/// of value against the expert, states weighted uniformly (0 is the expert; lower is better).
#[pyfunction]
fn criterion(py: Python<'_>, mdp: &PyMdp, policy: &Bound<'_, PyAny>) -> PyResult<f64> {
    let policy = policy_from(policy, &mdp.mdp)?;
    let expert = mdp.expert(py)?;
    let m = mdp.mdp.clone();
    py.detach(move || Evaluator::with_expert(&m, (*expert).clone()).criterion(policy.actions()))
        .map_err(|e| to_py(e.into()))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMdp>()?;
    m.add_function(wrap_pyfunction!(highway, m)?)?;
    m.add_function(wrap_pyfunction!(garnet, m)?)?;
    m.add_function(wrap_pyfunction!(sample_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(criterion, m)?)?;
    Ok(())
}
