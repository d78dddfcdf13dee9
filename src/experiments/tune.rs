//! Tuned settings (protocol.md, "A fair comparison"): each algorithm at its own best point of a
//! grid, chosen on validation datasets, then the test protocol at the chosen points.
//!
//! A [`Tune`] runs, for a test configuration `base` (an [`ExperimentConfig`] without sweeps):
//! 1. **validation**: for each algorithm with a non-empty grid, an ordinary experiment in
//!    `validation/ALGO/`: `base` with that algorithm only, its grid as sweeps,
//!    [`TuneConfig::validation_datasets`] datasets per `H_E` (and per Garnet), and
//!    [`validation`](ExperimentConfig::validation) set, so every dataset is drawn from a stream
//!    key with the [`VALIDATION`](super::VALIDATION) coordinate appended
//!    ([`dataset_streams`](super::dataset_streams)): disjoint from the test datasets, on the same
//!    MDPs (the Highway; the Garnets, whose draws do not depend on it); the algorithms' own
//!    streams (`fit`'s `rng`) get the coordinate too, so a randomised learner's validation fits
//!    share no draws with its test fits;
//! 2. **choice**: the point that minimises the mean `T` averaged over the `H_E` grid (the mean
//!    over `H_E` of the mean over the runs at that `H_E`; ties go to the earlier point of the
//!    grid, a point with a failed run is never chosen), written to `chosen.json` ([`Chosen`]);
//! 3. **test**: `base` once, each algorithm at its chosen point
//!    ([`ExperimentConfig::algorithm_overrides`]), in `test/`: the usual experiment folder.
//!
//! Nothing of the test protocol is read or drawn before `chosen.json` is written.
//!
//! ## Grids
//! With [`TuneConfig::grid`] given, an algorithm's grid is every combination of the keys that
//! apply to it (the rule of [`Plan`]: the key is among its parameters and it accepts
//! the values), the first key varying slowest; a key that applies to no algorithm is refused.
//! With `grid` empty, each algorithm gets its [`default_grid`]. An algorithm no key applies to is
//! not validated and runs at its defaults (`chosen` is `{}`, `grid` is `[]`).
//!
//! ## Folders, resuming, shards
//! In the output folder: `tune.json` (the tuning's configuration: a folder holds one, another is
//! refused), `validation/ALGO/`, `chosen.json`, `test/`. Every experiment folder resumes as an
//! experiment does, so rerunning a killed tuning loses only the runs in flight.
//!
//! With a shard `I/N` ([`TuneOptions::shard`]), a run does shard `I/N` of the current phase into
//! `shards/I-of-N/` (`shards/I-of-N/validation/ALGO/` before `chosen.json` exists,
//! `shards/I-of-N/test/` after) and stops. The next run without a shard merges every shard's runs
//! into the main folders (the runs are copied into their `runs.jsonl`), runs whatever is
//! missing, and goes on: the choice, then the test phase (or, with [`TuneOptions::phase`]
//! `Validation`, stops after the choice, so the test phase can be sharded in turn). A shard's
//! phase is [`TuneOptions::phase`], or by default the test phase once `chosen.json` exists.
//!
//! [`TuneOptions::phase`] `Test` without a shard runs the test phase alone, at the settings of
//! `chosen.json`, and reads nothing of `validation/`: a folder holding only `tune.json` and
//! `chosen.json` (those of a finished tuning, kept when its runs were not) runs its test
//! protocol, the same as the whole tuning's.
//!
//! [`TuneOptions::chosen_from`] takes the choices of another tuning folder instead of running
//! the validation phase, for the algorithms whose validation experiment is the same there
//! ([`TuneConfig::validation_config`] does not depend on the base's `datasets` or on its other
//! algorithms): one validation then serves a test on another number of datasets, or on a subset
//! of the algorithms, with the choices it would have made itself.

use std::collections::BTreeMap;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::ExperimentError;
use super::config::{ExperimentConfig, Shard, Sweep};
use super::plan::{Builder, Plan, RunKey};
use super::records::{self, RunRecord, Writer};
use super::runner::{Experiment, PlanInfo, RunObserver, RunOptions};
use super::summary::{Manifest, Summary, write_json};
use crate::error::{Error, Result};
use crate::params::ParamGuard;
use crate::registry;

/// The default number of validation datasets per `H_E` (and per Garnet).
pub const DEFAULT_VALIDATION_DATASETS: usize = 20;

/// The grid an algorithm gets when [`TuneConfig::grid`] is empty (protocol.md's suggestion; empty
/// for the algorithms it does not name):
///
/// | algorithm | grid | points |
/// |---|---|---|
/// | `tree` | `min_samples_split = 2, 10`; `max_depth = 4, 6, null`; `merge_points = false, true` | 12 |
/// | `boosted` | `min_samples_split = 2, 10`; `merge_points = false, true`; `rounds = 30, 100` | 8 |
/// | `rcal` | `lambda = 0.01, 0.1, 1`; `rounds = 30, 100`; `min_samples_split = 2, 10` | 12 |
/// | `scirl` | `ridge = 0.01, 0.1, 1`; `iterations = 20, 40, 80` | 9 |
/// | `re` | `ridge = 0.01, 0.1, 1`; `iterations = 25, 50, 100` | 9 |
///
/// The defaults of the algorithms (`min_samples_split = 10`, `max_depth = null`,
/// `merge_points = false`, `lambda = 0.1`, `rounds = 30`, `ridge = 0.1`, SCIRL's 40 and RE's 50
/// iterations) are points of their grids. A key the algorithm does not have is left out.
pub fn default_grid(algorithm: &str) -> Vec<Sweep> {
    let sweep = |key: &str, values: &[Value]| Sweep::new(key, values.to_vec());
    let split = || sweep("min_samples_split", &[2.into(), 10.into()]);
    let merge = || sweep("merge_points", &[false.into(), true.into()]);
    let rounds = || sweep("rounds", &[30.into(), 100.into()]);
    let ridge = || sweep("ridge", &[0.01.into(), 0.1.into(), 1.into()]);
    match algorithm {
        "tree" => vec![
            split(),
            sweep("max_depth", &[4.into(), 6.into(), Value::Null]),
            merge(),
        ],
        "boosted" => vec![split(), merge(), rounds()],
        "rcal" => vec![
            sweep("lambda", &[0.01.into(), 0.1.into(), 1.into()]),
            rounds(),
            split(),
        ],
        "scirl" => vec![
            ridge(),
            sweep("iterations", &[20.into(), 40.into(), 80.into()]),
        ],
        "re" => vec![
            ridge(),
            sweep("iterations", &[25.into(), 50.into(), 100.into()]),
        ],
        _ => Vec::new(),
    }
}

/// What decides a tuning's numbers: the test configuration, the grid, the validation size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneConfig {
    /// The test protocol: an experiment configuration without sweeps, `validation` or
    /// `algorithm_overrides` (the validation configurations derive from it).
    pub base: ExperimentConfig,
    /// The grid, `--grid KEY=V1,V2,...` (each key applies to the algorithms that have it); empty
    /// for the [`default_grid`] of each algorithm.
    pub grid: Vec<Sweep>,
    /// `K` of the validation: datasets per `H_E` (and per Garnet), `>= 1`. Default
    /// [`DEFAULT_VALIDATION_DATASETS`].
    pub validation_datasets: usize,
}

impl TuneConfig {
    /// A tuning of `base` with the default grids and validation size.
    pub fn new(base: ExperimentConfig) -> Self {
        TuneConfig {
            base,
            grid: Vec::new(),
            validation_datasets: DEFAULT_VALIDATION_DATASETS,
        }
    }

    /// The validation experiment of `grid`'s algorithm: the base with that algorithm only, its
    /// grid as sweeps, `validation_datasets` datasets, `validation` set. It does not depend on
    /// the base's `datasets` or on its other algorithms, so tunings that differ only in those
    /// have the same validation experiments (see [`TuneOptions::chosen_from`]).
    pub fn validation_config(&self, grid: &AlgorithmGrid) -> ExperimentConfig {
        let mut c = self.base.clone();
        c.algorithms = vec![grid.algorithm.clone()];
        c.sweeps = grid.sweeps.clone();
        c.datasets = self.validation_datasets;
        c.validation = true;
        c
    }
}

/// One algorithm's grid: the sweeps of its validation experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlgorithmGrid {
    /// The algorithm.
    pub algorithm: String,
    /// The keys that apply to it, with their values (empty: not tuned).
    pub sweeps: Vec<Sweep>,
}

impl AlgorithmGrid {
    /// Every point, the first key varying slowest (the order of the validation series and of
    /// `chosen.json`'s `grid`); one empty point when there are no sweeps.
    pub fn points(&self) -> Vec<Map<String, Value>> {
        let mut points = vec![Map::new()];
        for s in &self.sweeps {
            points = points
                .into_iter()
                .flat_map(|p| {
                    s.values.iter().map(move |v| {
                        let mut p = p.clone();
                        p.insert(s.key.clone(), v.clone());
                        p
                    })
                })
                .collect();
        }
        points
    }

    /// The number of points (0 when not tuned).
    pub fn len(&self) -> usize {
        if self.sweeps.is_empty() {
            0
        } else {
            self.sweeps.iter().map(|s| s.values.len()).product()
        }
    }

    /// `true` when the algorithm is not tuned (no key applies to it).
    pub fn is_empty(&self) -> bool {
        self.sweeps.is_empty()
    }
}

/// `chosen.json`: for each algorithm, its chosen point and the validation mean of every point.
pub type Chosen = BTreeMap<String, Choice>;

/// One algorithm's entry of `chosen.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Choice {
    /// The chosen point (`{}`: the algorithm's defaults, when it has no grid).
    pub chosen: Map<String, Value>,
    /// Every point of the grid, in order, with its validation mean.
    pub grid: Vec<GridPoint>,
}

impl Choice {
    /// The entry of an algorithm no grid key applies to: its defaults, no grid.
    fn untuned() -> Self {
        Choice {
            chosen: Map::new(),
            grid: Vec::new(),
        }
    }
}

/// One point of a grid and its validation score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridPoint {
    /// The point: grid key to value.
    pub params: Map<String, Value>,
    /// The mean `T` averaged over the `H_E` grid (`null` when a run failed, or an `H_E` has no
    /// run: never chosen).
    pub mean_t: Option<f64>,
}

/// The index of the chosen point: the smallest `mean_t`, the earlier on ties (`None` when no
/// point has a mean).
pub fn choose(grid: &[GridPoint]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, p) in grid.iter().enumerate() {
        if let Some(t) = p.mean_t
            && best.is_none_or(|(_, b)| t < b)
        {
            best = Some((i, t));
        }
    }
    best.map(|(i, _)| i)
}

/// The validation mean of each point of `grid` in the validation `summary`: the mean over the
/// `H_E` grid of the row means, `None` for a point with a failed run or an `H_E` without runs.
pub fn grid_means(grid: &AlgorithmGrid, summary: &Summary) -> Vec<GridPoint> {
    let horizons = &summary.config.horizons;
    grid.points()
        .into_iter()
        .map(|params| {
            let mut sum = 0.0;
            let mut complete = true;
            for &h_e in horizons {
                let row = summary
                    .results
                    .iter()
                    .find(|r| r.algorithm == grid.algorithm && r.h_e == h_e && r.sweep == params);
                match row {
                    Some(r) if r.failed == 0 && r.mean_t.is_some() => {
                        sum += r.mean_t.unwrap_or(0.0);
                    }
                    _ => complete = false,
                }
            }
            GridPoint {
                params,
                mean_t: complete.then(|| sum / horizons.len() as f64),
            }
        })
        .collect()
}

/// A phase of a tuning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// The grids on the validation datasets.
    Validation,
    /// The test protocol at the chosen points.
    Test,
}

impl Phase {
    /// `validation` or `test`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Validation => "validation",
            Phase::Test => "test",
        }
    }
}

/// What a tuning reports while it runs. Every hook has a default that does nothing; the run
/// hooks are called from the worker threads, concurrently.
pub trait TuneObserver: Sync {
    /// A phase starts, with the grids (`shard`: the share of the runs this process does).
    fn phase_started(&self, phase: Phase, grids: &[AlgorithmGrid], shard: Shard) {
        let _ = (phase, grids, shard);
    }
    /// One experiment of `phase` (a validation folder, or the test) starts on `config`.
    fn experiment_started(&self, phase: Phase, config: &ExperimentConfig, info: &PlanInfo) {
        let _ = (phase, config, info);
    }
    /// A run of `phase` on `config` starts: its datasets are those of `config` at `key`.
    fn run_started(&self, phase: Phase, config: &ExperimentConfig, key: &RunKey) {
        let _ = (phase, config, key);
    }
    /// A run of `phase` ended and its line is written.
    fn run_finished(&self, phase: Phase, record: &RunRecord) {
        let _ = (phase, record);
    }
    /// One experiment of `phase` is done and its summary written.
    fn experiment_finished(&self, phase: Phase, summary: &Summary) {
        let _ = (phase, summary);
    }
    /// Runs of earlier shards were merged into `folder`.
    fn merged(&self, phase: Phase, folder: &Path, runs: usize) {
        let _ = (phase, folder, runs);
    }
    /// `chosen.json` is written.
    fn chosen(&self, chosen: &Chosen) {
        let _ = chosen;
    }
}

/// The observer that ignores everything.
impl TuneObserver for () {}

/// How to run a tuning; nothing here changes its numbers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TuneOptions {
    /// The output folder (created if needed).
    pub out: PathBuf,
    /// Worker threads (as [`RunOptions::threads`]).
    pub threads: Option<usize>,
    /// The share of the runs of [`phase`](Self::phase) to do (see the [module docs](self)).
    /// Default [`Shard::ALL`]: every phase, merging the shards' runs first.
    pub shard: Shard,
    /// With a shard: the phase it belongs to (`None`: the test phase once `chosen.json` exists,
    /// else the validation phase; `Test` refuses to start before `chosen.json` exists). Without a
    /// shard: `Validation` stops once `chosen.json` is written (so the test phase can be sharded
    /// next); `Test` runs the test phase alone at the settings of `chosen.json`, without reading
    /// the validation folders (refused before `chosen.json` exists); `None` runs both phases.
    /// Default `None`.
    pub phase: Option<Phase>,
    /// Another tuning folder whose choices to take instead of running the validation phase
    /// (`--chosen-from DIR`): its `tune.json` and `chosen.json` are read, and each algorithm of
    /// this tuning gets the choice made there, which is the choice this tuning's validation would
    /// make, since its validation experiment is the same (the same grid and
    /// [`TuneConfig::validation_config`]); an algorithm whose validation differs there, or that
    /// is not there, is refused by name. So one validation serves test protocols that differ in
    /// their number of datasets or their subset of the algorithms. `chosen.json` is written in
    /// [`out`](Self::out) (one that holds other choices is refused), then the phases go on as if
    /// the validation had run there. Default `None`.
    pub chosen_from: Option<PathBuf>,
}

impl TuneOptions {
    /// The whole tuning, on all cores, into `out`.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        TuneOptions {
            out: out.into(),
            threads: None,
            shard: Shard::ALL,
            phase: None,
            chosen_from: None,
        }
    }
}

/// What a call of [`Tune::run`] did.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum TuneOutcome {
    /// A shard of the validation phase ran: the summaries of its validation folders (of this
    /// shard's runs).
    ValidationShard(Vec<Summary>),
    /// A shard of the test phase ran: the summary of its runs.
    TestShard(Box<Summary>),
    /// The choice is made (the validation phase only, [`TuneOptions::phase`]).
    Chosen(Chosen),
    /// Everything is done: the choice and the test summary.
    Done {
        /// `chosen.json`.
        chosen: Chosen,
        /// The test experiment's summary.
        test: Box<Summary>,
    },
}

/// `tune.json`: the configuration of a tuning folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct TuneManifest {
    /// [`ExperimentConfig::id`] of the base.
    base_id: String,
    rcal_version: String,
    tune: TuneConfig,
    grids: Vec<AlgorithmGrid>,
}

/// A tuning: its configuration and the function that makes its algorithms.
///
/// ```no_run
/// use rcal::experiments::{ExperimentConfig, ExperimentKind, Preset, Tune, TuneConfig, TuneOptions};
/// let base = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
/// let outcome = Tune::new(TuneConfig::new(base)).run(&TuneOptions::new("results/tune"), &())?;
/// # Ok::<(), rcal::Error>(())
/// ```
pub struct Tune<'a> {
    config: TuneConfig,
    builder: Box<Builder<'a>>,
    /// The registry of [`with_registry`](Tune::with_registry): its environments too.
    registry: Option<&'a registry::Registry>,
}

impl std::fmt::Debug for Tune<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tune")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

fn invalid(message: String) -> Error {
    ExperimentError::Invalid(message).into()
}

impl<'a> Tune<'a> {
    /// The tuning of `config` with the crate's algorithms ([`registry::build`]).
    pub fn new(config: TuneConfig) -> Self {
        Tune {
            config,
            builder: Box::new(registry::build),
            registry: None,
        }
    }

    /// Make the algorithms with `registry` (the built-ins and your own components), and take a
    /// registered environment from it ([`Experiment::with_registry`]).
    pub fn with_registry(mut self, registry: &'a registry::Registry) -> Self {
        self.builder = Box::new(move |name: &str, overrides: &Map<String, Value>| {
            registry.build(name, overrides)
        });
        self.registry = Some(registry);
        self
    }

    /// The configuration.
    pub fn config(&self) -> &TuneConfig {
        &self.config
    }

    /// Check the configuration and resolve each algorithm's grid (in the order of
    /// `base.algorithms`).
    ///
    /// Errors: an invalid base (or one with sweeps, `validation` or `algorithm_overrides`), 0
    /// validation datasets, a grid key that applies to no algorithm (named), a grid value an
    /// algorithm refuses, a grid key also set in `base.overrides`.
    pub fn grids(&self) -> Result<Vec<AlgorithmGrid>> {
        let c = &self.config;
        c.base.check()?;
        if !c.base.sweeps.is_empty() {
            return Err(invalid(format!(
                "a tuning takes its grid from `grid` (--grid), not sweeps (here: {})",
                c.base
                    .sweeps
                    .iter()
                    .map(|s| s.key.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        if c.base.validation || !c.base.algorithm_overrides.is_empty() {
            return Err(invalid(
                "a tuning's base is a test configuration: `validation` false and no `algorithm_overrides` (the tuning sets them)".into(),
            ));
        }
        if c.validation_datasets == 0 {
            return Err(invalid(
                "validation_datasets (--validation-datasets) must be at least 1".into(),
            ));
        }
        let build = &*self.builder;
        let with_sweeps = |algorithms: Vec<String>, sweeps: Vec<Sweep>| -> Result<Plan> {
            let mut cfg = c.base.clone();
            cfg.algorithms = algorithms;
            cfg.sweeps = sweeps;
            cfg.check().map_err(|e| invalid(format!("grid: {e}")))?;
            Plan::new(&cfg, build)
        };
        let algorithms = &c.base.algorithms;
        if !c.grid.is_empty() {
            let plan = with_sweeps(algorithms.clone(), c.grid.clone())?;
            return Ok(algorithms
                .iter()
                .map(|a| AlgorithmGrid {
                    algorithm: a.clone(),
                    sweeps: c
                        .grid
                        .iter()
                        .filter(|s| {
                            plan.applies
                                .iter()
                                .any(|p| p.key == s.key && p.algorithms.contains(a))
                        })
                        .cloned()
                        .collect(),
                })
                .collect());
        }
        let mut grids = Vec::new();
        for a in algorithms {
            let mut sweeps = Vec::new();
            for s in default_grid(a) {
                if c.base.overrides.contains_key(&s.key) {
                    continue; // set by the caller: not tuned
                }
                let applies = with_sweeps(vec![a.clone()], vec![s.clone()])
                    .map(|p| p.applies.iter().any(|x| x.algorithms.contains(a)))
                    .unwrap_or(false);
                if applies {
                    sweeps.push(s);
                }
            }
            grids.push(AlgorithmGrid {
                algorithm: a.clone(),
                sweeps,
            });
        }
        Ok(grids)
    }

    /// The validation experiment of `grid`'s algorithm ([`TuneConfig::validation_config`]).
    pub fn validation_config(&self, grid: &AlgorithmGrid) -> ExperimentConfig {
        self.config.validation_config(grid)
    }

    /// The test experiment: the base with each algorithm at its chosen point.
    pub fn test_config(&self, chosen: &Chosen) -> ExperimentConfig {
        let mut c = self.config.base.clone();
        c.algorithm_overrides = chosen
            .iter()
            .filter(|(_, ch)| !ch.chosen.is_empty())
            .map(|(a, ch)| (a.clone(), ch.chosen.clone()))
            .collect();
        c
    }

    fn experiment(&self, config: ExperimentConfig) -> Experiment<'_> {
        let build = &*self.builder;
        let experiment = match self.registry {
            Some(r) => Experiment::new(config).with_registry(r),
            None => Experiment::new(config),
        };
        experiment.with_builder(move |n: &str, o: &Map<String, Value>| build(n, o))
    }

    /// Run the tuning into `options.out` (see the [module docs](self) for the phases, the
    /// folders and the shards).
    pub fn run(&self, options: &TuneOptions, observer: &dyn TuneObserver) -> Result<TuneOutcome> {
        let grids = self.grids()?;
        let out = &options.out;
        std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
        let sharded = options.shard != Shard::ALL;
        if sharded && options.chosen_from.is_some() && options.phase == Some(Phase::Validation) {
            return Err(invalid(
                "--chosen-from takes the choices instead of the validation phase: there is no validation shard to run".into(),
            ));
        }
        let needs_chosen = || {
            invalid(format!(
                "{}: the test phase needs chosen.json: finish the validation phase first (a run without --phase, or with --phase validation, which merges its shards and chooses)",
                out.display()
            ))
        };
        // Shards may run side by side; the merging run has the folder to itself.
        let _lock = if sharded {
            crate::lock::FolderLock::shared(out)?
        } else {
            Some(crate::lock::FolderLock::exclusive(out)?)
        };
        // Another folder's choices are checked before anything is written here.
        let adopted = match &options.chosen_from {
            Some(from) => Some((from, self.choices_from(from, &grids)?)),
            None => None,
        };
        self.check_manifest(out, &grids)?;
        let chosen_path = out.join("chosen.json");
        if let Some((from, chosen)) = &adopted {
            adopt(&chosen_path, chosen, from)?;
            observer.chosen(chosen);
        }
        // Those choices are used as they are below, not read back from chosen.json.
        let adopted = adopted.map(|(_, chosen)| chosen);
        let run_options = |dir: PathBuf| RunOptions {
            out: dir,
            threads: options.threads,
            shard: options.shard,
        };
        if sharded {
            let shard_dir = out.join("shards").join(format!(
                "{}-of-{}",
                options.shard.index, options.shard.count
            ));
            let test = match options.phase {
                Some(Phase::Test) if !chosen_path.exists() => return Err(needs_chosen()),
                Some(p) => p == Phase::Test,
                None => chosen_path.exists(),
            };
            if test {
                let chosen = match adopted {
                    Some(chosen) => chosen,
                    None => read_chosen(&chosen_path)?,
                };
                observer.phase_started(Phase::Test, &grids, options.shard);
                let config = self.test_config(&chosen);
                let summary = self.run_one(
                    Phase::Test,
                    config,
                    &run_options(shard_dir.join("test")),
                    observer,
                )?;
                return Ok(TuneOutcome::TestShard(Box::new(summary)));
            }
            observer.phase_started(Phase::Validation, &grids, options.shard);
            let mut summaries = Vec::new();
            for g in grids.iter().filter(|g| !g.is_empty()) {
                let dir = shard_dir.join("validation").join(&g.algorithm);
                let config = self.validation_config(g);
                summaries.push(self.run_one(
                    Phase::Validation,
                    config,
                    &run_options(dir),
                    observer,
                )?);
            }
            return Ok(TuneOutcome::ValidationShard(summaries));
        }
        let chosen = if let Some(chosen) = adopted {
            // Chosen from another folder's validation: nothing to validate here.
            if options.phase == Some(Phase::Validation) {
                return Ok(TuneOutcome::Chosen(chosen));
            }
            chosen
        } else if options.phase == Some(Phase::Test) {
            // The test phase alone, at the settings of chosen.json (the validation folders are
            // not read: they may be gone, chosen.json and tune.json kept).
            if !chosen_path.exists() {
                return Err(needs_chosen());
            }
            read_chosen(&chosen_path)?
        } else {
            let chosen = self.validate(out, &chosen_path, &grids, &run_options, observer)?;
            if options.phase == Some(Phase::Validation) {
                return Ok(TuneOutcome::Chosen(chosen));
            }
            chosen
        };
        observer.phase_started(Phase::Test, &grids, Shard::ALL);
        let config = self.test_config(&chosen);
        let sub = PathBuf::from("test");
        self.merge_shards(Phase::Test, out, &sub, &config, observer)?;
        let test = self.run_one(Phase::Test, config, &run_options(out.join(&sub)), observer)?;
        Ok(TuneOutcome::Done {
            chosen,
            test: Box::new(test),
        })
    }

    /// The validation phase of a run without a shard: each grid's experiment (merging its
    /// shards first), the choice, written to `chosen_path`.
    fn validate(
        &self,
        out: &Path,
        chosen_path: &Path,
        grids: &[AlgorithmGrid],
        run_options: &dyn Fn(PathBuf) -> RunOptions,
        observer: &dyn TuneObserver,
    ) -> Result<Chosen> {
        observer.phase_started(Phase::Validation, grids, Shard::ALL);
        let mut chosen = Chosen::new();
        for g in grids {
            if g.is_empty() {
                chosen.insert(g.algorithm.clone(), Choice::untuned());
                continue;
            }
            let sub = Path::new("validation").join(&g.algorithm);
            let config = self.validation_config(g);
            let dir = out.join(&sub);
            self.merge_shards(Phase::Validation, out, &sub, &config, observer)?;
            let summary = self.run_one(
                Phase::Validation,
                config,
                &run_options(dir.clone()),
                observer,
            )?;
            let points = grid_means(g, &summary);
            let Some(best) = choose(&points) else {
                return Err(invalid(format!(
                    "{}: every grid point of {} has a failed validation run (see {}): nothing to choose",
                    out.display(),
                    g.algorithm,
                    dir.join("runs.jsonl").display()
                )));
            };
            chosen.insert(
                g.algorithm.clone(),
                Choice {
                    chosen: points[best].params.clone(),
                    grid: points,
                },
            );
        }
        write_json(chosen_path, &chosen)?;
        observer.chosen(&chosen);
        Ok(chosen)
    }

    fn run_one(
        &self,
        phase: Phase,
        config: ExperimentConfig,
        options: &RunOptions,
        observer: &dyn TuneObserver,
    ) -> Result<Summary> {
        let relay = Relay {
            phase,
            config: &config,
            observer,
        };
        self.experiment(config.clone()).run(options, &relay)
    }

    /// The choices the tuning folder `from` made for this tuning's algorithms (see
    /// [`TuneOptions::chosen_from`]), read without running or writing anything.
    ///
    /// Errors: an unreadable `tune.json` or `chosen.json` there, an algorithm `from` did not
    /// tune, or whose grid or validation experiment differs there (named, with the differences).
    pub fn chosen_from(&self, from: &Path) -> Result<Chosen> {
        self.choices_from(from, &self.grids()?)
    }

    fn choices_from(&self, from: &Path, grids: &[AlgorithmGrid]) -> Result<Chosen> {
        let manifest_path = from.join("tune.json");
        let text = crate::limits::read_text(&manifest_path, crate::limits::MAX_FILE_BYTES)?;
        let other: TuneManifest = serde_json::from_str(&text).map_err(|source| Error::Json {
            context: manifest_path.display().to_string(),
            source,
        })?;
        let mut theirs = read_chosen(&from.join("chosen.json"))?;
        let refuse = |algorithm: &str, why: String| {
            invalid(format!(
                "--chosen-from {}: cannot take the choice of {algorithm}: {why}",
                from.display()
            ))
        };
        let mut chosen = Chosen::new();
        for g in grids {
            if g.is_empty() {
                // Not tuned: its defaults, as a validation here would give.
                chosen.insert(g.algorithm.clone(), Choice::untuned());
                continue;
            }
            let Some(og) = other.grids.iter().find(|o| o.algorithm == g.algorithm) else {
                return Err(refuse(&g.algorithm, "that folder did not tune it".into()));
            };
            if og != g {
                let show = |g: &AlgorithmGrid| serde_json::to_string(&g.sweeps).unwrap_or_default();
                return Err(refuse(
                    &g.algorithm,
                    format!("its grid there is {}, here {}", show(og), show(g)),
                ));
            }
            let (there, here) = (
                other.tune.validation_config(og),
                self.config.validation_config(g),
            );
            if there.id() != here.id() {
                return Err(refuse(
                    &g.algorithm,
                    format!(
                        "its validation experiment differs (in {})",
                        super::summary::differences(&there, &here)
                    ),
                ));
            }
            let Some(choice) = theirs.remove(&g.algorithm) else {
                return Err(refuse(
                    &g.algorithm,
                    "its chosen.json has no entry for it".into(),
                ));
            };
            chosen.insert(g.algorithm.clone(), choice);
        }
        Ok(chosen)
    }

    /// Refuse a folder of another tuning; record this one in a new folder.
    fn check_manifest(&self, out: &Path, grids: &[AlgorithmGrid]) -> Result<()> {
        let manifest = TuneManifest {
            base_id: self.config.base.id(),
            rcal_version: env!("CARGO_PKG_VERSION").to_string(),
            tune: self.config.clone(),
            grids: grids.to_vec(),
        };
        let path = out.join("tune.json");
        if !path.exists() {
            return write_json(&path, &manifest);
        }
        let text = crate::limits::read_text(&path, crate::limits::MAX_FILE_BYTES)?;
        let old: TuneManifest = serde_json::from_str(&text).map_err(|source| Error::Json {
            context: path.display().to_string(),
            source,
        })?;
        let same = old.base_id == manifest.base_id
            && old.tune.grid == manifest.tune.grid
            && old.tune.validation_datasets == manifest.tune.validation_datasets
            && old.grids == manifest.grids;
        if same {
            return Ok(());
        }
        Err(ExperimentError::Mismatch {
            path: out.display().to_string(),
            message: format!(
                "holds a tuning of another configuration (differs in {}): use another output folder (--out), or delete this one",
                tune_differences(&old, &manifest)
            ),
        }
        .into())
    }

    /// Copy the runs of the shards' folders `out/shards/*/sub` into `out/sub/runs.jsonl` (those it
    /// does not hold yet), so the experiment there resumes from all of them.
    fn merge_shards(
        &self,
        phase: Phase,
        out: &Path,
        sub: &Path,
        config: &ExperimentConfig,
        observer: &dyn TuneObserver,
    ) -> Result<()> {
        let shards = out.join("shards");
        let mut dirs: Vec<PathBuf> = match std::fs::read_dir(&shards) {
            Ok(entries) => entries
                .filter_map(|e| e.ok())
                .map(|e| e.path().join(sub))
                .filter(|d| d.join("runs.jsonl").exists())
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(Error::io(&shards, e)),
        };
        if dirs.is_empty() {
            return Ok(());
        }
        dirs.sort();
        let target = out.join(sub);
        std::fs::create_dir_all(&target).map_err(|e| Error::io(&target, e))?;
        let _lock = crate::lock::FolderLock::exclusive(&target)?;
        let id = config.id();
        let runs_path = target.join("runs.jsonl");
        let existing = records::read(&runs_path)?;
        let mut have: HashSet<String> = existing
            .records
            .iter()
            .filter(|r| r.t.is_some())
            .map(RunRecord::identity)
            .collect();
        let mut writer: Option<Writer> = None;
        let mut copied = 0;
        for dir in &dirs {
            let _shared = crate::lock::FolderLock::shared(dir)?;
            let manifest = Manifest::load(dir)?;
            if manifest.config_id != id {
                return Err(ExperimentError::Mismatch {
                    path: dir.display().to_string(),
                    message: format!(
                        "holds runs of config {}, not {} (this tuning's {} phase): refusing to mix them",
                        manifest.config_id,
                        id,
                        phase.name()
                    ),
                }
                .into());
            }
            for r in records::read(&dir.join("runs.jsonl"))?.records {
                // Failed runs are not copied: they run again here.
                if r.t.is_none() || r.config_id != id || !have.insert(r.identity()) {
                    continue;
                }
                if writer.is_none() {
                    writer = Some(Writer::open(&runs_path, &existing)?);
                }
                if let Some(w) = writer.as_mut() {
                    w.append(&r)?;
                }
                copied += 1;
            }
        }
        if copied > 0 {
            observer.merged(phase, &target, copied);
        }
        Ok(())
    }
}

/// Write `chosen` (taken from the folder `from`) to `path`, unless `path` already holds it; a
/// `chosen.json` with other choices is refused.
fn adopt(path: &Path, chosen: &Chosen, from: &Path) -> Result<()> {
    if path.exists() {
        if read_chosen(path)? == *chosen {
            return Ok(());
        }
        return Err(ExperimentError::Mismatch {
            path: path.display().to_string(),
            message: format!(
                "holds other choices than those of --chosen-from {}: use another output folder (--out), or delete this one",
                from.display()
            ),
        }
        .into());
    }
    write_json(path, chosen)
}

/// Read `chosen.json`.
pub fn read_chosen(path: &Path) -> Result<Chosen> {
    let text = crate::limits::read_text(path, crate::limits::MAX_FILE_BYTES)?;
    serde_json::from_str(&text).map_err(|source| Error::Json {
        context: path.display().to_string(),
        source,
    })
}

fn tune_differences(a: &TuneManifest, b: &TuneManifest) -> String {
    let mut d = Vec::new();
    let (Ok(Value::Object(x)), Ok(Value::Object(y))) = (
        serde_json::to_value(&a.tune.base),
        serde_json::to_value(&b.tune.base),
    ) else {
        return "the configuration".into();
    };
    for (k, v) in &x {
        if k != "mdp" && y.get(k) != Some(v) {
            d.push(format!("{k}: {v} vs {}", y.get(k).unwrap_or(&Value::Null)));
        }
    }
    if a.tune.base.mdp.as_ref().map(|m| &m.hash) != b.tune.base.mdp.as_ref().map(|m| &m.hash) {
        d.push("the mdp".into());
    }
    if a.tune.grid != b.tune.grid {
        let show = |g: &[Sweep]| serde_json::to_string(g).unwrap_or_default();
        d.push(format!(
            "grid: {} vs {}",
            show(&a.tune.grid),
            show(&b.tune.grid)
        ));
    }
    if a.tune.validation_datasets != b.tune.validation_datasets {
        d.push(format!(
            "validation_datasets: {} vs {}",
            a.tune.validation_datasets, b.tune.validation_datasets
        ));
    }
    if d.is_empty() {
        "the grids the rcal version's algorithms resolve".into()
    } else {
        d.join("; ")
    }
}

/// An experiment observer that forwards to a tuning observer, with the phase and the
/// configuration.
struct Relay<'o> {
    phase: Phase,
    config: &'o ExperimentConfig,
    observer: &'o dyn TuneObserver,
}

impl RunObserver for Relay<'_> {
    fn experiment_started(&self, info: &PlanInfo) {
        self.observer
            .experiment_started(self.phase, self.config, info);
    }
    fn run_started(&self, key: &RunKey) {
        self.observer.run_started(self.phase, self.config, key);
    }
    fn run_finished(&self, record: &RunRecord) {
        self.observer.run_finished(self.phase, record);
    }
    fn experiment_finished(&self, summary: &Summary) {
        self.observer.experiment_finished(self.phase, summary);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn point(t: Option<f64>) -> GridPoint {
        GridPoint {
            params: Map::new(),
            mean_t: t,
        }
    }

    #[test]
    fn the_smallest_mean_wins_and_ties_go_to_the_earlier_point() {
        assert_eq!(
            choose(&[point(Some(0.3)), point(Some(0.1)), point(Some(0.2))]),
            Some(1)
        );
        assert_eq!(
            choose(&[point(Some(0.2)), point(Some(0.1)), point(Some(0.1))]),
            Some(1)
        );
        assert_eq!(
            choose(&[point(None), point(Some(0.5)), point(None)]),
            Some(1)
        );
        assert_eq!(choose(&[point(None)]), None);
        assert_eq!(choose(&[]), None);
    }

    #[test]
    fn grid_points_vary_the_first_key_slowest() {
        let g = AlgorithmGrid {
            algorithm: "rcal".into(),
            sweeps: vec![
                Sweep::new("lambda", vec![json!(0.1), json!(1)]),
                Sweep::new("rounds", vec![json!(5), json!(10), json!(20)]),
            ],
        };
        let p = g.points();
        assert_eq!(g.len(), 6);
        assert_eq!(p.len(), 6);
        assert_eq!(
            Value::Object(p[0].clone()),
            json!({"lambda": 0.1, "rounds": 5})
        );
        assert_eq!(
            Value::Object(p[2].clone()),
            json!({"lambda": 0.1, "rounds": 20})
        );
        assert_eq!(
            Value::Object(p[3].clone()),
            json!({"lambda": 1, "rounds": 5})
        );
        let none = AlgorithmGrid {
            algorithm: "re".into(),
            sweeps: Vec::new(),
        };
        assert_eq!((none.len(), none.is_empty()), (0, true));
    }

    #[test]
    fn default_grids_hold_the_algorithms_defaults() {
        // Every default grid contains the algorithm's default value of each of its keys, and
        // every key is a parameter of the algorithm.
        for a in crate::experiments::DEFAULT_ALGORITHMS {
            let params = registry::build(a, &Map::new()).unwrap().parameters();
            let grid = default_grid(a);
            assert!(!grid.is_empty(), "{a}");
            for s in grid {
                let default = &params[&s.key];
                assert!(
                    s.values
                        .iter()
                        .any(|v| v == default
                            || v.as_f64().is_some() && v.as_f64() == default.as_f64()),
                    "{a} {}: default {default} not in the grid",
                    s.key
                );
            }
        }
    }
}
