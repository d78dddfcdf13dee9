//! `rcal compare`: the series of two folders that drew the same datasets, paired dataset by
//! dataset. The pairs of two single-algorithm folders must be, bit for bit, those `paired.json`
//! gives for one folder that ran both algorithms; folders whose data differ are refused.

mod common;
use common::{Run, rcal_in, records, scratch};
use std::path::Path;

use rcal::experiments::{Comparison, Paired, PairedRow};

/// `rcal experiment highway` on `datasets` datasets, `H_E` in `he`, `algorithms`, into `out`,
/// plus `extra` arguments; it must succeed.
fn experiment(dir: &Path, out: &str, datasets: &str, he: &str, algorithms: &str, extra: &[&str]) {
    let mut args = vec![
        "experiment",
        "highway",
        "--datasets",
        datasets,
        "--he",
        he,
        "--algorithms",
        algorithms,
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    let r = rcal_in(dir, &args);
    assert_eq!(r.code, Some(0), "{r:?}");
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> T {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn find<'a>(pairs: &'a [PairedRow], first: &str, second: &str, h_e: usize) -> &'a PairedRow {
    pairs
        .iter()
        .find(|p| p.first == first && p.second == second && p.h_e == h_e)
        .unwrap_or_else(|| panic!("no pair {first} - {second} at H_E {h_e} in {pairs:?}"))
}

fn compare(dir: &Path, args: &[&str]) -> Run {
    rcal_in(dir, &[&["compare"], args].concat())
}

#[test]
fn two_folders_pair_as_one_folder_that_ran_both_algorithms() {
    let d = scratch("compare-equal");
    experiment(&d, "both", "3", "5,10", "tree,boosted", &[]);
    experiment(&d, "tree", "3", "5", "tree", &[]);
    experiment(&d, "boosted", "3", "5,10", "boosted", &[]);
    experiment(&d, "boosted2", "2", "5,10", "boosted", &[]);
    let both: Paired = read_json(&d.join("both/paired.json"));
    let reference = find(&both.pairs, "tree", "boosted", 5);
    assert_eq!(reference.datasets, 3);

    let r = compare(&d, &["tree", "boosted", "--out", "c.json"]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let c: Comparison = read_json(&d.join("c.json"));
    // Only the H_E both grids have (5), one pair: tree - boosted, bit for bit paired.json's.
    assert_eq!(c.pairs, vec![reference.clone()]);
    assert_eq!(c.first.series, vec!["tree".to_string()]);
    assert_eq!(c.second.series, vec!["boosted".to_string()]);
    assert_eq!((c.first.finished_runs, c.second.finished_runs), (3, 6));
    let line = format!(
        "{:+.4} +- {:.4}",
        reference.mean_diff.unwrap(),
        reference.sem_diff.unwrap()
    );
    assert!(r.out.contains(&line), "{line} not in {}", r.out);

    // The other way round, every H_E of the first's grid: the negated differences.
    let back = {
        let r = compare(&d, &["boosted", "both", "--out", "back.json"]);
        assert_eq!(r.code, Some(0), "{r:?}");
        read_json::<Comparison>(&d.join("back.json"))
    };
    assert_eq!(back.pairs.len(), 4, "boosted x (tree, boosted) x (5, 10)");
    for h_e in [5, 10] {
        let forward = find(&both.pairs, "tree", "boosted", h_e);
        let reverse = find(&back.pairs, "boosted", "tree", h_e);
        assert_eq!(reverse.datasets, forward.datasets);
        assert_eq!(
            (reverse.first_better, reverse.second_better),
            (forward.second_better, forward.first_better)
        );
        assert_eq!(
            reverse.mean_diff.unwrap().to_bits(),
            (-forward.mean_diff.unwrap()).to_bits()
        );
        // The same series on the same datasets: a zero difference, no wins.
        let same = find(&back.pairs, "boosted", "boosted", h_e);
        assert_eq!(
            (same.mean_diff, same.first_better, same.second_better),
            (Some(0.0), 0, 0)
        );
    }

    // Datasets both ran: 2 of the 3, recomputed here from the runs.
    let c2: Comparison = {
        let r = compare(&d, &["tree", "boosted2", "--out", "c2.json"]);
        assert_eq!(r.code, Some(0), "{r:?}");
        read_json(&d.join("c2.json"))
    };
    let t = |dir: &str, k: usize| {
        records(&d.join(dir))
            .into_iter()
            .find(|r| r.h_e == 5 && r.dataset == k)
            .unwrap()
            .t
            .unwrap()
    };
    let diffs: Vec<f64> = (0..2).map(|k| t("tree", k) - t("boosted2", k)).collect();
    let row = &c2.pairs[0];
    assert_eq!(row.datasets, 2);
    approx::assert_abs_diff_eq!(
        row.mean_diff.unwrap(),
        (diffs[0] + diffs[1]) / 2.0,
        epsilon = 1e-15
    );
    approx::assert_abs_diff_eq!(
        row.sem_diff.unwrap(),
        ((diffs[0] - diffs[1]).abs() / 2.0) / 2f64.sqrt(),
        epsilon = 1e-15
    );
}

#[test]
fn folders_whose_datasets_differ_are_refused_by_name() {
    let d = scratch("compare-refused");
    experiment(&d, "a", "1", "5", "tree", &[]);
    experiment(&d, "seed", "1", "5", "tree", &["--seed", "1"]);
    experiment(&d, "h10", "1", "10", "tree", &[]);
    experiment(
        &d,
        "experts",
        "1",
        "5",
        "tree",
        &["--expert-trajectories", "2"],
    );
    let seed = compare(&d, &["a", "seed"]);
    let msg = seed.clean_failure();
    assert!(
        msg.contains("seed: 0 vs 1") && msg.contains("cannot be paired"),
        "{msg}"
    );
    let experts = compare(&d, &["a", "experts"]);
    assert!(
        experts
            .clean_failure()
            .contains("expert_trajectories: 5 vs 2"),
        "{experts:?}"
    );
    let no_common = compare(&d, &["a", "h10"]);
    assert!(
        no_common.clean_failure().contains("no H_E in common"),
        "{no_common:?}"
    );
    // A folder without runs, and a missing folder.
    std::fs::create_dir_all(d.join("empty")).unwrap();
    std::fs::copy(d.join("a/config.json"), d.join("empty/config.json")).unwrap();
    let empty = compare(&d, &["a", "empty"]);
    assert!(
        empty.clean_failure().contains("no runs to compare"),
        "{empty:?}"
    );
    let missing = compare(&d, &["a", "nowhere"]);
    assert!(missing.clean_failure().contains("nowhere"), "{missing:?}");
    // --out on a file that is not a comparison: refused, the file untouched.
    let before = std::fs::read(d.join("a/config.json")).unwrap();
    let r = compare(&d, &["a", "a", "--out", "a/config.json"]);
    assert!(r.clean_failure().contains("is not a comparison"), "{r:?}");
    assert_eq!(std::fs::read(d.join("a/config.json")).unwrap(), before);
    // ... and a comparison file is replaced.
    assert_eq!(compare(&d, &["a", "a", "--out", "self.json"]).code, Some(0));
    assert_eq!(compare(&d, &["a", "a", "--out", "self.json"]).code, Some(0));
}
