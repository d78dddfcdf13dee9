//! Paths: every output is written to a temporary file beside the target and renamed over a
//! regular file only; links, FIFOs, devices, directories and the command's own inputs are
//! refused, and a failed write leaves the previous file intact.

mod common;
use common::{rcal_in, scratch};
use std::path::Path;

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}

/// The files of `dir`, sorted (to see that no temporary is left behind).
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn links_fifos_devices_and_directories_are_refused() {
    let d = scratch("paths-special");
    std::fs::write(d.join("keep.json"), "precious").unwrap();
    std::os::unix::fs::symlink("keep.json", d.join("link.json")).unwrap();
    std::fs::create_dir(d.join("dir.json")).unwrap();
    assert!(
        std::process::Command::new("mkfifo")
            .arg(d.join("fifo"))
            .status()
            .unwrap()
            .success()
    );
    for (target, kind) in [
        ("link.json", "a symbolic link"),
        ("dir.json", "a directory"),
        ("fifo", "a FIFO"),
        ("/dev/null", "a device"),
    ] {
        for args in [
            vec!["env", "export", "highway", "-o", target],
            vec!["demos", "--env", "highway", "-o", target],
        ] {
            let r = rcal_in(&d, &args);
            assert_eq!(
                r.clean_failure(),
                format!(
                    "error: {target}: refusing to write: it is {kind} (rcal writes regular files only)"
                ),
                "{args:?}"
            );
        }
    }
    assert_eq!(read(&d.join("keep.json")), b"precious");
    assert!(
        std::fs::symlink_metadata(d.join("link.json"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(
        names(&d),
        vec!["dir.json", "fifo", "keep.json", "link.json"]
    );
}

#[test]
fn a_command_never_overwrites_its_inputs() {
    let d = scratch("paths-inputs");
    assert_eq!(
        rcal_in(
            &d,
            &[
                "demos", "--env", "highway", "--length", "5", "-o", "d.jsonl"
            ]
        )
        .code,
        Some(0)
    );
    assert_eq!(
        rcal_in(&d, &["env", "export", "highway", "-o", "h.json"]).code,
        Some(0)
    );
    std::fs::hard_link(d.join("d.jsonl"), d.join("hard.jsonl")).unwrap();
    let demos = read(&d.join("d.jsonl"));
    let mdp = read(&d.join("h.json"));
    for (args, input) in [
        (
            vec![
                "fit", "--env", "highway", "--demos", "d.jsonl", "-o", "d.jsonl",
            ],
            "d.jsonl",
        ),
        (
            vec![
                "fit",
                "--env",
                "highway",
                "--demos",
                "d.jsonl",
                "-o",
                "./d.jsonl",
            ],
            "d.jsonl",
        ),
        (
            vec![
                "fit",
                "--env",
                "highway",
                "--demos",
                "d.jsonl",
                "-o",
                "hard.jsonl",
            ],
            "d.jsonl",
        ),
        (
            vec![
                "fit", "--mdp", "h.json", "--demos", "d.jsonl", "-o", "h.json",
            ],
            "h.json",
        ),
        (
            vec![
                "fit",
                "--env",
                "highway",
                "--demos",
                "d.jsonl",
                "--dynamics",
                "hard.jsonl",
                "-o",
                "hard.jsonl",
            ],
            "d.jsonl",
        ),
        (vec!["demos", "--mdp", "h.json", "-o", "h.json"], "h.json"),
    ] {
        let r = rcal_in(&d, &args);
        let line = r.clean_failure();
        assert!(
            line.contains("refusing to write: it is the input"),
            "{args:?}: {line}"
        );
        assert!(
            line.contains(input) || line.contains("hard.jsonl"),
            "{line}"
        );
    }
    assert_eq!(read(&d.join("d.jsonl")), demos);
    assert_eq!(read(&d.join("h.json")), mdp);
}

#[test]
fn outputs_replace_regular_files_whole_and_leave_no_temporary() {
    let d = scratch("paths-atomic");
    std::fs::write(d.join("m.json"), "old").unwrap();
    assert_eq!(
        rcal_in(
            &d,
            &[
                "demos", "--env", "highway", "--length", "5", "-o", "d.jsonl"
            ]
        )
        .code,
        Some(0)
    );
    let r = rcal_in(
        &d,
        &[
            "fit", "--env", "highway", "--demos", "d.jsonl", "--rounds", "2", "-o", "m.json",
        ],
    );
    assert_eq!(r.code, Some(0), "{r:?}");
    assert!(read(&d.join("m.json")).starts_with(b"{"));
    // A failed fit (a bad option found late) leaves the previous model as it was.
    std::fs::write(d.join("m.json"), "old").unwrap();
    let r = rcal_in(
        &d,
        &[
            "fit", "--env", "garnet", "--demos", "d.jsonl", "-o", "m.json",
        ],
    );
    r.clean_failure();
    assert_eq!(read(&d.join("m.json")), b"old");
    assert_eq!(names(&d), vec!["d.jsonl", "m.json"]);
    // A missing folder is named.
    let r = rcal_in(
        &d,
        &["env", "export", "highway", "-o", "no/such/dir/h.json"],
    );
    assert!(r.clean_failure().contains("no/such/dir/h.json"), "{r:?}");
}

#[test]
fn a_full_disk_leaves_the_previous_output_intact() {
    // A 64 KiB file system (tmpfs, when this machine lets us mount one): the Highway's file
    // does not fit.
    let d = scratch("paths-full");
    let small = d.join("small");
    std::fs::create_dir(&small).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&small)
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("skipped: cannot mount a small file system here");
        return;
    }
    std::fs::write(small.join("h.json"), "old").unwrap();
    let r = rcal_in(&d, &["env", "export", "highway", "-o", "small/h.json"]);
    let kept = std::fs::read(small.join("h.json"));
    let left = names(&small);
    let _ = std::process::Command::new("umount").arg(&small).status();
    let line = r.clean_failure();
    assert!(line.contains("No space left on device"), "{line}");
    assert_eq!(kept.unwrap(), b"old");
    assert_eq!(left, vec!["h.json"]);
}
