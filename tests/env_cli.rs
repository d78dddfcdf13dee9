//! The `rcal env` command, end to end.

use std::process::Command;

use approx::{assert_abs_diff_eq, assert_relative_eq};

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

fn json(s: &str) -> serde_json::Value {
    assert_eq!(s.lines().count(), 1, "one line of JSON: {s}");
    serde_json::from_str(s).expect("JSON")
}

#[test]
fn info_highway_reports_the_published_expert_value() {
    let (ok, out, err) = rcal(&["env", "info", "highway", "--gamma", "0.9"]);
    assert!(ok, "{err}");
    let v = json(&out);
    assert_eq!(v["num_states"], 729);
    assert_eq!(v["num_actions"], 5);
    assert_eq!(v["num_transitions"], 4995);
    let expert = v["expert_value"].as_f64().unwrap();
    assert_abs_diff_eq!(expert, 7.74, epsilon = 0.005);
    let random = v["random_value"].as_f64().unwrap();
    let t = v["random_T"].as_f64().unwrap();
    assert!(random < expert);
    assert_abs_diff_eq!(t, (expert - random) / expert, epsilon = 1e-12);
}

#[test]
fn info_garnet_describes_the_fixed_and_drawn_parameters() {
    let (ok, out, err) = rcal(&[
        "env",
        "info",
        "garnet",
        "--seed",
        "3",
        "--sizes",
        "4,5",
        "--actions",
        "3",
    ]);
    assert!(ok, "{err}");
    let v = json(&out);
    assert_eq!(v["num_states"], 20);
    assert_eq!(v["num_actions"], 3);
    assert_eq!(v["sizes"], serde_json::json!([4, 5]));
    assert_eq!(v["rewarded_states"], 2);
    let nb = v["branching"].as_u64().unwrap();
    assert_eq!(v["num_transitions"].as_u64().unwrap(), 20 * 3 * nb);
    let expert = v["expert_value"].as_f64().unwrap();
    let random = v["random_value"].as_f64().unwrap();
    assert!(expert >= random && random >= 0.0);
    // the same seed gives the same line
    let (_, again, _) = rcal(&[
        "env",
        "info",
        "garnet",
        "--seed",
        "3",
        "--sizes",
        "4,5",
        "--actions",
        "3",
    ]);
    assert_eq!(out, again);
}

#[test]
fn out_of_range_parameters_are_refused() {
    let (ok, _, err) = rcal(&["env", "info", "garnet", "--seed", "1", "--dims", "7"]);
    assert!(!ok);
    assert!(err.contains("`dims` = 7") && err.contains("2..=5"), "{err}");
    let (ok, _, err) = rcal(&["env", "info", "highway", "--gamma", "1"]);
    assert!(!ok);
    assert!(err.contains("`gamma` = 1"), "{err}");
}

/// A path in a per-process scratch directory.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("rcal-cli-env-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `rcal mdp solve FILE`'s policy and values.
fn solve(file: &std::path::Path) -> (Vec<usize>, Vec<f64>) {
    let (ok, out, err) = rcal(&["mdp", "solve", file.to_str().unwrap()]);
    assert!(ok, "{err}");
    let v = json(&out);
    let policy = v["policy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_u64().unwrap() as usize)
        .collect();
    let values = v["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    (policy, values)
}

#[test]
fn exported_highway_solves_to_the_same_expert() {
    let file = scratch("highway.json");
    let (ok, _, err) = rcal(&[
        "env",
        "export",
        "highway",
        "--gamma",
        "0.9",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let highway = rcal::env::Highway::new(0.9).unwrap();
    let loaded = rcal::mdp::format::load(&file).unwrap();
    assert_eq!(loaded, highway.sparse());
    assert_eq!(
        loaded.features().row(307).to_vec(),
        vec![1.0, 2.0, 3.0, 1.0]
    );
    let expert = highway.expert().unwrap();
    let (policy, values) = solve(&file);
    assert_eq!(policy, expert.policy);
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    assert_abs_diff_eq!(mean, 7.74, epsilon = 0.005);
    for (a, b) in values.iter().zip(&expert.values) {
        assert_abs_diff_eq!(a, b, epsilon = 1e-9);
    }
}

#[test]
fn exported_garnet_is_the_same_bytes_for_the_same_seed_and_solves_alike() {
    let export = |seed: &str, name: &str| {
        let file = scratch(name);
        let (ok, _, err) = rcal(&[
            "env",
            "export",
            "garnet",
            "--seed",
            seed,
            "--dims",
            "2",
            "--actions",
            "4",
            "--branching",
            "3",
            "--sigma",
            "1.5",
            "-o",
            file.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
        file
    };
    let a = export("11", "g11a.json");
    let b = export("11", "g11b.json");
    let c = export("12", "g12.json");
    let (bytes_a, bytes_b) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(bytes_a, bytes_b);
    assert_ne!(bytes_a, std::fs::read(&c).unwrap());
    let params = rcal::env::GarnetParams::default()
        .dims(2)
        .actions(4)
        .branching(3)
        .sigma(1.5);
    let garnet = rcal::env::Garnet::new(&params, 11).unwrap();
    let loaded = rcal::mdp::format::load(&a).unwrap();
    assert_eq!(&loaded, garnet.sparse());
    assert_eq!(loaded.feature_dim(), 2);
    let expert = garnet.expert().unwrap();
    let (policy, values) = solve(&a);
    assert_eq!(policy, expert.policy);
    for (x, y) in values.iter().zip(&expert.values) {
        assert_relative_eq!(x, y, epsilon = 1e-8, max_relative = 1e-8);
    }
}

#[test]
fn export_refuses_bad_parameters_and_leaves_no_file() {
    let file = scratch("never.json");
    let (ok, _, err) = rcal(&[
        "env",
        "export",
        "garnet",
        "--seed",
        "1",
        "--sigma",
        "-1",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("`sigma` = -1"), "{err}");
    assert!(!file.exists());
}
