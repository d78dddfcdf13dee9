//! `rcal experiment` and `rcal summarize` from the outside: refusals with clear messages.

use std::path::PathBuf;
use std::process::Command;

const SLURM: [&str; 5] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_MAX",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_CPUS_PER_TASK",
];

/// Run rcal with the Slurm variables `vars` (and no others, even inside a Slurm job).
fn rcal_in(vars: &[(&str, &str)], args: &[&str]) -> (bool, String, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rcal"));
    for v in SLURM {
        c.env_remove(v);
    }
    let out = c
        .envs(vars.iter().copied())
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn rcal(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rcal"))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn unknown_experiments_presets_and_shards_are_refused() {
    let (ok, _, err) = rcal(&["experiment", "higway"]);
    assert!(!ok);
    assert!(
        err.contains(
            "unknown experiment `higway` (known: highway, highway-random, garnet, garnet-random, mdp; registered environments: none)"
        ),
        "{err}"
    );
    let (ok, _, err) = rcal(&["experiment", "highway", "--preset", "huge"]);
    assert!(
        !ok && err.contains("unknown preset `huge` (known: quick, paper)"),
        "{err}"
    );
    let (ok, _, err) = rcal(&["experiment", "highway", "--shard", "0/4"]);
    assert!(
        !ok && err.contains("shards are numbered 1/N to N/N"),
        "{err}"
    );
    let (ok, _, err) = rcal(&["experiment", "highway", "--garnets", "4"]);
    assert!(
        !ok && err.contains(
            "--garnets applies to the Garnet experiments and registered environments only"
        ),
        "{err}"
    );
    let (ok, _, err) = rcal(&["experiment", "highway", "--sweep", "lambda"]);
    assert!(
        !ok && err.contains("--sweep `lambda`: expected KEY=VALUE,VALUE,..."),
        "{err}"
    );
    let (ok, _, err) = rcal(&[
        "experiment",
        "highway",
        "--lambda",
        "0.1",
        "--set",
        "lambda=0.2",
    ]);
    assert!(
        !ok && err.contains("parameter `lambda` is set twice"),
        "{err}"
    );
    let (ok, _, err) = rcal(&["experiment", "highway", "--he", "5,5"]);
    assert!(
        !ok && err.contains("H_E") && err.contains("listed twice"),
        "{err}"
    );
}

#[test]
fn summarize_needs_folders_of_experiments() {
    let (ok, _, err) = rcal(&["summarize", "/nonexistent/a", "/nonexistent/b"]);
    assert!(
        !ok && err.contains("say where to write the merged summary with --out"),
        "{err}"
    );
    let (ok, _, err) = rcal(&["summarize", "/nonexistent/a"]);
    assert!(!ok && err.contains("/nonexistent/a/config.json"), "{err}");
}

#[test]
fn unknown_algorithms_and_parameters_are_refused() {
    let (ok, _, err) = rcal(&[
        "experiment",
        "highway",
        "--algorithms",
        "rcal,svm",
        "--dry-run",
    ]);
    assert!(
        !ok && err.contains("unknown algorithm `svm` (known: rcal, boosted"),
        "{err}"
    );
    let (ok, _, err) = rcal(&["experiment", "highway", "--sweep", "lamda=0,1", "--dry-run"]);
    assert!(!ok, "{err}");
    assert!(
        err.contains("`lamda` is not a parameter of any selected algorithm"),
        "{err}"
    );
    assert!(err.contains("rcal: ") && err.contains("lambda"), "{err}");
    // lambda on boosted alone: fixed by definition, said so.
    let (ok, _, err) = rcal(&[
        "experiment",
        "highway",
        "--algorithms",
        "boosted",
        "--lambda",
        "0.5",
        "--dry-run",
    ]);
    assert!(!ok && err.contains("`lambda` cannot be changed"), "{err}");
    let (ok, out, err) = rcal(&[
        "experiment",
        "highway",
        "--sweep",
        "lambda=0,0.1,1",
        "--dry-run",
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("sweep `lambda` applies to rcal (fixed in boosted)"),
        "{out}"
    );
    assert!(
        out.contains("series: rcal lambda=0.1") && out.contains("210 runs"),
        "{out}"
    );
    let (ok, _, err) = rcal(&["experiment", "garnet", "--garnet", "colour=3", "--dry-run"]);
    assert!(
        !ok && err.contains("unknown Garnet parameter `colour` (known: "),
        "{err}"
    );
}

#[test]
fn shard_auto_reads_the_slurm_array_and_is_refused_outside_one() {
    let (ok, _, err) = rcal_in(
        &[],
        &["experiment", "highway", "--shard", "auto", "--dry-run"],
    );
    assert!(
        !ok && err
            .contains("--shard auto: not in a Slurm array job (SLURM_ARRAY_TASK_ID is not set)"),
        "{err}"
    );
    let task = |id, lo, hi, n| {
        [
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_MIN", lo),
            ("SLURM_ARRAY_TASK_MAX", hi),
            ("SLURM_ARRAY_TASK_COUNT", n),
        ]
    };
    let dry = ["experiment", "highway", "--shard", "auto", "--dry-run"];
    let (ok, out, err) = rcal_in(&task("2", "1", "3", "3"), &dry);
    assert!(
        ok && out.contains("150 runs (this is shard 2/3)"),
        "{out}{err}"
    );
    // A rerun of task 2 alone needs N, and gets it from auto/N.
    let (ok, _, err) = rcal_in(&task("2", "2", "2", "1"), &dry);
    assert!(!ok && err.contains("give N: --shard auto/N"), "{err}");
    let (ok, out, err) = rcal_in(
        &task("2", "2", "2", "1"),
        &["experiment", "highway", "--shard", "auto/3", "--dry-run"],
    );
    assert!(ok && out.contains("(this is shard 2/3)"), "{out}{err}");
    let (ok, _, err) = rcal_in(&task("5", "1", "4", "4"), &dry);
    assert!(!ok && err.contains("inconsistent Slurm array"), "{err}");
    let (ok, _, err) = rcal_in(
        &[("SLURM_CPUS_PER_TASK", "0")],
        &["experiment", "highway", "--dry-run"],
    );
    assert!(
        !ok && err.contains("SLURM_CPUS_PER_TASK=\"0\" is not a positive number of CPUs"),
        "{err}"
    );
}

#[test]
fn summarize_lists_the_missing_runs_and_their_shards() {
    let dir = std::env::temp_dir().join(format!("rcal-cli-missing-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let shard1: PathBuf = dir.join("shard-1");
    let s1 = shard1.to_str().unwrap();
    // 6 runs of the tree (3 s in all); shard 1 of 2 holds some of them.
    let exp = [
        "experiment",
        "highway",
        "--algorithms",
        "tree",
        "--he",
        "5",
        "--datasets",
        "6",
        "--threads",
        "1",
    ];
    let (ok, _, err) = rcal_in(&[], &[&exp[..], &["--shard", "1/2", "--out", s1]].concat());
    assert!(ok, "{err}");
    let merged = dir.join("merged");
    let (ok, out, err) = rcal_in(
        &[],
        &[
            "summarize",
            s1,
            "--out",
            merged.to_str().unwrap(),
            "--shards",
            "2",
        ],
    );
    assert!(ok, "{err}");
    let done = std::fs::read_to_string(shard1.join("runs.jsonl"))
        .unwrap()
        .lines()
        .count();
    assert!(done > 0 && done < 6, "{done}");
    assert!(
        out.contains(&format!("{done} of 6 runs (partial)")),
        "{out}"
    );
    assert!(
        err.contains(&format!("warning: {} of 6 runs are missing", 6 - done))
            && err.contains("tree, H_E 5, dataset")
            && err.contains("(shard 2/2)")
            && !err.contains("(shard 1/2)")
            && err.contains("missing shards of 2: 2 "),
        "{err}"
    );
    // The rest, and nothing is missing.
    let shard2 = dir.join("shard-2");
    let s2 = shard2.to_str().unwrap();
    let (ok, _, err) = rcal_in(&[], &[&exp[..], &["--shard", "2/2", "--out", s2]].concat());
    assert!(ok, "{err}");
    let (ok, out, err) = rcal_in(
        &[],
        &[
            "summarize",
            s1,
            s2,
            "--out",
            merged.to_str().unwrap(),
            "--shards",
            "2",
        ],
    );
    assert!(
        ok && out.contains("6 of 6 runs\n") && !err.contains("are missing"),
        "{out}{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
