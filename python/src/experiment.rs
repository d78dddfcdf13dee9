//! The paper's experiments (`rcal::experiments`), with an optional progress callback.

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use pyo3::prelude::*;

use rcal::experiments::{
    Experiment, ExperimentConfig, ExperimentKind, PlanInfo, Preset, RunObserver, RunOptions,
    RunRecord, Shard,
};

use crate::{to_py, value_error};

/// The configuration of `experiment` under `preset`, as JSON text (the fields of
/// `rcal::experiments::ExperimentConfig`).
#[pyfunction]
fn experiment_preset(experiment: &str, preset: &str) -> PyResult<String> {
    let kind: ExperimentKind = experiment
        .parse()
        .map_err(|e| to_py(rcal::Error::from(e)))?;
    let preset: Preset = preset.parse().map_err(|e| to_py(rcal::Error::from(e)))?;
    Ok(
        serde_json::to_string(&ExperimentConfig::preset(kind, preset))
            .expect("a config serialises"),
    )
}

/// Hands every finished run to a Python callable `progress(record_json, done, total)`.
struct Progress {
    callback: Option<Py<PyAny>>,
    total: AtomicUsize,
    done: AtomicUsize,
    error: Mutex<Option<PyErr>>,
}

impl RunObserver for Progress {
    fn experiment_started(&self, info: &PlanInfo) {
        self.total.store(info.to_run, Ordering::SeqCst);
    }

    fn run_finished(&self, record: &RunRecord) {
        let done = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        let Some(cb) = &self.callback else { return };
        let mut slot = self.error.lock().expect("no poisoning");
        if slot.is_some() {
            return;
        }
        let json = serde_json::to_string(record).expect("a record serialises");
        let total = self.total.load(Ordering::SeqCst);
        if let Err(e) = Python::attach(|py| cb.bind(py).call1((json, done, total)).map(|_| ())) {
            *slot = Some(e);
        }
    }
}

/// Run the experiment of `config` (JSON text of an `ExperimentConfig`) into `out`: the runs not
/// yet there, then the summary, table and plots. Returns the summary as JSON text.
#[pyfunction]
#[pyo3(signature = (config, out, threads = None, shard = None, progress = None))]
fn run_experiment(
    py: Python<'_>,
    config: &str,
    out: PathBuf,
    threads: Option<usize>,
    shard: Option<(usize, usize)>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let config: ExperimentConfig = serde_json::from_str(config)
        .map_err(|e| value_error(format!("the experiment's configuration: {e}")))?;
    if threads == Some(0) {
        return Err(value_error("`threads` must be at least 1"));
    }
    let shard = match shard {
        Some((i, n)) => Shard::new(i, n).map_err(|e| to_py(e.into()))?,
        None => Shard::ALL,
    };
    let options = RunOptions {
        out,
        threads,
        shard,
    };
    let observer = Progress {
        callback: progress.map(|p| p.clone().unbind()),
        total: AtomicUsize::new(0),
        done: AtomicUsize::new(0),
        error: Mutex::new(None),
    };
    let summary = py.detach(|| Experiment::new(config).run(&options, &observer));
    if let Some(e) = observer.error.lock().expect("no poisoning").take() {
        return Err(e);
    }
    let summary = summary.map_err(to_py)?;
    Ok(serde_json::to_string(&summary).expect("a summary serialises"))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(experiment_preset, m)?)?;
    m.add_function(wrap_pyfunction!(run_experiment, m)?)?;
    Ok(())
}
