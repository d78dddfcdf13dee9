//! Rounds sweeps scored as prefixes of one fit (protocol.md, "Sweeps"): every record of a
//! `rounds` sweep run through `Experiment` equals, bit for bit, fitting the `k`-round booster on
//! its own by hand, with the fit stream rebuilt from the documented coordinates (keyed without
//! the rounds value); for the built-in trees and for a user learner that draws from the stream;
//! after a resume that finds some prefixes done; and in two shards merged. The prefix models
//! themselves score as the separate fits, bit for bit, also when the booster stops early.

mod common;
use common::records;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rand::{Rng, RngCore};
use rcal::algorithms::{Apprentice, FittedModel, Task};
use rcal::boosting::History;
use rcal::data::Demonstrations;
use rcal::evaluation::Evaluator;
use rcal::experiments::{
    Environment, Experiment, ExperimentConfig, ExperimentKind, PlanInfo, Preset, RunObserver,
    RunOptions, RunRecord, Shard, StandardEnvironment, Sweep, dataset, summarize,
};
use rcal::learners::{
    ClassificationTree, ClassificationTreeModel, LearnerError, Rows, WeakLearner,
};
use rcal::mdp::{Duplicates, SparseMdp, SparseMdpBuilder};
use rcal::policy::DeterministicPolicy;
use rcal::registry::Registry;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

const SEED: u64 = 11;
const ROUNDS: [u64; 4] = [1, 2, 5, 20];

/// Fits of [`Jittered`], by its `counter` option (one slot per test, tests run in parallel).
static FITS: [AtomicUsize; 4] = [const { AtomicUsize::new(0) }; 4];

/// A randomised weak learner: the classification tree (`min_samples_split = 2`) on the rows
/// with each weight scaled by a uniform factor in `[1 - spread, 1 + spread]` drawn from the
/// run's stream. Counts its fits in `FITS[counter]`. With `fail_below > 0`, fails when a
/// uniform draw is below it (so a fit fails in some round, the earlier prefixes do not).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct Jittered {
    spread: f64,
    counter: usize,
    fail_below: f64,
}

impl Default for Jittered {
    fn default() -> Self {
        Jittered {
            spread: 0.9,
            counter: 0,
            fail_below: 0.0,
        }
    }
}

impl WeakLearner for Jittered {
    type Model = ClassificationTreeModel;

    fn is_classifier(&self) -> bool {
        true
    }

    fn fit(&self, rows: &Rows<'_>, rng: &mut dyn RngCore) -> Result<Self::Model, LearnerError> {
        FITS[self.counter].fetch_add(1, Ordering::SeqCst);
        if self.fail_below > 0.0 && rng.random::<f64>() < self.fail_below {
            return Err(LearnerError::Empty);
        }
        let weights: Vec<f64> = rows
            .weights
            .iter()
            .map(|w| w * rng.random_range(1.0 - self.spread..=1.0 + self.spread))
            .collect();
        let rows = Rows {
            weights: &weights,
            ..*rows
        };
        ClassificationTree::default()
            .with_min_samples_split(2)
            .fit(&rows, rng)
    }
}

fn registry() -> Registry {
    let mut r = Registry::builtin();
    r.learner::<Jittered>("jittered");
    r
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("rounds-prefix-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn options(out: &Path) -> RunOptions {
    RunOptions {
        threads: Some(2),
        ..RunOptions::new(out)
    }
}

/// FNV-1a, 64 bits (the coordinates of the fit stream, module docs of `experiments`).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// highway-random, one `H_E`, two datasets, RCAL and boosted classification swept over
/// [`ROUNDS`], with `overrides`.
fn highway_sweep(overrides: Value) -> ExperimentConfig {
    let mut c = ExperimentConfig::preset(ExperimentKind::HighwayRandom, Preset::Quick);
    c.algorithms = vec!["rcal".into(), "boosted".into()];
    c.horizons = vec![20];
    c.datasets = 2;
    c.seed = SEED;
    c.overrides = overrides.as_object().unwrap().clone();
    c.sweeps = vec![Sweep::new(
        "rounds",
        ROUNDS.iter().map(|&r| json!(r)).collect(),
    )];
    c
}

/// The records by identity, without their time, `T` as bits.
fn by_identity(records: &[RunRecord]) -> BTreeMap<String, (Option<u64>, Value)> {
    records
        .iter()
        .map(|r| (r.identity(), (r.t.map(f64::to_bits), r.parameters.clone())))
        .collect()
}

/// The Highway of `config`, as the experiment builds it.
fn highway(config: &ExperimentConfig) -> SparseMdp {
    StandardEnvironment::of(config).mdp(0, config.seed).unwrap()
}

/// Every record's `T` against the `k`-round booster fitted on its own: `registry.build(algorithm,
/// overrides + sweep)`, the run's data, the stream `[4, experiment, 0, H_E, k, fnv(algorithm),
/// fnv(sweep without rounds)]`. Returns the number of records whose `T` with the stream keyed
/// with the rounds
/// value as well (the key before prefixes) differing from it: whether the key matters.
fn check_against_separate_fits(
    config: &ExperimentConfig,
    code: u64,
    mdp: &SparseMdp,
    registry: &Registry,
    records: &[RunRecord],
) -> usize {
    let task = Task::new(mdp);
    let evaluator = Evaluator::new(mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let mut differs_with_old_key = 0;
    for r in records {
        assert_eq!(r.error, None, "{r:?}");
        let demos = dataset(config, mdp, &expert, 0, r.h_e, r.dataset).unwrap();
        let mut overrides = config.overrides.clone();
        overrides.extend(r.sweep.clone());
        let apprentice = registry.build(&r.algorithm, &overrides).unwrap();
        assert_eq!(apprentice.parameters(), r.parameters);
        let stream = |sweep: &Map<String, Value>| {
            rcal::rng::stream(
                config.seed,
                &[
                    4,
                    code,
                    0,
                    r.h_e as u64,
                    r.dataset as u64,
                    fnv1a(r.algorithm.as_bytes()),
                    fnv1a(serde_json::to_string(sweep).unwrap().as_bytes()),
                ],
            )
        };
        let t_with = |rng: &mut dyn RngCore| {
            let model = apprentice.fit(&task, &demos, rng).unwrap();
            evaluator
                .criterion(model.policy(&task).unwrap().actions())
                .unwrap()
        };
        let mut without_rounds = r.sweep.clone();
        without_rounds.remove("rounds");
        let t = t_with(&mut stream(&without_rounds));
        assert_eq!(
            r.t.map(f64::to_bits),
            Some(t.to_bits()),
            "{} {:?} dataset {}",
            r.algorithm,
            r.sweep,
            r.dataset
        );
        if t_with(&mut stream(&r.sweep)) != t {
            differs_with_old_key += 1;
        }
    }
    differs_with_old_key
}

/// The weak-learner fits (in `FITS[counter]`) of `algorithm` fitted on its own at `rounds`,
/// on dataset `k` of `config` (the first H_E), from the run's stream.
fn weak_fits(
    config: &ExperimentConfig,
    registry: &Registry,
    counter: usize,
    (algorithm, k, rounds): (&str, usize, u64),
) -> usize {
    let mdp = highway(config);
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let h_e = config.horizons[0];
    let demos = dataset(config, &mdp, &expert, 0, h_e, k).unwrap();
    let mut overrides = config.overrides.clone();
    overrides.insert("rounds".into(), json!(rounds));
    let apprentice = registry.build(algorithm, &overrides).unwrap();
    let mut rng = rcal::rng::stream(
        config.seed,
        &[
            4,
            1,
            0,
            h_e as u64,
            k as u64,
            fnv1a(algorithm.as_bytes()),
            fnv1a(b"{}"),
        ],
    );
    let before = FITS[counter].load(Ordering::SeqCst);
    apprentice.fit(&Task::new(&mdp), &demos, &mut rng).unwrap();
    FITS[counter].load(Ordering::SeqCst) - before
}

#[test]
fn the_prefix_scored_sweep_equals_separate_fits_with_the_built_in_tree() {
    let config = highway_sweep(json!({}));
    let experiment = Experiment::new(config.clone());
    let plan = experiment.plan().unwrap();
    // 1 H_E x 2 datasets x 2 algorithms x 4 rounds; one fit per algorithm and dataset.
    assert_eq!((plan.total_runs(), plan.total_fits()), (16, 4));
    assert_eq!(
        plan.prefix_sweeps(),
        vec![("rounds".to_string(), vec!["rcal".into(), "boosted".into()])]
    );
    let dir = scratch("builtin");
    let summary = experiment.run(&options(&dir), &()).unwrap();
    assert_eq!((summary.finished_runs, summary.failed_runs), (16, 0));
    let recs = records(&dir);
    assert_eq!(recs.len(), 16);
    let differs =
        check_against_separate_fits(&config, 1, &highway(&config), &Registry::builtin(), &recs);
    // The tree draws nothing: the stream's key does not matter to it.
    assert_eq!(differs, 0);
    // Not degenerate: the number of rounds changes T.
    let ts: BTreeSet<u64> = recs
        .iter()
        .filter(|r| r.algorithm == "rcal" && r.dataset == 0)
        .map(|r| r.t.unwrap().to_bits())
        .collect();
    assert!(ts.len() > 1, "{ts:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_randomised_learner_sees_the_same_stream_in_a_prefix_as_in_its_own_fit() {
    let registry = registry();
    let config = highway_sweep(json!({"learner": "jittered", "counter": 1}));
    let dir = scratch("jittered");
    FITS[1].store(0, Ordering::SeqCst);
    Experiment::new(config.clone())
        .with_registry(&registry)
        .run(&options(&dir), &())
        .unwrap();
    // One fit per algorithm and dataset: the weak learners of the 20-round fits alone (fewer
    // than 20 when a fit stops early), not those of 1 + 2 + 5 + 20 rounds.
    let done = FITS[1].load(Ordering::SeqCst);
    let mut longest = 0;
    for algorithm in ["rcal", "boosted"] {
        for k in 0..2 {
            longest += weak_fits(&config, &registry, 1, (algorithm, k, 20));
        }
    }
    assert_eq!(done, longest);
    assert!(done > 4 * (1 + 2 + 5), "{done}");
    let recs = records(&dir);
    assert_eq!(recs.len(), 16);
    assert_eq!(recs[0].parameters["spread"], json!(0.9));
    let differs = check_against_separate_fits(&config, 1, &highway(&config), &registry, &recs);
    // The learner's draws change T: keyed with the rounds value, separate fits would differ.
    assert!(differs > 0, "the randomised learner must matter");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn when_the_one_fit_fails_each_prefix_is_fitted_on_its_own() {
    let registry = registry();
    let config = highway_sweep(json!({"learner": "jittered", "fail_below": 0.1}));
    let dir = scratch("failing");
    let summary = Experiment::new(config.clone())
        .with_registry(&registry)
        .run(&options(&dir), &())
        .unwrap();
    let mdp = highway(&config);
    let task = Task::new(&mdp);
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let recs = records(&dir);
    assert_eq!(recs.len(), 16);
    // By hand: each k-round fit on its own (the stream without the rounds value).
    let mut outcome = BTreeMap::new();
    for r in &recs {
        let demos = dataset(&config, &mdp, &expert, 0, r.h_e, r.dataset).unwrap();
        let mut overrides = config.overrides.clone();
        overrides.extend(r.sweep.clone());
        let apprentice = registry.build(&r.algorithm, &overrides).unwrap();
        let mut rng = rcal::rng::stream(
            SEED,
            &[
                4,
                1,
                0,
                20,
                r.dataset as u64,
                fnv1a(r.algorithm.as_bytes()),
                fnv1a(b"{}"),
            ],
        );
        let t = apprentice.fit(&task, &demos, &mut rng).map(|m| {
            evaluator
                .criterion(m.policy(&task).unwrap().actions())
                .unwrap()
        });
        match &t {
            Ok(t) => assert_eq!(r.t.map(f64::to_bits), Some(t.to_bits()), "{r:?}"),
            Err(e) => {
                assert_eq!(r.t, None, "{r:?}");
                assert_eq!(r.error.as_deref(), Some(e.to_string().as_str()));
            }
        }
        outcome
            .entry((r.algorithm.clone(), r.dataset))
            .or_insert_with(BTreeSet::new)
            .insert(t.is_ok());
    }
    // Some family has a prefix that succeeds and a longer one that fails: its one fit failed.
    assert!(outcome.values().any(|o| o.len() == 2), "{outcome:?}");
    assert!(summary.failed_runs > 0 && summary.finished_runs > summary.failed_runs);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Counts what the experiment said it would run.
#[derive(Default)]
struct Info(Mutex<Option<PlanInfo>>);

impl RunObserver for Info {
    fn experiment_started(&self, info: &PlanInfo) {
        *self.0.lock().unwrap() = Some(info.clone());
    }
}

#[test]
fn a_resume_that_finds_some_prefixes_done_runs_the_others_bit_identically() {
    let registry = registry();
    let config = highway_sweep(json!({"learner": "jittered", "counter": 2}));
    let full = scratch("resume-full");
    let cut = scratch("resume-cut");
    let run = |dir: &Path, observer: &dyn RunObserver| {
        Experiment::new(config.clone())
            .with_registry(&registry)
            .run(&options(dir), observer)
            .unwrap()
    };
    run(&full, &());
    // Keep the config and the runs except rounds 1 and 20 of dataset 0 and rounds 5 of dataset 1.
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::copy(full.join("config.json"), cut.join("config.json")).unwrap();
    let dropped = |r: &RunRecord| {
        let k = r.sweep["rounds"].as_u64().unwrap();
        (r.dataset == 0 && (k == 20 || k == 1)) || (r.dataset == 1 && k == 5)
    };
    let text = std::fs::read_to_string(full.join("runs.jsonl")).unwrap();
    let kept: String = text
        .lines()
        .filter(|l| !dropped(&serde_json::from_str(l).unwrap()))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(cut.join("runs.jsonl"), kept).unwrap();
    let info = Info::default();
    FITS[2].store(0, Ordering::SeqCst);
    run(&cut, &info);
    let info = info.0.lock().unwrap().clone().unwrap();
    assert_eq!((info.already_done, info.to_run), (10, 6));
    // Per algorithm, dataset 0 refits at 20 rounds (for its missing 1 and 20), dataset 1 at 5.
    let done = FITS[2].load(Ordering::SeqCst);
    let mut longest = 0;
    for algorithm in ["rcal", "boosted"] {
        longest += weak_fits(&config, &registry, 2, (algorithm, 0, 20));
        longest += weak_fits(&config, &registry, 2, (algorithm, 1, 5));
    }
    assert_eq!(done, longest);
    assert_eq!(by_identity(&records(&full)), by_identity(&records(&cut)));
    std::fs::remove_dir_all(&full).unwrap();
    std::fs::remove_dir_all(&cut).unwrap();
}

#[test]
fn two_shards_merged_equal_the_unsharded_run() {
    let registry = registry();
    let config = highway_sweep(json!({"learner": "jittered", "counter": 3}));
    let whole = scratch("shards-whole");
    let run = |dir: &Path, shard: Shard| {
        let options = RunOptions {
            shard,
            ..options(dir)
        };
        Experiment::new(config.clone())
            .with_registry(&registry)
            .run(&options, &())
            .unwrap()
    };
    let unsharded = run(&whole, Shard::ALL);
    let parts = [scratch("shards-1"), scratch("shards-2")];
    for (i, dir) in parts.iter().enumerate() {
        run(dir, Shard::new(i + 1, 2).unwrap());
    }
    let (a, b) = (records(&parts[0]), records(&parts[1]));
    // The split cuts families: some (algorithm, dataset) has prefixes in both shards.
    let family = |r: &RunRecord| (r.algorithm.clone(), r.dataset);
    let fa: BTreeSet<_> = a.iter().map(family).collect();
    assert!(b.iter().any(|r| fa.contains(&family(r))), "{a:?} {b:?}");
    let merged_dir = scratch("shards-merged");
    let merged = summarize(&parts, &merged_dir).unwrap();
    let both: Vec<RunRecord> = a.into_iter().chain(b).collect();
    assert_eq!(both.len(), 16);
    assert_eq!(by_identity(&both), by_identity(&records(&whole)));
    assert_eq!(merged.results, unsharded.results);
    assert!(merged.missing.is_empty());
    for d in parts.iter().chain([&whole, &merged_dir]) {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// A chain of 6 states, two actions (0 forward, 1 back), reward in the last state.
fn chain() -> SparseMdp {
    let n = 6;
    let mut b = SparseMdpBuilder::new(n, 2, 0.9, Duplicates::Reject).unwrap();
    for s in 0..n {
        let r = if s == n - 1 { 1.0 } else { 0.0 };
        b.push(r, &[((s + 1).min(n - 1), 1.0)]).unwrap();
        b.push(r, &[(s.saturating_sub(1), 1.0)]).unwrap();
    }
    b.finish(None).unwrap()
}

/// The demonstrations of dataset 0 at `H_E = 10` of the `mdp` experiment on `mdp`.
fn demos_of(mdp: &SparseMdp) -> Demonstrations {
    let config = ExperimentConfig::for_mdp(mdp, Preset::Quick);
    let evaluator = Evaluator::new(mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    dataset(&config, mdp, &expert, 0, 10, 0).unwrap()
}

fn obj(v: Value) -> Map<String, Value> {
    v.as_object().unwrap().clone()
}

/// `value` with every shared weak model, `{"type": "shared", "model": m}`, replaced by `m`.
fn unshared(value: Value) -> Value {
    match value {
        Value::Object(mut m) => {
            if m.len() == 2 && m.get("type") == Some(&json!("shared")) {
                return unshared(m.remove("model").unwrap());
            }
            Value::Object(m.into_iter().map(|(k, v)| (k, unshared(v))).collect())
        }
        Value::Array(a) => Value::Array(a.into_iter().map(unshared).collect()),
        v => v,
    }
}

/// `fit_prefixes(lengths)` against `build(rounds = k).fit` for each `k`, the same stream: the
/// scores are bit for bit those of the separate fit, before and after saving and loading, and
/// the saved model is the separate fit's but for the `shared` wrapper around each weak model.
fn prefixes_equal_separate_fits(
    registry: &Registry,
    algorithm: &str,
    params: Value,
    mdp: &SparseMdp,
    lengths: &[usize],
) {
    let task = Task::new(mdp);
    let demos = demos_of(mdp);
    let apprentice = registry.build(algorithm, &obj(params.clone())).unwrap();
    assert_eq!(apprentice.prefix_key(), Some("rounds"));
    let models = apprentice
        .fit_prefixes(&task, &demos, &mut rcal::rng::seeded(5), lengths)
        .unwrap();
    assert_eq!(models.len(), lengths.len());
    for (model, &k) in models.iter().zip(lengths) {
        let mut p = obj(params.clone());
        p.insert("rounds".into(), json!(k));
        let alone = registry
            .build(algorithm, &p)
            .unwrap()
            .fit(&task, &demos, &mut rcal::rng::seeded(5))
            .unwrap();
        let bits = |q: Vec<f64>| q.into_iter().map(f64::to_bits).collect::<Vec<_>>();
        let want = bits(alone.scores(&task).unwrap());
        assert_eq!(bits(model.scores(&task).unwrap()), want, "k = {k}");
        let saved = model.to_json().unwrap();
        let loaded = FittedModel::from_json(&saved).unwrap();
        assert_eq!(bits(loaded.scores(&task).unwrap()), want, "k = {k}");
        let json = |text: &str| serde_json::from_str::<Value>(text).unwrap();
        assert_eq!(
            unshared(json(&saved)),
            json(&alone.to_json().unwrap()),
            "k = {k}"
        );
        assert_eq!(model.parameters["rounds"], json!(k));
    }
}

#[test]
fn prefix_models_are_the_separate_fits_also_when_the_booster_stops_early() {
    let registry = registry();
    let highway = highway(&highway_sweep(json!({})));
    for params in [
        json!({}),
        json!({"learner": "jittered", "spread": 0.5}),
        json!({"learner": "linear"}),
    ] {
        prefixes_equal_separate_fits(&registry, "rcal", params, &highway, &[7, 1, 3, 7, 12]);
    }
    // Boosted classification with the exact (tabular) projection on two actions reaches a
    // stationary point after a few rounds: every longer prefix is the whole fit, as a longer
    // separate fit stops at the same round.
    let mdp = chain();
    let task = Task::new(&mdp);
    let boosted = registry
        .rcal("boosted", &obj(json!({"learner": "tabular", "rounds": 50})))
        .unwrap();
    let mut history = History::default();
    boosted
        .fit_observed(
            &task,
            &demos_of(&mdp),
            &mut rcal::rng::seeded(5),
            &mut history,
        )
        .unwrap();
    let stop = history.stationary.expect("the fit stops early");
    assert!((1..10).contains(&stop), "{stop}");
    prefixes_equal_separate_fits(
        &registry,
        "boosted",
        json!({"learner": "tabular"}),
        &mdp,
        &[1, stop, stop + 1, 50],
    );
    // An apprentice without prefixes refuses, naming itself.
    let tree = registry.build("tree", &Map::new()).unwrap();
    assert_eq!(tree.prefix_key(), None);
    let e = tree
        .fit_prefixes(&task, &demos_of(&mdp), &mut rcal::rng::seeded(0), &[1])
        .unwrap_err();
    assert_eq!(e.to_string(), "algorithm `tree` does not fit prefixes");
    // A length the booster refuses is refused by name.
    let e = boosted
        .fit_prefixes(&task, &demos_of(&mdp), &mut rcal::rng::seeded(0), &[3, 0])
        .unwrap_err();
    assert!(e.to_string().contains("`rounds` = 0"), "{e}");
}
