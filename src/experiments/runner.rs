//! Running an experiment: the plan, the parallel runs, the output files.

use std::collections::HashSet;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde_json::{Map, Value};

use super::ExperimentError;
use super::config::{ExperimentConfig, ExperimentKind, Shard, fnv1a};
use super::environment::{
    AtGamma, Environment, MdpFile, SolvedMdp, StandardEnvironment, TAG_FIT, dataset, with_gamma,
};
use super::plan::{Applicability, Builder, Plan, RunKey, RunSpec, Series};
use super::records::{self, RunRecord, Writer};
use super::summary::{Manifest, Summary, write_outputs};
use crate::error::{Error, Result};
use crate::evaluation::Evaluator;
use crate::mdp::SparseMdp;
use crate::mdp::{Memo, Task};
use crate::model::{Apprentice, FittedModel};
use crate::params::ParamGuard;
use crate::policy::DeterministicPolicy;
use crate::registry;
use crate::rng;

/// What an experiment reports while it runs. Every hook has a default that does nothing; hooks
/// are called from the worker threads, concurrently.
pub trait RunObserver: Sync {
    /// The plan is made and the output folder read: `info` says how many runs remain.
    fn experiment_started(&self, info: &PlanInfo) {
        let _ = info;
    }
    /// A run starts.
    fn run_started(&self, key: &RunKey) {
        let _ = key;
    }
    /// A run ended and its line is written to `runs.jsonl`.
    fn run_finished(&self, record: &RunRecord) {
        let _ = record;
    }
    /// Every run of the shard is done and the summary written.
    fn experiment_finished(&self, summary: &Summary) {
        let _ = summary;
    }
}

/// The observer that ignores everything.
impl RunObserver for () {}

/// The old name of [`RunObserver`] (the booster's observer is
/// [`RoundObserver`](crate::boosting::RoundObserver)): an `impl Observer` still works, as a
/// [`RunObserver`].
#[deprecated(since = "0.1.0", note = "renamed `RunObserver`")]
pub trait Observer: Sync {
    /// See [`RunObserver::experiment_started`].
    fn experiment_started(&self, info: &PlanInfo) {
        let _ = info;
    }
    /// See [`RunObserver::run_started`].
    fn run_started(&self, key: &RunKey) {
        let _ = key;
    }
    /// See [`RunObserver::run_finished`].
    fn run_finished(&self, record: &RunRecord) {
        let _ = record;
    }
    /// See [`RunObserver::experiment_finished`].
    fn experiment_finished(&self, summary: &Summary) {
        let _ = summary;
    }
}

#[allow(deprecated)]
impl<T: Observer + ?Sized> RunObserver for T {
    fn experiment_started(&self, info: &PlanInfo) {
        Observer::experiment_started(self, info)
    }
    fn run_started(&self, key: &RunKey) {
        Observer::run_started(self, key)
    }
    fn run_finished(&self, record: &RunRecord) {
        Observer::run_finished(self, record)
    }
    fn experiment_finished(&self, summary: &Summary) {
        Observer::experiment_finished(self, summary)
    }
}

/// What an experiment is about to do, for [`RunObserver::experiment_started`].
#[derive(Debug, Clone)]
pub struct PlanInfo {
    /// The experiment's name ([`ExperimentConfig::name`]).
    pub experiment: String,
    /// The output folder.
    pub out: PathBuf,
    /// The worker threads.
    pub threads: usize,
    /// The shard.
    pub shard: Shard,
    /// The runs of the whole configuration.
    pub total_runs: usize,
    /// The runs of this shard.
    pub shard_runs: usize,
    /// The runs of this shard already in `runs.jsonl` (skipped).
    pub already_done: usize,
    /// The runs to do now.
    pub to_run: usize,
    /// The MDPs to build and solve for them.
    pub mdps: usize,
    /// The series (algorithms with their swept values).
    pub series: Vec<Series>,
    /// Which algorithms each override and sweep key applies to.
    pub applies: Vec<Applicability>,
}

/// How to run an experiment; nothing here changes its numbers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunOptions {
    /// The output folder (created if needed).
    pub out: PathBuf,
    /// Worker threads; `None` (default) for rayon's default, all cores (or
    /// `RAYON_NUM_THREADS`). The experiment uses a pool of its own, never the global one.
    pub threads: Option<usize>,
    /// The share of the runs to do. Default [`Shard::ALL`].
    pub shard: Shard,
}

impl RunOptions {
    /// Every run, on all cores, into `out`.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        RunOptions {
            out: out.into(),
            threads: None,
            shard: Shard::ALL,
        }
    }
}

/// An experiment: a configuration, the environment its MDPs come from and the function that makes
/// its algorithms (by default the paper's, and [`registry::build`]).
///
/// ```no_run
/// use rcal::experiments::{Experiment, ExperimentConfig, ExperimentKind, Preset, RunOptions};
/// let config = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
/// let summary = Experiment::new(config).run(&RunOptions::new("results/highway"), &())?;
/// print!("{}", summary.table());
/// # Ok::<(), rcal::Error>(())
/// ```
pub struct Experiment<'a> {
    config: ExperimentConfig,
    environment: Box<dyn Environment + 'a>,
    /// Why the experiment cannot run on its environment (a registered environment without the
    /// registry that has it), reported by [`plan`](Experiment::plan).
    environment_error: Option<String>,
    builder: Box<Builder<'a>>,
}

impl std::fmt::Debug for Experiment<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Experiment")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl<'a> Experiment<'a> {
    /// The experiment of `config` on the paper's MDPs with the crate's algorithms.
    ///
    /// On the `mdp` experiment, the MDP is read from the configuration's recorded file
    /// ([`MdpSource::path`](super::MdpSource::path)) and checked against its hash when the runs
    /// start; to give the MDP itself, use [`on_mdp`](Self::on_mdp). A registered environment
    /// ([`ExperimentKind::Environment`]) needs the registry that has it:
    /// [`with_registry`](Self::with_registry).
    pub fn new(config: ExperimentConfig) -> Self {
        let environment: Box<dyn Environment + 'a> = if config.experiment == ExperimentKind::Mdp {
            Box::new(MdpFile {
                source: config.mdp.clone(),
                gamma: config.gamma,
            })
        } else {
            Box::new(StandardEnvironment::of(&config))
        };
        let environment_error = (config.experiment == ExperimentKind::Environment).then(|| {
            format!(
                "the experiment runs on the registered environment `{}`: run it with Experiment::with_registry on a registry that has it",
                config.name()
            )
        });
        Experiment {
            config,
            environment,
            environment_error,
            builder: Box::new(registry::build),
        }
    }

    /// The `mdp` experiment of `config` (from [`ExperimentConfig::for_mdp`]) on `mdp`, with the
    /// crate's algorithms: the paper's protocol on an MDP of your own (any
    /// [`Mdp`](crate::mdp::Mdp) converts with [`SparseMdp::from_mdp`]).
    ///
    /// The expert is solved by policy iteration (at the configuration's `gamma`) and refused when
    /// it makes the criterion `T` undefined (`|E_rho[V^{pi_E}]|` below
    /// [`CRITERION_FLOOR`](crate::evaluation::CRITERION_FLOOR)` * max(1, max |R|)`: a zero
    /// reward, say); also refused: a configuration of another experiment, or of another MDP
    /// (its [`MdpSource`](super::MdpSource) hash).
    ///
    /// ```
    /// use rcal::experiments::{Experiment, ExperimentConfig, Preset, RunOptions};
    /// let mdp = rcal::mdp::format::from_str(
    ///     r#"{"format": "rcal-mdp/1", "num_states": 2, "num_actions": 2, "gamma": 0.9,
    ///         "rewards": [[0, 1], [1, 0]],
    ///         "transitions": [[[[0, 1]], [[1, 1]]], [[[1, 1]], [[0, 1]]]]}"#,
    /// )?;
    /// let mut config = ExperimentConfig::for_mdp(&mdp, Preset::Quick);
    /// config.algorithms = vec!["rcal".into(), "tree".into()];
    /// config.horizons = vec![5, 20];
    /// config.datasets = 2;
    /// config.random_trajectories = 10; // D_P adds 10 uniform-policy trajectories of length 10
    /// # let dir = std::env::temp_dir().join(format!("rcal-doc-on-mdp-{}", std::process::id()));
    /// # let out = dir.to_str().unwrap();
    /// let summary = Experiment::on_mdp(config, mdp)?.run(&RunOptions::new(out), &())?;
    /// assert_eq!(summary.finished_runs, 2 * 2 * 2);
    /// # std::fs::remove_dir_all(&dir).ok();
    /// # Ok::<(), rcal::Error>(())
    /// ```
    pub fn on_mdp(config: ExperimentConfig, mdp: SparseMdp) -> Result<Self> {
        if config.experiment != ExperimentKind::Mdp {
            return Err(ExperimentError::Invalid(format!(
                "Experiment::on_mdp runs the mdp experiment, not {}: start from ExperimentConfig::for_mdp",
                config.experiment
            ))
            .into());
        }
        config.check()?;
        let source = config
            .mdp
            .as_ref()
            .expect("checked: the mdp experiment has its MDP");
        source.check(&mdp)?;
        let mdp = with_gamma(mdp, config.gamma)?;
        let evaluator = Evaluator::new(&mdp)
            .map_err(|e| Error::Other(format!("solving the MDP's expert: {e}")))?;
        check_criterion(&evaluator)?;
        // the runs reuse this expert rather than solving the MDP again
        let expert = evaluator.expert().clone();
        Ok(Experiment::new(config).with_environment(SolvedMdp { mdp, expert }))
    }

    /// Run on the MDPs of `environment` instead (MDP `i` for `i` in `0..num_mdps`).
    pub fn with_environment(mut self, environment: impl Environment + 'a) -> Self {
        self.environment = Box::new(environment);
        self.environment_error = None;
        self
    }

    /// Make the algorithms with `builder` instead of [`registry::build`] (to run algorithms of
    /// your own; fall back on `build` for the others).
    pub fn with_builder(
        mut self,
        builder: impl Fn(&str, &Map<String, Value>) -> Result<Box<dyn Apprentice>> + Sync + 'a,
    ) -> Self {
        self.builder = Box::new(builder);
        self
    }

    /// Make the algorithms with `registry` (the built-ins and your own components), and, on a
    /// registered environment ([`ExperimentKind::Environment`]), run on the MDPs of the
    /// registry's environment of that name and options, at the configuration's `gamma`.
    ///
    /// ```
    /// use rcal::environment::Environment;
    /// use rcal::experiments::{Experiment, ExperimentConfig, Preset, RunOptions};
    /// use rcal::registry::Registry;
    ///
    /// /// Two states, action 1 switches them; `reward` in state 1 (its one option).
    /// #[derive(serde::Serialize, serde::Deserialize)]
    /// #[serde(default, deny_unknown_fields)]
    /// struct Switch {
    ///     reward: f64,
    /// }
    /// impl Default for Switch {
    ///     fn default() -> Self {
    ///         Switch { reward: 1.0 }
    ///     }
    /// }
    /// impl Environment for Switch {
    ///     fn mdp(&self, _index: usize, _seed: u64) -> rcal::Result<rcal::mdp::SparseMdp> {
    ///         let r = self.reward;
    ///         Ok(rcal::mdp::format::from_str(&format!(
    ///             r#"{{"format": "rcal-mdp/1", "num_states": 2, "num_actions": 2, "gamma": 0.9,
    ///                 "rewards": [[0, 0], [{r}, {r}]],
    ///                 "transitions": [[[[0, 1]], [[1, 1]]], [[[1, 1]], [[0, 1]]]]}}"#
    ///         ))?)
    ///     }
    /// }
    ///
    /// let mut registry = Registry::builtin();
    /// registry.environment::<Switch>("switch");
    /// let options = serde_json::json!({"reward": 2.0});
    /// let (_, options) = registry.make_environment("switch", options.as_object().unwrap())?;
    /// let mut config = ExperimentConfig::for_environment("switch", options, Preset::Quick);
    /// config.algorithms = vec!["rcal".into(), "tree".into()];
    /// config.horizons = vec![5];
    /// config.datasets = 2;
    /// # let dir = std::env::temp_dir().join(format!("rcal-doc-registered-{}", std::process::id()));
    /// # let out = dir.to_str().unwrap();
    /// let summary = Experiment::new(config)
    ///     .with_registry(&registry)
    ///     .run(&RunOptions::new(out), &())?;
    /// assert_eq!(summary.finished_runs, 2 * 2);
    /// # std::fs::remove_dir_all(&dir).ok();
    /// # Ok::<(), rcal::Error>(())
    /// ```
    pub fn with_registry(mut self, registry: &'a registry::Registry) -> Self {
        if let (ExperimentKind::Environment, Some(source)) =
            (self.config.experiment, &self.config.environment)
        {
            match registry.make_environment(&source.name, &source.options) {
                Ok((inner, _)) => {
                    self.environment = Box::new(AtGamma {
                        inner,
                        gamma: self.config.gamma,
                    });
                    self.environment_error = None;
                }
                Err(e) => self.environment_error = Some(e.to_string()),
            }
        }
        self.with_builder(move |name: &str, overrides: &Map<String, Value>| {
            registry.build(name, overrides)
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// Check the configuration and build its algorithms: the series and what each key applies
    /// to, without running anything.
    pub fn plan(&self) -> Result<Plan> {
        self.config.check()?;
        if let Some(e) = &self.environment_error {
            return Err(ExperimentError::Invalid(e.clone()).into());
        }
        Plan::new(&self.config, &*self.builder)
    }

    /// Run the runs of `options.shard` not yet in `options.out`, then write the summary, the
    /// table and the plots of every run in the folder.
    ///
    /// A run whose algorithm fails (an error, or a panic) is recorded with its error and `t`
    /// null, and the experiment goes on; a failure to build or solve an MDP, or to write the
    /// outputs, stops it (the runs already written stay, and a restart resumes).
    pub fn run(&self, options: &RunOptions, observer: &dyn RunObserver) -> Result<Summary> {
        let config = &self.config;
        let plan = self.plan()?;
        let out = &options.out;
        std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
        // One process per folder: held until the summary is written.
        let _lock = crate::lock::FolderLock::exclusive(out)?;
        let manifest = Manifest {
            experiment: config.name().to_string(),
            config_id: config.id(),
            rcal_version: env!("CARGO_PKG_VERSION").to_string(),
            expected_runs: plan.total_runs(),
            series: plan.series(),
            applies: plan.applies.clone(),
            config: config.clone(),
        };
        if out.join("config.json").exists() {
            Manifest::load(out)?.check_same(
                &manifest,
                out,
                "holds runs of another configuration: use another output folder (--out), or delete this one",
            )?;
        } else {
            manifest.save(out)?;
        }
        let runs_path = out.join("runs.jsonl");
        let existing = records::read(&runs_path)?;
        super::summary::refuse_foreign_runs(
            &runs_path,
            &existing.records,
            &manifest,
            "use another output folder",
        )?;
        for r in &existing.records {
            manifest
                .check_member(r)
                .map_err(|message| ExperimentError::Mismatch {
                    path: runs_path.display().to_string(),
                    message,
                })?;
        }
        // Failed runs are not done: they run again (and their new record supersedes the old).
        let done: HashSet<String> = existing
            .records
            .iter()
            .filter(|r| r.t.is_some())
            .map(|r| r.identity())
            .collect();
        let mut shard_runs = 0;
        let mut pending: Vec<RunSpec> = Vec::new();
        for spec in plan.runs() {
            let id = plan.identity(&spec);
            if !options.shard.contains(fnv1a(id.as_bytes())) {
                continue;
            }
            shard_runs += 1;
            if !done.contains(&id) {
                pending.push(spec);
            }
        }
        // Group by MDP (the plan is MDP-major).
        let mut groups: Vec<(usize, Vec<RunSpec>)> = Vec::new();
        for spec in pending.iter().copied() {
            match groups.last_mut() {
                Some((m, g)) if *m == spec.mdp => g.push(spec),
                _ => groups.push((spec.mdp, vec![spec])),
            }
        }
        // Never more threads than runs to do (nor than the limit).
        let threads = match options.threads {
            Some(t) => crate::limits::at_most("threads", t, crate::limits::MAX_THREADS, "threads")?,
            None => rayon::current_num_threads().min(crate::limits::MAX_THREADS),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.min(pending.len()).max(1))
            .build()
            .map_err(|e| Error::Other(format!("cannot start the worker threads: {e}")))?;
        observer.experiment_started(&PlanInfo {
            experiment: config.name().to_string(),
            out: out.clone(),
            threads: pool.current_num_threads(),
            shard: options.shard,
            total_runs: plan.total_runs(),
            shard_runs,
            already_done: shard_runs - pending.len(),
            to_run: pending.len(),
            mdps: groups.len(),
            series: plan.series(),
            applies: plan.applies.clone(),
        });
        let writer = Mutex::new(Writer::open(&runs_path, &existing)?);
        drop(existing);
        let state = Shared {
            config,
            plan: &plan,
            config_id: &manifest.config_id,
            writer,
            observer,
            stop: AtomicBool::new(false),
            failure: Mutex::new(None),
        };
        pool.install(|| {
            groups
                .par_iter()
                .for_each(|(mdp, runs)| state.run_mdp(&*self.environment, *mdp, runs));
        });
        let failure = state
            .failure
            .into_inner()
            .unwrap_or_else(|p| p.into_inner());
        let records = records::read(&runs_path)?.records;
        let summary = write_outputs(out, &manifest, &records)?;
        if let Some(e) = failure {
            return Err(e);
        }
        observer.experiment_finished(&summary);
        Ok(summary)
    }
}

/// Run `config` on the paper's MDPs with the crate's algorithms:
/// `Experiment::new(config.clone()).run(options, observer)`.
pub fn run(
    config: &ExperimentConfig,
    options: &RunOptions,
    observer: &dyn RunObserver,
) -> Result<Summary> {
    Experiment::new(config.clone()).run(options, observer)
}

/// Refuse an MDP whose expert makes the criterion `T` undefined (algorithms.md): every run would
/// fail.
fn check_criterion(evaluator: &Evaluator<'_>) -> Result<()> {
    if evaluator.criterion_defined() {
        return Ok(());
    }
    let rmax = evaluator
        .mdp()
        .rewards()
        .iter()
        .fold(0.0f64, |m, r| m.max(r.abs()));
    Err(ExperimentError::Invalid(format!(
        "the criterion T is undefined on this MDP: the expert's mean value E_rho[V^pi_E] = {} is below {} in absolute value (CRITERION_FLOOR * max(1, max |R|)); give the MDP rewards under which the expert's mean value is not 0",
        crate::limits::number(evaluator.expert_value()),
        crate::limits::number(crate::evaluation::CRITERION_FLOOR * rmax.max(1.0))
    ))
    .into())
}

struct Shared<'s> {
    config: &'s ExperimentConfig,
    plan: &'s Plan,
    config_id: &'s str,
    writer: Mutex<Writer>,
    observer: &'s dyn RunObserver,
    stop: AtomicBool,
    failure: Mutex<Option<Error>>,
}

impl Shared<'_> {
    fn fail(&self, e: Error) {
        self.stop.store(true, Ordering::SeqCst);
        let mut f = self.failure.lock().unwrap_or_else(|p| p.into_inner());
        f.get_or_insert(e);
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// Build and solve MDP `index` once, then do its runs in parallel.
    fn run_mdp(&self, environment: &dyn Environment, index: usize, runs: &[RunSpec]) {
        if self.stopped() {
            return;
        }
        let name = match self.plan.garnet_of(index) {
            Some(g) if self.config.experiment == ExperimentKind::Environment => {
                format!("{} MDP {g}", self.config.name())
            }
            Some(g) => format!("garnet {g}"),
            None if self.config.experiment == ExperimentKind::Mdp => "the MDP".to_string(),
            None => format!("the {} MDP", self.config.experiment),
        };
        let context = |e: Error| Error::Other(format!("{name}: {e}"));
        let mdp = match environment.mdp(index, self.config.seed) {
            Ok(m) => m,
            Err(e) => return self.fail(context(e)),
        };
        let solved = match environment.solved_expert(index, self.config.seed) {
            Some(expert) => Ok(Evaluator::with_expert(&mdp, expert)),
            None => Evaluator::new(&mdp),
        };
        let evaluator = match solved {
            Ok(ev) => ev,
            Err(e) => return self.fail(context(Error::Other(format!("solving the expert: {e}")))),
        };
        if let Err(e) = check_criterion(&evaluator) {
            return self.fail(context(e));
        }
        let expert =
            match DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()) {
                Ok(p) => p,
                Err(e) => return self.fail(context(Error::Other(e.to_string()))),
            };
        // A prefix family's runs at one dataset are one fit (the plan's `fits`), and the fits
        // of one dataset run one after the other with one memo (the IRL baselines share their
        // features and first factorisation): unless there are too few datasets to keep the
        // threads busy, then each fit runs on its own (the results are the same either way).
        let groups = Plan::dataset_groups(self.plan.fits(runs));
        let groups: Vec<Vec<Vec<RunSpec>>> = if groups.len() >= 2 * rayon::current_num_threads() {
            groups
        } else {
            groups.into_iter().flatten().map(|f| vec![f]).collect()
        };
        groups.par_iter().for_each(|group| {
            let memo = Memo::new();
            for fit in group {
                if self.stopped() {
                    return;
                }
                for spec in fit {
                    self.observer.run_started(&self.plan.key(spec));
                }
                let records = match fit.as_slice() {
                    [spec] => vec![self.execute(spec, &mdp, &evaluator, &expert, &memo)],
                    family => self.execute_prefixes(family, &mdp, &evaluator, &expert, &memo),
                };
                for record in records {
                    let written = self
                        .writer
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .append(&record);
                    match written {
                        Ok(()) => self.observer.run_finished(&record),
                        Err(e) => return self.fail(e),
                    }
                }
            }
        });
    }

    /// The fit stream of `spec` (the same for every run of a prefix family).
    fn fit_stream(&self, spec: &RunSpec) -> rng::Rng {
        let variant = &self.plan.variants[spec.variant];
        let mut key = vec![
            TAG_FIT,
            self.config.code(),
            spec.mdp as u64,
            spec.h_e as u64,
            spec.dataset as u64,
            variant.codes.0,
            variant.codes.1,
        ];
        // validation fits draw from streams of their own too (tune's validation family)
        if self.config.validation {
            key.push(super::VALIDATION);
        }
        rng::stream(self.config.seed, &key)
    }

    fn execute(
        &self,
        spec: &RunSpec,
        mdp: &SparseMdp,
        evaluator: &Evaluator<'_>,
        expert: &DeterministicPolicy,
        memo: &Memo,
    ) -> RunRecord {
        let start = Instant::now();
        let variant = &self.plan.variants[spec.variant];
        let result = catch_unwind(AssertUnwindSafe(|| -> Result<f64> {
            let demos = dataset(self.config, mdp, expert, spec.mdp, spec.h_e, spec.dataset)?;
            let mut rng = self.fit_stream(spec);
            let task = Task::new(mdp).with_memo(memo);
            let model = variant.apprentice.fit(&task, &demos, &mut rng)?;
            score(&model, &task, evaluator)
        }));
        self.record(spec, result, start.elapsed().as_secs_f64())
    }

    /// The runs of one prefix family at one dataset from one fit at the longest length
    /// ([`Apprentice::fit_prefixes`]), each prefix scored on its own. Each record's `seconds`
    /// is its share of the data and the fit plus its own scoring. If the fit fails (or panics),
    /// every run is done on its own instead ([`execute`](Self::execute)), so each gets exactly
    /// the record of a separate fit (a fit that fails in round 40 still has a 30-round prefix).
    fn execute_prefixes(
        &self,
        family: &[RunSpec],
        mdp: &SparseMdp,
        evaluator: &Evaluator<'_>,
        expert: &DeterministicPolicy,
        memo: &Memo,
    ) -> Vec<RunRecord> {
        let start = Instant::now();
        let lengths: Vec<usize> = family
            .iter()
            .map(|s| {
                self.plan.variants[s.variant]
                    .prefix
                    .as_ref()
                    .map_or(0, |p| p.1)
            })
            .collect();
        let longest = (0..family.len())
            .max_by_key(|&i| lengths[i])
            .expect("a family has runs");
        let spec = &family[longest];
        let task = Task::new(mdp).with_memo(memo);
        let fitted = catch_unwind(AssertUnwindSafe(|| -> Result<Vec<FittedModel>> {
            let demos = dataset(self.config, mdp, expert, spec.mdp, spec.h_e, spec.dataset)?;
            let mut rng = self.fit_stream(spec);
            let apprentice = &self.plan.variants[spec.variant].apprentice;
            apprentice.fit_prefixes(&task, &demos, &mut rng, &lengths)
        }));
        let models = match fitted {
            Ok(Ok(models)) if models.len() == family.len() => models,
            _ => {
                return family
                    .iter()
                    .map(|s| self.execute(s, mdp, evaluator, expert, memo))
                    .collect();
            }
        };
        let shared = start.elapsed().as_secs_f64() / family.len() as f64;
        family
            .iter()
            .zip(&models)
            .map(|(spec, model)| {
                let start = Instant::now();
                let result = catch_unwind(AssertUnwindSafe(|| score(model, &task, evaluator)));
                self.record(spec, result, shared + start.elapsed().as_secs_f64())
            })
            .collect()
    }

    /// The record of `spec` with the outcome of its fit and scoring.
    fn record(
        &self,
        spec: &RunSpec,
        result: std::thread::Result<Result<f64>>,
        seconds: f64,
    ) -> RunRecord {
        let variant = &self.plan.variants[spec.variant];
        let (t, error) = match result {
            Ok(Ok(t)) if t.is_finite() => (Some(t), None),
            Ok(Ok(t)) => (None, Some(format!("the criterion T = {t} is not finite"))),
            Ok(Err(e)) => (None, Some(e.to_string())),
            Err(panic) => {
                let message = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                (None, Some(format!("the algorithm panicked: {message}")))
            }
        };
        RunRecord {
            experiment: self.config.name().to_string(),
            algorithm: variant.series.algorithm.clone(),
            h_e: spec.h_e,
            dataset: spec.dataset,
            garnet: self.plan.garnet_of(spec.mdp),
            seed: self.config.seed,
            t,
            seconds,
            sweep: variant.series.sweep.clone(),
            parameters: variant.parameters.clone(),
            error,
            config_id: self.config_id.to_string(),
        }
    }
}

/// The criterion `T` of `model`'s greedy policy.
fn score(model: &FittedModel, task: &Task<'_>, evaluator: &Evaluator<'_>) -> Result<f64> {
    let policy = model.policy(task)?;
    Ok(evaluator.criterion(policy.actions())?)
}
