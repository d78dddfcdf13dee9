//! `rcal mdp solve` end to end: output format, values, and failures.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use approx::abs_diff_eq;

const THREE_STATE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/examples/data/three-state.json"
);

fn rcal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rcal"))
        .args(args)
        .output()
        .expect("the rcal binary runs")
}

/// A file in a per-process scratch directory, with `content`.
fn scratch(name: &str, content: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rcal-cli-mdp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, content).unwrap();
    path
}

fn three_state_with(from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(THREE_STATE).unwrap();
    assert_eq!(text.matches(from).count(), 1);
    text.replace(from, to)
}

/// Parse the one line of JSON on stdout.
fn solution(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout.clone()).unwrap();
    assert_eq!(stdout.lines().count(), 1, "one line: {stdout}");
    assert!(stdout.ends_with('\n'));
    serde_json::from_str(&stdout).unwrap()
}

/// A failure: non-zero exit, nothing on stdout, one line on stderr; returns that line.
fn failure(out: &Output) -> String {
    assert!(!out.status.success());
    assert!(out.stdout.is_empty(), "partial output: {:?}", out.stdout);
    let stderr = String::from_utf8(out.stderr.clone()).unwrap();
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    stderr.trim_end().to_string()
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn solves_the_shipped_example_by_both_methods() {
    // Hand solution (gamma = 0.99): state 2 is absorbing with reward 1 under both actions, so
    // V(2) = 1 / (1 - 0.99) = 100 and action 0 (tie rule). State 1: action 0 goes to 2 for
    // 0 + 0.99 * 100 = 99; action 1 gives 1 + 0.99 V(0). State 0: action 1 goes to 1 for
    // 0.99 V(1) = 98.01; action 0 gives 0.99 (V(0) + V(1)) / 2. With V = (98.01, 99, 100):
    // Q(1, 1) = 1 + 0.99 * 98.01 = 98.0299 < 99 and Q(0, 0) = 0.99 * 98.505 = 97.51995 < 98.01.
    for method in ["pi", "vi"] {
        let sol = solution(&rcal(&["mdp", "solve", THREE_STATE, "--method", method]));
        let values = floats(&sol["values"]);
        for (v, expected) in values.iter().zip([98.01, 99.0, 100.0]) {
            assert!(
                abs_diff_eq!(*v, expected, epsilon = 1e-7),
                "{method}: {values:?}"
            );
        }
        assert_eq!(sol["policy"], serde_json::json!([1, 0, 0]), "{method}");
        assert!(sol["iterations"].as_u64().unwrap() >= 1);
        let keys: Vec<_> = sol.as_object().unwrap().keys().cloned().collect();
        assert_eq!(keys.len(), 3);
    }
}

#[test]
fn output_is_spaced_as_in_the_spec() {
    let out = rcal(&["mdp", "solve", THREE_STATE]);
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.starts_with("{\"values\": [98.0"), "{stdout}");
    assert!(
        stdout.contains("], \"policy\": [1, 0, 0], \"iterations\": "),
        "{stdout}"
    );
}

#[test]
fn tolerance_is_used_and_checked() {
    let loose = solution(&rcal(&[
        "mdp",
        "solve",
        THREE_STATE,
        "--method",
        "vi",
        "--tol",
        "1e-2",
    ]));
    let tight = solution(&rcal(&["mdp", "solve", THREE_STATE, "--method", "vi"]));
    let (l, t) = (
        loose["iterations"].as_u64().unwrap(),
        tight["iterations"].as_u64().unwrap(),
    );
    assert!(l < t, "{l} sweeps at tol 1e-2, {t} at the default");
    // the values are within the requested tolerance of the exact ones
    let values = floats(&loose["values"]);
    assert!(abs_diff_eq!(values[2], 100.0, epsilon = 1e-2), "{values:?}");
    for bad in ["0", "-1", "nan", "inf"] {
        let msg = failure(&rcal(&["mdp", "solve", THREE_STATE, "--tol", bad]));
        assert!(msg.contains("`tol`"), "{msg}");
    }
}

#[test]
fn a_missing_file_is_named() {
    let msg = failure(&rcal(&["mdp", "solve", "/nonexistent/m.json"]));
    assert!(msg.starts_with("error: /nonexistent/m.json: "), "{msg}");
}

#[test]
fn a_bad_file_names_the_problem() {
    for (name, from, to, expected) in [
        (
            "gamma.json",
            "0.99",
            "1.0",
            "`gamma` = 1: must be in [0, 1)",
        ),
        (
            "dup.json",
            "[[0, 0.5], [1, 0.5]]",
            "[[1, 0.5], [1, 0.5]]",
            "state 0, action 0: successor 1 is listed more than once",
        ),
        (
            "sum.json",
            "[[[2, 1.0]],           [[0, 1.0]]]",
            "[[[2, 1.0]], [[0, 0.5]]]",
            "state 1, action 1: transition probabilities sum to 0.5",
        ),
        (
            "syntax.json",
            "[[[2, 1.0]],           [[0, 1.0]]]",
            "[[[2, 1.0]], [[0 1.0]]]",
            "state 1, action 1 (`transitions[1][1]`): expected `,` or `]` at line 9",
        ),
    ] {
        let path = scratch(name, &three_state_with(from, to));
        let msg = failure(&rcal(&["mdp", "solve", path.to_str().unwrap()]));
        assert!(
            msg.starts_with(&format!("error: {}: ", path.display())),
            "{msg}"
        );
        assert!(msg.contains(expected), "{name}: {msg}");
    }
}

#[test]
fn a_saved_random_mdp_solves_like_the_library() {
    let mdp = rcal::mdp::random::random_sparse(300, 4, 5, 0.95, 9).unwrap();
    let path = scratch("random.json", "");
    rcal::mdp::format::save(&mdp, &path).unwrap();
    let sol = solution(&rcal(&["mdp", "solve", path.to_str().unwrap()]));
    let lib = rcal::solve::policy_iteration(&mdp, &Default::default()).unwrap();
    // the printed numbers read back to the library's f64s exactly
    assert_eq!(floats(&sol["values"]), lib.values);
    let policy: Vec<usize> = sol["policy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(policy, lib.policy);
    let _ = std::fs::remove_file(Path::new(&path));
}
