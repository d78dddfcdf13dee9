//! `rcal fit` and `rcal evaluate`: learn a policy from demonstrations, score a saved model.

use std::path::PathBuf;

use clap::Args;
use serde_json::{Map, Value};

use rcal::algorithms::{FittedModel, Task};
use rcal::data::{Demonstrations, read_demos};
use rcal::evaluation::Evaluator;

use super::select::{EnvArgs, finite};

/// `rcal fit` arguments.
#[derive(Debug, Clone, Args)]
pub struct FitArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// The expert demonstrations `D_E` (JSON Lines).
    #[arg(long, value_name = "FILE.jsonl")]
    demos: PathBuf,
    /// Extra, non-expert transitions added to `D_P` (without it, `D_P = D_E`).
    #[arg(long, value_name = "FILE.jsonl")]
    dynamics: Option<PathBuf>,
    /// The algorithm (rcal, boosted, tree, scirl, re, lspi).
    #[arg(long, default_value = "rcal")]
    algorithm: String,
    /// Shorthand for `--set lambda=L`.
    #[arg(long, allow_hyphen_values = true)]
    lambda: Option<f64>,
    /// Shorthand for `--set rounds=T`.
    #[arg(long, allow_hyphen_values = true)]
    rounds: Option<i64>,
    /// Shorthand for `--set learner=NAME` (tree, stump, regression-tree, linear, tabular).
    #[arg(long)]
    learner: Option<String>,
    /// Shorthand for `--set max_depth=D`.
    #[arg(long, allow_hyphen_values = true)]
    max_depth: Option<i64>,
    /// Shorthand for `--set features=KIND` (scirl, re, lspi: auto, onehot, gaussian).
    #[arg(long)]
    features: Option<String>,
    /// Shorthand for `--set ridge=R` (scirl, re, lspi: LSPI's ridge).
    #[arg(long, allow_hyphen_values = true)]
    ridge: Option<f64>,
    /// Shorthand for `--set nu=NU` (scirl, re, lspi: the ALD threshold of Gaussian features).
    #[arg(long, allow_hyphen_values = true)]
    nu: Option<f64>,
    /// Shorthand for `--set iterations=N` (scirl, re: the IRL iterations; lspi: LSPI's).
    #[arg(long, allow_hyphen_values = true)]
    iterations: Option<i64>,
    /// Any parameter of the algorithm, as `name=value` (the value is read as JSON when it
    /// parses, else as a string); repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// The seed of the algorithm's random stream.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print the objective after each boosting round (RCAL, boosted) to stderr.
    #[arg(long)]
    trace: bool,
    /// The output model file (JSON).
    #[arg(short, long, value_name = "MODEL.json")]
    output: PathBuf,
}

/// The overrides of `--lambda`, `--rounds`, ... and `--set`.
fn overrides(args: &FitArgs) -> rcal::Result<Map<String, Value>> {
    let mut map = Map::new();
    if let Some(l) = args.lambda {
        map.insert("lambda".into(), finite("--lambda", l)?);
    }
    if let Some(t) = args.rounds {
        map.insert("rounds".into(), Value::from(t));
    }
    if let Some(l) = &args.learner {
        map.insert("learner".into(), Value::from(l.clone()));
    }
    if let Some(d) = args.max_depth {
        map.insert("max_depth".into(), Value::from(d));
    }
    if let Some(f) = &args.features {
        map.insert("features".into(), Value::from(f.clone()));
    }
    if let Some(r) = args.ridge {
        map.insert("ridge".into(), finite("--ridge", r)?);
    }
    if let Some(n) = args.nu {
        map.insert("nu".into(), finite("--nu", n)?);
    }
    if let Some(n) = args.iterations {
        map.insert("iterations".into(), Value::from(n));
    }
    for kv in &args.set {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| rcal::Error::Other(format!("--set {kv}: expected NAME=VALUE")))?;
        let value = rcal::experiments::parse_value(v.trim(), kv)?;
        map.insert(k.trim().to_string(), value);
    }
    Ok(map)
}

/// Run `rcal fit`.
pub fn run_fit(args: FitArgs, registry: &rcal::registry::Registry) -> rcal::Result<()> {
    let apprentice = registry.build(&args.algorithm, &overrides(&args)?)?;
    // Refuse a bad output before the fit, not after it.
    rcal::outfile::check_target(&args.output)?;
    let inputs: Vec<&std::path::Path> = [
        Some(&args.demos),
        args.dynamics.as_ref(),
        args.env.mdp.as_ref(),
    ]
    .into_iter()
    .flatten()
    .map(PathBuf::as_path)
    .collect();
    rcal::outfile::check_not_input(&args.output, &inputs)?;
    let mdp = args.env.load()?;
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    let expert = read_demos(&args.demos, ns, na)?;
    let extra = match &args.dynamics {
        Some(p) => read_demos(p, ns, na)?,
        None => Vec::new(),
    };
    let demos = Demonstrations::new(expert, extra)?;
    let task = Task::new(&mdp);
    let mut rng = rcal::rng::seeded(args.seed);
    let model = if args.trace && matches!(args.algorithm.as_str(), "rcal" | "boosted") {
        let rcal = registry.rcal(&args.algorithm, &overrides(&args)?)?;
        rcal.fit_observed(&task, &demos, &mut rng, &mut Trace)?
    } else {
        apprentice.fit(&task, &demos, &mut rng)?
    };
    model.save(&args.output)?;
    eprintln!(
        "fitted {} on {} expert and {} extra transitions; wrote {}",
        apprentice.name(),
        demos.expert().len(),
        demos.extra().len(),
        args.output.display()
    );
    Ok(())
}

/// Prints each boosting round as a JSON line on stderr.
struct Trace;

impl rcal::boosting::RoundObserver for Trace {
    fn start(&mut self, s: &rcal::boosting::Stats) {
        eprintln!(
            "{}",
            serde_json::json!({"round": null, "j": s.objective, "w": s.regularization,
                "j_w": s.regularized_objective, "accuracy": s.expert_accuracy})
        );
    }
    fn round(&mut self, r: &rcal::boosting::Round<'_>) {
        let s = r.stats;
        eprintln!(
            "{}",
            serde_json::json!({"round": r.round, "step": r.step, "rows": r.rows,
                "j": s.objective, "w": s.regularization, "j_w": s.regularized_objective,
                "accuracy": s.expert_accuracy})
        );
    }
    fn stationary(&mut self, round: usize) {
        eprintln!("stationary point: stopped before round {round}");
    }
}

/// `rcal evaluate` arguments.
#[derive(Debug, Clone, Args)]
pub struct EvaluateArgs {
    /// The model file written by `rcal fit`.
    model: PathBuf,
    #[command(flatten)]
    env: EnvArgs,
}

/// Run `rcal evaluate`: print `{"t": ..., "value": ..., "expert_value": ...}`.
pub fn run_evaluate(args: EvaluateArgs) -> rcal::Result<()> {
    let model = FittedModel::load(&args.model)?;
    let mdp = args.env.load()?;
    let task = Task::new(&mdp);
    let policy = model.policy(&task)?;
    let evaluator = Evaluator::new(&mdp)?;
    let value = evaluator.mean_value(policy.actions())?;
    let t = evaluator.criterion(policy.actions())?;
    // in this order: {"t": ..., "value": ..., "expert_value": ...}
    let num = |x: f64| serde_json::to_string(&x).expect("a number serialises");
    super::print_line(format_args!(
        "{{\"t\": {}, \"value\": {}, \"expert_value\": {}}}",
        num(t),
        num(value),
        num(evaluator.expert_value())
    ))
}
