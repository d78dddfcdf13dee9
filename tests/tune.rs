//! `rcal tune`: validation datasets disjoint from the test datasets, never a test dataset before
//! the choice, the validation argmin (ties to the earlier point), resuming, shards, refusals.

mod common;

use std::collections::{BTreeMap, HashSet};
use std::path::Path;
use std::sync::Mutex;

use rcal::data::Transition;
use rcal::evaluation::Evaluator;
use rcal::experiments::{
    self, Chosen, Environment, ExperimentConfig, ExperimentKind, Phase, Preset, RunKey, Shard,
    StandardEnvironment, Sweep, Tune, TuneConfig, TuneObserver, TuneOptions, TuneOutcome, dataset,
    dataset_streams,
};
use rcal::policy::DeterministicPolicy;
use serde_json::{Value, json};

/// A small tuning on the quick Highway: tree and boosted, a grid where `max_depth = 10000`
/// equals `null` (a tree on at most a few hundred rows never gets that deep: a guaranteed tie).
fn small_tuning() -> TuneConfig {
    let mut base = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    base.horizons = vec![5, 20];
    base.datasets = 4;
    base.algorithms = vec!["tree".into(), "boosted".into()];
    TuneConfig {
        base,
        grid: vec![
            Sweep::new("max_depth", vec![json!(10000), Value::Null]),
            Sweep::new("rounds", vec![json!(1), json!(5)]),
        ],
        validation_datasets: 3,
    }
}

fn options(out: &Path) -> TuneOptions {
    TuneOptions {
        threads: Some(2),
        ..TuneOptions::new(out)
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn records(path: &Path) -> Vec<Value> {
    read(path)
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Each trajectory of `transitions` as its list of `(s, a, s')`.
fn trajectories(transitions: &[Transition]) -> Vec<Vec<(usize, usize, usize)>> {
    let mut by_id: BTreeMap<usize, Vec<(usize, usize, usize)>> = BTreeMap::new();
    for t in transitions {
        by_id
            .entry(t.trajectory)
            .or_default()
            .push((t.state, t.action, t.next_state));
    }
    by_id.into_values().collect()
}

#[test]
fn validation_stream_keys_are_disjoint_from_the_test_keys_which_are_unchanged() {
    for kind in [ExperimentKind::HighwayRandom, ExperimentKind::GarnetRandom] {
        let test = ExperimentConfig::preset(kind, Preset::Quick);
        let validation = ExperimentConfig {
            validation: true,
            ..test.clone()
        };
        let family = u64::from(kind.is_garnet());
        let mut test_keys = HashSet::new();
        let mut validation_keys = HashSet::new();
        for g in 0..test.num_mdps() {
            for &h in &test.horizons {
                for k in 0..20 {
                    let t = dataset_streams(&test, g, h, k);
                    let v = dataset_streams(&validation, g, h, k);
                    // The test keys are those of every existing result.
                    let coords = [family, g as u64, h as u64, k as u64];
                    assert_eq!(t.expert, [&[2][..], &coords].concat());
                    assert_eq!(t.random, Some([&[3][..], &coords].concat()));
                    assert_eq!(v.expert, [&[2][..], &coords, &[1]].concat());
                    assert_eq!(v.random, Some([&[3][..], &coords, &[1]].concat()));
                    test_keys.extend([t.expert, t.random.unwrap()]);
                    validation_keys.extend([v.expert, v.random.unwrap()]);
                }
            }
        }
        assert!(test_keys.is_disjoint(&validation_keys), "{kind}");
        // The validation flag is not written when false: the test configurations' ids are
        // unchanged.
        let text = serde_json::to_string(&test).unwrap();
        assert!(!text.contains("validation") && !text.contains("algorithm_overrides"));
        assert_ne!(test.id(), validation.id());
    }
}

#[test]
fn validation_datasets_differ_from_the_test_datasets_on_the_same_mdps() {
    // The Highway: no validation trajectory equals a test one at the same H_E.
    let test = ExperimentConfig::preset(ExperimentKind::HighwayRandom, Preset::Quick);
    let validation = ExperimentConfig {
        validation: true,
        ..test.clone()
    };
    let mdp = StandardEnvironment::of(&test).mdp(0, test.seed).unwrap();
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    for h_e in [20, 50] {
        let mut seen = HashSet::new();
        for k in 0..10 {
            let d = dataset(&test, &mdp, &expert, 0, h_e, k).unwrap();
            seen.extend(trajectories(d.expert()));
        }
        let mut random_seen = HashSet::new();
        for k in 0..10 {
            let d = dataset(&test, &mdp, &expert, 0, h_e, k).unwrap();
            random_seen.extend(trajectories(d.extra()));
        }
        for k in 0..10 {
            let d = dataset(&validation, &mdp, &expert, 0, h_e, k).unwrap();
            let ours = trajectories(d.expert());
            assert_eq!(ours.len(), validation.expert_trajectories);
            for t in ours {
                assert_eq!(t.len(), h_e);
                assert!(
                    !seen.contains(&t),
                    "H_E {h_e}, dataset {k}: a test trajectory"
                );
            }
            // Random trajectories of length 10 on 729 states: a whole dataset never repeats.
            let extra = trajectories(d.extra());
            assert_eq!(extra.len(), validation.random_trajectories);
            assert!(extra.iter().filter(|t| random_seen.contains(*t)).count() < extra.len());
        }
    }
    // Garnets: the validation configuration has the very same MDPs.
    let test = ExperimentConfig::preset(ExperimentKind::Garnet, Preset::Quick);
    let validation = ExperimentConfig {
        validation: true,
        ..test.clone()
    };
    for g in 0..test.garnets {
        let a = StandardEnvironment::of(&test).mdp(g, test.seed).unwrap();
        let b = StandardEnvironment::of(&validation)
            .mdp(g, validation.seed)
            .unwrap();
        assert_eq!(a, b, "garnet {g}");
    }
}

/// Every event of a tuning, in order: `(event, validation flag, expert stream key)`.
#[derive(Default)]
struct Log {
    events: Mutex<Vec<(String, bool, Vec<u64>)>>,
}

impl Log {
    fn push(&self, e: (String, bool, Vec<u64>)) {
        self.events.lock().unwrap().push(e);
    }
}

impl TuneObserver for Log {
    fn run_started(&self, phase: Phase, config: &ExperimentConfig, key: &RunKey) {
        let keys = dataset_streams(config, key.garnet.unwrap_or(0), key.h_e, key.dataset);
        self.push((phase.name().into(), config.validation, keys.expert));
    }
    fn chosen(&self, _chosen: &Chosen) {
        self.push(("chosen".into(), false, Vec::new()));
    }
}

/// The validation mean of every point, computed from the folder's runs: the mean over `H_E` of
/// the mean over the runs.
fn means_from_runs(dir: &Path, horizons: &[usize]) -> Vec<(Value, f64)> {
    let mut cells: BTreeMap<(String, usize), Vec<f64>> = BTreeMap::new();
    let mut order: Vec<Value> = Vec::new();
    for r in records(&dir.join("runs.jsonl")) {
        let sweep = r["sweep"].clone();
        if !order.contains(&sweep) {
            order.push(sweep.clone());
        }
        cells
            .entry((sweep.to_string(), r["h_e"].as_u64().unwrap() as usize))
            .or_default()
            .push(r["t"].as_f64().unwrap());
    }
    order
        .into_iter()
        .map(|sweep| {
            let per_h: Vec<f64> = horizons
                .iter()
                .map(|&h| {
                    let ts = &cells[&(sweep.to_string(), h)];
                    ts.iter().sum::<f64>() / ts.len() as f64
                })
                .collect();
            let mean = per_h.iter().sum::<f64>() / per_h.len() as f64;
            (sweep, mean)
        })
        .collect()
}

#[test]
fn the_choice_is_the_validation_argmin_and_no_test_dataset_is_read_before_it() {
    let out = common::scratch("tune-argmin");
    let config = small_tuning();
    let log = Log::default();
    let outcome = Tune::new(config.clone()).run(&options(&out), &log).unwrap();
    let TuneOutcome::Done { chosen, test } = outcome else {
        panic!("a whole tuning ends with the test phase");
    };
    assert_eq!(test.failed_runs, 0);
    assert_eq!(test.finished_runs, 2 * 2 * 4);

    // Before `chosen`: validation runs only, each on a validation key; after: test keys only.
    let events = log.events.into_inner().unwrap();
    let at = events.iter().position(|e| e.0 == "chosen").unwrap();
    assert_eq!(
        at,
        2 * 2 * 3 + 4 * 2 * 3,
        "every validation run comes first"
    );
    for (phase, validation, key) in &events[..at] {
        assert_eq!((phase.as_str(), *validation), ("validation", true));
        assert_eq!((key.len(), key[5]), (6, experiments::VALIDATION));
    }
    for (phase, validation, key) in &events[at + 1..] {
        assert_eq!((phase.as_str(), *validation), ("test", false));
        assert_eq!(key.len(), 5);
    }
    assert_eq!(events.len(), at + 1 + 16);

    // chosen.json against the validation folders' own runs.
    let on_disk: Value = serde_json::from_str(&read(&out.join("chosen.json"))).unwrap();
    assert_eq!(serde_json::to_value(&chosen).unwrap(), on_disk);
    for algorithm in ["tree", "boosted"] {
        let dir = out.join("validation").join(algorithm);
        let manifest: Value = serde_json::from_str(&read(&dir.join("config.json"))).unwrap();
        assert_eq!(manifest["config"]["validation"], json!(true));
        assert_eq!(manifest["config"]["datasets"], json!(3));
        let means = means_from_runs(&dir, &config.base.horizons);
        let entry = &on_disk[algorithm];
        let grid = entry["grid"].as_array().unwrap();
        assert_eq!(grid.len(), means.len(), "{algorithm}");
        for (p, (sweep, mean)) in grid.iter().zip(&means) {
            assert_eq!(&p["params"], sweep);
            let got = p["mean_t"].as_f64().unwrap();
            assert!(
                (got - mean).abs() < 1e-12,
                "{algorithm} {sweep}: {got} vs {mean}"
            );
        }
        // The first point with the smallest mean.
        let best = means
            .iter()
            .enumerate()
            .fold(None, |b: Option<(usize, f64)>, (i, (_, m))| match b {
                Some((_, bm)) if bm <= *m => b,
                _ => Some((i, *m)),
            })
            .unwrap()
            .0;
        assert_eq!(entry["chosen"], means[best].0, "{algorithm}");
        // max_depth 10000 ties with null: the earlier point (10000) is chosen.
        assert_eq!(entry["chosen"]["max_depth"], json!(10000), "{algorithm}");
    }
    let tree = &on_disk["tree"]["grid"];
    assert_eq!(tree[0]["mean_t"], tree[1]["mean_t"], "the tie");

    // The test folder runs each algorithm at its chosen point.
    let test_manifest: Value = serde_json::from_str(&read(&out.join("test/config.json"))).unwrap();
    assert_eq!(
        test_manifest["config"]["algorithm_overrides"],
        json!({"boosted": on_disk["boosted"]["chosen"], "tree": on_disk["tree"]["chosen"]})
    );
    for r in records(&out.join("test/runs.jsonl")) {
        let chosen = &on_disk[r["algorithm"].as_str().unwrap()]["chosen"];
        for (k, v) in chosen.as_object().unwrap() {
            assert_eq!(&r["parameters"][k], v);
        }
    }
    for f in ["summary.json", "paired.json", "table.txt"] {
        assert!(out.join("test").join(f).exists(), "{f}");
    }

    // Another grid in the same folder is refused, naming what differs.
    let mut other = config;
    other.grid[1] = Sweep::new("rounds", vec![json!(1), json!(2)]);
    let e = Tune::new(other)
        .run(&options(&out), &())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("another configuration") && e.contains("grid"),
        "{e}"
    );
}

/// Keep the first `keep` lines of `path` and a cut-off fragment of the next (a kill mid-write).
fn truncate_runs(path: &Path, keep: usize) {
    let text = read(path);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() > keep);
    let mut cut: String = lines[..keep].iter().map(|l| format!("{l}\n")).collect();
    cut.push_str(&lines[keep][..lines[keep].len() / 2]);
    std::fs::write(path, cut).unwrap();
}

#[test]
fn an_interrupted_or_sharded_tuning_gives_the_same_choice_and_test_summary() {
    let config = small_tuning();
    let whole = common::scratch("tune-whole");
    Tune::new(config.clone())
        .run(&options(&whole), &())
        .unwrap();
    let chosen = read(&whole.join("chosen.json"));
    let summary = read(&whole.join("test/summary.json"));

    // Interrupted: half a validation folder, no chosen.json, a third of the test runs.
    let resumed = common::scratch("tune-resumed");
    Tune::new(config.clone())
        .run(&options(&resumed), &())
        .unwrap();
    truncate_runs(&resumed.join("validation/boosted/runs.jsonl"), 12);
    std::fs::remove_file(resumed.join("chosen.json")).unwrap();
    truncate_runs(&resumed.join("test/runs.jsonl"), 5);
    std::fs::remove_file(resumed.join("test/summary.json")).unwrap();
    Tune::new(config.clone())
        .run(&options(&resumed), &())
        .unwrap();
    assert_eq!(read(&resumed.join("chosen.json")), chosen);
    assert_eq!(read(&resumed.join("test/summary.json")), summary);
    assert_eq!(
        records(&resumed.join("validation/boosted/runs.jsonl")).len(),
        24
    );

    // Sharded: validation shards, the merge and choice, test shards, the merge.
    let sharded = common::scratch("tune-sharded");
    let shard = |i, phase| TuneOptions {
        shard: Shard::new(i, 2).unwrap(),
        phase,
        ..options(&sharded)
    };
    let tune = Tune::new(config);
    for i in [1, 2] {
        let o = tune.run(&shard(i, Some(Phase::Validation)), &()).unwrap();
        assert!(matches!(o, TuneOutcome::ValidationShard(_)));
    }
    assert!(!sharded.join("chosen.json").exists());
    // The test phase cannot start before the choice.
    let e = tune
        .run(&shard(1, Some(Phase::Test)), &())
        .unwrap_err()
        .to_string();
    assert!(e.contains("needs chosen.json"), "{e}");
    let validation_only = TuneOptions {
        phase: Some(Phase::Validation),
        ..options(&sharded)
    };
    let o = tune.run(&validation_only, &()).unwrap();
    assert!(matches!(o, TuneOutcome::Chosen(_)));
    assert_eq!(read(&sharded.join("chosen.json")), chosen);
    // Every validation run came from the shards: none ran again (the seconds are the shards').
    let merged = records(&sharded.join("validation/tree/runs.jsonl"));
    let from_shards: usize = [1, 2]
        .iter()
        .map(|i| {
            records(&sharded.join(format!("shards/{i}-of-2/validation/tree/runs.jsonl"))).len()
        })
        .sum();
    assert_eq!((merged.len(), from_shards), (12, 12));
    for i in [1, 2] {
        // chosen.json exists: a shard without --phase is a test shard.
        let o = tune.run(&shard(i, None), &()).unwrap();
        assert!(matches!(o, TuneOutcome::TestShard(_)));
    }
    let o = tune.run(&options(&sharded), &()).unwrap();
    assert!(matches!(o, TuneOutcome::Done { .. }));
    assert_eq!(read(&sharded.join("test/summary.json")), summary);

    // The test phase alone: refused before chosen.json exists; then, in a folder that kept only
    // a finished tuning's tune.json and chosen.json, the same test protocol, with nothing of
    // validation/ read or written.
    let kept = common::scratch("tune-test-only");
    let alone = TuneOptions {
        phase: Some(Phase::Test),
        ..options(&kept)
    };
    let e = tune.run(&alone, &()).unwrap_err().to_string();
    assert!(e.contains("needs chosen.json"), "{e}");
    assert!(!kept.join("test").exists() && !kept.join("validation").exists());
    for f in ["tune.json", "chosen.json"] {
        std::fs::copy(whole.join(f), kept.join(f)).unwrap();
    }
    let o = tune.run(&alone, &()).unwrap();
    assert!(matches!(o, TuneOutcome::Done { .. }));
    assert_eq!(read(&kept.join("test/summary.json")), summary);
    assert_eq!(read(&kept.join("chosen.json")), chosen);
    assert!(!kept.join("validation").exists());
}

/// The `t` of every finished run of `dir`, by (algorithm, `H_E`, dataset).
fn ts_by_run(dir: &Path) -> BTreeMap<(String, u64, u64), f64> {
    records(&dir.join("runs.jsonl"))
        .iter()
        .map(|r| {
            let key = (
                r["algorithm"].as_str().unwrap().to_string(),
                r["h_e"].as_u64().unwrap(),
                r["dataset"].as_u64().unwrap(),
            );
            (key, r["t"].as_f64().unwrap())
        })
        .collect()
}

#[test]
fn choices_taken_from_another_folder_are_those_its_validation_made() {
    let config = small_tuning();
    let whole = common::scratch("tune-from-whole");
    Tune::new(config.clone())
        .run(&options(&whole), &())
        .unwrap();
    let chosen_text = read(&whole.join("chosen.json"));
    let chosen: Chosen = serde_json::from_str(&chosen_text).unwrap();
    let from = |out: &Path| TuneOptions {
        chosen_from: Some(whole.clone()),
        ..options(out)
    };

    // The same tuning, its choices taken from `whole`: the same choices and test summary,
    // and no validation run.
    let same = common::scratch("tune-from-same");
    let o = Tune::new(config.clone()).run(&from(&same), &()).unwrap();
    assert!(matches!(o, TuneOutcome::Done { .. }));
    assert_eq!(read(&same.join("chosen.json")), chosen_text);
    assert_eq!(
        read(&same.join("test/summary.json")),
        read(&whole.join("test/summary.json"))
    );
    assert!(!same.join("validation").exists());

    // More test datasets and one of the two algorithms: its choice, and test runs that extend
    // the whole tuning's (the same `t` on the datasets both have).
    let mut subset = config.clone();
    subset.base.datasets = 6;
    subset.base.algorithms = vec!["boosted".into()];
    let tune = Tune::new(subset.clone());
    let expected: Chosen = chosen
        .iter()
        .filter(|(a, _)| a.as_str() == "boosted")
        .map(|(a, c)| (a.clone(), c.clone()))
        .collect();
    assert!(!expected["boosted"].chosen.is_empty());
    assert_eq!(tune.chosen_from(&whole).unwrap(), expected);
    let out = common::scratch("tune-from-subset");
    let o = tune.run(&from(&out), &()).unwrap();
    let TuneOutcome::Done { test, .. } = o else {
        panic!("{o:?}")
    };
    assert_eq!(test.finished_runs, 2 * 6);
    assert!(!out.join("validation").exists());
    let mine = ts_by_run(&out.join("test"));
    let theirs = ts_by_run(&whole.join("test"));
    let shared: Vec<_> = theirs
        .iter()
        .filter(|((a, _, _), _)| a.as_str() == "boosted")
        .collect();
    assert_eq!(shared.len(), 2 * 4);
    for (key, t) in shared {
        assert_eq!(mine[key].to_bits(), t.to_bits(), "{key:?}");
    }
    // Rerunning resumes (chosen.json holds the same choices); other choices there are refused.
    tune.run(&from(&out), &()).unwrap();
    let mut other = expected.clone();
    other.get_mut("boosted").unwrap().chosen = serde_json::Map::new();
    std::fs::write(
        out.join("chosen.json"),
        serde_json::to_string(&other).unwrap(),
    )
    .unwrap();
    let e = tune.run(&from(&out), &()).unwrap_err().to_string();
    assert!(e.contains("holds other choices"), "{e}");

    // Refused, by algorithm, before anything runs: another validation size, another seed,
    // another grid, an algorithm the folder did not tune; and a validation shard.
    let refused = |c: TuneConfig, what: &str| {
        let dir = common::scratch("tune-from-refused");
        let e = Tune::new(c).run(&from(&dir), &()).unwrap_err().to_string();
        assert!(e.contains(what), "{what}: {e}");
        assert!(!dir.join("tune.json").exists() && !dir.join("test").exists());
    };
    let mut c = config.clone();
    c.validation_datasets = 2;
    refused(
        c,
        "cannot take the choice of tree: its validation experiment differs (in datasets: 3 vs 2)",
    );
    let mut c = config.clone();
    c.base.seed = 7;
    refused(c, "seed: 0 vs 7");
    let mut c = config.clone();
    c.grid[1] = Sweep::new("rounds", vec![json!(1), json!(6)]);
    refused(c, "cannot take the choice of boosted: its grid there is");
    let mut c = config.clone();
    c.base.algorithms.push("rcal".into());
    refused(
        c,
        "cannot take the choice of rcal: that folder did not tune it",
    );
    let dir = common::scratch("tune-from-shard");
    let shard = TuneOptions {
        shard: Shard::new(1, 2).unwrap(),
        phase: Some(Phase::Validation),
        ..from(&dir)
    };
    let e = Tune::new(config).run(&shard, &()).unwrap_err().to_string();
    assert!(e.contains("no validation shard to run"), "{e}");
}

#[test]
fn a_grid_key_of_no_algorithm_is_refused_by_name() {
    let out = common::scratch("tune-cli-refused");
    let folder = out.join("t");
    let run = common::rcal_in(
        &out,
        &[
            "tune",
            "highway",
            "--grid",
            "max_depth=2,3",
            "--grid",
            "max_dpeth=2,3",
            "--out",
            folder.to_str().unwrap(),
        ],
    );
    let err = run.clean_failure();
    assert!(
        err.contains("`max_dpeth` is not a parameter of any selected algorithm"),
        "{err}"
    );
    assert!(!folder.exists(), "refused before anything is written");
    // A key of some algorithms only: those get it, the others are not tuned.
    let run = common::rcal_in(
        &out,
        &[
            "tune",
            "highway",
            "--algorithms",
            "rcal,scirl",
            "--grid",
            "lambda=0.1,1",
            "--dry-run",
        ],
    );
    assert_eq!(run.code, Some(0), "{}", run.err);
    assert!(
        run.out
            .contains("rcal: lambda=0.1,1: 2 points, 120 validation runs"),
        "{}",
        run.out
    );
    assert!(run.out.contains("scirl: no grid key applies"));
    assert!(run.out.contains("test: 60 runs"), "{}", run.out);
}

#[test]
fn the_command_tunes_resumes_and_prints_the_test_table() {
    let dir = common::scratch("tune-cli-run");
    let args = [
        "tune",
        "highway",
        "--he",
        "5",
        "--datasets",
        "2",
        "--validation-datasets",
        "2",
        "--algorithms",
        "tree,re",
        "--grid",
        "max_depth=2,null",
        "--out",
        "t",
    ];
    let run = common::rcal_in(&dir, &args);
    assert_eq!(run.code, Some(0), "{}", run.err);
    assert!(run.err.contains("not tuned: re"), "{}", run.err);
    assert!(run.err.contains("chosen: tree max_depth="), "{}", run.err);
    // The test table on stdout: one row per H_E, one column per algorithm.
    assert!(run.out.contains("H_E  tree"), "{}", run.out);
    let chosen: Value = serde_json::from_str(&read(&dir.join("t/chosen.json"))).unwrap();
    assert_eq!(chosen["re"], json!({"chosen": {}, "grid": []}));
    assert_eq!(chosen["tree"]["grid"].as_array().unwrap().len(), 2);
    // A rerun resumes: nothing runs again.
    let again = common::rcal_in(&dir, &args);
    assert_eq!(again.code, Some(0), "{}", again.err);
    assert!(again.err.contains("4 already in"), "{}", again.err);
    assert!(again.err.contains("0 to run"), "{}", again.err);
    assert_eq!(again.out, run.out);
    // The tree alone on 3 datasets, with the choices of `t`: the dry run names the choice, the
    // run validates nothing and tests 3 datasets.
    let from = [
        "tune",
        "highway",
        "--he",
        "5",
        "--datasets",
        "3",
        "--validation-datasets",
        "2",
        "--algorithms",
        "tree",
        "--grid",
        "max_depth=2,null",
        "--chosen-from",
        "t",
        "--out",
        "u",
    ];
    let dry = common::rcal_in(&dir, &[&from[..], &["--dry-run"]].concat());
    assert_eq!(dry.code, Some(0), "{}", dry.err);
    let label = match &chosen["tree"]["chosen"]["max_depth"] {
        Value::Null => "tree max_depth=null: chosen in t".to_string(),
        v => format!("tree max_depth={v}: chosen in t"),
    };
    assert!(dry.out.contains(&label), "{label}: {}", dry.out);
    assert!(dry.out.contains("validation: 0 runs"), "{}", dry.out);
    let run = common::rcal_in(&dir, &from);
    assert_eq!(run.code, Some(0), "{}", run.err);
    assert!(!dir.join("u/validation").exists());
    assert_eq!(records(&dir.join("u/test/runs.jsonl")).len(), 3);
    assert_eq!(
        serde_json::from_str::<Value>(&read(&dir.join("u/chosen.json"))).unwrap()["tree"],
        chosen["tree"]
    );
}
