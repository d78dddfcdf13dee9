//! A user-defined environment (the grid worlds of `examples/custom_env.rs`) through the
//! registry: `Experiment` and the command line run the paper's protocol on each of its MDPs,
//! checked run by run against building the MDP, its expert, the dataset and the fit by hand.

mod common;
use common::records;
use std::path::{Path, PathBuf};

use rcal::environment::Environment;
use rcal::evaluation::Evaluator;
use rcal::experiments::{
    self, Experiment, ExperimentConfig, ExperimentKind, Preset, RunOptions, Sweep,
};
use rcal::mdp::Task;
use rcal::policy::DeterministicPolicy;
use rcal::registry::Registry;
use serde_json::{Map, Value, json};

#[path = "../examples/components/grid_world.rs"]
mod grid_world;
use grid_world::GridWorld;

fn registry() -> Registry {
    let mut r = Registry::builtin();
    r.environment::<GridWorld>("grid-world");
    r
}

fn object(v: Value) -> Map<String, Value> {
    v.as_object().expect("an object").clone()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rcal-envreg-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every record of `config`'s runs in `dir` is the fit of its algorithm, with its recorded
/// parameters, on the dataset rebuilt by hand from the environment's MDP and its expert.
fn check_by_hand(config: &ExperimentConfig, dir: &Path, world: &GridWorld) {
    let registry = registry();
    for r in records(dir) {
        assert_eq!(r.error, None, "{r:?}");
        assert_eq!(r.experiment, "grid-world");
        let g = r
            .garnet
            .expect("a family of MDPs: each run records its MDP");
        let mdp = world
            .mdp(g, config.seed)
            .unwrap()
            .with_gamma(config.gamma)
            .unwrap();
        let evaluator = Evaluator::new(&mdp).unwrap();
        let expert =
            DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
        let demos = experiments::dataset(config, &mdp, &expert, g, r.h_e, r.dataset).unwrap();
        assert_eq!(demos.expert().len(), config.expert_trajectories * r.h_e);
        assert_eq!(
            demos.extra().len(),
            config.random_trajectories * config.random_length
        );
        let task = Task::new(&mdp);
        let params = r.parameters.as_object().unwrap();
        // the built-in tree learners draw nothing from the fit stream
        let model = registry
            .build(&r.algorithm, params)
            .unwrap()
            .fit(&task, &demos, &mut rcal::rng::seeded(0))
            .unwrap();
        let t = evaluator
            .criterion(model.policy(&task).unwrap().actions())
            .unwrap();
        assert_eq!(r.t, Some(t), "{} on MDP {g}, {r:?}", r.algorithm);
    }
}

#[test]
fn a_registered_environment_runs_the_protocol_on_each_of_its_mdps() {
    let registry = registry();
    let (_, options) = registry
        .make_environment(
            "grid-world",
            &object(json!({"width": 5, "random_goals": true})),
        )
        .unwrap();
    // the registry reports every option, defaults included
    assert_eq!(
        Value::Object(options.clone()),
        json!({"width": 5, "height": 4, "slip": 0.2, "random_goals": true})
    );
    let world: GridWorld = serde_json::from_value(Value::Object(options.clone())).unwrap();
    let mut config = ExperimentConfig::for_environment("grid-world", options, Preset::Quick);
    assert_eq!(config.experiment, ExperimentKind::Environment);
    assert_eq!(config.random_trajectories, 0);
    config.garnets = 2;
    config.datasets = 2;
    config.horizons = vec![5, 15];
    config.algorithms = vec!["rcal".into(), "tree".into()];
    config.random_trajectories = 4;
    config.random_length = 3;
    config.seed = 3;
    config.sweeps = vec![Sweep::new("lambda", vec![json!(0.1), json!(1.0)])];
    let dir = temp("run");
    let summary = Experiment::new(config.clone())
        .with_registry(&registry)
        .run(&RunOptions::new(&dir), &())
        .unwrap();
    // 2 MDPs x 2 H_E x 2 datasets x (rcal at 2 lambdas + the tree once)
    assert_eq!(summary.finished_runs, 2 * 2 * 2 * 3);
    assert_eq!(summary.experiment, "grid-world");
    check_by_hand(&config, &dir, &world);
    // the MDPs of the family differ (their goals are drawn from the seed)
    let (a, b) = (
        world.grid(0, 3).unwrap().goal,
        world.grid(1, 3).unwrap().goal,
    );
    assert_ne!(a, b, "the test needs two different goals");
    // config.json names the environment and its options, and a restart resumes
    let text = std::fs::read_to_string(dir.join("config.json")).unwrap();
    let manifest: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(manifest["experiment"], json!("grid-world"));
    assert_eq!(
        manifest["config"]["environment"],
        json!({"name": "grid-world", "options": {"width": 5, "height": 4, "slip": 0.2, "random_goals": true}})
    );
    let again = Experiment::new(config.clone())
        .with_registry(&registry)
        .run(&RunOptions::new(&dir), &())
        .unwrap();
    assert_eq!(again.finished_runs, summary.finished_runs);
    assert_eq!(records(&dir).len(), summary.finished_runs);
    // other options are another configuration: refused in the same folder
    let mut other = config.clone();
    other.environment.as_mut().unwrap().options["width"] = json!(6);
    let e = Experiment::new(other)
        .with_registry(&registry)
        .run(&RunOptions::new(&dir), &())
        .unwrap_err()
        .to_string();
    assert!(e.contains("environment"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_streams_of_a_registered_environment_are_its_own_and_stable() {
    let registry = registry();
    let (_, options) = registry
        .make_environment("grid-world", &Map::new())
        .unwrap();
    let config = ExperimentConfig::for_environment("grid-world", options.clone(), Preset::Quick);
    let streams = experiments::dataset_streams(&config, 0, 5, 1);
    // [2, family, g, H_E, k], the family the FNV-1a hash of the name: not the Highway's (0),
    // the Garnets' (1) or mdp's (2)
    assert_eq!(streams.expert[0], 2);
    assert_eq!(&streams.expert[2..], &[0, 5, 1]);
    assert!(streams.expert[1] > 4, "{:?}", streams.expert);
    assert_eq!(streams.random, None);
    let renamed = ExperimentConfig::for_environment("grid-world-2", options, Preset::Quick);
    assert_ne!(
        experiments::dataset_streams(&renamed, 0, 5, 1).expert,
        streams.expert
    );
    // FNV-1a of "grid-world", by the published constants: the key does not depend on the build
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in b"grid-world" {
        h = (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    assert_eq!(streams.expert[1], h);
}

#[test]
fn bad_environments_and_options_are_refused_with_their_names() {
    let registry = registry();
    let plan_error = |config: ExperimentConfig, registry: &Registry| {
        Experiment::new(config)
            .with_registry(registry)
            .plan()
            .unwrap_err()
            .to_string()
    };
    let config = ExperimentConfig::for_environment("grid-world", Map::new(), Preset::Quick);
    // without the registry that has it
    let e = Experiment::new(config.clone())
        .plan()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("registered environment `grid-world`") && e.contains("with_registry"),
        "{e}"
    );
    let e = plan_error(config.clone(), &Registry::builtin());
    assert_eq!(e, "unknown environment `grid-world` (registered: none)");
    // an option the type does not have, and a bad value
    let e = registry
        .make_environment("grid-world", &object(json!({"widht": 5})))
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("environment `grid-world`") && e.contains("widht"),
        "{e}"
    );
    let e = registry
        .make_environment("grid-world", &object(json!({"width": "wide"})))
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("environment `grid-world`"), "{e}");
    // a built-in experiment's name
    let mut taken = Registry::builtin();
    taken.environment::<GridWorld>("highway");
    let e = plan_error(
        ExperimentConfig::for_environment("highway", Map::new(), Preset::Quick),
        &taken,
    );
    assert!(e.contains("built-in experiment"), "{e}");
    // an environment on a built-in experiment, and one-MDP experiments with several
    let mut mixed = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    mixed.environment = config.environment.clone();
    assert!(plan_error(mixed, &registry).contains("is a registered environment"));
    let mut two = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    two.garnets = 2;
    assert!(plan_error(two, &registry).contains("highway is one MDP"));
    // an option value the environment refuses stops the run with the MDP named, and no run
    // is recorded
    let mut bad = ExperimentConfig::for_environment(
        "grid-world",
        object(json!({"width": 1, "height": 1})),
        Preset::Quick,
    );
    bad.algorithms = vec!["tree".into()];
    bad.datasets = 1;
    let dir = temp("bad");
    let e = Experiment::new(bad)
        .with_registry(&registry)
        .run(&RunOptions::new(&dir), &())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("grid-world MDP 0") && e.contains("at least 2 cells"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_command_line_runs_a_registered_environment_by_name() {
    let dir = temp("cli");
    let out = dir.to_str().unwrap();
    let args = [
        "rcal",
        "experiment",
        "grid-world",
        "--env",
        "width=4",
        "--env",
        "random_goals=true",
        "--mdps",
        "2",
        "--datasets",
        "2",
        "--he",
        "5,10",
        "--algorithms",
        "rcal,tree",
        "--random-trajectories",
        "3",
        "--threads",
        "2",
        "--out",
        out,
    ];
    let code = rcal::cli::run(registry(), args);
    assert_eq!(code, std::process::ExitCode::SUCCESS);
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap()).unwrap();
    let config: ExperimentConfig = serde_json::from_value(manifest["config"].clone()).unwrap();
    assert_eq!(config.garnets, 2);
    assert_eq!(config.random_trajectories, 3);
    assert_eq!(records(&dir).len(), 2 * 2 * 2 * 2);
    let world: GridWorld =
        serde_json::from_value(Value::Object(config.environment.clone().unwrap().options)).unwrap();
    assert_eq!((world.width, world.random_goals), (4, true));
    check_by_hand(&config, &dir, &world);
    // the summary and the table are written, as for any experiment
    assert!(dir.join("summary.json").exists() && dir.join("table.txt").exists());
    std::fs::remove_dir_all(&dir).unwrap();

    // a misspelt option is refused, before any folder is made
    let args = [
        "rcal",
        "experiment",
        "grid-world",
        "--env",
        "widht=4",
        "--out",
        out,
    ];
    let code = rcal::cli::run(registry(), args);
    assert_eq!(code, std::process::ExitCode::FAILURE);
    assert!(!dir.exists());
}

#[test]
fn the_rcal_binary_names_its_experiments_and_refuses_env_options_elsewhere() {
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_rcal"))
            .args(args)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8(out.stderr).unwrap()
    };
    let e = run(&["experiment", "grid-world", "--dry-run"]);
    assert_eq!(
        e.trim(),
        "error: unknown experiment `grid-world` (known: highway, highway-random, garnet, garnet-random, mdp; registered environments: none)"
    );
    let e = run(&["experiment", "highway", "--env", "width=4", "--dry-run"]);
    assert!(
        e.contains("--env sets the options of a registered environment, not of highway"),
        "{e}"
    );
}
