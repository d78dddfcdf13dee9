//! `rcal demos`, `rcal fit` and `rcal evaluate`, end to end.

use std::path::{Path, PathBuf};
use std::process::Command;

use approx::assert_abs_diff_eq;

fn rcal(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rcal"))
        .args(args)
        .output()
        .expect("run rcal");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) -> String {
    let (success, out, err) = rcal(args);
    assert!(success, "rcal {args:?} failed: {err}");
    out
}

fn fails(args: &[&str]) -> String {
    let (success, _, err) = rcal(args);
    assert!(!success, "rcal {args:?} should fail");
    err
}

/// A fresh directory under the target dir.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn demos_fit_evaluate_on_the_highway() {
    let d = scratch("cli_fit_highway");
    let (de, dr, m1, m2) = (
        d.join("expert.jsonl"),
        d.join("random.jsonl"),
        d.join("m1.json"),
        d.join("m2.json"),
    );
    ok(&[
        "demos",
        "--env",
        "highway",
        "--policy",
        "expert",
        "--trajectories",
        "5",
        "--length",
        "50",
        "--seed",
        "1",
        "-o",
        s(&de),
    ]);
    let text = std::fs::read_to_string(&de).unwrap();
    assert_eq!(text.lines().count(), 250);
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(first["trajectory"], 0);
    assert_eq!(first["step"], 0);
    ok(&[
        "demos",
        "--env",
        "highway",
        "--policy",
        "random",
        "--trajectories",
        "100",
        "--length",
        "10",
        "--seed",
        "2",
        "-o",
        s(&dr),
    ]);
    for m in [&m1, &m2] {
        ok(&[
            "fit",
            "--env",
            "highway",
            "--demos",
            s(&de),
            "--dynamics",
            s(&dr),
            "--algorithm",
            "rcal",
            "--lambda",
            "0.1",
            "--rounds",
            "10",
            "--learner",
            "tabular",
            "--seed",
            "3",
            "-o",
            s(m),
        ]);
    }
    // same inputs and seed: byte-identical models
    assert_eq!(std::fs::read(&m1).unwrap(), std::fs::read(&m2).unwrap());
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&m1).unwrap()).unwrap();
    assert_eq!(model["algorithm"], "rcal");
    assert_eq!(model["parameters"]["rounds"], 10);
    assert_eq!(model["scorer"]["type"], "ensemble");

    // the default learner (the classification tree), boosted classification, the plain tree
    for (i, algo) in ["rcal", "boosted", "tree"].iter().enumerate() {
        let m = d.join(format!("a{i}.json"));
        ok(&[
            "fit",
            "--env",
            "highway",
            "--demos",
            s(&de),
            "--algorithm",
            algo,
            "--max-depth",
            "6",
            "-o",
            s(&m),
        ]);
        let v: serde_json::Value =
            serde_json::from_str(&ok(&["evaluate", s(&m), "--env", "highway"])).unwrap();
        let t = v["t"].as_f64().unwrap();
        assert!((-1e-12..1.5).contains(&t), "{algo}: T = {t}");
    }

    let out = ok(&["evaluate", s(&m1), "--env", "highway"]);
    assert!(out.starts_with("{\"t\": "), "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let (t, value, expert) = (
        v["t"].as_f64().unwrap(),
        v["value"].as_f64().unwrap(),
        v["expert_value"].as_f64().unwrap(),
    );
    assert_abs_diff_eq!(t, (expert - value) / expert, epsilon = 1e-12);
    assert!(value <= expert + 1e-9 && t >= -1e-12, "{out}");
}

#[test]
fn bad_parameters_and_files_are_refused() {
    let d = scratch("cli_fit_refusals");
    let de = d.join("expert.jsonl");
    ok(&[
        "demos",
        "--env",
        "highway",
        "--trajectories",
        "1",
        "--length",
        "5",
        "--seed",
        "1",
        "-o",
        s(&de),
    ]);
    let m = d.join("m.json");
    let fit = |extra: &[&str]| {
        let mut a = vec!["fit", "--env", "highway", "--demos", s(&de), "-o", s(&m)];
        a.extend_from_slice(extra);
        fails(&a)
    };
    let e = fit(&["--lambda", "-1"]);
    assert!(e.contains("invalid parameter `lambda` = -1"), "{e}");
    let e = fit(&["--rounds", "0"]);
    assert!(
        e.contains("invalid parameter `rounds` = 0: must be at least 1"),
        "{e}"
    );
    let e = fit(&["--algorithm", "nope"]);
    assert!(e.contains("unknown algorithm `nope`"), "{e}");
    let e = fit(&["--set", "nonsense=3"]);
    assert!(e.contains("parameter `nonsense`"), "{e}");
    let e = fit(&["--algorithm", "boosted", "--lambda", "0.5"]);
    assert!(
        e.contains("boosted classification is RCAL with lambda = 0"),
        "{e}"
    );
    assert!(!m.exists(), "nothing is written on a refusal");

    // a demonstration file with a state out of range, a broken line, an empty file
    for (name, content, message) in [
        (
            "range.jsonl",
            "{\"trajectory\": 0, \"step\": 0, \"state\": 12, \"action\": 5, \"next_state\": 40}\n",
            "line 1: action 5 is out of range (there are 5)",
        ),
        (
            "broken.jsonl",
            "{\"trajectory\": 0, \"step\": 0, \"state\": 12, \"action\": 1, \"next_state\": 40}\n{\"trajectory\": 0,\n",
            "line 2: EOF while parsing a value",
        ),
        ("empty.jsonl", "", "is empty"),
    ] {
        let p = d.join(name);
        std::fs::write(&p, content).unwrap();
        let e = fails(&["fit", "--env", "highway", "--demos", s(&p), "-o", s(&m)]);
        assert!(e.contains(name) && e.contains(message), "{e}");
        assert!(!m.exists());
    }
    // a model evaluated on an MDP of other sizes
    let small = d.join("small.json");
    ok(&[
        "fit",
        "--env",
        "highway",
        "--demos",
        s(&de),
        "--rounds",
        "2",
        "--learner",
        "tabular",
        "-o",
        s(&small),
    ]);
    let mdp = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/three-state.json");
    let e = fails(&["evaluate", s(&small), "--mdp", s(&mdp)]);
    assert!(e.contains("729 states, 5 actions"), "{e}");
}

#[test]
fn a_users_mdp_file_works_end_to_end() {
    let d = scratch("cli_fit_mdp_file");
    let mdp = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/three-state.json");
    let (de, m) = (d.join("e.jsonl"), d.join("m.json"));
    ok(&[
        "demos",
        "--mdp",
        s(&mdp),
        "--trajectories",
        "3",
        "--length",
        "6",
        "--seed",
        "4",
        "-o",
        s(&de),
    ]);
    ok(&[
        "fit",
        "--mdp",
        s(&mdp),
        "--demos",
        s(&de),
        "--learner",
        "tabular",
        "--set",
        "margin=\"zero\"",
        "--set",
        "regularizer=none",
        "-o",
        s(&m),
    ]);
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
    assert_eq!(model["parameters"]["margin"], "zero");
    assert_eq!(model["parameters"]["regularizer"], "none");
    let out = ok(&["evaluate", s(&m), "--mdp", s(&mdp)]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["t"].is_number(), "{out}");
}

#[test]
fn garnet_options_are_spelt_as_in_experiment_and_the_old_flags_name_the_new() {
    // main wrote these demos with `--garnet-dims 2 --garnet-sizes 3,3 --garnet-actions 2`
    let d = scratch("garnet-spelling");
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/");
    let demos = d.join("d.jsonl");
    let garnet = [
        "--env",
        "garnet",
        "--env-seed",
        "3",
        "--garnet",
        "dims=2",
        "--garnet",
        "sizes=[3,3]",
        "--garnet",
        "actions=2",
    ];
    let mut args = vec!["demos"];
    args.extend(garnet);
    args.extend([
        "--trajectories",
        "2",
        "--length",
        "6",
        "--seed",
        "1",
        "-o",
        s(&demos),
    ]);
    ok(&args);
    assert_eq!(
        std::fs::read_to_string(&demos).unwrap(),
        std::fs::read_to_string(format!("{data}demos-garnet3-small.jsonl")).unwrap()
    );
    // evaluate reads the same options (the model was saved by main on that Garnet)
    let mut args = vec![
        "evaluate",
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/model-main-regression-tree.json"
        ),
    ];
    args.extend(garnet);
    let out = ok(&args);
    assert!(out.contains("\"t\":"), "{out}");
    // the old spellings are refused, naming the new one
    let e = fails(&[
        "fit",
        "--env",
        "garnet",
        "--garnet-sizes",
        "3,3",
        "--demos",
        s(&demos),
        "-o",
        s(&d.join("m.json")),
    ]);
    assert!(
        e.contains("--garnet-sizes is now spelt --garnet sizes=[3,3]"),
        "{e}"
    );
    let e = fails(&[
        "demos",
        "--env",
        "garnet",
        "--garnet",
        "centre-sigma=1",
        "-o",
        s(&d.join("x.jsonl")),
    ]);
    assert!(e.contains("unknown Garnet parameter `centre-sigma` (parameter keys are snake_case: `centre_sigma`)"), "{e}");
    let e = fails(&[
        "demos",
        "--env",
        "highway",
        "--garnet",
        "dims=2",
        "-o",
        s(&d.join("x.jsonl")),
    ]);
    assert!(e.contains("--garnet options need --env garnet"), "{e}");
}
