//! `paired.json`: paired differences of `T` between the series of an experiment, cell by cell.
//!
//! Every series of a configuration runs on the same datasets (the datasets of a cell depend only
//! on the coordinates, never on the algorithm), so two series can be compared dataset by dataset:
//! for each pair of series and each `H_E`, over the datasets (and Garnets) both ran successfully,
//! the mean and the standard error of `T_first - T_second`, and on how many datasets each is
//! better (lower `T`).

use std::collections::{BTreeMap, HashMap};

use serde::{Deserialize, Serialize};

use super::records::RunRecord;
use super::summary::{Manifest, mean_std};

/// `T` by `(garnet, dataset)`.
pub(crate) type ByDataset = BTreeMap<(Option<usize>, usize), f64>;

/// One pair of series at one `H_E`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairedRow {
    /// The first series' label (`rcal`, `rcal lambda=0.1`).
    pub first: String,
    /// The second series' label.
    pub second: String,
    /// The expert trajectory length.
    pub h_e: usize,
    /// The datasets (Garnet, dataset) both ran successfully.
    pub datasets: usize,
    /// The mean of `T_first - T_second` over them (`null` when none).
    pub mean_diff: Option<f64>,
    /// Its standard error: the population standard deviation of the differences over
    /// `sqrt(datasets)` (`null` when none).
    pub sem_diff: Option<f64>,
    /// The datasets on which the first has the lower `T`.
    pub first_better: usize,
    /// The datasets on which the second has the lower `T`.
    pub second_better: usize,
}

/// `paired.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Paired {
    /// The experiment's name.
    pub experiment: String,
    /// The configuration's id.
    pub config_id: String,
    /// Every pair of series (in table order, the first before the second) at every `H_E`.
    pub pairs: Vec<PairedRow>,
}

impl Paired {
    /// The paired statistics of `records` (one configuration's runs; a run present twice
    /// counts once).
    pub fn from_records(manifest: &Manifest, records: &[RunRecord]) -> Self {
        let labels: Vec<String> = manifest.series.iter().map(|s| s.label()).collect();
        let cells = by_cell(records);
        let mut pairs = Vec::new();
        for (i, first) in labels.iter().enumerate() {
            for second in &labels[i + 1..] {
                for &h_e in &manifest.config.horizons {
                    pairs.push(pair(
                        (first, cell(&cells, first, h_e)),
                        (second, cell(&cells, second, h_e)),
                        h_e,
                    ));
                }
            }
        }
        Paired {
            experiment: manifest.experiment.clone(),
            config_id: manifest.config_id.clone(),
            pairs,
        }
    }
}

/// The successful runs of `records` by series label and `H_E`, then by `(garnet, dataset)` (a
/// run present twice counts once).
pub(crate) fn by_cell(records: &[RunRecord]) -> HashMap<(String, usize), ByDataset> {
    let mut cells: HashMap<(String, usize), ByDataset> = HashMap::new();
    for r in records {
        if let Some(t) = r.t {
            let label = super::plan::Series {
                algorithm: r.algorithm.clone(),
                sweep: r.sweep.clone(),
            }
            .label();
            cells
                .entry((label, r.h_e))
                .or_default()
                .insert((r.garnet, r.dataset), t);
        }
    }
    cells
}

static EMPTY: ByDataset = BTreeMap::new();

/// The cell of `label` at `h_e` in `cells` (empty when it has no successful run).
pub(crate) fn cell<'c>(
    cells: &'c HashMap<(String, usize), ByDataset>,
    label: &str,
    h_e: usize,
) -> &'c ByDataset {
    cells.get(&(label.to_string(), h_e)).unwrap_or(&EMPTY)
}

/// The paired row of `first` against `second` (each a label and its cell) at `h_e`, over the
/// datasets both ran successfully, in `(garnet, dataset)` order.
pub(crate) fn pair(
    (first, a): (&str, &ByDataset),
    (second, b): (&str, &ByDataset),
    h_e: usize,
) -> PairedRow {
    let diffs: Vec<f64> = a
        .iter()
        .filter_map(|(k, ta)| b.get(k).map(|tb| ta - tb))
        .collect();
    let (mean_diff, std) = mean_std(&diffs);
    PairedRow {
        first: first.to_string(),
        second: second.to_string(),
        h_e,
        datasets: diffs.len(),
        mean_diff,
        sem_diff: std.map(|s| s / (diffs.len() as f64).sqrt()),
        first_better: diffs.iter().filter(|&&d| d < 0.0).count(),
        second_better: diffs.iter().filter(|&&d| d > 0.0).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::plan::Series;
    use crate::experiments::{ExperimentConfig, ExperimentKind, Preset, Summary};

    fn record(algorithm: &str, dataset: usize, t: Option<f64>) -> RunRecord {
        RunRecord {
            experiment: "highway".into(),
            algorithm: algorithm.into(),
            h_e: 5,
            dataset,
            garnet: None,
            seed: 0,
            t,
            seconds: 0.0,
            sweep: Default::default(),
            parameters: serde_json::json!({}),
            error: t.is_none().then(|| "failed".into()),
            config_id: "x".into(),
        }
    }

    #[test]
    fn sem_and_paired_differences_match_a_hand_computation() {
        let mut config = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
        config.horizons = vec![5];
        let series = |a: &str| Series {
            algorithm: a.into(),
            sweep: Default::default(),
        };
        let manifest = Manifest {
            experiment: "highway".into(),
            config_id: "x".into(),
            rcal_version: "0".into(),
            expected_runs: 8,
            series: vec![series("rcal"), series("tree")],
            applies: vec![],
            config,
        };
        // rcal: 0.1 0.4 0.2 0.5; tree: 0.3 0.1 0.2 (failed on dataset 3)
        let mut records = Vec::new();
        for (k, t) in [0.1, 0.4, 0.2, 0.5].into_iter().enumerate() {
            records.push(record("rcal", k, Some(t)));
        }
        for (k, t) in [Some(0.3), Some(0.1), Some(0.2), None]
            .into_iter()
            .enumerate()
        {
            records.push(record("tree", k, t));
        }
        records.push(record("rcal", 0, Some(0.1))); // a duplicate counts once
        let summary = Summary::from_records(&manifest, &records).unwrap();
        // rcal: mean 0.3, population variance (0.04 + 0.01 + 0.01 + 0.04) / 4 = 0.025
        let rcal = &summary.results[0];
        approx::assert_abs_diff_eq!(rcal.sem.unwrap(), (0.025f64).sqrt() / 2.0, epsilon = 1e-12);
        // tree: 0.3 0.1 0.2: mean 0.2, variance 0.02 / 3
        let tree = &summary.results[1];
        approx::assert_abs_diff_eq!(
            tree.sem.unwrap(),
            (0.02f64 / 3.0).sqrt() / 3f64.sqrt(),
            epsilon = 1e-12
        );

        // paired on datasets 0, 1, 2: differences -0.2, 0.3, 0.0; mean 0.1 / 3;
        // variance ((-0.2 - m)^2 + (0.3 - m)^2 + m^2) / 3
        let p = Paired::from_records(&manifest, &records);
        assert_eq!(p.pairs.len(), 1);
        let row = &p.pairs[0];
        assert_eq!((row.first.as_str(), row.second.as_str()), ("rcal", "tree"));
        assert_eq!(
            (row.datasets, row.first_better, row.second_better),
            (3, 1, 1)
        );
        let m = 0.1 / 3.0;
        let var = ((-0.2f64 - m).powi(2) + (0.3f64 - m).powi(2) + m * m) / 3.0;
        approx::assert_abs_diff_eq!(row.mean_diff.unwrap(), m, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(row.sem_diff.unwrap(), (var / 3.0).sqrt(), epsilon = 1e-12);
    }
}
