//! The experiment machinery end to end on hand-built MDPs with small test apprentices:
//! hand-derived criterion values, thread-count independence, resume after a kill, shards,
//! refusals.

mod common;
use common::records;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use approx::{abs_diff_eq, assert_abs_diff_eq};
use rand::{Rng, RngCore};
use rcal::Result;
use rcal::algorithms::{Apprentice, FittedModel, TabularScorer, Task};
use rcal::data::Demonstrations;
use rcal::experiments::{
    Experiment, ExperimentConfig, ExperimentKind, PlanInfo, Preset, RunKey, RunObserver,
    RunOptions, RunRecord, Shard, Sweep, summarize,
};
use rcal::mdp::{Duplicates, SparseMdp, SparseMdpBuilder};
use serde::Deserialize;
use serde_json::{Map, Value, json};

/// Two states, two actions, gamma 0.5; action 0 stays, action 1 switches; reward 1 in state 0.
/// Expert: stay in 0, switch in 1. `V_E = (2, 1)`, mean 1.5; the policy "action 0 everywhere"
/// has `V = (2, 0)`, mean 1, so `T = (1.5 - 1) / 1.5 = 1/3`.
fn two_states() -> SparseMdp {
    let mut b = SparseMdpBuilder::new(2, 2, 0.5, Duplicates::Reject).unwrap();
    b.push(1.0, &[(0, 1.0)]).unwrap();
    b.push(1.0, &[(1, 1.0)]).unwrap();
    b.push(0.0, &[(1, 1.0)]).unwrap();
    b.push(0.0, &[(0, 1.0)]).unwrap();
    b.finish(None).unwrap()
}

/// A ring of `n` states, reward 1 in state 0; action 0 stays, 1 steps forward (by 1 w.p. 0.7,
/// by 2 w.p. 0.3), 2 steps back. Many different datasets and criterion values.
fn ring(n: usize) -> SparseMdp {
    let mut b = SparseMdpBuilder::new(n, 3, 0.9, Duplicates::Reject).unwrap();
    for s in 0..n {
        let r = if s == 0 { 1.0 } else { 0.0 };
        b.push(r, &[(s, 1.0)]).unwrap();
        b.push(r, &[((s + 1) % n, 0.7), ((s + 2) % n, 0.3)])
            .unwrap();
        b.push(r, &[((s + n - 1) % n, 1.0)]).unwrap();
    }
    b.finish(None).unwrap()
}

fn ring_environment(index: usize, _seed: u64) -> Result<SparseMdp> {
    Ok(ring(5 + index))
}

/// Learns, for each state seen in `D_E`, its most frequent expert action (ties low); `default`
/// elsewhere. With `flip > 0`, each state's action is replaced by a uniform one with probability
/// `flip`, drawn from the run's stream.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct TableParams {
    default_action: usize,
    flip: f64,
}

impl Default for TableParams {
    fn default() -> Self {
        TableParams {
            default_action: 0,
            flip: 0.0,
        }
    }
}

#[derive(Debug)]
struct Table {
    name: String,
    params: TableParams,
    with_flip: bool,
}

impl Apprentice for Table {
    fn name(&self) -> &str {
        &self.name
    }
    fn parameters(&self) -> Value {
        if self.with_flip {
            json!({"default_action": self.params.default_action, "flip": self.params.flip})
        } else {
            json!({"default_action": self.params.default_action})
        }
    }
    fn fit(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        rng: &mut dyn RngCore,
    ) -> Result<FittedModel> {
        let (ns, na) = (task.num_states(), task.num_actions());
        let mut counts = vec![0usize; ns * na];
        for t in demos.expert() {
            counts[t.state * na + t.action] += 1;
        }
        let mut q = vec![0.0; ns * na];
        for s in 0..ns {
            let row = &counts[s * na..(s + 1) * na];
            let best = (0..na).fold(0, |b, a| if row[a] > row[b] { a } else { b });
            let mut a = if row[best] > 0 {
                best
            } else {
                self.params.default_action
            };
            if self.params.flip > 0.0 && rng.random::<f64>() < self.params.flip {
                a = rng.random_range(0..na);
            }
            q[s * na + a] = 1.0;
        }
        Ok(FittedModel::new(
            self.name.clone(),
            self.parameters(),
            task,
            Box::new(TabularScorer { num_actions: na, q }),
        ))
    }
}

/// An algorithm that always fails, and one that panics.
#[derive(Debug)]
struct Broken {
    panic: bool,
}

impl Apprentice for Broken {
    fn name(&self) -> &str {
        if self.panic { "panics" } else { "fails" }
    }
    fn parameters(&self) -> Value {
        json!({})
    }
    fn fit(
        &self,
        _: &Task<'_>,
        demos: &Demonstrations,
        _: &mut dyn RngCore,
    ) -> Result<FittedModel> {
        if self.panic {
            panic!("index out of bounds in a test");
        }
        Err(rcal::Error::Other(format!(
            "cannot fit {} transitions",
            demos.num_dynamics()
        )))
    }
}

fn build(name: &str, overrides: &Map<String, Value>) -> Result<Box<dyn Apprentice>> {
    let params = || -> Result<TableParams> {
        serde_json::from_value(Value::Object(overrides.clone())).map_err(|source| {
            rcal::Error::Json {
                context: format!("parameters of `{name}`"),
                source,
            }
        })
    };
    match name {
        "table" => Ok(Box::new(Table {
            name: name.into(),
            params: params()?,
            with_flip: false,
        })),
        // Like boosted classification's lambda: `flip` is a parameter, fixed at 0.
        "table2" => {
            let p = params()?;
            if p.flip != 0.0 {
                return Err(rcal::Error::Other("table2 never flips".into()));
            }
            Ok(Box::new(Table {
                name: name.into(),
                params: p,
                with_flip: true,
            }))
        }
        "noisy" => Ok(Box::new(Table {
            name: name.into(),
            params: params()?,
            with_flip: true,
        })),
        "fails" => Ok(Box::new(Broken { panic: false })),
        "panics" => Ok(Box::new(Broken { panic: true })),
        _ => Err(rcal::Error::Other(format!(
            "unknown algorithm `{name}` (known: table, table2, noisy, fails, panics)"
        ))),
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rcal-exp-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn options(out: &Path, threads: usize) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        threads: Some(threads),
        shard: Shard::ALL,
    }
}

/// The garnet-kind configuration used by most tests: 3 ring MDPs, 2 horizons, 4 datasets,
/// three algorithms and a sweep of `flip` (noisy only).
fn ring_config() -> ExperimentConfig {
    let mut c = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Quick);
    c.garnets = 3;
    c.datasets = 4;
    c.horizons = vec![2, 6];
    c.algorithms = vec!["table".into(), "table2".into(), "noisy".into()];
    c.sweeps = vec![Sweep::new("flip", vec![json!(0.0), json!(0.5)])];
    c.random_trajectories = 3;
    c.random_length = 4;
    c.seed = 11;
    c
}

fn experiment(config: &ExperimentConfig) -> Experiment<'static> {
    Experiment::new(config.clone())
        .with_environment(ring_environment)
        .with_builder(build)
}

/// The runs of a folder as JSON values without `seconds`, sorted.
fn runs_without_time(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
    let mut lines: Vec<String> = text
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("seconds");
            v.to_string()
        })
        .collect();
    lines.sort();
    lines
}

#[derive(Default)]
struct Counting {
    info: Mutex<Option<PlanInfo>>,
    started: Mutex<usize>,
    finished: Mutex<usize>,
}

impl RunObserver for Counting {
    fn experiment_started(&self, info: &PlanInfo) {
        *self.info.lock().unwrap() = Some(info.clone());
    }
    fn run_started(&self, _: &rcal::experiments::RunKey) {
        *self.started.lock().unwrap() += 1;
    }
    fn run_finished(&self, _: &RunRecord) {
        *self.finished.lock().unwrap() += 1;
    }
}

#[test]
fn criterion_and_summary_match_the_hand_derivation() {
    let mut c = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    c.algorithms = vec!["table".into()];
    c.horizons = vec![1, 3];
    c.datasets = 40;
    c.expert_trajectories = 1;
    let dir = temp_dir("hand");
    let summary = Experiment::new(c.clone())
        .with_environment(|_: usize, _: u64| Ok(two_states()))
        .with_builder(build)
        .run(&options(&dir, 2), &())
        .unwrap();
    // One expert trajectory from a uniform start. Starting in 0 the expert stays there, state 1
    // is never seen and gets action 0: T = 1/3. Starting in 1 the expert switches: state 1 is
    // seen with its expert action, state 0 either seen (stay) or defaulting to action 0, which
    // is its expert action: T = 0.
    let recs = records(&dir);
    assert_eq!(recs.len(), 80);
    for h in [1, 3] {
        let ts: Vec<f64> = recs
            .iter()
            .filter(|r| r.h_e == h)
            .map(|r| r.t.unwrap())
            .collect();
        assert_eq!(ts.len(), 40);
        let near = |x: f64| {
            ts.iter()
                .filter(|&&t| abs_diff_eq!(t, x, epsilon = 1e-9))
                .count()
        };
        let (bad, good) = (near(1.0 / 3.0), near(0.0));
        assert_eq!(bad + good, 40, "every T is 0 or 1/3: {ts:?}");
        assert!(bad > 5 && good > 5, "uniform starts give both outcomes");
        // Mean p/3 and population std sqrt(p (1 - p)) / 3 with p the share of 1/3.
        let p = bad as f64 / 40.0;
        let row = summary.results.iter().find(|r| r.h_e == h).unwrap();
        assert_eq!((row.runs, row.failed), (40, 0));
        assert_abs_diff_eq!(row.mean_t.unwrap(), p / 3.0, epsilon = 1e-9);
        assert_abs_diff_eq!(
            row.std_t.unwrap(),
            (p * (1.0 - p)).sqrt() / 3.0,
            epsilon = 1e-9
        );
    }
    assert_eq!((summary.expected_runs, summary.finished_runs), (80, 80));
    assert!(summary.table().contains("+-"));
    for f in ["summary.json", "config.json", "table.txt"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    // The plots are drawn with the `plot` feature only.
    for f in [
        "mean_t.svg",
        "mean_t.png",
        "std_vs_mean.svg",
        "std_vs_mean.png",
    ] {
        assert_eq!(dir.join(f).is_file(), cfg!(feature = "plot"), "{f}");
    }
    if cfg!(feature = "plot") {
        // The PNG is a real PNG, the SVG has the legend text.
        let png = std::fs::read(dir.join("mean_t.png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let svg = std::fs::read_to_string(dir.join("mean_t.svg")).unwrap();
        assert!(svg.contains("table"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn threads_do_not_change_the_numbers_and_data_is_shared() {
    let c = ring_config();
    let one = temp_dir("threads1");
    let two = temp_dir("threads2");
    let counting = Counting::default();
    let s1 = experiment(&c).run(&options(&one, 1), &counting).unwrap();
    let s2 = experiment(&c).run(&options(&two, 2), &()).unwrap();
    // 3 MDPs x 2 H_E x 4 datasets x (table, table2, noisy x 2 flips) = 96 runs.
    assert_eq!(s1.expected_runs, 96);
    assert_eq!(*counting.started.lock().unwrap(), 96);
    assert_eq!(*counting.finished.lock().unwrap(), 96);
    let info = counting.info.lock().unwrap().clone().unwrap();
    assert_eq!(
        (info.to_run, info.already_done, info.mdps, info.threads),
        (96, 0, 3, 1)
    );
    assert_eq!(info.applies.len(), 1);
    assert_eq!(info.applies[0].algorithms, vec!["noisy".to_string()]);
    assert_eq!(info.applies[0].fixed, vec!["table2".to_string()]);
    assert_eq!(runs_without_time(&one), runs_without_time(&two));
    assert_eq!(s1, s2);
    assert_eq!(
        std::fs::read(one.join("summary.json")).unwrap(),
        std::fs::read(two.join("summary.json")).unwrap()
    );
    // Every algorithm and swept value saw the same data: table, table2 and noisy with flip 0
    // agree at every coordinate; flip 0.5 differs somewhere (it draws from its stream).
    let recs = records(&one);
    let t_of = |alg: &str, flip: Option<f64>, r: &RunRecord| {
        recs.iter()
            .find(|x| {
                x.algorithm == alg
                    && x.garnet == r.garnet
                    && x.h_e == r.h_e
                    && x.dataset == r.dataset
                    && x.sweep.get("flip").and_then(Value::as_f64) == flip
            })
            .unwrap()
            .t
            .unwrap()
    };
    let mut differs = 0;
    let mut distinct = std::collections::BTreeSet::new();
    for r in recs.iter().filter(|r| r.algorithm == "table") {
        let t = r.t.unwrap();
        distinct.insert(t.to_bits());
        assert_eq!(t, t_of("table2", None, r));
        assert_eq!(t, t_of("noisy", Some(0.0), r));
        if t != t_of("noisy", Some(0.5), r) {
            differs += 1;
        }
        assert!(r.garnet.is_some());
    }
    assert!(differs > 0);
    assert!(
        distinct.len() > 3,
        "the datasets differ: {} distinct T",
        distinct.len()
    );
    // The swept value reaches the algorithm's parameters.
    assert!(
        recs.iter()
            .any(|r| r.algorithm == "noisy" && r.parameters["flip"] == json!(0.5))
    );
    std::fs::remove_dir_all(&one).unwrap();
    std::fs::remove_dir_all(&two).unwrap();
}

#[test]
fn a_killed_experiment_resumes_where_it_stopped() {
    let c = ring_config();
    let full = temp_dir("full");
    let killed = temp_dir("killed");
    experiment(&c).run(&options(&full, 2), &()).unwrap();
    // Simulate a kill: keep the config and 40 runs and a half line.
    std::fs::create_dir_all(&killed).unwrap();
    std::fs::copy(full.join("config.json"), killed.join("config.json")).unwrap();
    let text = std::fs::read_to_string(full.join("runs.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut cut: String = lines[..40].iter().map(|l| format!("{l}\n")).collect();
    cut.push_str(&lines[40][..lines[40].len() / 2]);
    std::fs::write(killed.join("runs.jsonl"), cut).unwrap();
    let counting = Counting::default();
    let s = experiment(&c).run(&options(&killed, 2), &counting).unwrap();
    let info = counting.info.lock().unwrap().clone().unwrap();
    assert_eq!((info.already_done, info.to_run), (40, 56));
    assert_eq!(runs_without_time(&full), runs_without_time(&killed));
    assert_eq!(s.finished_runs, 96);
    assert_eq!(
        std::fs::read(full.join("summary.json")).unwrap(),
        std::fs::read(killed.join("summary.json")).unwrap()
    );
    // A third run finds nothing to do.
    let counting = Counting::default();
    experiment(&c).run(&options(&killed, 2), &counting).unwrap();
    assert_eq!(counting.info.lock().unwrap().as_ref().unwrap().to_run, 0);
    assert_eq!(records(&killed).len(), 96);
    std::fs::remove_dir_all(&full).unwrap();
    std::fs::remove_dir_all(&killed).unwrap();
}

#[test]
fn shards_merge_into_the_unsharded_summary() {
    let c = ring_config();
    let all = temp_dir("all");
    let a = temp_dir("shard1");
    let b = temp_dir("shard2");
    let merged = temp_dir("merged");
    experiment(&c).run(&options(&all, 2), &()).unwrap();
    for (dir, i) in [(&a, 1), (&b, 2)] {
        let o = RunOptions {
            shard: Shard::new(i, 2).unwrap(),
            ..options(dir, 1)
        };
        let s = experiment(&c).run(&o, &()).unwrap();
        assert!(
            s.finished_runs > 20 && s.finished_runs < 76,
            "{}",
            s.finished_runs
        );
    }
    let (ra, rb) = (runs_without_time(&a), runs_without_time(&b));
    assert_eq!(ra.len() + rb.len(), 96);
    let mut union = [ra, rb].concat();
    union.sort();
    assert_eq!(union, runs_without_time(&all));
    // One shard alone: the missing runs are exactly the other shard's, and say so.
    let partial = temp_dir("partial");
    let s = summarize(std::slice::from_ref(&a), &partial).unwrap();
    let mut missing: Vec<String> = s.missing.iter().map(|k| k.to_string()).collect();
    let mut of_b: Vec<String> = records(&b)
        .into_iter()
        .map(|r| {
            RunKey {
                garnet: r.garnet,
                h_e: r.h_e,
                dataset: r.dataset,
                algorithm: r.algorithm,
                sweep: r.sweep,
            }
            .to_string()
        })
        .collect();
    missing.sort();
    of_b.sort();
    assert_eq!(missing, of_b);
    assert!(
        s.missing
            .iter()
            .all(|k| k.shard(2).unwrap() == Shard::new(2, 2).unwrap())
    );
    let s = summarize(&[a.clone(), b.clone()], &merged).unwrap();
    assert_eq!(s.finished_runs, 96);
    assert!(s.missing.is_empty());
    assert_eq!(
        std::fs::read(all.join("summary.json")).unwrap(),
        std::fs::read(merged.join("summary.json")).unwrap()
    );
    for f in ["mean_t.png", "sweep.svg"] {
        assert_eq!(merged.join(f).is_file(), cfg!(feature = "plot"), "{f}");
    }
    // A folder of another configuration is refused, naming what differs.
    let other = temp_dir("other");
    let mut c2 = c.clone();
    c2.seed = 12;
    experiment(&c2).run(&options(&other, 1), &()).unwrap();
    let e = summarize(&[a.clone(), other.clone()], &merged)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("another configuration") && e.contains("seed: 12 vs 11"),
        "{e}"
    );
    // So is running another configuration into an existing folder.
    let e = experiment(&c2)
        .run(&options(&a, 1), &())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("another configuration") && e.contains("--out"),
        "{e}"
    );
    for d in [all, a, b, merged, other, partial] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn unknown_names_and_keys_are_refused_clearly() {
    let mut c = ring_config();
    c.algorithms.push("nope".into());
    let e = experiment(&c).plan().unwrap_err().to_string();
    assert!(e.contains("unknown algorithm `nope`"), "{e}");
    let mut c = ring_config();
    c.sweeps = vec!["flipp=0,1".parse().unwrap()];
    let e = experiment(&c).plan().unwrap_err().to_string();
    assert_eq!(
        e,
        "`flipp` is not a parameter of any selected algorithm (their parameters: \
         table: default_action; table2: default_action, flip; noisy: default_action, flip)"
    );
    let mut c = ring_config();
    c.sweeps.clear();
    c.overrides.insert("flip".into(), json!("much"));
    let e = experiment(&c).plan().unwrap_err().to_string();
    assert!(e.contains("refuses flip = \"much\": parameters of"), "{e}");
    // A value refused by every algorithm that has the parameter is an error naming the refusal.
    let mut c = ring_config();
    c.sweeps = vec![Sweep::new("flip", vec![json!(0.0), json!(2.0)])];
    c.algorithms = vec!["table".into(), "table2".into()];
    let e = experiment(&c).plan().unwrap_err().to_string();
    assert!(
        e.contains("`flip` cannot be changed") && e.contains("table2 never flips"),
        "{e}"
    );
    // Some values refused, others accepted: a bad value, not a fixed parameter.
    let mut c = ring_config();
    c.sweeps = vec![Sweep::new("default_action", vec![json!(1), json!("x")])];
    let e = experiment(&c).plan().unwrap_err().to_string();
    assert!(
        e.contains("algorithm `table` refuses default_action = \"x\""),
        "{e}"
    );
    let e = "garnets".parse::<ExperimentKind>().unwrap_err().to_string();
    assert!(
        e.contains("unknown experiment `garnets` (known: highway"),
        "{e}"
    );
    // An override that applies to all three reaches all three.
    let mut c = ring_config();
    c.overrides.insert("default_action".into(), json!(2));
    let plan = experiment(&c).plan().unwrap();
    assert_eq!(plan.applies[0].algorithms.len(), 3);
}

#[test]
fn failing_algorithms_are_recorded_not_fatal() {
    let mut c = ring_config();
    c.algorithms = vec!["table".into(), "fails".into(), "panics".into()];
    c.sweeps.clear();
    c.garnets = 1;
    c.datasets = 2;
    let dir = temp_dir("fails");
    let s = experiment(&c).run(&options(&dir, 2), &()).unwrap();
    assert_eq!(s.failed_runs, 8);
    let recs = records(&dir);
    let fails = recs.iter().find(|r| r.algorithm == "fails").unwrap();
    assert_eq!(fails.t, None);
    // D_P = 1 expert trajectory of H_E steps + 3 random ones of 4.
    let n = fails.h_e + 12;
    assert_eq!(
        fails.error.as_deref(),
        Some(format!("cannot fit {n} transitions").as_str())
    );
    let p = recs.iter().find(|r| r.algorithm == "panics").unwrap();
    assert!(
        p.error
            .as_deref()
            .unwrap()
            .contains("panicked: index out of bounds")
    );
    assert!(s.table().contains("failed*"));
    let row = s.results.iter().find(|r| r.algorithm == "table").unwrap();
    assert_eq!((row.runs, row.failed), (2, 0));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_mdp_that_cannot_be_built_stops_the_experiment_with_its_name() {
    let mut c = ring_config();
    c.sweeps.clear();
    let dir = temp_dir("nomdp");
    let e = Experiment::new(c)
        .with_environment(|i: usize, _: u64| {
            if i == 1 {
                Err(rcal::Error::Other("no such MDP".into()))
            } else {
                Ok(ring(5))
            }
        })
        .with_builder(build)
        .run(&options(&dir, 1), &())
        .unwrap_err()
        .to_string();
    assert_eq!(e, "garnet 1: no such MDP");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn random_experiments_add_to_the_same_expert_data() {
    use rcal::experiments::dataset;
    use rcal::policy::DeterministicPolicy;
    let mdp = ring(7);
    let expert = DeterministicPolicy::new(vec![0, 2, 2, 2, 1, 1, 1], 3).unwrap();
    let plain = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
    let random = ExperimentConfig::preset(ExperimentKind::HighwayRandom, Preset::Quick);
    let a = dataset(&plain, &mdp, &expert, 0, 10, 3).unwrap();
    let b = dataset(&random, &mdp, &expert, 0, 10, 3).unwrap();
    assert_eq!(a.expert(), b.expert());
    assert_eq!(a.expert().len(), 5 * 10);
    assert!(a.extra().is_empty());
    assert_eq!(b.extra().len(), 100 * 10);
    assert_eq!(b.extra()[0].trajectory, 5);
    assert!(
        a.expert()
            .iter()
            .all(|t| t.action == expert.action(t.state))
    );
    // Other coordinates, other data.
    assert_ne!(
        a.expert(),
        dataset(&plain, &mdp, &expert, 0, 10, 4).unwrap().expert()
    );
    assert_ne!(
        a.expert(),
        dataset(&plain, &mdp, &expert, 1, 10, 3).unwrap().expert()
    );
}

#[test]
fn runs_on_the_paper_environments_can_be_redone_alone() {
    use rcal::env::{Garnet, GarnetParams, Highway};
    use rcal::evaluation::Evaluator;
    use rcal::experiments::{StandardEnvironment, dataset};
    use rcal::policy::DeterministicPolicy;
    // Two small Garnets (a fixed 3 x 4 grid, 3 actions) and the Highway.
    let mut g = ExperimentConfig::preset(ExperimentKind::Garnet, Preset::Quick);
    g.garnets = 2;
    g.datasets = 3;
    g.horizons = vec![7];
    g.algorithms = vec!["table".into()];
    g.garnet = GarnetParams::default().dims(2).sizes(vec![3, 4]).actions(3);
    g.seed = 5;
    let mut h = ExperimentConfig::preset(ExperimentKind::HighwayRandom, Preset::Quick);
    h.datasets = 2;
    h.horizons = vec![10];
    h.algorithms = vec!["table".into()];
    for config in [g, h] {
        let dir = temp_dir(&format!("redo-{}", config.experiment));
        Experiment::new(config.clone())
            .with_builder(build)
            .run(&options(&dir, 2), &())
            .unwrap();
        let recs = records(&dir);
        assert_eq!(recs.len(), config.num_mdps() * config.datasets);
        for r in &recs {
            let mdp = match r.garnet {
                Some(i) => {
                    let params = GarnetParams {
                        gamma: config.gamma,
                        ..config.garnet.clone()
                    };
                    let seed = StandardEnvironment::garnet_seed(config.seed, i);
                    Garnet::new(&params, seed).unwrap().into_sparse()
                }
                None => Highway::new(0.99).unwrap().sparse(),
            };
            assert_eq!(mdp.num_states(), if r.garnet.is_some() { 12 } else { 729 });
            let ev = Evaluator::new(&mdp).unwrap();
            let expert =
                DeterministicPolicy::new(ev.expert().policy.clone(), mdp.num_actions()).unwrap();
            let demos = dataset(
                &config,
                &mdp,
                &expert,
                r.garnet.unwrap_or(0),
                r.h_e,
                r.dataset,
            )
            .unwrap();
            let model = build("table", &Map::new())
                .unwrap()
                .fit(&Task::new(&mdp), &demos, &mut rcal::rng::seeded(0))
                .unwrap();
            let policy = model.policy(&Task::new(&mdp)).unwrap();
            let t = ev.criterion(policy.actions()).unwrap();
            assert_eq!(r.t, Some(t), "{r:?}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
