//! Helpers of the integration tests: run the real binary under a memory cap and a deadline, read
//! an experiment folder's runs.
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What a run of the binary gave.
#[derive(Debug)]
pub struct Run {
    /// The exit code (`None` when killed by a signal).
    pub code: Option<i32>,
    /// Stdout.
    pub out: String,
    /// Stderr.
    pub err: String,
}

impl Run {
    /// A failure with exactly one line on stderr, `error: ...`, with no panic.
    pub fn clean_failure(&self) -> &str {
        assert_eq!(self.code, Some(1), "expected exit 1: {self:?}");
        assert!(!self.err.contains("panicked"), "{self:?}");
        let lines: Vec<&str> = self
            .err
            .lines()
            .filter(|l| l.starts_with("error:"))
            .collect();
        assert_eq!(lines.len(), 1, "one error line expected: {self:?}");
        lines[0]
    }
}

/// Virtual memory cap of every run, in KiB (the 200 MB of the issue, plus the address space
/// the allocator and thread stacks reserve without using).
pub const MEMORY_KIB: u64 = 1_000_000;

/// Run `rcal args` in `dir` under [`MEMORY_KIB`] and a 60 s deadline.
pub fn rcal_in(dir: &Path, args: &[&str]) -> Run {
    let script = format!("ulimit -v {MEMORY_KIB}; exec \"$0\" \"$@\"");
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_rcal"))
        .args(args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", "2")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run rcal");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out.read_to_end(&mut s);
        s
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err.read_to_end(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("rcal {args:?} still running after 60 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Run {
        code: status.code(),
        out: String::from_utf8_lossy(&reader.join().unwrap()).into_owned(),
        err: String::from_utf8_lossy(&err_reader.join().unwrap()).into_owned(),
    }
}

/// A fresh directory under the target dir.
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small MDP file: `rewards` rows, every action staying in its state... or moving to state 0.
pub fn mdp_text(gamma: f64, rewards: &[&[f64]]) -> String {
    let ns = rewards.len();
    let na = rewards[0].len();
    let rows: Vec<String> = rewards
        .iter()
        .map(|r| {
            format!(
                "[{}]",
                r.iter()
                    .map(|x| format!("{x:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    let trans: Vec<String> = (0..ns)
        .map(|s| {
            let acts: Vec<String> = (0..na).map(|_| format!("[[{s}, 1.0]]")).collect();
            format!("[{}]", acts.join(", "))
        })
        .collect();
    format!(
        "{{\"format\": \"rcal-mdp/1\", \"num_states\": {ns}, \"num_actions\": {na}, \"gamma\": {gamma:?}, \"rewards\": [{}], \"transitions\": [{}]}}\n",
        rows.join(", "),
        trans.join(", ")
    )
}

/// `rcal demos`: one Highway trajectory of length 5 into `d.jsonl` (the fixture most tests start
/// from).
pub const TINY_DEMOS: &[&str] = &[
    "demos",
    "--env",
    "highway",
    "--trajectories",
    "1",
    "--length",
    "5",
    "-o",
    "d.jsonl",
];

/// `rcal experiment highway`, one dataset of `H_E = 5`, the tree baseline only, into `out`.
pub fn tiny_experiment(out: &str) -> [&str; 10] {
    [
        "experiment",
        "highway",
        "--datasets",
        "1",
        "--he",
        "5",
        "--algorithms",
        "tree",
        "--out",
        out,
    ]
}

/// The binary as a [`Command`] (2 worker threads), for runs that need their own pipes.
pub fn command() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rcal"));
    c.env("RAYON_NUM_THREADS", "2");
    c
}

/// The records of `dir/runs.jsonl`, in file order.
pub fn records(dir: &Path) -> Vec<rcal::experiments::RunRecord> {
    std::fs::read_to_string(dir.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}
