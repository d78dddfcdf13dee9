//! The paper's experiments and their ablations, from one configuration: runs in parallel,
//! resumable, shardable, with the summary, the table and the plots.
//!
//! An [`Experiment`] runs every combination of an [`ExperimentConfig`]: for each MDP (the
//! Highway, or each of `G` Garnets), each expert trajectory length `H_E`, each of `K` datasets and
//! each algorithm (and each value of the swept parameters), it draws the demonstrations, fits the
//! algorithm through the [`Apprentice`](crate::model::Apprentice) trait and scores its policy
//! by the criterion `T` ([`Evaluator`](crate::evaluation::Evaluator)). The protocols are those of
//! the paper's section 5 as fixed by `protocol.md`:
//!
//! | experiment | MDPs | `D_E` | `D_P` |
//! |---|---|---|---|
//! | `highway` | the Highway, `gamma = 0.99` | `K_E = 5` expert trajectories of length `H_E` | `D_E` |
//! | `highway-random` | the same | the same | `D_E` + 100 uniform-policy trajectories of length 10 |
//! | `garnet` | `G` structured Garnets | 1 expert trajectory of length `H_E` | `D_E` |
//! | `garnet-random` | the same | the same | `D_E` + 100 uniform-policy trajectories of length 10 |
//! | `mdp` | an MDP of your own ([`Experiment::on_mdp`], `rcal experiment mdp --mdp FILE.json`) | `K_E = 5` expert trajectories of length `H_E` | `D_E`, + `random_trajectories` uniform-policy trajectories when not 0 |
//! | a registered environment ([`ExperimentKind::Environment`]) | MDPs `0..garnets` of an environment of your own ([`Registry::environment`](crate::registry::Registry::environment), [`ExperimentConfig::for_environment`], `rcal experiment NAME --env KEY=VALUE` from a binary whose registry has it) | the same | the same |
//!
//! Every trajectory starts from a uniformly drawn state.
//!
//! ## Random streams
//! Every random draw comes from [`rng::stream`](crate::rng::stream)`(seed, coordinates)`, never
//! from the thread that runs it, so the numbers are bit-identical with 1 thread or 16, with or
//! without restarts and shards:
//!
//! | what | coordinates |
//! |---|---|
//! | Garnet `g` (its generator's seed: the stream's first `u64`) | `[1, g]` |
//! | the expert trajectories `D_E` | `[2, family, g, H_E, k]` |
//! | the random-policy trajectories | `[3, family, g, H_E, k]` |
//! | the algorithm's own stream (`fit`'s `rng`) | `[4, experiment, g, H_E, k, fnv(algorithm), fnv(sweep)]` |
//!
//! `family` is 0 on the Highway, 1 on Garnets, 2 on `mdp` and `fnv(name)` on a registered
//! environment, `g = 0` on the Highway and `mdp`, `k` the dataset, `experiment` 0 to 4 in the
//! order of the table above (`fnv(name)` on a registered environment), `fnv` the 64-bit FNV-1a
//! hash of the algorithm's name and of the swept values as JSON (less a prefix key: see "Prefix
//! sweeps" below). So the datasets at one `(g, H_E, k)` are the same for every algorithm and every
//! swept value (algorithms are compared on identical data), and the `-random` experiments add
//! their random trajectories to the very `D_E` of the plain ones.
//! [`dataset`] rebuilds the demonstrations of any run, [`dataset_streams`] gives its keys.
//!
//! The validation datasets of [`Tune`] ([`ExperimentConfig::validation`]) append the coordinate
//! [`VALIDATION`] to every key but the Garnets' (`[2, family, g, H_E, k, 1]`,
//! `[3, family, g, H_E, k, 1]`, and the algorithm's stream `[4, ..., fnv(sweep), 1]`): disjoint
//! from the test datasets and the test fits, on the same MDPs (the Garnet stream `[1, g]` is the
//! same).
//!
//! ## Parameters, overrides and sweeps
//! Each algorithm is made by [`build`](crate::registry::build)`(name, overrides)`.
//! [`ExperimentConfig::overrides`] and [`ExperimentConfig::sweeps`] name parameters by the keys
//! of the algorithms' [`parameters()`](crate::model::Apprentice::parameters). **The rule:** a
//! key applies to a selected algorithm when the key is among its default parameters and the
//! algorithm accepts the key's values (`build(name, {key: value})` succeeds for each). An
//! algorithm that has the key but refuses every value other than its default *fixes* the
//! parameter by definition (boosted classification is RCAL with `lambda = 0`). The algorithms a
//! key does not apply to run once, with their defaults (not once per swept value), and appear in
//! the table and plots as reference lines. Refused:
//! - a key that is a parameter of no selected algorithm (the message lists each algorithm's
//!   parameters);
//! - a key every algorithm that has it refuses (the message gives the refusal);
//! - a value refused by an algorithm that accepts other values of the key (a bad value).
//!
//! So `lambda` applies to RCAL only (fixed in boosted classification), `rounds` to RCAL and
//! boosted classification, a tree parameter to every algorithm built on trees.
//! [`Plan::applies`] lists which algorithms each key reached and which fix it.
//!
//! ## Prefix sweeps: rounds are free
//! An algorithm whose [`prefix_key`](crate::model::Apprentice::prefix_key) is swept (`rounds`
//! on RCAL and boosted classification: the first `k` rounds of a `T`-round fit are the `k`-round
//! fit) is fitted once per dataset, at the largest value among the runs to do, and every
//! prefix is scored from that fit ([`fit_prefixes`](crate::model::Apprentice::fit_prefixes)):
//! `--sweep rounds=1,2,5,10,20,30,50,100` costs one 100-round fit per dataset. Its fit stream
//! is keyed without the prefix value, so the `k`-round run is bit for bit the `k`-round fit on
//! its own, also with a weak learner that draws from the stream; the records are those of
//! separate fits, one per run, and a resumed or sharded run groups only the runs it does (its
//! `seconds` are its share of the fit plus its own scoring). If the one fit fails, each run is
//! fitted on its own. [`Plan::total_fits`] counts the fits, [`Plan::prefix_sweeps`] the keys.
//!
//! ## Outputs (the contract of protocol.md)
//! In the output folder ([`RunOptions::out`]):
//! - `config.json`: the configuration, its id, the expected number of runs, the series (each
//!   algorithm with each combination of swept values). A folder holds one configuration only:
//!   starting another configuration in it is refused.
//! - `runs.jsonl`: one [`RunRecord`] per finished run, appended and flushed as each run ends. A
//!   restarted experiment reads it, skips the runs it holds (a truncated last line, left by a
//!   kill, is dropped) and runs the rest.
//! - `paired.json` ([`Paired`]): for each pair of series and `H_E`, the mean and standard
//!   error of the paired difference of `T` over the datasets both ran, and win counts.
//! - `summary.json` ([`Summary`], with `sem` in every row), `table.txt` (the table, also returned by [`Summary::table`]),
//!   and the plots `mean_t`, `std_vs_mean` (and `sweep` when there are sweeps), each as `.svg` and
//!   `.png` ([`plot`]).
//!
//! [`Tune`] (`rcal tune`) gives each algorithm its best point of a grid, chosen on validation
//! datasets of their own, then runs the test protocol at the chosen points (module [`tune`]).
//!
//! [`summarize`] merges the folders of several shards ([`Shard`]) into one summary, and lists
//! the runs no folder holds ([`Summary::missing`]). On a Slurm cluster the shards are the tasks of
//! a job array: [`shard_from_slurm`] reads a task's shard from its environment (`--shard auto`),
//! [`cpus_from_slurm`] its CPUs.
//!
//! ## Sharing and memory
//! Runs are grouped by MDP: each MDP is built (a Garnet generated) and solved for its expert once
//! per process, when the first of its runs starts, and dropped when its last run ends; rayon's
//! work stealing keeps about one MDP per thread alive at a time. The fits of one dataset (one
//! `H_E` and dataset of an MDP) run one after the other with one [`Memo`](crate::mdp::Memo),
//! dropped after the last of them, when the runs to do have at least twice as many datasets as
//! there are threads (else each fit runs on its own): the IRL baselines compute their Gaussian
//! features and LSPI's first factorisation once per dataset. The results are the same either
//! way; a run's `seconds` do not count the shared work it read.
//!
//! ## References
//! - B. Piot, M. Geist, O. Pietquin. Boosted and reward-regularized classification for
//!   apprenticeship learning. In *Proc. of AAMAS*, 2014. Section 5.

mod compare;
mod config;
mod environment;
mod paired;
mod plan;
pub mod plot;
mod records;
mod runner;
mod slurm;
mod summary;
pub mod tune;

pub use compare::{
    Compared, ComparedFolder, Comparison, NOT_DATA_FIELDS, compare, data_differences,
};
pub use config::{
    DEFAULT_ALGORITHMS, EnvironmentSource, ExperimentConfig, ExperimentKind, GARNET_HORIZONS,
    HIGHWAY_HORIZONS, Preset, Shard, Sweep, parse_assignment, parse_value,
};
pub use environment::{
    DatasetStreams, Environment, MdpSource, StandardEnvironment, VALIDATION, dataset,
    dataset_streams,
};
pub use paired::{Paired, PairedRow};
pub use plan::{Applicability, Builder, Plan, RunKey, Series};
pub use records::RunRecord;
#[allow(deprecated)]
pub use runner::{Experiment, Observer, PlanInfo, RunObserver, RunOptions, run};
pub use slurm::{cpus_from_slurm, shard_from_slurm};
pub use summary::{Manifest, Summary, SummaryRow, summarize};
pub use tune::{
    AlgorithmGrid, Choice, Chosen, DEFAULT_VALIDATION_DATASETS, GridPoint, Phase, Tune, TuneConfig,
    TuneObserver, TuneOptions, TuneOutcome, choose, default_grid, grid_means, read_chosen,
};

/// An invalid experiment, or output files that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// An experiment name that does not exist.
    #[error("unknown experiment `{name}` (known: {})", known.join(", "))]
    UnknownExperiment {
        /// The name given.
        name: String,
        /// The known names.
        known: Vec<&'static str>,
    },
    /// An override or sweep key that is a parameter of none of the selected algorithms.
    #[error("{}", unknown_parameter(key, parameters))]
    UnknownParameter {
        /// The key.
        key: String,
        /// Each selected algorithm with its parameter names.
        parameters: Vec<(String, Vec<String>)>,
    },
    /// An output folder or file that belongs to another configuration, or a mix of them.
    #[error("{path}: {message}")]
    Mismatch {
        /// The folder or file.
        path: String,
        /// What differs.
        message: String,
    },
    /// A line of a `runs.jsonl` that cannot be read.
    #[error("{path}, line {line}: {message}")]
    RunsFile {
        /// The file.
        path: String,
        /// The 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A plot that could not be drawn.
    #[error("plot {path}: {message}")]
    Plot {
        /// The file.
        path: String,
        /// The drawing error.
        message: String,
    },
    /// Any other invalid input, with its message.
    #[error("{0}")]
    Invalid(String),
}

fn unknown_parameter(key: &str, parameters: &[(String, Vec<String>)]) -> String {
    let listed: Vec<String> = parameters
        .iter()
        .map(|(a, p)| {
            if p.is_empty() {
                format!("{a}: none")
            } else {
                format!("{a}: {}", p.join(", "))
            }
        })
        .collect();
    format!(
        "`{key}` is not a parameter of any selected algorithm (their parameters: {})",
        listed.join("; ")
    )
}
