//! The classification-tree baseline (`tree`) built by name (moved from `algorithms::tree`, whose
//! own module does not name the registry).

use crate::data::Demonstrations;
use crate::data::Transition;
use crate::mdp::Task;
use crate::mdp::{Duplicates, SparseMdpBuilder};
use crate::model::FittedModel;
use crate::registry::build;
use serde_json::json;

#[test]
fn the_tree_learns_the_expert_labels_and_round_trips() {
    // 6 states on a line, features = index; the expert goes right (1) on 0..=2, left (0) on
    // 3..=5. D_E holds each state twice; the extra (non-expert) transitions are ignored.
    let mut b = SparseMdpBuilder::new(6, 2, 0.9, Duplicates::Reject).unwrap();
    for s in 0..6usize {
        b.push(0.0, &[(s.saturating_sub(1), 1.0)]).unwrap();
        b.push(0.0, &[((s + 1).min(5), 1.0)]).unwrap();
    }
    let mdp = b.finish(None).unwrap();
    let task = Task::new(&mdp);
    let t = |state: usize, action: usize| Transition {
        trajectory: 0,
        step: 0,
        state,
        action,
        next_state: state,
    };
    let expert: Vec<_> = (0..12).map(|i| t(i % 6, usize::from(i % 6 < 3))).collect();
    let extra = vec![t(0, 0), t(1, 0), t(2, 0)];
    let demos = Demonstrations::new(expert, extra).unwrap();
    let a = build(
        "tree",
        &json!({"min_samples_split": 2}).as_object().unwrap().clone(),
    )
    .unwrap();
    assert_eq!(a.name(), "tree");
    assert_eq!(a.parameters()["criterion"], json!("gini"));
    let m = a.fit(&task, &demos, &mut crate::rng::seeded(0)).unwrap();
    assert_eq!(m.policy(&task).unwrap().actions(), &[1, 1, 1, 0, 0, 0]);
    let back = FittedModel::from_json(&m.to_json().unwrap()).unwrap();
    assert_eq!(back.to_json().unwrap(), m.to_json().unwrap());
    assert_eq!(back.policy(&task).unwrap(), m.policy(&task).unwrap());

    let e = build("tree", &json!({"depth": 2}).as_object().unwrap().clone()).unwrap_err();
    assert!(e.to_string().contains("parameter `depth`"), "{e}");
    let e = build(
        "tree",
        &json!({"min_samples_split": 1}).as_object().unwrap().clone(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("`min_samples_split` = 1"), "{e}");
}

#[test]
fn merged_rows_count_once_and_stop_the_tree_earlier() {
    // 2 states on a line; D_E: state 0 with action 1 three times, state 1 with action 0 once.
    // min_samples_split = 4: one row per transition is 4 rows, so the root splits and each
    // state gets its own action; merged, the 2 weighted rows (3 and 1) cannot split and the
    // single leaf gives the heavier action 1 everywhere.
    let mut b = SparseMdpBuilder::new(2, 2, 0.9, Duplicates::Reject).unwrap();
    for _ in 0..4 {
        b.push(0.0, &[(0, 1.0)]).unwrap();
    }
    let mdp = b.finish(None).unwrap();
    let task = Task::new(&mdp);
    let t = |state: usize, action: usize| Transition {
        trajectory: 0,
        step: 0,
        state,
        action,
        next_state: 0,
    };
    let demos = Demonstrations::new(vec![t(0, 1), t(0, 1), t(0, 1), t(1, 0)], vec![]).unwrap();
    let fit = |merge: bool| {
        let a = build(
            "tree",
            &json!({"min_samples_split": 4, "merge_points": merge})
                .as_object()
                .unwrap()
                .clone(),
        )
        .unwrap();
        assert_eq!(a.parameters()["merge_points"], json!(merge));
        let m = a.fit(&task, &demos, &mut crate::rng::seeded(0)).unwrap();
        m.policy(&task).unwrap().actions().to_vec()
    };
    assert_eq!(fit(false), vec![1, 0]);
    assert_eq!(fit(true), vec![1, 1]);
    // the baseline has no action input
    let e = build(
        "tree",
        &json!({"action_encoding": "onehot"})
            .as_object()
            .unwrap()
            .clone(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("action_encoding"), "{e}");
}
