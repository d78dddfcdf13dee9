//! Paired differences of `T` between the series of two experiment folders (`rcal compare`).
//!
//! `paired.json` pairs the series of one configuration. Two configurations draw the very same
//! datasets when they agree on every field the data depend on: the datasets at `(g, H_E, k)`
//! come from streams keyed by the seed, the environment family and the coordinates only
//! ([random streams](super#random-streams)), whatever the algorithms, their overrides and
//! sweeps, the `H_E` grid, and the numbers of datasets and Garnets. So a tuned run and an
//! untuned one, or an algorithm run later in a folder of its own, can be compared dataset by
//! dataset: [`compare`] pairs every series of the first folder with every series of the second
//! at every `H_E` both have, over the `(garnet, dataset)` both ran successfully, with the
//! statistics of `paired.json` ([`PairedRow`]). Configurations whose data differ (another
//! seed, experiment, number of expert or random trajectories, discount, Garnet generator, MDP
//! (its content, not the path it was read from) or environment, or validation against test
//! datasets) are refused, naming the fields.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::ExperimentError;
use super::config::ExperimentConfig;
use super::paired::{PairedRow, by_cell, cell, pair};
use super::records::RunRecord;
use super::summary::{Manifest, Summary, aligned, read_runs, same_dir, write_json};
use crate::error::Result;

/// The fields of an [`ExperimentConfig`] that do not change the datasets of a run: two
/// configurations that differ in these only draw the same datasets at the same coordinates.
pub const NOT_DATA_FIELDS: [&str; 7] = [
    "datasets",
    "garnets",
    "horizons",
    "algorithms",
    "overrides",
    "sweeps",
    "algorithm_overrides",
];

/// The fields other than [`NOT_DATA_FIELDS`] in which `a` and `b` differ, as `name: a vs b`
/// (empty when their runs at the same coordinates see the same datasets). The `mdp`
/// experiment's MDPs are compared by content (hash and sizes), not by the file's path.
pub fn data_differences(a: &ExperimentConfig, b: &ExperimentConfig) -> Vec<String> {
    let value = |c: &ExperimentConfig| {
        let mut c = c.clone();
        if let Some(m) = &mut c.mdp {
            m.path = None;
        }
        serde_json::to_value(c).expect("a configuration serialises")
    };
    let (Value::Object(a), Value::Object(b)) = (value(a), value(b)) else {
        unreachable!("a configuration is an object")
    };
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| !NOT_DATA_FIELDS.contains(&k.as_str()) && a.get(*k) != b.get(*k))
        .map(|k| {
            let show = |v: Option<&Value>| v.map_or("absent".to_string(), Value::to_string);
            format!("{k}: {} vs {}", show(a.get(k)), show(b.get(k)))
        })
        .collect()
}

/// One side of a [`Comparison`]: a folder's configuration and runs.
#[derive(Debug, Clone, Copy)]
pub struct Compared<'a> {
    /// The folder's name, as it is to appear in the comparison.
    pub folder: &'a str,
    /// Its `config.json`.
    pub manifest: &'a Manifest,
    /// Its runs (every record must belong to `manifest`'s plan).
    pub records: &'a [RunRecord],
}

/// What a [`Comparison`] says of one of its folders.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComparedFolder {
    /// The folder, as given.
    pub folder: String,
    /// The experiment's name.
    pub experiment: String,
    /// [`ExperimentConfig::id`].
    pub config_id: String,
    /// Its series' labels, in table order.
    pub series: Vec<String>,
    /// The runs found in it (successful or failed, each once).
    pub finished_runs: usize,
    /// The runs of its whole configuration.
    pub expected_runs: usize,
}

/// `rcal compare`'s JSON: every series of the first folder against every series of the second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The folder whose series are `first` in [`pairs`](Self::pairs).
    pub first: ComparedFolder,
    /// The folder whose series are `second`.
    pub second: ComparedFolder,
    /// For each series of the first folder, each series of the second and each `H_E` both
    /// grids have (in the first's order): `T_first - T_second` over the `(garnet, dataset)`
    /// both ran successfully.
    pub pairs: Vec<PairedRow>,
}

impl Comparison {
    /// The comparison of two folders' runs. Refused when their datasets differ
    /// ([`data_differences`]), when their `H_E` grids share no value, or when a record is not
    /// of its folder's plan (or one run appears twice with different results).
    pub fn from_records(first: Compared<'_>, second: Compared<'_>) -> Result<Self> {
        let differ = data_differences(&first.manifest.config, &second.manifest.config);
        if !differ.is_empty() {
            return Err(ExperimentError::Mismatch {
                path: second.folder.to_string(),
                message: format!(
                    "does not draw the datasets of {} (differs in {}): its runs cannot be paired",
                    first.folder,
                    differ.join("; ")
                ),
            }
            .into());
        }
        let horizons: Vec<usize> = first
            .manifest
            .config
            .horizons
            .iter()
            .copied()
            .filter(|h| second.manifest.config.horizons.contains(h))
            .collect();
        if horizons.is_empty() {
            return Err(ExperimentError::Invalid(format!(
                "{} (H_E {:?}) and {} (H_E {:?}) have no H_E in common",
                first.folder,
                first.manifest.config.horizons,
                second.folder,
                second.manifest.config.horizons
            ))
            .into());
        }
        let describe = |side: &Compared<'_>| -> Result<ComparedFolder> {
            let summary = Summary::from_records(side.manifest, side.records)?;
            Ok(ComparedFolder {
                folder: side.folder.to_string(),
                experiment: side.manifest.experiment.clone(),
                config_id: side.manifest.config_id.clone(),
                series: side.manifest.series.iter().map(|s| s.label()).collect(),
                finished_runs: summary.finished_runs,
                expected_runs: side.manifest.expected_runs,
            })
        };
        let (a, b) = (describe(&first)?, describe(&second)?);
        let (cells_a, cells_b) = (by_cell(first.records), by_cell(second.records));
        let mut pairs = Vec::new();
        for x in &a.series {
            for y in &b.series {
                for &h_e in &horizons {
                    pairs.push(pair(
                        (x, cell(&cells_a, x, h_e)),
                        (y, cell(&cells_b, y, h_e)),
                        h_e,
                    ));
                }
            }
        }
        Ok(Comparison {
            first: a,
            second: b,
            pairs,
        })
    }

    /// The pairs as a table: one line per pair of series and `H_E`.
    pub fn table(&self) -> String {
        let mut rows = vec![vec![
            "H_E".to_string(),
            "first".to_string(),
            "second".to_string(),
            "first - second".to_string(),
            "first better / second better".to_string(),
            "datasets".to_string(),
        ]];
        for p in &self.pairs {
            rows.push(vec![
                p.h_e.to_string(),
                p.first.clone(),
                p.second.clone(),
                match (p.mean_diff, p.sem_diff) {
                    (Some(m), Some(s)) => format!("{m:+.4} +- {s:.4}"),
                    _ => "-".into(),
                },
                format!("{} / {}", p.first_better, p.second_better),
                p.datasets.to_string(),
            ]);
        }
        let mut out = format!(
            "paired T(first) - T(second), lower is better; first: {} (config {}, {} of {} runs), second: {} (config {}, {} of {} runs)\n",
            self.first.folder,
            self.first.config_id,
            self.first.finished_runs,
            self.first.expected_runs,
            self.second.folder,
            self.second.config_id,
            self.second.finished_runs,
            self.second.expected_runs,
        );
        out.push_str(&aligned(&rows));
        out
    }

    /// Write the comparison as JSON to `path` (through a temporary file). An existing file there
    /// that is not a comparison is refused, never overwritten.
    pub fn save(&self, path: &Path) -> Result<()> {
        if path.is_dir() {
            return Err(ExperimentError::Invalid(format!(
                "{} is a folder: give a file name for the comparison",
                path.display()
            ))
            .into());
        }
        if path.exists() {
            let text = crate::limits::read_text(path, crate::limits::MAX_FILE_BYTES)?;
            if serde_json::from_str::<Comparison>(&text).is_err() {
                return Err(ExperimentError::Mismatch {
                    path: path.display().to_string(),
                    message: "exists and is not a comparison written by rcal: refusing to \
                              overwrite it"
                        .into(),
                }
                .into());
            }
        }
        write_json(path, self)
    }
}

/// Pair every series of the experiment folder `first` with every series of `second`
/// ([`Comparison::from_records`]), reading their `config.json` and `runs.jsonl` under shared
/// locks (a folder that an experiment is writing is refused).
pub fn compare(first: &Path, second: &Path) -> Result<Comparison> {
    let mut locks = Vec::new();
    for (i, dir) in [first, second].into_iter().enumerate() {
        // A folder that does not exist is named by the read of its config.json below.
        if dir.is_dir() && !(i == 1 && same_dir(first, second)) {
            locks.push(crate::lock::FolderLock::shared(dir)?);
        }
    }
    let (ma, mb) = (Manifest::load(first)?, Manifest::load(second)?);
    let (ra, rb) = (read_runs(first, &ma)?, read_runs(second, &mb)?);
    for (dir, records) in [(first, &ra), (second, &rb)] {
        if records.is_empty() {
            return Err(ExperimentError::Invalid(format!(
                "{}: no runs to compare (runs.jsonl is missing or empty)",
                dir.display()
            ))
            .into());
        }
    }
    let (fa, fb) = (first.display().to_string(), second.display().to_string());
    let comparison = Comparison::from_records(
        Compared {
            folder: &fa,
            manifest: &ma,
            records: &ra,
        },
        Compared {
            folder: &fb,
            manifest: &mb,
            records: &rb,
        },
    );
    drop(locks);
    comparison
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::{ExperimentKind, Preset};

    #[test]
    fn only_the_fields_the_data_depend_on_are_differences() {
        let a = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Quick);
        let mut b = a.clone();
        b.datasets += 7;
        b.garnets += 1;
        b.horizons = vec![10];
        b.algorithms = vec!["scirl".into()];
        b.overrides.insert("ridge".into(), 1.into());
        b.algorithm_overrides
            .insert("scirl".into(), serde_json::Map::new());
        assert!(
            data_differences(&a, &b).is_empty(),
            "{:?}",
            data_differences(&a, &b)
        );
        b.seed = 3;
        b.random_length += 1;
        b.validation = true;
        assert_eq!(
            data_differences(&a, &b),
            vec![
                "random_length: 10 vs 11".to_string(),
                "seed: 0 vs 3".to_string(),
                "validation: absent vs true".to_string(),
            ]
        );
        // One MDP read from two paths is the same data; another MDP is not.
        let mut m = ExperimentConfig::preset(ExperimentKind::Mdp, Preset::Quick);
        m.mdp = Some(crate::experiments::MdpSource {
            hash: "00000000000000aa".into(),
            num_states: 3,
            num_actions: 2,
            path: Some("here/m.json".into()),
        });
        let mut moved = m.clone();
        moved.mdp.as_mut().unwrap().path = Some("there/m.json".into());
        assert!(data_differences(&m, &moved).is_empty());
        moved.mdp.as_mut().unwrap().hash = "00000000000000bb".into();
        let d = data_differences(&m, &moved);
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(d[0].starts_with("mdp: ") && d[0].contains("bb"), "{d:?}");
        let highway = ExperimentConfig::preset(ExperimentKind::HighwayRandom, Preset::Quick);
        let d = data_differences(&a, &highway);
        assert!(
            d.iter()
                .any(|x| x.starts_with("experiment: \"garnet-random\" vs \"highway-random\"")),
            "{d:?}"
        );
    }
}
