//! Sizes: every count that sizes an allocation or a loop is checked against its documented limit
//! before anything is allocated; over it, one error line naming the flag, the value and the
//! limit, within seconds and bounded memory (each run is capped at 1 GB of address space).

mod common;
use common::{TINY_DEMOS, rcal_in, scratch};

const MAX: &str = "18446744073709551615";

#[test]
fn demos_refuse_sizes_over_the_limit() {
    let d = scratch("sizes-demos");
    for (n, l, value) in [
        (MAX, "5", "92233720368547758075"),
        ("100000000", "100", "10000000000"),
        ("5", MAX, "92233720368547758075"),
    ] {
        let r = rcal_in(
            &d,
            &[
                "demos",
                "--env",
                "highway",
                "--trajectories",
                n,
                "--length",
                l,
                "-o",
                "t.jsonl",
            ],
        );
        let line = r.clean_failure();
        assert_eq!(
            line,
            format!(
                "error: --trajectories x --length = {value} is over the limit of 10000000 transitions"
            )
        );
        assert!(!d.join("t.jsonl").exists());
    }
    // 0 is refused as such.
    let r = rcal_in(
        &d,
        &[
            "demos",
            "--env",
            "highway",
            "--trajectories",
            "0",
            "-o",
            "t.jsonl",
        ],
    );
    assert!(
        r.clean_failure()
            .contains("`trajectories` = 0: must be at least 1"),
        "{r:?}"
    );
    // Negative and non-numeric counts are refused by the parser.
    let r = rcal_in(
        &d,
        &[
            "demos", "--env", "highway", "--length", "-1", "-o", "t.jsonl",
        ],
    );
    assert_eq!(r.code, Some(2), "{r:?}");
}

#[test]
fn experiment_plans_are_counted_without_wrapping() {
    let d = scratch("sizes-experiment");
    // 1229782938247303442 x 15 series wraps to 14 in 64 bits.
    let r = rcal_in(
        &d,
        &[
            "experiment",
            "highway",
            "--datasets",
            "1229782938247303442",
            "--dry-run",
        ],
    );
    let line = r.clean_failure();
    assert!(
        line.contains("= 18446744073709551630 is over the limit of 1000000 runs"),
        "{line}"
    );
    let r = rcal_in(&d, &["experiment", "highway", "--he", MAX, "--out", "e"]);
    let line = r.clean_failure();
    assert!(line.contains("K_E) x H_E` = 92233720368547758075: is over the limit of 10000000 transitions per dataset"), "{line}");
    assert!(!d.join("e").join("runs.jsonl").exists());
    let r = rcal_in(
        &d,
        &["experiment", "highway", "--threads", "100000", "--out", "e"],
    );
    assert_eq!(
        r.clean_failure(),
        "error: --threads = 100000 is over the limit of 1024 threads"
    );
    let r = rcal_in(&d, &["experiment", "highway", "--rounds", MAX, "--dry-run"]);
    assert!(
        r.clean_failure()
            .contains("must be at most 100000 (the limit)"),
        "{r:?}"
    );
    let r = rcal_in(&d, &["experiment", "highway", "--garnets", "0"]);
    r.clean_failure();
    // A grid of sweeps is bounded before it is built: 2000 x 2000 values.
    let values: Vec<String> = (0..2000).map(|i| i.to_string()).collect();
    let a = format!("rounds={}", values.join(","));
    let b = format!("max_depth={}", values.join(","));
    let r = rcal_in(
        &d,
        &[
            "experiment",
            "highway",
            "--sweep",
            &a,
            "--sweep",
            &b,
            "--dry-run",
        ],
    );
    assert!(
        r.clean_failure()
            .contains("rounds x max_depth = 4000000 is over the limit of 1000000 series"),
        "{r:?}"
    );
}

#[test]
fn fit_rounds_and_iterations_are_bounded() {
    let d = scratch("sizes-fit");
    let r = rcal_in(&d, TINY_DEMOS);
    assert_eq!(r.code, Some(0), "{r:?}");
    for (flag, value, algorithm) in [
        ("--rounds", "100000000", "rcal"),
        ("--iterations", "100000000", "scirl"),
        ("--iterations", "100000000", "lspi"),
    ] {
        let r = rcal_in(
            &d,
            &[
                "fit",
                "--env",
                "highway",
                "--demos",
                "d.jsonl",
                "--algorithm",
                algorithm,
                flag,
                value,
                "-o",
                "m.json",
            ],
        );
        assert!(
            r.clean_failure()
                .contains("must be at most 100000 (the limit)"),
            "{flag} {value}: {r:?}"
        );
    }
    let r = rcal_in(
        &d,
        &[
            "fit", "--env", "highway", "--demos", "d.jsonl", "--rounds", "0", "-o", "m.json",
        ],
    );
    assert!(
        r.clean_failure()
            .contains("`rounds` = 0: must be at least 1"),
        "{r:?}"
    );
    let r = rcal_in(
        &d,
        &[
            "fit", "--env", "highway", "--demos", "d.jsonl", "--rounds", "-5", "-o", "m.json",
        ],
    );
    r.clean_failure();
    assert!(!d.join("m.json").exists());
}

#[test]
fn value_iteration_refuses_what_it_cannot_finish() {
    let d = scratch("sizes-vi");
    let r = rcal_in(
        &d,
        &[
            "env", "export", "garnet", "--seed", "1", "--gamma", "0.99999", "--sizes", "4,4", "-o",
            "g.json",
        ],
    );
    assert_eq!(r.code, Some(0), "{r:?}");
    let start = std::time::Instant::now();
    let r = rcal_in(&d, &["mdp", "solve", "--method", "vi", "g.json"]);
    let line = r.clean_failure();
    assert!(
        line.contains("value iteration would need about 3"),
        "{line}"
    );
    assert!(line.contains("use policy iteration"), "{line}");
    assert!(start.elapsed().as_secs() < 5);
    // Policy iteration solves it.
    let r = rcal_in(&d, &["mdp", "solve", "g.json"]);
    assert_eq!(r.code, Some(0), "{r:?}");
    for tol in ["NaN", "inf", "-1", "0"] {
        let r = rcal_in(
            &d,
            &["mdp", "solve", "--method", "vi", "--tol", tol, "g.json"],
        );
        assert!(
            r.clean_failure().contains("must be a finite number > 0"),
            "{tol}: {r:?}"
        );
    }
}

#[test]
fn binary_and_endless_inputs_are_refused_at_once() {
    let d = scratch("sizes-files");
    let r = rcal_in(&d, &["mdp", "solve", "/dev/zero"]);
    assert_eq!(
        r.clean_failure(),
        "error: /dev/zero: not a text file (a NUL byte at offset 0)"
    );
    let r = rcal_in(
        &d,
        &[
            "fit",
            "--env",
            "highway",
            "--demos",
            "/dev/zero",
            "-o",
            "m.json",
        ],
    );
    assert!(r.clean_failure().contains("not a text file"), "{r:?}");
    let r = rcal_in(&d, &["evaluate", "/dev/urandom", "--env", "highway"]);
    r.clean_failure();
}
