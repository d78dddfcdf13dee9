//! Messages: NaN and infinity named as such, one spelling of numbers (no 300-digit integers, no
//! `Some(...)`), a byte-order mark or a JSON value of the wrong kind named as such.

mod common;
use common::{TINY_DEMOS, rcal_in, scratch};

fn setup(name: &str) -> std::path::PathBuf {
    let d = scratch(name);
    let r = rcal_in(&d, TINY_DEMOS);
    assert_eq!(r.code, Some(0), "{r:?}");
    d
}

/// No message may hold a long run of digits, a debug `Some(`, or a JSON `null` for a number.
fn well_spelled(line: &str) {
    let mut run = 0;
    for c in line.chars() {
        run = if c.is_ascii_digit() { run + 1 } else { 0 };
        assert!(run <= 24, "a long number in: {line}");
    }
    assert!(!line.contains("Some("), "{line}");
    assert!(!line.contains("= null"), "{line}");
}

#[test]
fn non_finite_flags_are_named_as_such() {
    let d = setup("messages-flags");
    let fit = |flag: &str, value: &str| {
        rcal_in(
            &d,
            &[
                "fit",
                "--env",
                "highway",
                "--demos",
                "d.jsonl",
                "--algorithm",
                "lspi",
                flag,
                value,
                "-o",
                "m.json",
            ],
        )
    };
    for (flag, value, spelled) in [
        ("--lambda", "NaN", "NaN"),
        ("--lambda", "inf", "infinity"),
        ("--lambda", "-inf", "-infinity"),
        ("--ridge", "NaN", "NaN"),
        ("--nu", "infinity", "infinity"),
    ] {
        let r = fit(flag, value);
        let line = r.clean_failure();
        assert_eq!(
            line,
            format!("error: {flag} {spelled}: must be a finite number")
        );
    }
    for (set, spelled) in [
        ("lambda=NaN", "NaN is NaN"),
        ("ridge=1e400", "1e400 is infinity"),
        ("ridge=-inf", "-inf is -infinity"),
    ] {
        let r = rcal_in(
            &d,
            &[
                "fit", "--env", "highway", "--demos", "d.jsonl", "--set", set, "-o", "m.json",
            ],
        );
        let line = r.clean_failure();
        assert!(
            line.contains(spelled) && line.contains("not a finite number"),
            "{line}"
        );
    }
    let r = rcal_in(
        &d,
        &["experiment", "highway", "--lambda", "NaN", "--dry-run"],
    );
    assert_eq!(
        r.clean_failure(),
        "error: --lambda NaN: must be a finite number"
    );
    let r = rcal_in(
        &d,
        &["experiment", "highway", "--set", "lambda=inf", "--dry-run"],
    );
    assert!(r.clean_failure().contains("inf is infinity"), "{r:?}");
    for (gamma, spelled) in [
        ("NaN", "NaN"),
        ("inf", "infinity"),
        ("1e300", "1e300"),
        ("-1", "-1"),
    ] {
        for args in [
            vec!["env", "info", "highway", "--gamma", gamma],
            vec!["experiment", "highway", "--gamma", gamma, "--dry-run"],
            vec![
                "demos", "--env", "highway", "--gamma", gamma, "-o", "x.jsonl",
            ],
        ] {
            let r = rcal_in(&d, &args);
            let line = r.clean_failure();
            well_spelled(line);
            assert!(
                line.contains(&format!("= {spelled}: must be in [0, 1)")),
                "{args:?}: {line}"
            );
        }
    }
    for lambda in ["1e300", "-1e300", "1e-300"] {
        let r = rcal_in(
            &d,
            &[
                "fit", "--env", "highway", "--demos", "d.jsonl", "--lambda", lambda, "-o", "m.json",
            ],
        );
        if r.code != Some(0) {
            well_spelled(r.clean_failure());
        }
    }
}

#[test]
fn a_byte_order_mark_or_a_wrong_kind_of_value_is_named() {
    let d = setup("messages-files");
    let good = std::fs::read_to_string(d.join("d.jsonl")).unwrap();
    let cases = [
        (
            format!("\u{feff}{good}"),
            "line 1: starts with a byte-order mark (U+FEFF)",
        ),
        (
            format!("[1, 2]\n{good}"),
            "line 1: expected an object, found an array",
        ),
        (
            format!("{good}42\n"),
            "line 6: expected an object, found a number",
        ),
        (
            format!("{good}null\n"),
            "line 6: expected an object, found null",
        ),
        (
            format!("\"state\"\n{good}"),
            "line 1: expected an object, found a string",
        ),
    ];
    for (text, message) in cases {
        std::fs::write(d.join("bad.jsonl"), text).unwrap();
        let r = rcal_in(
            &d,
            &[
                "fit",
                "--env",
                "highway",
                "--demos",
                "bad.jsonl",
                "-o",
                "m.json",
            ],
        );
        let line = r.clean_failure();
        assert!(line.contains(&format!("bad.jsonl: {message}")), "{line}");
    }
    // An MDP file and a model file with a BOM, and a model of the wrong kind.
    let r = rcal_in(&d, &["env", "export", "highway", "-o", "h.json"]);
    assert_eq!(r.code, Some(0));
    let h = std::fs::read_to_string(d.join("h.json")).unwrap();
    std::fs::write(d.join("bom.json"), format!("\u{feff}{h}")).unwrap();
    let r = rcal_in(&d, &["mdp", "solve", "bom.json"]);
    assert!(
        r.clean_failure()
            .contains("bom.json: starts with a byte-order mark (U+FEFF)"),
        "{r:?}"
    );
    std::fs::write(d.join("m.json"), "\u{feff}{}").unwrap();
    let r = rcal_in(&d, &["evaluate", "m.json", "--env", "highway"]);
    assert!(
        r.clean_failure()
            .contains("m.json: not a model: starts with a byte-order mark"),
        "{r:?}"
    );
    std::fs::write(d.join("m.json"), "[1, 2, 3]").unwrap();
    let r = rcal_in(&d, &["evaluate", "m.json", "--env", "highway"]);
    assert!(
        r.clean_failure()
            .contains("m.json: not a model: expected an object, found an array"),
        "{r:?}"
    );
}

#[test]
fn numbers_in_mdp_errors_have_one_spelling() {
    let d = scratch("messages-mdp");
    for (gamma, spelled) in [("1e300", "`gamma` = 1e300"), ("1.5", "`gamma` = 1.5")] {
        let text = format!(
            "{{\"format\": \"rcal-mdp/1\", \"num_states\": 1, \"num_actions\": 1, \"gamma\": {gamma}, \"rewards\": [[0.0]], \"transitions\": [[[[0, 1.0]]]]}}"
        );
        std::fs::write(d.join("m.json"), text).unwrap();
        let r = rcal_in(&d, &["mdp", "solve", "m.json"]);
        let line = r.clean_failure();
        well_spelled(line);
        assert!(line.contains(spelled), "{line}");
    }
}
