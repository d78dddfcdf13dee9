//! The criterion and the solver (algorithms.md): `T` divides by `|E V^E|`, so larger is worse on
//! every MDP, and is refused when that is ~0; the tie tolerance never ties a suboptimal action,
//! however large the values.

mod common;
use approx::abs_diff_eq;
use common::{mdp_text, rcal_in, scratch};
use serde_json::Value;

fn solve(dir: &std::path::Path, file: &str, method: &str) -> Value {
    let r = rcal_in(dir, &["mdp", "solve", "--method", method, file]);
    assert_eq!(r.code, Some(0), "{r:?}");
    serde_json::from_str(&r.out).unwrap()
}

#[test]
fn huge_values_never_tie_a_suboptimal_action() {
    let d = scratch("criterion-ties");
    for (gamma, rewards) in [
        (0.0, vec![vec![1e9, 1e9 + 1.0]]),
        (0.9, vec![vec![1e9, 1e9 + 1.0]]),
        (0.99, vec![vec![1e12, 1e12 + 1.0, 1e12 - 1.0]]),
        (0.5, vec![vec![-1e9 - 1.0, -1e9], vec![-1e9, -1e9 - 1.0]]),
    ] {
        let rows: Vec<&[f64]> = rewards.iter().map(|r| r.as_slice()).collect();
        std::fs::write(d.join("m.json"), mdp_text(gamma, &rows)).unwrap();
        // The best action of each state, by hand: every action stays in the state, so the
        // largest reward wins.
        let best: Vec<usize> = rewards
            .iter()
            .map(|r| (0..r.len()).fold(0, |b, a| if r[a] > r[b] { a } else { b }))
            .collect();
        for method in ["pi", "vi"] {
            let s = solve(&d, "m.json", method);
            let policy: Vec<usize> = s["policy"]
                .as_array()
                .unwrap()
                .iter()
                .map(|a| a.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(policy, best, "gamma {gamma}, {rewards:?}, {method}");
        }
    }
    // True ties still go to the lowest action.
    std::fs::write(d.join("t.json"), mdp_text(0.9, &[&[1e9, 1e9, 1e9]])).unwrap();
    assert_eq!(solve(&d, "t.json", "pi")["policy"][0], 0);
}

#[test]
fn the_criterion_has_the_right_sign_on_negative_values() {
    let d = scratch("criterion-sign");
    // Two states, two actions; action 0 stays, action 1 moves to the other state. Rewards are
    // negative: state 0 costs 1 per step, state 1 costs 2; the expert stays in 0 and moves from
    // 1 to 0. With gamma = 0.5: V^E(0) = -1 / (1 - 0.5) = -2, V^E(1) = -2 + 0.5 V^E(0) = -3,
    // E V^E = -2.5. The policy "always stay": V(0) = -2, V(1) = -4, mean -3.
    // T = (-2.5 - (-3)) / |-2.5| = 0.2 > 0 (worse than the expert), where dividing by E V^E
    // would give -0.2.
    let text = r#"{"format": "rcal-mdp/1", "num_states": 2, "num_actions": 2, "gamma": 0.5,
        "rewards": [[-1.0, -1.0], [-2.0, -2.0]],
        "transitions": [[[[0, 1.0]], [[1, 1.0]]], [[[1, 1.0]], [[0, 1.0]]]],
        "state_features": [[0.0], [1.0]]}"#;
    std::fs::write(d.join("neg.json"), text).unwrap();
    let s = solve(&d, "neg.json", "pi");
    assert_eq!(s["policy"], serde_json::json!([0, 1]));
    let v: Vec<f64> = s["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        abs_diff_eq!(v[0], -2.0, epsilon = 1e-9) && abs_diff_eq!(v[1], -3.0, epsilon = 1e-9),
        "{v:?}"
    );
    // Demonstrations that only ever show action 0: the tree learns "always stay".
    let demos = "{\"trajectory\": 0, \"step\": 0, \"state\": 0, \"action\": 0, \"next_state\": 0}\n{\"trajectory\": 0, \"step\": 1, \"state\": 1, \"action\": 0, \"next_state\": 1}\n";
    std::fs::write(d.join("d.jsonl"), demos).unwrap();
    let r = rcal_in(
        &d,
        &[
            "fit",
            "--mdp",
            "neg.json",
            "--demos",
            "d.jsonl",
            "--algorithm",
            "tree",
            "-o",
            "m.json",
        ],
    );
    assert_eq!(r.code, Some(0), "{r:?}");
    let r = rcal_in(&d, &["evaluate", "m.json", "--mdp", "neg.json"]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let e: Value = serde_json::from_str(&r.out).unwrap();
    assert!(
        abs_diff_eq!(e["t"].as_f64().unwrap(), 0.2, epsilon = 1e-9),
        "{e}"
    );
    assert!(
        abs_diff_eq!(e["expert_value"].as_f64().unwrap(), -2.5, epsilon = 1e-9),
        "{e}"
    );
    // env info's random_T follows the same rule (the paper's MDPs: unchanged, positive).
    let r = rcal_in(&d, &["env", "info", "highway", "--gamma", "0.9"]);
    let info: Value = serde_json::from_str(&r.out).unwrap();
    assert!(info["random_T"].as_f64().unwrap() > 0.0);
}

#[test]
fn the_criterion_is_refused_when_the_expert_value_is_about_zero() {
    let d = scratch("criterion-zero");
    // Rewards +1 and -1 that cancel exactly: E V^E = 0.
    let text = r#"{"format": "rcal-mdp/1", "num_states": 2, "num_actions": 1, "gamma": 0.5,
        "rewards": [[1.0], [-1.0]],
        "transitions": [[[[0, 1.0]]], [[[1, 1.0]]]],
        "state_features": [[0.0], [1.0]]}"#;
    std::fs::write(d.join("z.json"), text).unwrap();
    let demos =
        "{\"trajectory\": 0, \"step\": 0, \"state\": 0, \"action\": 0, \"next_state\": 0}\n";
    std::fs::write(d.join("d.jsonl"), demos).unwrap();
    let r = rcal_in(
        &d,
        &[
            "fit",
            "--mdp",
            "z.json",
            "--demos",
            "d.jsonl",
            "--algorithm",
            "tree",
            "-o",
            "m.json",
        ],
    );
    assert_eq!(r.code, Some(0), "{r:?}");
    let r = rcal_in(&d, &["evaluate", "m.json", "--mdp", "z.json"]);
    let line = r.clean_failure();
    assert!(
        line.contains("the criterion T is undefined: the expert's mean value 0 is below 1e-12"),
        "{line}"
    );
}
