//! `rcal experiment mdp --mdp FILE.json`: the paper's protocol on a user's MDP file, with a sweep
//! and a shard pair merged by `rcal summarize`, each run's `T` checked against fitting the same
//! algorithm by hand (streams rebuilt from the documented coordinates); a changed file refused
//! on resume; an MDP whose criterion is undefined refused.

mod common;
use common::records;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use rcal::data::{Demonstrations, sample_trajectories};
use rcal::evaluation::Evaluator;
use rcal::experiments::{
    Experiment, ExperimentConfig, ExperimentKind, MdpSource, Preset, RunOptions, RunRecord,
};
use rcal::mdp::{Task, format};
use rcal::policy::{DeterministicPolicy, UniformPolicy};
use serde_json::{Value, json};

const SEED: u64 = 3;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `rcal args` in `dir`: (success, stdout, stderr).
fn rcal(dir: &Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rcal"))
        .args(args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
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

#[test]
fn a_sweep_in_two_shards_merges_and_every_t_is_the_hand_fitted_one() {
    assert_eq!(fnv1a(b"a"), 0xaf63dc4c8601ec8c); // the published test vector
    let dir = scratch("experiment-mdp-shards");
    std::fs::copy(data("mdp-ring.json"), dir.join("ring.json")).unwrap();
    let common = [
        "experiment",
        "mdp",
        "--mdp",
        "ring.json",
        "--he",
        "5,20",
        "--datasets",
        "2",
        "--sweep",
        "lambda=0.1,1",
        "--random-trajectories",
        "5",
        "--random-length",
        "4",
        "--seed",
        "3",
    ];
    for (shard, out) in [("1/2", "a"), ("2/2", "b")] {
        let mut args = common.to_vec();
        args.extend(["--shard", shard, "--out", out]);
        let (ok, _, err) = rcal(&dir, &args);
        assert!(ok, "{err}");
    }
    let (ok, table, err) = rcal(&dir, &["summarize", "a", "b", "--out", "merged"]);
    assert!(ok, "{err}");
    assert!(table.contains("rcal lambda=0.1"), "{table}");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("merged/summary.json")).unwrap())
            .unwrap();
    // 2 H_E x 2 datasets x 6 series (rcal at two lambdas, boosted, tree, scirl, re).
    assert_eq!(summary["finished_runs"], json!(24), "{summary}");
    assert_eq!(summary["failed_runs"], json!(0), "{summary}");

    let mdp = format::load(data("mdp-ring.json")).unwrap();
    let config: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("merged/config.json")).unwrap())
            .unwrap();
    assert_eq!(config["experiment"], json!("mdp"));
    assert_eq!(config["config"]["mdp"]["path"], json!("ring.json"));
    assert_eq!(
        config["config"]["mdp"]["hash"],
        json!(MdpSource::of(&mdp).hash)
    );

    let (a, b) = (records(&dir.join("a")), records(&dir.join("b")));
    assert!(!a.is_empty() && !b.is_empty(), "both shards have runs");
    let all: Vec<RunRecord> = a.into_iter().chain(b).collect();
    let ids: BTreeSet<String> = all
        .iter()
        .map(|r| format!("{}/{}/{}/{:?}", r.algorithm, r.h_e, r.dataset, r.sweep))
        .collect();
    assert_eq!(ids.len(), 24, "the shards are disjoint and complete");

    // By hand: the expert by policy iteration, D_E and the random trajectories from the streams
    // [2 | 3, family 2, 0, H_E, k], the algorithm by `registry::build` with its swept values,
    // fitted with the stream [4, experiment 4, 0, H_E, k, fnv(name), fnv(sweep)].
    let task = Task::new(&mdp);
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert =
        DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions()).unwrap();
    let uniform = UniformPolicy {
        num_actions: mdp.num_actions(),
    };
    let mut checked = 0;
    for r in &all {
        assert_eq!(r.error, None);
        assert_eq!(r.garnet, None);
        let coords = [2, 0, r.h_e as u64, r.dataset as u64];
        let mut rng = rcal::rng::stream(SEED, &[&[2][..], &coords].concat());
        let d_e = sample_trajectories(&mdp, &expert, 5, r.h_e, 0, &mut rng);
        let mut rng = rcal::rng::stream(SEED, &[&[3][..], &coords].concat());
        let extra = sample_trajectories(&mdp, &uniform, 5, 4, 5, &mut rng);
        let demos = Demonstrations::new(d_e, extra).unwrap();
        let apprentice = rcal::registry::build(&r.algorithm, &r.sweep).unwrap();
        let sweep = serde_json::to_string(&r.sweep).unwrap();
        let mut rng = rcal::rng::stream(
            SEED,
            &[
                4,
                4,
                0,
                r.h_e as u64,
                r.dataset as u64,
                fnv1a(r.algorithm.as_bytes()),
                fnv1a(sweep.as_bytes()),
            ],
        );
        let model = apprentice.fit(&task, &demos, &mut rng).unwrap();
        let t = evaluator
            .criterion(model.policy(&task).unwrap().actions())
            .unwrap();
        assert_eq!(r.t, Some(t), "{} {:?} H_E {}", r.algorithm, r.sweep, r.h_e);
        checked += 1;
    }
    assert_eq!(checked, 24);
    // Not a degenerate MDP: the algorithms and the swept values give different T.
    let rcal_ts: BTreeSet<String> = all
        .iter()
        .filter(|r| r.algorithm == "rcal")
        .map(|r| format!("{:?}", r.t))
        .collect();
    assert!(rcal_ts.len() > 1, "{rcal_ts:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_changed_file_is_refused_on_resume_and_a_reformatted_one_resumes() {
    let dir = scratch("experiment-mdp-resume");
    let text = std::fs::read_to_string(data("mdp-ring.json")).unwrap();
    std::fs::write(dir.join("m.json"), &text).unwrap();
    let args = [
        "experiment",
        "mdp",
        "--mdp",
        "m.json",
        "--algorithms",
        "tree",
        "--he",
        "5",
        "--datasets",
        "1",
        "--out",
        "out",
    ];
    let (ok, _, err) = rcal(&dir, &args);
    assert!(ok, "{err}");
    // The same MDP laid out differently: the same configuration, resumed.
    std::fs::write(dir.join("m.json"), text.replace("\n", "\n  ")).unwrap();
    let (ok, _, err) = rcal(&dir, &args);
    assert!(ok && err.contains("1 already in out, 0 to run"), "{err}");
    // One reward changed: another MDP, refused.
    std::fs::write(dir.join("m.json"), text.replace("[1, 1, 1]", "[2, 1, 1]")).unwrap();
    let (ok, _, err) = rcal(&dir, &args);
    assert!(!ok, "{err}");
    assert!(
        err.contains("holds runs of another configuration") && err.contains("mdp: {\"hash\""),
        "{err}"
    );
    assert_eq!(records(&dir.join("out")).len(), 1, "nothing was added");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_mdp_whose_criterion_is_undefined_is_refused() {
    let dir = scratch("experiment-mdp-undefined");
    let file = data("mdp-zero-reward.json");
    let file = file.to_str().unwrap();
    for extra in [&[][..], &["--dry-run"][..]] {
        let mut args = vec!["experiment", "mdp", "--mdp", file, "--out", "out"];
        args.extend(extra);
        let (ok, _, err) = rcal(&dir, &args);
        assert!(!ok);
        assert_eq!(
            err.trim(),
            "error: the criterion T is undefined on this MDP: the expert's mean value E_rho[V^pi_E] = 0 is below 1e-12 in absolute value (CRITERION_FLOOR * max(1, max |R|)); give the MDP rewards under which the expert's mean value is not 0"
        );
        assert!(!dir.join("out").exists(), "nothing is written");
    }
    // The library refuses it too, before any output.
    let mdp = format::load(data("mdp-zero-reward.json")).unwrap();
    let config = ExperimentConfig::for_mdp(&mdp, Preset::Quick);
    let e = Experiment::on_mdp(config, mdp).unwrap_err().to_string();
    assert!(e.contains("the criterion T is undefined"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_mdp_flags_are_checked() {
    let dir = scratch("experiment-mdp-flags");
    let ring = data("mdp-ring.json");
    let ring = ring.to_str().unwrap();
    let cases: [(&[&str], &str); 4] = [
        (&["experiment", "mdp"], "give its file with --mdp FILE.json"),
        (
            &["experiment", "highway", "--mdp", ring],
            "--mdp applies to the mdp experiment only (highway runs on its own MDPs)",
        ),
        (
            &["experiment", "garnet", "--random-trajectories", "5"],
            "(garnet adds none: use garnet-random)",
        ),
        (
            &["experiment", "mdp", "--mdp", "absent.json"],
            "absent.json",
        ),
    ];
    for (args, message) in cases {
        let (ok, _, err) = rcal(&dir, args);
        assert!(!ok && err.contains(message), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    // The dry run names the MDP and the default folder is the file's.
    let (ok, out, err) = rcal(
        &dir,
        &["experiment", "mdp", "--mdp", ring, "--he", "5", "--dry-run"],
    );
    assert!(ok, "{err}");
    assert!(out.contains("\"num_states\": 6"), "{out}");
    // 1 H_E x 10 datasets x 5 algorithms.
    assert!(
        out.contains("50 runs; output folder results/mdp-mdp-ring-quick"),
        "{out}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_library_identifies_the_mdp() {
    let mdp = format::load(data("mdp-ring.json")).unwrap();
    let config = ExperimentConfig::for_mdp(&mdp, Preset::Quick);
    assert_eq!(config.experiment, ExperimentKind::Mdp);
    assert_eq!(config.gamma, 0.9);
    assert_eq!(
        (config.expert_trajectories, config.random_trajectories),
        (5, 0)
    );
    // The path is recorded, not part of the id; the content is.
    let mut with_path = config.clone();
    with_path.mdp = with_path.mdp.map(|m| m.with_path("elsewhere/ring.json"));
    assert_eq!(config.id(), with_path.id());
    let other = mdp.with_gamma(0.8).unwrap();
    assert_ne!(
        ExperimentConfig::for_mdp(&other, Preset::Quick).id(),
        config.id()
    );
    // Another MDP than the configuration's is refused; so is a configuration without one.
    let e = Experiment::on_mdp(config.clone(), other)
        .unwrap_err()
        .to_string();
    assert!(e.contains("is not the configuration's"), "{e}");
    let mut bare = ExperimentConfig::preset(ExperimentKind::Mdp, Preset::Quick);
    let e = Experiment::new(bare.clone())
        .plan()
        .unwrap_err()
        .to_string();
    assert!(e.contains("needs its MDP"), "{e}");
    // The paper's configurations carry no `mdp` field (their ids are unchanged).
    bare.experiment = ExperimentKind::Highway;
    let v = serde_json::to_value(&bare).unwrap();
    assert!(v.get("mdp").is_none(), "{v}");
    // An MDP made in code, through any `Mdp`: the library run gives the CLI's numbers.
    let dir = scratch("experiment-mdp-library");
    let mut config = config;
    config.algorithms = vec!["rcal".into()];
    config.horizons = vec![5];
    config.datasets = 1;
    let sparse = rcal::mdp::SparseMdp::from_mdp(&mdp).unwrap();
    let summary = Experiment::on_mdp(config.clone(), sparse)
        .unwrap()
        .run(&RunOptions::new(dir.join("lib")), &())
        .unwrap();
    assert_eq!(summary.finished_runs, 1);
    let ring = data("mdp-ring.json");
    let (ok, _, err) = rcal(
        &dir,
        &[
            "experiment",
            "mdp",
            "--mdp",
            ring.to_str().unwrap(),
            "--algorithms",
            "rcal",
            "--he",
            "5",
            "--datasets",
            "1",
            "--out",
            "cli",
        ],
    );
    assert!(ok, "{err}");
    let (lib, cli) = (records(&dir.join("lib")), records(&dir.join("cli")));
    assert_eq!(lib[0].t, cli[0].t);
    assert_eq!(lib[0].config_id, cli[0].config_id);
    std::fs::remove_dir_all(&dir).unwrap();
}
