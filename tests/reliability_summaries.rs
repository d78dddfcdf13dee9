//! Summaries: a record counts only if it belongs to the folder's plan, exactly once; a failed
//! run is recorded, makes the command exit non-zero with a count, and runs again on the next
//! run of the same command; `summarize` never replaces results it cannot rebuild.

mod common;
use common::{rcal_in, scratch, tiny_experiment};
use serde_json::Value;
use std::path::Path;

const SMALL: &[&str] = &[
    "experiment",
    "highway",
    "--datasets",
    "2",
    "--he",
    "5",
    "--algorithms",
    "tree",
    "--out",
    "e",
];

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn runs(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn write_runs(dir: &Path, runs: &[Value]) {
    let text: String = runs.iter().map(|r| format!("{r}\n")).collect();
    std::fs::write(dir.join("runs.jsonl"), text).unwrap();
}

#[test]
fn records_outside_the_plan_are_refused() {
    let d = scratch("summaries-plan");
    assert_eq!(rcal_in(&d, SMALL).code, Some(0));
    let e = d.join("e");
    let good = runs(&e);
    assert_eq!(good.len(), 2);
    for (field, value, what) in [
        ("dataset", Value::from(7), "has dataset 7, the plan has 2"),
        ("h_e", Value::from(6), "has H_E = 6, not in the grid"),
        (
            "garnet",
            Value::from(0),
            "has a garnet (MDP index) on highway",
        ),
        (
            "algorithm",
            Value::from("rcal"),
            "is not a series of the plan",
        ),
        ("seed", Value::from(9), "has seed 9, not 0"),
    ] {
        let mut extra = good[0].clone();
        extra[field] = value;
        write_runs(&e, &[good[0].clone(), good[1].clone(), extra]);
        for args in [SMALL.to_vec(), vec!["summarize", "e"]] {
            let r = rcal_in(&d, &args);
            let line = r.clean_failure();
            assert!(
                line.contains(what) && line.contains("not part of the plan"),
                "{field}: {line}"
            );
        }
    }
    // A duplicate of a run counts once.
    write_runs(&e, &[good[0].clone(), good[1].clone(), good[0].clone()]);
    let r = rcal_in(&d, &["summarize", "e"]);
    assert_eq!(r.code, Some(0), "{r:?}");
    assert_eq!(summary(&e)["finished_runs"], 2);
    assert_eq!(summary(&e)["results"][0]["runs"], 2);
}

#[test]
fn failed_runs_are_counted_exit_non_zero_and_are_retried() {
    let d = scratch("summaries-failures");
    assert_eq!(rcal_in(&d, SMALL).code, Some(0));
    let e = d.join("e");
    let good = runs(&e);
    // Make both runs look failed, as an earlier, broken run would have left them.
    let failed: Vec<Value> = good
        .iter()
        .map(|r| {
            let mut f = r.clone();
            f["t"] = Value::Null;
            f["error"] = Value::from("out of memory");
            f
        })
        .collect();
    write_runs(&e, &failed);
    let r = rcal_in(&d, &["summarize", "e"]);
    assert_eq!(r.code, Some(0), "{r:?}");
    assert_eq!(summary(&e)["failed_runs"], 2);
    // Rerunning the command retries them; the new records supersede the failed ones.
    let r = rcal_in(&d, SMALL);
    assert_eq!(r.code, Some(0), "{r:?}");
    assert!(r.err.contains("0 already in e, 2 to run"), "{}", r.err);
    let s = summary(&e);
    assert_eq!(
        (s["finished_runs"].as_u64(), s["failed_runs"].as_u64()),
        (Some(2), Some(0))
    );
    assert_eq!(runs(&e).len(), 4);
    // The same T as the first time (the runs are deterministic).
    let again = rcal_in(&d, &["summarize", "e"]);
    assert_eq!(again.code, Some(0));
    assert_eq!(summary(&e)["results"][0]["runs"], 2);
    // Run order depends on the threads: compare by dataset.
    let by_dataset = |rs: &[Value]| {
        let mut v: Vec<(u64, f64)> = rs
            .iter()
            .map(|r| (r["dataset"].as_u64().unwrap(), r["t"].as_f64().unwrap()))
            .collect();
        v.sort_by_key(|a| a.0);
        v
    };
    assert_eq!(by_dataset(&runs(&e)[2..]), by_dataset(&good));
}

#[test]
fn an_experiment_whose_runs_fail_exits_non_zero_with_a_count_and_retries_them() {
    let d = scratch("summaries-exit");
    // LSPI with ridge 0 on a few transitions: a singular system, refused at fit time.
    let args = [
        "experiment",
        "highway",
        "--datasets",
        "2",
        "--he",
        "5",
        "--algorithms",
        "lspi,tree",
        "--set",
        "ridge=0",
        "--out",
        "e",
    ];
    let r = rcal_in(&d, &args);
    assert_eq!(
        r.clean_failure(),
        "error: 2 of 4 runs failed (their errors are in e/runs.jsonl): rerun the same command to retry them"
    );
    let e = d.join("e");
    let first = runs(&e);
    assert_eq!(first.len(), 4);
    assert_eq!(first.iter().filter(|r| r["error"].is_string()).count(), 2);
    // The outputs are written all the same.
    assert_eq!(summary(&e)["failed_runs"], 2);
    // The next run retries the two failed runs only (they fail again), and each run counts once.
    let r = rcal_in(&d, &args);
    assert!(r.err.contains("2 already in e, 2 to run"), "{}", r.err);
    r.clean_failure();
    assert_eq!(runs(&e).len(), 6);
    let s = summary(&e);
    assert_eq!(
        (s["finished_runs"].as_u64(), s["failed_runs"].as_u64()),
        (Some(4), Some(2))
    );
}

#[test]
fn summarize_never_replaces_results_it_cannot_rebuild() {
    let d = scratch("summaries-overwrite");
    let sharded = |i: &str| {
        let out = format!("s{i}");
        let r = rcal_in(
            &d,
            &[
                "experiment",
                "highway",
                "--datasets",
                "4",
                "--he",
                "5",
                "--algorithms",
                "tree",
                "--shard",
                &format!("{i}/2"),
                "--out",
                &out,
            ],
        );
        assert_eq!(r.code, Some(0), "{r:?}");
    };
    sharded("1");
    sharded("2");
    let r = rcal_in(&d, &["summarize", "s1", "s2", "--out", "all"]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let before = std::fs::read(d.join("all/summary.json")).unwrap();
    assert_eq!(summary(&d.join("all"))["finished_runs"], 4);
    // Fewer runs than the summary there: refused, nothing changed.
    let r = rcal_in(&d, &["summarize", "s1", "--out", "all"]);
    let line = r.clean_failure();
    assert!(
        line.contains("holds a summary of 4 runs and the folders given have"),
        "{line}"
    );
    assert_eq!(std::fs::read(d.join("all/summary.json")).unwrap(), before);
    // A folder with runs of its own that are not among the inputs: refused.
    let r = rcal_in(&d, &["summarize", "s1", "--out", "s2"]);
    assert!(
        r.clean_failure()
            .contains("holds runs (runs.jsonl) that are not among the folders given"),
        "{r:?}"
    );
    // Another configuration's folder: refused.
    let r = rcal_in(&d, &tiny_experiment("other"));
    assert_eq!(r.code, Some(0));
    let other = std::fs::read(d.join("other/summary.json")).unwrap();
    let r = rcal_in(&d, &["summarize", "s1", "s2", "--out", "other"]);
    assert!(
        r.clean_failure().contains("holds another configuration"),
        "{r:?}"
    );
    assert_eq!(std::fs::read(d.join("other/summary.json")).unwrap(), other);
    // The same inputs again: allowed, same bytes.
    let r = rcal_in(&d, &["summarize", "s1", "s2", "--out", "all"]);
    assert_eq!(r.code, Some(0), "{r:?}");
    assert_eq!(std::fs::read(d.join("all/summary.json")).unwrap(), before);
}
