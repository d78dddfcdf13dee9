//! Locking: an experiment folder is locked while a process uses it; a second process gets
//! "in use by pid N" at once, and two configurations racing on a new folder never mix.

mod common;
use common::{command, rcal_in, scratch, tiny_experiment};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A slow experiment (several SCIRL runs) started in the background on `out`.
fn start(dir: &std::path::Path, out: &str, seed: &str) -> std::process::Child {
    command()
        .args([
            "experiment",
            "highway-random",
            "--datasets",
            "4",
            "--algorithms",
            "scirl,re,rcal",
            "--threads",
            "1",
            "--seed",
            seed,
            "--out",
            out,
        ])
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Wait until `out/.rcal.lock` names a pid.
fn wait_locked(dir: &std::path::Path, out: &str) -> u32 {
    let start = Instant::now();
    loop {
        if let Ok(t) = std::fs::read_to_string(dir.join(out).join(".rcal.lock"))
            && let Ok(pid) = t.trim().parse()
        {
            return pid;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "never locked");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_second_process_is_refused_with_the_first_ones_pid() {
    let d = scratch("locking-second");
    let r = rcal_in(&d, &tiny_experiment("e"));
    assert_eq!(r.code, Some(0), "{r:?}");
    // This test process holds the folder, as a running experiment would.
    let held = rcal::lock::FolderLock::exclusive(&d.join("e")).unwrap();
    let pid = std::process::id();
    let before = std::fs::read(d.join("e/runs.jsonl")).unwrap();
    for args in [
        vec![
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
        ],
        vec!["experiment", "garnet", "--out", "e"],
        vec!["summarize", "e"],
        vec!["summarize", "e", "--out", "merged"],
    ] {
        let t = Instant::now();
        let r = rcal_in(&d, &args);
        assert_eq!(
            r.clean_failure(),
            format!("error: e: in use by pid {pid}: wait for it to end, or use another folder"),
            "{args:?}"
        );
        assert!(t.elapsed() < Duration::from_secs(5));
    }
    assert_eq!(std::fs::read(d.join("e/runs.jsonl")).unwrap(), before);
    drop(held);
    // A real experiment holds it while it runs; once it is killed the lock is gone.
    let mut first = start(&d, "slow", "0");
    let pid = wait_locked(&d, "slow");
    assert_eq!(pid, first.id());
    let r = rcal_in(&d, &["summarize", "slow"]);
    if first.try_wait().unwrap().is_none() {
        assert!(
            r.clean_failure().contains(&format!("in use by pid {pid}")),
            "{r:?}"
        );
    }
    let _ = first.kill();
    let _ = first.wait();
    let r = rcal_in(&d, &["summarize", "slow"]);
    assert!(!r.err.contains("in use"), "{r:?}");
}

#[test]
fn two_configurations_racing_on_a_new_folder_never_mix() {
    let d = scratch("locking-race");
    let mut a = start(&d, "new", "1");
    let mut b = start(&d, "new", "2");
    let (sa, sb) = (a.wait().unwrap(), b.wait().unwrap());
    // Exactly one of them owns the folder; every run in it is of that one configuration.
    assert!(sa.success() ^ sb.success(), "{sa:?} {sb:?}");
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("new/config.json")).unwrap()).unwrap();
    let id = config["config_id"].as_str().unwrap().to_string();
    let runs = std::fs::read_to_string(d.join("new/runs.jsonl")).unwrap_or_default();
    for line in runs.lines() {
        let r: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(r["config_id"].as_str(), Some(id.as_str()), "{line}");
    }
}
