//! `rcal experiment ...`, `rcal summarize ...` and `rcal compare ...`: a thin layer over
//! [`rcal::experiments`].

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rcal::experiments::{
    self, ExperimentConfig, ExperimentKind, PlanInfo, Preset, RunObserver, RunOptions, RunRecord,
    Shard, Summary, Sweep,
};
use rcal::mdp::SparseMdp;
use rcal::registry::Registry;
use serde_json::Value;

/// How the output lists name the figures: the plots, or that this build has none.
#[cfg(feature = "plot")]
const PLOTS: &str = "plots (svg, png)";
/// How the output lists name the figures: the plots, or that this build has none.
#[cfg(not(feature = "plot"))]
const PLOTS: &str = "no plots (plots are not built: rcal was compiled without the `plot` feature)";

/// `rcal experiment` arguments.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// The protocol (shared with `rcal tune`).
    #[command(flatten)]
    pub(super) protocol: ProtocolArgs,
    /// Sweep a parameter, KEY=V1,V2,... (repeatable: a grid), e.g. lambda=0,0.01,0.1,1 or
    /// max_depth=1,2,3,null. It applies to the algorithms that have the parameter; the others
    /// run once, as reference lines.
    #[arg(long, value_name = "KEY=VALUES")]
    sweep: Vec<String>,
    /// Output folder [results/EXPERIMENT-PRESET, plus -KEY for sweeps]. A folder holds one
    /// configuration; rerunning the same command resumes it.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads [SLURM_CPUS_PER_TASK in a Slurm job, else all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Run only shard I of N (I/N, 1-based); merge the shards' folders with `rcal summarize`.
    /// `auto`: in a Slurm array job `sbatch --array=1-N`, the task's shard (I from
    /// SLURM_ARRAY_TASK_ID, N from SLURM_ARRAY_TASK_COUNT); `auto/N` to rerun some shards of N
    /// (`sbatch --array=3,5`).
    #[arg(long, value_parser = parse_shard)]
    shard: Option<ShardArg>,
    /// Print the plan (series, runs, what each parameter applies to) and stop.
    #[arg(long)]
    dry_run: bool,
}

/// The protocol's options, shared by `rcal experiment` and `rcal tune`.
#[derive(Debug, Args)]
pub(super) struct ProtocolArgs {
    /// The experiment: highway, highway-random, garnet, garnet-random, mdp (the protocol on
    /// the MDP file given by --mdp), or the name of an environment registered in this binary's
    /// registry (its options with --env KEY=VALUE).
    pub(super) experiment: String,
    /// quick (a first look, well under a minute) or paper (the full protocol).
    #[arg(long, default_value = "quick", value_parser = parse_preset)]
    pub(super) preset: Preset,
    /// Datasets per H_E (and per Garnet) [quick: 10 on the Highway, 5 on Garnets; paper: 100].
    #[arg(long)]
    datasets: Option<usize>,
    /// Garnets (Garnet experiments), or MDPs of a registered environment [quick: 3 Garnets,
    /// paper: 100; a registered environment: 1].
    #[arg(long, visible_alias = "mdps")]
    garnets: Option<usize>,
    /// The H_E grid, comma-separated [Highway paper: 5,10,20,30,50,70,100; Garnet paper:
    /// 10,25,50,100,200,400].
    #[arg(long, value_delimiter = ',')]
    he: Option<Vec<usize>>,
    /// The algorithms, comma-separated [rcal,boosted,tree,scirl,re].
    #[arg(long, value_delimiter = ',')]
    algorithms: Option<Vec<String>>,
    /// Boosting rounds T (sets `rounds` on every algorithm that has it).
    #[arg(long)]
    rounds: Option<usize>,
    /// The regularisation weight (sets `lambda` on every algorithm that has it: RCAL).
    #[arg(long, allow_negative_numbers = true)]
    lambda: Option<f64>,
    /// Set any algorithm parameter, KEY=VALUE (repeatable), on every algorithm that has it.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// The discount factor of the MDPs [0.99].
    #[arg(long, allow_negative_numbers = true)]
    gamma: Option<f64>,
    /// The seed every random stream derives from [0].
    #[arg(long)]
    seed: Option<u64>,
    /// Fix a draw of the Garnet generator, KEY=VALUE (repeatable): dims, sizes (a JSON list),
    /// actions, branching, sigma, centre_sigma (local dynamics: centres drawn around each
    /// state), rewarded_states [all drawn, sigma 1, uniform centres].
    #[arg(long = "garnet", value_name = "KEY=VALUE")]
    garnet: Vec<String>,
    /// Set an option of a registered environment, KEY=VALUE (repeatable) [its type's defaults].
    #[arg(long = "env", value_name = "KEY=VALUE")]
    env: Vec<String>,
    /// Expert trajectories per dataset, K_E [Highway, mdp and registered environments: 5,
    /// Garnets: 1].
    #[arg(long)]
    expert_trajectories: Option<usize>,
    /// The mdp experiment's MDP: a file of the rcal-mdp/1 format (see `rcal mdp solve --help`);
    /// the learners see its `state_features`. Its content hash is part of the configuration, so a
    /// changed file is refused when resuming.
    #[arg(long, value_name = "FILE.json")]
    pub(super) mdp: Option<PathBuf>,
    /// Uniform-policy trajectories added to D_P (mdp, registered environments and the -random
    /// experiments) [mdp and registered environments: 0, -random: 100].
    #[arg(long, value_name = "N")]
    random_trajectories: Option<usize>,
    /// Their length [10].
    #[arg(long, value_name = "L")]
    random_length: Option<usize>,
}

/// `rcal summarize` arguments.
#[derive(Debug, Args)]
pub struct SummarizeArgs {
    /// Experiment output folders of one configuration (for example the shards' folders).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where to write the merged config.json, summary.json, table.txt and plots (with the `plot`
    /// feature) [the folder,
    /// when only one is given].
    #[arg(long)]
    out: Option<PathBuf>,
    /// The number of shards the folders came from: the list of missing runs then says which
    /// shard (I/N) each belongs to, to rerun just those.
    #[arg(long)]
    shards: Option<usize>,
}

/// `rcal compare` arguments.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The experiment folder whose series come first (with its runs.jsonl).
    first: PathBuf,
    /// The experiment folder whose series come second; its configuration must draw the same
    /// datasets (it may differ in algorithms, overrides, sweeps, H_E grid, datasets, Garnets).
    second: PathBuf,
    /// Also write the comparison as JSON to this file (an existing file that is not a
    /// comparison is refused).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// `--shard`: a given shard, or the Slurm array task's.
#[derive(Debug, Clone, Copy)]
pub(super) enum ShardArg {
    Given(Shard),
    /// `auto` (`None`) or `auto/N`.
    Slurm(Option<usize>),
}

impl ProtocolArgs {
    /// The experiment kind its name gives: a built-in experiment, else a registered
    /// environment (checked against the registry by [`protocol_config`]).
    pub(super) fn kind(&self) -> ExperimentKind {
        self.experiment
            .parse()
            .unwrap_or(ExperimentKind::Environment)
    }
}
fn parse_preset(s: &str) -> Result<Preset, String> {
    s.parse()
        .map_err(|e: experiments::ExperimentError| e.to_string())
}
pub(super) fn parse_shard(s: &str) -> Result<ShardArg, String> {
    if s == "auto" {
        return Ok(ShardArg::Slurm(None));
    }
    if let Some(n) = s.strip_prefix("auto/") {
        return match n.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(ShardArg::Slurm(Some(n))),
            _ => Err(format!(
                "shard `{s}`: expected auto/N with N >= 1 shards (for example auto/8)"
            )),
        };
    }
    s.parse()
        .map(ShardArg::Given)
        .map_err(|e: experiments::ExperimentError| format!("{e} (or `auto` in a Slurm array job)"))
}

fn slurm_env(name: &str) -> Option<String> {
    std::env::var(name).ok()
}

pub(super) fn invalid(message: String) -> rcal::Error {
    experiments::ExperimentError::Invalid(message).into()
}

/// The mdp experiment's MDP, read from `--mdp` (`None` on the other experiments).
pub(super) fn user_mdp(args: &ProtocolArgs) -> rcal::Result<Option<SparseMdp>> {
    match (&args.mdp, args.kind()) {
        (Some(path), ExperimentKind::Mdp) => Ok(Some(rcal::mdp::format::load(path)?)),
        (None, ExperimentKind::Mdp) => Err(invalid(
            "the mdp experiment runs on your MDP: give its file with --mdp FILE.json (the rcal-mdp/1 format)".into(),
        )),
        (Some(_), _) => Err(invalid(format!(
            "--mdp applies to the mdp experiment only ({} runs on its own MDPs)",
            args.experiment
        ))),
        (None, _) => Ok(None),
    }
}

/// The configuration and options the arguments describe (`mdp`: the mdp experiment's MDP).
fn configure(
    args: &ExperimentArgs,
    mdp: Option<&SparseMdp>,
    registry: &Registry,
) -> rcal::Result<(ExperimentConfig, RunOptions)> {
    let mut config = protocol_config(&args.protocol, mdp, registry)?;
    for s in &args.sweep {
        config.sweeps.push(s.parse::<Sweep>()?);
    }
    let out = args.out.clone().unwrap_or_else(|| {
        let mut name = default_name(&args.protocol);
        for s in &config.sweeps {
            name.push('-');
            name.push_str(&s.key);
        }
        PathBuf::from("results").join(name)
    });
    let shard = resolve_shard(args.shard)?;
    let options = RunOptions {
        out,
        threads: resolve_threads(args.threads)?,
        shard,
    };
    Ok((config, options))
}

/// `EXPERIMENT-PRESET`, or `mdp-FILE-PRESET` (one folder per MDP file).
pub(super) fn default_name(args: &ProtocolArgs) -> String {
    match args.mdp.as_ref().and_then(|p| p.file_stem()) {
        Some(stem) => format!(
            "{}-{}-{}",
            args.experiment,
            stem.to_string_lossy(),
            args.preset.name()
        ),
        None => format!("{}-{}", args.experiment, args.preset.name()),
    }
}

/// The shard `--shard` gives (every run without it).
pub(super) fn resolve_shard(shard: Option<ShardArg>) -> rcal::Result<Shard> {
    Ok(match shard {
        None => Shard::ALL,
        Some(ShardArg::Given(s)) => s,
        Some(ShardArg::Slurm(count)) => experiments::shard_from_slurm(&slurm_env, count)?,
    })
}

/// The threads `--threads` gives (else the Slurm job's CPUs, else `None`: all cores), checked.
pub(super) fn resolve_threads(threads: Option<usize>) -> rcal::Result<Option<usize>> {
    let threads = match threads {
        Some(t) => Some(t),
        None => experiments::cpus_from_slurm(&slurm_env)?,
    };
    if threads == Some(0) {
        return Err(invalid("--threads must be at least 1".into()));
    }
    if let Some(t) = threads {
        rcal::limits::at_most("--threads", t, rcal::limits::MAX_THREADS, "threads")?;
    }
    Ok(threads)
}

/// The configuration of the registered environment `args.experiment` with the options of
/// `--env` (refused when `registry` has no environment of that name).
fn environment_config(args: &ProtocolArgs, registry: &Registry) -> rcal::Result<ExperimentConfig> {
    if !registry.has_environment(&args.experiment) {
        let registered = registry.environments();
        let known = ExperimentKind::BUILT_IN.map(|k| k.name());
        return Err(invalid(format!(
            "unknown experiment `{}` (known: {}; registered environments: {})",
            args.experiment,
            known.join(", "),
            if registered.is_empty() {
                "none".to_string()
            } else {
                registered.join(", ")
            }
        )));
    }
    let mut options = serde_json::Map::new();
    for s in &args.env {
        let (k, v) = experiments::parse_assignment(s, "--env")?;
        if options
            .insert(k.to_string(), experiments::parse_value(v, s)?)
            .is_some()
        {
            return Err(invalid(format!("--env `{k}` is set twice")));
        }
    }
    let (_, options) = registry.make_environment(&args.experiment, &options)?;
    Ok(ExperimentConfig::for_environment(
        &args.experiment,
        options,
        args.preset,
    ))
}

/// The experiment configuration of the protocol's options, without sweeps.
pub(super) fn protocol_config(
    args: &ProtocolArgs,
    mdp: Option<&SparseMdp>,
    registry: &Registry,
) -> rcal::Result<ExperimentConfig> {
    let kind = args.kind();
    let mut config = match (mdp, &args.mdp) {
        (Some(m), Some(path)) => {
            let mut c = ExperimentConfig::for_mdp(m, args.preset);
            c.mdp = c.mdp.map(|s| s.with_path(path.display().to_string()));
            c
        }
        _ if kind == ExperimentKind::Environment => environment_config(args, registry)?,
        _ => ExperimentConfig::preset(kind, args.preset),
    };
    if !args.env.is_empty() && kind != ExperimentKind::Environment {
        return Err(invalid(format!(
            "--env sets the options of a registered environment, not of {} (the Garnets' are --garnet KEY=VALUE)",
            args.experiment
        )));
    }
    if let Some(d) = args.datasets {
        config.datasets = d;
    }
    if let Some(g) = args.garnets {
        if !config.is_family() {
            return Err(invalid(format!(
                "--garnets applies to the Garnet experiments and registered environments only ({} runs on one MDP)",
                args.experiment
            )));
        }
        config.garnets = g;
    }
    if let Some(h) = &args.he {
        config.horizons = h.clone();
    }
    if let Some(a) = &args.algorithms {
        config.algorithms = a.iter().map(|s| s.trim().to_string()).collect();
    }
    if let Some(s) = args.seed {
        config.seed = s;
    }
    if !args.garnet.is_empty() && !kind.is_garnet() {
        return Err(invalid(format!(
            "--garnet applies to the Garnet experiments only, not {}",
            args.experiment
        )));
    }
    config.garnet = super::select::garnet_assignments(&config.garnet, &args.garnet)?;
    if let Some(gamma) = args.gamma {
        config.gamma = gamma;
    }
    if let Some(k) = args.expert_trajectories {
        config.expert_trajectories = k;
    }
    let random = args.random_trajectories.is_some() || args.random_length.is_some();
    if random
        && !config.adds_random()
        && !matches!(kind, ExperimentKind::Mdp | ExperimentKind::Environment)
    {
        return Err(invalid(format!(
            "--random-trajectories and --random-length apply to mdp and the -random experiments ({} adds none: use {}-random)",
            args.experiment, args.experiment
        )));
    }
    if let Some(n) = args.random_trajectories {
        config.random_trajectories = n;
    }
    if let Some(l) = args.random_length {
        config.random_length = l;
    }
    let mut set = |key: &str, value: Value, flag: &str| -> rcal::Result<()> {
        if config.overrides.insert(key.to_string(), value).is_some() {
            return Err(invalid(format!("parameter `{key}` is set twice ({flag})")));
        }
        Ok(())
    };
    if let Some(r) = args.rounds {
        set("rounds", Value::from(r), "--rounds")?;
    }
    if let Some(l) = args.lambda {
        set("lambda", super::select::finite("--lambda", l)?, "--lambda")?;
    }
    for s in &args.set {
        let (k, v) = experiments::parse_assignment(s, "--set")?;
        set(k, experiments::parse_value(v, s)?, "--set")?;
    }
    Ok(config)
}

/// Run `rcal experiment`.
pub fn run(args: ExperimentArgs, registry: &Registry) -> rcal::Result<()> {
    let mdp = user_mdp(&args.protocol)?;
    let (config, options) = configure(&args, mdp.as_ref(), registry)?;
    // The mdp experiment on the file's MDP, its expert checked (the criterion must be defined).
    let experiment = match mdp {
        Some(m) => experiments::Experiment::on_mdp(config.clone(), m)?,
        None => experiments::Experiment::new(config.clone()),
    }
    .with_registry(registry);
    if args.dry_run {
        let plan = experiment.plan()?;
        let mut text = serde_json::to_string_pretty(&config).expect("serialises");
        text.push('\n');
        for (s, parameters) in plan.parameters() {
            text.push_str(&format!("series: {} {parameters}\n", s.label()));
        }
        for a in &plan.applies {
            text.push_str(&format!(
                "{} `{}` applies to {}{}\n",
                if a.swept { "sweep" } else { "parameter" },
                a.key,
                a.algorithms.join(", "),
                if a.fixed.is_empty() {
                    String::new()
                } else {
                    format!(" (fixed in {})", a.fixed.join(", "))
                }
            ));
        }
        for (key, algorithms) in plan.prefix_sweeps() {
            text.push_str(&format!(
                "{key}: scored as prefixes of one fit ({}): {} fits for the {} runs\n",
                algorithms.join(", "),
                plan.total_fits(),
                plan.total_runs()
            ));
        }
        let shard = if options.shard.count > 1 {
            format!(" (this is shard {})", options.shard)
        } else {
            String::new()
        };
        text.push_str(&format!(
            "{} runs{shard}; output folder {}\n",
            plan.total_runs(),
            options.out.display()
        ));
        return super::print(&text);
    }
    let progress = Progress::default();
    let summary = experiment.run(&options, &progress)?;
    progress.finish(&summary, &options)
}

/// Run `rcal summarize`.
pub fn summarize(args: SummarizeArgs) -> rcal::Result<()> {
    let out = match (&args.out, args.dirs.as_slice()) {
        (Some(o), _) => o.clone(),
        (None, [one]) => one.clone(),
        (None, _) => {
            return Err(invalid(
                "several folders given: say where to write the merged summary with --out".into(),
            ));
        }
    };
    if args.shards == Some(0) {
        return Err(invalid("--shards must be at least 1".into()));
    }
    let summary = experiments::summarize(&args.dirs, &out)?;
    super::print(&summary.table())?;
    eprintln!(
        "merged {} runs from {} folder(s) into {}: config.json, summary.json, paired.json, table.txt, {PLOTS}",
        summary.finished_runs,
        args.dirs.len(),
        out.display()
    );
    report_missing(&summary, args.shards);
    Ok(())
}

/// `rcal compare`.
pub fn compare(args: CompareArgs) -> rcal::Result<()> {
    let comparison = experiments::compare(&args.first, &args.second)?;
    if let Some(out) = &args.out {
        comparison.save(out)?;
    }
    super::print(&comparison.table())?;
    if let Some(out) = &args.out {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

const SHOWN_MISSING: usize = 10;

/// List the runs no folder holds, and (given the number of shards) the shards to rerun.
fn report_missing(summary: &Summary, shards: Option<usize>) {
    let missing = &summary.missing;
    if missing.is_empty() {
        return;
    }
    eprintln!(
        "warning: {} of {} runs are missing (in none of the folders):",
        missing.len(),
        summary.expected_runs
    );
    for key in missing.iter().take(SHOWN_MISSING) {
        match shards.map(|n| key.shard(n)) {
            Some(Ok(s)) => eprintln!("  {key} (shard {s})"),
            _ => eprintln!("  {key}"),
        }
    }
    if missing.len() > SHOWN_MISSING {
        eprintln!("  ... and {} more", missing.len() - SHOWN_MISSING);
    }
    match shards {
        Some(n) => {
            let mut ids: Vec<usize> = missing
                .iter()
                .filter_map(|k| k.shard(n).ok())
                .map(|s| s.index)
                .collect();
            ids.sort_unstable();
            ids.dedup();
            let list: Vec<String> = ids.iter().map(usize::to_string).collect();
            eprintln!(
                "missing shards of {n}: {} (rerun them, e.g. sbatch --array={} with --shard auto/{n}, then summarize again)",
                list.join(" "),
                list.join(",")
            );
        }
        None => eprintln!(
            "rerun the shards that did not finish (give --shards N to see which), then summarize again"
        ),
    }
}

/// A progress bar of `runs` runs with an ETA, on a terminal only (`None` elsewhere, or with no
/// runs to do).
pub(super) fn runs_bar(runs: usize) -> Option<ProgressBar> {
    if !std::io::stderr().is_terminal() || runs == 0 {
        return None;
    }
    let bar = ProgressBar::new(runs as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs, ETA {eta_precise}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar.enable_steady_tick(Duration::from_millis(250));
    Some(bar)
}

/// The CLI's observer: a start message, a progress bar with an ETA on a terminal, failures,
/// time by algorithm.
#[derive(Default)]
struct Progress {
    bar: OnceLock<ProgressBar>,
    start: OnceLock<Instant>,
    failed: AtomicUsize,
    seconds: Mutex<BTreeMap<String, (f64, usize)>>,
}

const SHOWN_FAILURES: usize = 5;

impl RunObserver for Progress {
    fn experiment_started(&self, info: &PlanInfo) {
        let _ = self.start.set(Instant::now());
        let shard = if info.shard.count > 1 {
            format!(", shard {} ({} runs)", info.shard, info.shard_runs)
        } else {
            String::new()
        };
        eprintln!(
            "{}: {} runs{shard}; {} already in {}, {} to run over {} MDP(s) on {} threads",
            info.experiment,
            info.total_runs,
            info.already_done,
            info.out.display(),
            info.to_run,
            info.mdps,
            info.threads
        );
        let all: Vec<&str> = {
            let mut v: Vec<&str> = Vec::new();
            for s in &info.series {
                if !v.contains(&s.algorithm.as_str()) {
                    v.push(&s.algorithm);
                }
            }
            v
        };
        for a in &info.applies {
            let others: Vec<&str> = all
                .iter()
                .copied()
                .filter(|x| !a.algorithms.iter().any(|y| y == x) && !a.fixed.iter().any(|y| y == x))
                .collect();
            let mut notes = Vec::new();
            if !a.fixed.is_empty() {
                notes.push(format!("fixed in {}", a.fixed.join(", ")));
            }
            if !others.is_empty() {
                notes.push(format!("not a parameter of {}", others.join(", ")));
            }
            eprintln!(
                "{} `{}` applies to {}{}",
                if a.swept { "sweep" } else { "parameter" },
                a.key,
                a.algorithms.join(", "),
                if notes.is_empty() {
                    String::new()
                } else {
                    format!(
                        " ({}: they run once, with their own values)",
                        notes.join("; ")
                    )
                }
            );
        }
        if let Some(bar) = runs_bar(info.to_run) {
            let _ = self.bar.set(bar);
        }
    }

    fn run_finished(&self, record: &RunRecord) {
        if let Some(bar) = self.bar.get() {
            bar.inc(1);
        }
        {
            let mut s = self.seconds.lock().unwrap_or_else(|p| p.into_inner());
            let e = s.entry(record.algorithm.clone()).or_default();
            e.0 += record.seconds;
            e.1 += 1;
        }
        if let Some(error) = &record.error {
            let n = self.failed.fetch_add(1, Ordering::SeqCst) + 1;
            if n <= SHOWN_FAILURES {
                let garnet = record
                    .garnet
                    .map(|g| format!("garnet {g}, "))
                    .unwrap_or_default();
                let message = format!(
                    "warning: run failed ({}{garnet}H_E {}, dataset {}): {error}",
                    record.algorithm, record.h_e, record.dataset
                );
                match self.bar.get() {
                    Some(bar) => bar.println(message),
                    None => eprintln!("{message}"),
                }
            }
        }
    }
}

impl Progress {
    fn finish(&self, summary: &Summary, options: &RunOptions) -> rcal::Result<()> {
        if let Some(bar) = self.bar.get() {
            bar.finish_and_clear();
        }
        let printed = super::print(&summary.table());
        let failed = self.failed.load(Ordering::SeqCst);
        if failed > SHOWN_FAILURES {
            eprintln!("warning: {failed} runs failed in all (see `error` in runs.jsonl)");
        }
        let seconds = self.seconds.lock().unwrap_or_else(|p| p.into_inner());
        if !seconds.is_empty() {
            let wall = self.start.get().map_or(0.0, |s| s.elapsed().as_secs_f64());
            let parts: Vec<String> = seconds
                .iter()
                .map(|(a, (s, n))| format!("{a} {s:.1} s ({:.1} ms/run)", 1e3 * s / *n as f64))
                .collect();
            eprintln!(
                "{wall:.1} s wall; thread time by algorithm: {}",
                parts.join(", ")
            );
        }
        eprintln!(
            "outputs in {}: runs.jsonl, config.json, summary.json, paired.json, table.txt, {PLOTS}",
            options.out.display()
        );
        printed?;
        if summary.failed_runs > 0 {
            return Err(invalid(format!(
                "{} of {} runs failed (their errors are in {}): rerun the same command to retry them",
                summary.failed_runs,
                summary.finished_runs,
                options.out.join("runs.jsonl").display()
            )));
        }
        Ok(())
    }
}
