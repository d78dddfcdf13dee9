//! `rcal tune ...`: a thin layer over [`rcal::experiments::tune`].

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use clap::Args;
use indicatif::ProgressBar;
use rcal::experiments::{
    self, AlgorithmGrid, Chosen, ExperimentConfig, Phase, PlanInfo, RunRecord, Shard, Summary,
    Sweep, Tune, TuneConfig, TuneObserver, TuneOptions, TuneOutcome,
};

use super::experiment::{
    ProtocolArgs, ShardArg, default_name, invalid, parse_shard, protocol_config, resolve_shard,
    resolve_threads, runs_bar, user_mdp,
};

/// `rcal tune` arguments.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// The protocol (as `rcal experiment`'s): the test configuration.
    #[command(flatten)]
    protocol: ProtocolArgs,
    /// A grid key, KEY=V1,V2,... (repeatable): each algorithm gets every combination of the keys
    /// that apply to it; a key that applies to no algorithm is refused [without --grid, each
    /// algorithm's default grid: tree min_samples_split=2,10 max_depth=4,6,null
    /// merge_points=false,true; boosted min_samples_split, merge_points, rounds=30,100; rcal
    /// lambda=0.01,0.1,1 rounds=30,100 min_samples_split=2,10; scirl ridge=0.01,0.1,1
    /// iterations=20,40,80; re ridge=0.01,0.1,1 iterations=25,50,100].
    #[arg(long, value_name = "KEY=VALUES")]
    grid: Vec<String>,
    /// Validation datasets per H_E (and per Garnet), drawn from streams of their own [20].
    #[arg(long, value_name = "K")]
    validation_datasets: Option<usize>,
    /// Output folder [results/tune-EXPERIMENT-PRESET]: tune.json, validation/ALGO/, chosen.json,
    /// test/. Rerunning the same command resumes it.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads [SLURM_CPUS_PER_TASK in a Slurm job, else all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Run only shard I of N of a phase (I/N, or auto, auto/N in a Slurm array job) into
    /// OUT/shards/I-of-N/ and stop; a later run without --shard merges the shards and goes on.
    #[arg(long, value_parser = parse_shard)]
    shard: Option<ShardArg>,
    /// validation: stop once chosen.json is written (without --shard), or shard the validation
    /// phase (with it); test: the test phase alone at the settings of chosen.json, without
    /// reading validation/ (needs chosen.json; with --shard, one shard of it) [with --shard:
    /// test once chosen.json exists, else validation; without: both phases].
    #[arg(long, value_parser = parse_phase)]
    phase: Option<Phase>,
    /// Take the choices of the tuning folder DIR (its tune.json and chosen.json) instead of
    /// running the validation phase: for a test on another --datasets or on a subset of its
    /// --algorithms, whose validation experiments are the same (an algorithm whose validation
    /// differs there is refused by name).
    #[arg(long, value_name = "DIR")]
    chosen_from: Option<PathBuf>,
    /// Print each algorithm's grid and the run counts, and stop.
    #[arg(long)]
    dry_run: bool,
}

fn parse_phase(s: &str) -> Result<Phase, String> {
    match s {
        "validation" => Ok(Phase::Validation),
        "test" => Ok(Phase::Test),
        _ => Err(format!("unknown phase `{s}` (known: validation, test)")),
    }
}

/// `--grid KEY=V1,V2,...`.
fn parse_grid(s: &str) -> rcal::Result<Sweep> {
    let (key, values) = experiments::parse_assignment(s, "--grid")?;
    let values = values
        .split(',')
        .map(|v| experiments::parse_value(v.trim(), s))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Sweep::new(key, values))
}

/// Run `rcal tune`.
pub fn run(args: TuneArgs, registry: &rcal::registry::Registry) -> rcal::Result<()> {
    let mdp = user_mdp(&args.protocol)?;
    let base = protocol_config(&args.protocol, mdp.as_ref(), registry)?;
    if let Some(m) = &mdp {
        // The mdp experiment's MDP is read again from its file by each experiment: check it once
        // here, with its expert (the criterion must be defined).
        experiments::Experiment::on_mdp(base.clone(), m.clone())?;
    }
    let config = TuneConfig {
        base,
        grid: args
            .grid
            .iter()
            .map(|g| parse_grid(g))
            .collect::<rcal::Result<_>>()?,
        validation_datasets: args
            .validation_datasets
            .unwrap_or(experiments::DEFAULT_VALIDATION_DATASETS),
    };
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("results").join(format!("tune-{}", default_name(&args.protocol)))
    });
    let options = TuneOptions {
        out,
        shard: resolve_shard(args.shard)?,
        threads: resolve_threads(args.threads)?,
        phase: args.phase,
        chosen_from: args.chosen_from.clone(),
    };
    let tune = Tune::new(config).with_registry(registry);
    if args.dry_run {
        return dry_run(&tune, &options);
    }
    let progress = Progress::default();
    let start = Instant::now();
    let outcome = tune.run(&options, &progress)?;
    progress.clear();
    let wall = start.elapsed().as_secs_f64();
    let out = options.out.display();
    match outcome {
        TuneOutcome::ValidationShard(summaries) => {
            let runs: usize = summaries.iter().map(|s| s.finished_runs).sum();
            eprintln!(
                "{wall:.1} s wall; validation shard {} done ({runs} runs in {out}/shards): when every shard is done, run the same command without --shard to merge them and choose",
                options.shard
            );
            fail_on(&summaries)
        }
        TuneOutcome::TestShard(summary) => {
            eprintln!(
                "{wall:.1} s wall; test shard {} done ({} runs in {out}/shards): when every shard is done, run the same command without --shard to merge them",
                options.shard, summary.finished_runs
            );
            fail_on(std::slice::from_ref(&*summary))
        }
        TuneOutcome::Chosen(_) => {
            eprintln!(
                "{wall:.1} s wall; chosen settings in {out}/chosen.json; the test phase is next (shard it with --phase test --shard I/N, or run without --phase)"
            );
            Ok(())
        }
        TuneOutcome::Done { test, .. } => {
            let printed = super::print(&test.table());
            let folders = match (options.phase, &options.chosen_from) {
                // the choices of another folder: no validation here
                (_, Some(_)) => "tune.json, chosen.json, test/",
                // the test phase alone: validation/ was not read
                (Some(Phase::Test), None) => "test/",
                _ => "tune.json, validation/ALGO/, chosen.json, test/",
            };
            eprintln!(
                "{wall:.1} s wall; outputs in {out}: {folders} (runs.jsonl, config.json, summary.json, paired.json, table.txt, plots)"
            );
            printed?;
            fail_on(std::slice::from_ref(&*test))
        }
    }
}

/// Refuse to report success when runs failed (a rerun retries them), as `rcal experiment` does.
fn fail_on(summaries: &[Summary]) -> rcal::Result<()> {
    let failed: usize = summaries.iter().map(|s| s.failed_runs).sum();
    if failed == 0 {
        return Ok(());
    }
    Err(invalid(format!(
        "{failed} runs failed (their errors are in the runs.jsonl files): rerun the same command to retry them"
    )))
}

/// `--dry-run`: each algorithm's grid, the run counts of both phases.
fn dry_run(tune: &Tune<'_>, options: &TuneOptions) -> rcal::Result<()> {
    let grids = tune.grids()?;
    let config = tune.config();
    let base = &config.base;
    let cells = base.num_mdps() * base.horizons.len();
    let mut text = String::new();
    let mut validation_runs = 0;
    if let Some(from) = &options.chosen_from {
        // No validation here: the choices of `from`, checked as the run would check them.
        let chosen = tune.chosen_from(from)?;
        for (algorithm, choice) in &chosen {
            text.push_str(&format!(
                "{}: chosen in {}\n",
                point_label(algorithm, &choice.chosen),
                from.display()
            ));
        }
    }
    for g in grids.iter().filter(|_| options.chosen_from.is_none()) {
        if g.is_empty() {
            text.push_str(&format!(
                "{}: no grid key applies: not tuned (its defaults)\n",
                g.algorithm
            ));
            continue;
        }
        let runs = g.len() * cells * config.validation_datasets;
        validation_runs += runs;
        text.push_str(&format!(
            "{}: {}: {} points, {runs} validation runs\n",
            g.algorithm,
            describe(g),
            g.len()
        ));
    }
    let test_runs = base.algorithms.len() * cells * base.datasets;
    let mdps = if base.is_family() {
        format!("{} MDPs x ", base.num_mdps())
    } else {
        String::new()
    };
    text.push_str(&format!(
        "validation: {validation_runs} runs (points x {mdps}{} H_E x {} datasets); test: {test_runs} runs ({} algorithms x {mdps}{} H_E x {} datasets); output folder {}\n",
        base.horizons.len(),
        config.validation_datasets,
        base.algorithms.len(),
        base.horizons.len(),
        base.datasets,
        options.out.display()
    ));
    super::print(&text)
}

/// `lambda=0.01,0.1,1 x rounds=30,100`.
fn describe(grid: &AlgorithmGrid) -> String {
    grid.sweeps
        .iter()
        .map(|s| {
            let values: Vec<String> = s.values.iter().map(|v| v.to_string()).collect();
            format!("{}={}", s.key, values.join(","))
        })
        .collect::<Vec<_>>()
        .join(" x ")
}

/// `rcal` or `rcal lambda=0.1 rounds=100`.
fn point_label(algorithm: &str, params: &serde_json::Map<String, serde_json::Value>) -> String {
    let mut s = algorithm.to_string();
    for (k, v) in params {
        s.push_str(&format!(" {k}={v}"));
    }
    s
}

/// The CLI's observer: a line per phase and per experiment, a progress bar on a terminal,
/// failures, the choice.
#[derive(Default)]
struct Progress {
    bar: Mutex<Option<ProgressBar>>,
    failed: AtomicUsize,
}

const SHOWN_FAILURES: usize = 5;

impl Progress {
    fn clear(&self) {
        if let Some(bar) = self.bar.lock().unwrap_or_else(|p| p.into_inner()).take() {
            bar.finish_and_clear();
        }
    }

    fn say(&self, message: &str) {
        match &*self.bar.lock().unwrap_or_else(|p| p.into_inner()) {
            Some(bar) => bar.println(message),
            None => eprintln!("{message}"),
        }
    }
}

impl TuneObserver for Progress {
    fn phase_started(&self, phase: Phase, grids: &[AlgorithmGrid], shard: Shard) {
        let shard = if shard.count > 1 {
            format!(", shard {shard}")
        } else {
            String::new()
        };
        match phase {
            Phase::Validation => {
                let tuned: Vec<String> = grids
                    .iter()
                    .filter(|g| !g.is_empty())
                    .map(|g| format!("{} ({} points: {})", g.algorithm, g.len(), describe(g)))
                    .collect();
                let fixed: Vec<&str> = grids
                    .iter()
                    .filter(|g| g.is_empty())
                    .map(|g| g.algorithm.as_str())
                    .collect();
                let fixed = if fixed.is_empty() {
                    String::new()
                } else {
                    format!("; not tuned: {}", fixed.join(", "))
                };
                eprintln!("tune: validation phase{shard}: {}{fixed}", tuned.join(", "));
            }
            Phase::Test => eprintln!("tune: test phase{shard}, at the chosen settings"),
        }
    }

    fn experiment_started(&self, phase: Phase, config: &ExperimentConfig, info: &PlanInfo) {
        eprintln!(
            "{} {}: {} runs{}; {} already in {}, {} to run on {} threads",
            phase.name(),
            config.algorithms.join(", "),
            info.shard_runs,
            if info.shard.count > 1 {
                format!(" of shard {}", info.shard)
            } else {
                String::new()
            },
            info.already_done,
            info.out.display(),
            info.to_run,
            info.threads
        );
        if let Some(bar) = runs_bar(info.to_run) {
            *self.bar.lock().unwrap_or_else(|p| p.into_inner()) = Some(bar);
        }
    }

    fn run_finished(&self, _phase: Phase, record: &RunRecord) {
        if let Some(bar) = &*self.bar.lock().unwrap_or_else(|p| p.into_inner()) {
            bar.inc(1);
        }
        if let Some(error) = &record.error {
            let n = self.failed.fetch_add(1, Ordering::SeqCst) + 1;
            if n <= SHOWN_FAILURES {
                let garnet = record
                    .garnet
                    .map(|g| format!("garnet {g}, "))
                    .unwrap_or_default();
                self.say(&format!(
                    "warning: run failed ({}, {garnet}H_E {}, dataset {}): {error}",
                    point_label(&record.algorithm, &record.sweep),
                    record.h_e,
                    record.dataset
                ));
            }
        }
    }

    fn experiment_finished(&self, _phase: Phase, _summary: &Summary) {
        self.clear();
    }

    fn merged(&self, phase: Phase, folder: &Path, runs: usize) {
        self.say(&format!(
            "{}: merged {runs} runs of the shards into {}",
            phase.name(),
            folder.display()
        ));
    }

    fn chosen(&self, chosen: &Chosen) {
        for (algorithm, choice) in chosen {
            let best = choice
                .grid
                .iter()
                .find(|p| p.params == choice.chosen)
                .and_then(|p| p.mean_t);
            let failed = choice.grid.iter().filter(|p| p.mean_t.is_none()).count();
            let failed = if failed > 0 {
                format!("; {failed} points with failed runs, not eligible")
            } else {
                String::new()
            };
            match best {
                Some(t) => self.say(&format!(
                    "chosen: {} (validation mean T {t:.4}, best of {} points{failed})",
                    point_label(algorithm, &choice.chosen),
                    choice.grid.len()
                )),
                None => self.say(&format!("chosen: {algorithm} (its defaults: not tuned)")),
            }
        }
    }
}
