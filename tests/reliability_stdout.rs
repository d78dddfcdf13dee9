//! Stdout: a closed pipe ends a command quietly with status 141 (128 + SIGPIPE, the shells'
//! convention), a full device is a one-line error, never a panic.

mod common;
use common::{command, scratch, tiny_experiment};
use std::process::Stdio;

fn garnet(dir: &std::path::Path) {
    let s = command()
        .args(["env", "export", "garnet", "--seed", "2", "-o"])
        .arg(dir.join("g.json"))
        .status()
        .unwrap();
    assert!(s.success());
}

/// Commands that print, with their arguments (run in a folder holding `g.json`, `d.jsonl`,
/// `m.json` and a finished experiment `e/`).
fn printers() -> Vec<Vec<&'static str>> {
    vec![
        vec!["env", "info", "highway"],
        vec!["mdp", "solve", "g.json"],
        vec!["evaluate", "m.json", "--env", "highway"],
        tiny_experiment("e").to_vec(),
        vec!["summarize", "e"],
        [&tiny_experiment("e")[..], &["--dry-run"]].concat(),
    ]
}

fn setup(name: &str) -> std::path::PathBuf {
    let d = scratch(name);
    garnet(&d);
    let run = |args: &[&str]| {
        let o = command().args(args).current_dir(&d).output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    run(&[
        "demos", "--env", "highway", "--length", "5", "-o", "d.jsonl",
    ]);
    run(&[
        "fit",
        "--env",
        "highway",
        "--demos",
        "d.jsonl",
        "--algorithm",
        "tree",
        "-o",
        "m.json",
    ]);
    d
}

#[test]
fn a_full_stdout_is_a_one_line_error() {
    let d = setup("stdout-full");
    for args in printers() {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let o = command()
            .args(&args)
            .current_dir(&d)
            .stdout(full)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        let last = err.lines().last().unwrap();
        assert_eq!(
            last, "error: <stdout>: No space left on device (os error 28)",
            "{args:?}"
        );
    }
}

#[test]
fn a_closed_pipe_ends_quietly_with_status_141() {
    let d = setup("stdout-pipe");
    for args in printers() {
        // The reading end is closed before the command starts.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = command()
            .args(&args)
            .current_dir(&d)
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(141), "{args:?}: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("error:"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn a_closed_stderr_is_no_panic() {
    let d = setup("stdout-stderr");
    let o = command()
        .args([
            "demos", "--env", "highway", "--length", "5", "-o", "x.jsonl",
        ])
        .current_dir(&d)
        .stderr(
            std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/full")
                .unwrap(),
        )
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(d.join("x.jsonl").exists());
}
