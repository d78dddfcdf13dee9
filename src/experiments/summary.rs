//! From runs to results: `config.json`, `summary.json`, the table, and the merging of shards.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::ExperimentError;
use super::config::ExperimentConfig;
use super::plan::{Applicability, RunKey, Series, identity};
use super::records::{self, RunRecord};
use crate::error::{Error, Result};

/// `config.json`: what an output folder holds, written when an experiment starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The experiment's name.
    pub experiment: String,
    /// [`ExperimentConfig::id`].
    pub config_id: String,
    /// The version of rcal that wrote it.
    pub rcal_version: String,
    /// The runs of the whole configuration (every shard).
    pub expected_runs: usize,
    /// The series (algorithms with their swept values), in table order.
    pub series: Vec<Series>,
    /// Which algorithms each override and sweep key applies to.
    pub applies: Vec<Applicability>,
    /// The configuration.
    pub config: ExperimentConfig,
}

impl Manifest {
    /// Read `dir/config.json`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join("config.json");
        let text = crate::limits::read_text(&path, crate::limits::MAX_FILE_BYTES)?;
        serde_json::from_str(&text).map_err(|source| Error::Json {
            context: path.display().to_string(),
            source,
        })
    }

    /// Write `dir/config.json` (through a temporary file, so it is never half written).
    pub fn save(&self, dir: &Path) -> Result<()> {
        write_json(&dir.join("config.json"), self)
    }

    /// `Ok(())` when `record` is a run of this configuration's plan: its configuration id,
    /// experiment and seed, a series of the plan, an `H_E` of the grid, a dataset below
    /// `datasets`, a Garnet below `garnets` on the Garnet experiments (none on the Highway);
    /// else what does not fit.
    pub fn check_member(&self, record: &RunRecord) -> std::result::Result<(), String> {
        let c = &self.config;
        let why = if record.config_id != self.config_id {
            format!(
                "belongs to config {}, not {}",
                record.config_id, self.config_id
            )
        } else if record.experiment != self.experiment {
            format!(
                "is a run of experiment {}, not {}",
                record.experiment, self.experiment
            )
        } else if record.seed != c.seed {
            format!("has seed {}, not {}", record.seed, c.seed)
        } else if !self
            .series
            .iter()
            .any(|s| s.algorithm == record.algorithm && s.sweep == record.sweep)
        {
            "is not a series of the plan".to_string()
        } else if !c.horizons.contains(&record.h_e) {
            format!("has H_E = {}, not in the grid", record.h_e)
        } else if record.dataset >= c.datasets {
            format!(
                "has dataset {}, the plan has {}",
                record.dataset, c.datasets
            )
        } else {
            match (c.is_family(), record.garnet) {
                (true, Some(g)) if g < c.garnets => return Ok(()),
                (true, Some(g)) => format!("has garnet {g}, the plan has {}", c.garnets),
                (true, None) => format!("has no garnet (MDP index) on {}", c.name()),
                (false, None) => return Ok(()),
                (false, Some(_)) => format!("has a garnet (MDP index) on {}", c.name()),
            }
        };
        Err(format!(
            "run {} {why}: it is not part of the plan",
            record.identity()
        ))
    }

    /// `Ok(())` when `other` is the same configuration, else an error naming `path` and the
    /// fields that differ.
    pub(crate) fn check_same(&self, other: &Manifest, path: &Path, what: &str) -> Result<()> {
        if self.config_id == other.config_id {
            return Ok(());
        }
        Err(ExperimentError::Mismatch {
            path: path.display().to_string(),
            message: format!(
                "{what} (config {} vs {}; differs in {})",
                other.config_id,
                self.config_id,
                differences(&other.config, &self.config)
            ),
        }
        .into())
    }
}

/// The fields in which two configurations differ, as `name: a vs b`.
pub(crate) fn differences(a: &ExperimentConfig, b: &ExperimentConfig) -> String {
    let (Value::Object(a), Value::Object(b)) = (
        serde_json::to_value(a).expect("serialises"),
        serde_json::to_value(b).expect("serialises"),
    ) else {
        unreachable!("a configuration is an object")
    };
    let d: Vec<String> = a
        .iter()
        .filter(|(k, v)| b.get(*k) != Some(v))
        .map(|(k, v)| format!("{k}: {v} vs {}", b.get(k).unwrap_or(&Value::Null)))
        .collect();
    if d.is_empty() {
        "the rcal version's algorithms".into()
    } else {
        d.join("; ")
    }
}

/// One row of `summary.json`: a series at one `H_E`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// The algorithm.
    pub algorithm: String,
    /// Its swept parameters and their values (absent for algorithms no sweep applies to).
    #[serde(flatten)]
    pub sweep: Map<String, Value>,
    /// The expert trajectory length.
    pub h_e: usize,
    /// The mean of `T` over the successful runs (`null` if none).
    pub mean_t: Option<f64>,
    /// Their standard deviation (population: divided by their number, as in the paper).
    pub std_t: Option<f64>,
    /// The standard error of the mean, `std_t / sqrt(runs)`.
    pub sem: Option<f64>,
    /// The successful runs.
    pub runs: usize,
    /// The failed runs (their errors are in `runs.jsonl`).
    pub failed: usize,
}

impl SummaryRow {
    /// The series label: `rcal`, `rcal lambda=0.1`.
    pub fn label(&self) -> String {
        Series {
            algorithm: self.algorithm.clone(),
            sweep: self.sweep.clone(),
        }
        .label()
    }
}

/// `summary.json`: the mean and standard deviation of `T` for each series and `H_E`.
///
/// A pure function of the configuration and the runs (their order in the files does not matter),
/// so a run in one go, a resumed run and merged shards give the same bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The experiment's name.
    pub experiment: String,
    /// [`ExperimentConfig::id`].
    pub config_id: String,
    /// The configuration.
    pub config: ExperimentConfig,
    /// The runs of the whole configuration.
    pub expected_runs: usize,
    /// The runs found (successful or failed).
    pub finished_runs: usize,
    /// The failed runs among them.
    pub failed_runs: usize,
    /// One row per series and `H_E`, in table order (rows without runs are left out).
    pub results: Vec<SummaryRow>,
    /// The runs of the configuration found in no folder (neither succeeded nor failed), in the
    /// plan's order (MDP, `H_E`, dataset, series). Not part of `summary.json`.
    #[serde(skip)]
    pub missing: Vec<RunKey>,
}

impl Summary {
    /// The summary of `records` (all of `manifest`'s configuration; duplicates of one run are
    /// merged, and must agree).
    pub fn from_records(manifest: &Manifest, records: &[RunRecord]) -> Result<Self> {
        for r in records {
            manifest
                .check_member(r)
                .map_err(|message| ExperimentError::Mismatch {
                    path: "runs.jsonl".into(),
                    message,
                })?;
        }
        let sorted = settle(records)?;
        let index: HashMap<String, usize> = manifest
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| (series_key(&s.algorithm, &s.sweep), i))
            .collect();
        let horizons = &manifest.config.horizons;
        let mut cells: Vec<Vec<&RunRecord>> =
            vec![Vec::new(); manifest.series.len() * horizons.len()];
        for (id, r) in &sorted {
            let s = index.get(&series_key(&r.algorithm, &r.sweep));
            let h = horizons.iter().position(|&h| h == r.h_e);
            match (s, h) {
                (Some(&s), Some(h)) => cells[s * horizons.len() + h].push(r),
                _ => {
                    return Err(ExperimentError::Mismatch {
                        path: "runs.jsonl".into(),
                        message: format!("run {id} is not part of config {}", manifest.config_id),
                    }
                    .into());
                }
            }
        }
        let found: HashSet<&str> = sorted.iter().map(|(id, _)| id.as_str()).collect();
        let missing = missing_runs(manifest, &found);
        let mut results = Vec::new();
        for (s, series) in manifest.series.iter().enumerate() {
            for (h, &h_e) in horizons.iter().enumerate() {
                let cell = &cells[s * horizons.len() + h];
                if cell.is_empty() {
                    continue;
                }
                let ts: Vec<f64> = cell.iter().filter_map(|r| r.t).collect();
                let (mean_t, std_t) = mean_std(&ts);
                results.push(SummaryRow {
                    algorithm: series.algorithm.clone(),
                    sweep: series.sweep.clone(),
                    h_e,
                    mean_t,
                    std_t,
                    sem: std_t.map(|s| s / (ts.len() as f64).sqrt()),
                    runs: ts.len(),
                    failed: cell.len() - ts.len(),
                });
            }
        }
        Ok(Summary {
            experiment: manifest.experiment.clone(),
            config_id: manifest.config_id.clone(),
            config: manifest.config.clone(),
            expected_runs: manifest.expected_runs,
            finished_runs: sorted.len(),
            failed_runs: results.iter().map(|r| r.failed).sum(),
            results,
            missing,
        })
    }

    /// The table: one row per `H_E`, one column per series, `mean +- std`.
    pub fn table(&self) -> String {
        let mut labels: Vec<String> = Vec::new();
        for r in &self.results {
            let l = r.label();
            if !labels.contains(&l) {
                labels.push(l);
            }
        }
        let mut header = vec!["H_E".to_string()];
        header.extend(labels.iter().cloned());
        let mut rows = vec![header];
        let mut any_failed = false;
        for &h_e in &self.config.horizons {
            let mut row = vec![h_e.to_string()];
            for l in &labels {
                let cell = self
                    .results
                    .iter()
                    .find(|r| r.h_e == h_e && &r.label() == l);
                row.push(match cell {
                    None => "-".into(),
                    Some(r) => {
                        let mark = if r.failed > 0 {
                            any_failed = true;
                            "*"
                        } else {
                            ""
                        };
                        match (r.mean_t, r.std_t) {
                            (Some(m), Some(s)) => format!("{m:.4} +- {s:.4}{mark}"),
                            _ => format!("failed{mark}"),
                        }
                    }
                });
            }
            rows.push(row);
        }
        let mut out = format!(
            "{}: T (0 = the expert, lower is better), mean +- std over the runs of each cell; {} of {} runs{}\n",
            self.experiment,
            self.finished_runs,
            self.expected_runs,
            if self.finished_runs < self.expected_runs {
                " (partial)"
            } else {
                ""
            }
        );
        out.push_str(&aligned(&rows));
        if any_failed {
            out.push_str(&format!(
                "* some runs failed ({} in all): see `error` in runs.jsonl\n",
                self.failed_runs
            ));
        }
        out
    }
}

/// `rows` as text, one line each, every column left-aligned to its widest cell and two spaces
/// apart (no trailing spaces).
pub(crate) fn aligned(rows: &[Vec<String>]) -> String {
    let columns = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..columns)
        .map(|c| {
            rows.iter()
                .filter_map(|r| r.get(c))
                .map(String::len)
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for row in rows {
        let line: Vec<String> = row
            .iter()
            .zip(&widths)
            .map(|(c, &w)| format!("{c:<w$}"))
            .collect();
        out.push_str(line.join("  ").trim_end());
        out.push('\n');
    }
    out
}

/// Each run once, by identity: a successful record wins over failed ones (a retried run), the
/// last failed record stands for a run that never succeeded; two successful records of one run
/// must agree.
pub(crate) fn settle(records: &[RunRecord]) -> Result<Vec<(String, &RunRecord)>> {
    // Stable sort: records of one run keep their file order.
    let mut sorted: Vec<(String, &RunRecord)> = records.iter().map(|r| (r.identity(), r)).collect();
    sorted.sort_by(|a, b| a.0.cmp(&b.0));
    let mut out: Vec<(String, &RunRecord)> = Vec::with_capacity(sorted.len());
    for (id, r) in sorted {
        match out.last_mut() {
            Some((last, kept)) if *last == id => match (kept.t, r.t) {
                (Some(a), Some(b)) if a.to_bits() != b.to_bits() => {
                    return Err(ExperimentError::Mismatch {
                        path: "runs.jsonl".into(),
                        message: format!(
                            "run {id} appears twice with different results (T = {} and {})",
                            crate::limits::number(a),
                            crate::limits::number(b)
                        ),
                    }
                    .into());
                }
                (Some(_), _) => {}
                (None, _) => *kept = r,
            },
            _ => out.push((id, r)),
        }
    }
    Ok(out)
}

/// The runs of `manifest`'s configuration whose identity is not in `found`, in the plan's order.
fn missing_runs(manifest: &Manifest, found: &HashSet<&str>) -> Vec<RunKey> {
    let config = &manifest.config;
    let garnets: Vec<Option<usize>> = if config.is_family() {
        (0..config.num_mdps()).map(Some).collect()
    } else {
        vec![None]
    };
    let mut missing = Vec::new();
    for &garnet in &garnets {
        for &h_e in &config.horizons {
            for dataset in 0..config.datasets {
                for s in &manifest.series {
                    let id = identity(garnet, h_e, dataset, &s.algorithm, &s.sweep);
                    if !found.contains(id.as_str()) {
                        missing.push(RunKey {
                            garnet,
                            h_e,
                            dataset,
                            algorithm: s.algorithm.clone(),
                            sweep: s.sweep.clone(),
                        });
                    }
                }
            }
        }
    }
    missing
}

fn series_key(algorithm: &str, sweep: &Map<String, Value>) -> String {
    format!(
        "{algorithm}/{}",
        serde_json::to_string(sweep).expect("serialises")
    )
}

/// Mean and population standard deviation (`None` for no values).
pub(crate) fn mean_std(ts: &[f64]) -> (Option<f64>, Option<f64>) {
    if ts.is_empty() {
        return (None, None);
    }
    let n = ts.len() as f64;
    let mean = ts.iter().sum::<f64>() / n;
    let var = ts.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / n;
    (Some(mean), Some(var.sqrt()))
}

/// Write `value` as pretty JSON to `path` through a temporary file.
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(|source| Error::Json {
        context: path.display().to_string(),
        source,
    })?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::outfile::write(path, bytes)?;
    Ok(())
}

/// Write `summary.json`, `table.txt` and (feature `plot`) the plots of `records` into `dir`.
pub(crate) fn write_outputs(
    dir: &Path,
    manifest: &Manifest,
    records: &[RunRecord],
) -> Result<Summary> {
    let summary = Summary::from_records(manifest, records)?;
    write_json(&dir.join("summary.json"), &summary)?;
    write_json(
        &dir.join("paired.json"),
        &super::paired::Paired::from_records(manifest, records),
    )?;
    write_atomic(&dir.join("table.txt"), summary.table().as_bytes())?;
    super::plot::write_plots(&summary, dir)?;
    Ok(summary)
}

/// Merge the runs of the output folders `dirs` (the shards of one configuration) and write
/// `config.json`, `summary.json`, `table.txt` and (feature `plot`) the plots into `out`.
///
/// Every folder must hold the same configuration (else an error naming the folder and the fields
/// that differ). `out` may be one of `dirs`.
pub fn summarize(dirs: &[PathBuf], out: &Path) -> Result<Summary> {
    let Some(first) = dirs.first() else {
        return Err(ExperimentError::Invalid("summarize: no folders given".into()).into());
    };
    // No process may write the folders while they are read (nor the output while it is written).
    let mut locks = Vec::new();
    let mut held_dirs: Vec<&Path> = Vec::new();
    for dir in dirs {
        if held_dirs.iter().any(|d| same_dir(d, dir)) {
            continue;
        }
        // A folder that does not exist is named by the read of its config.json below.
        if !dir.is_dir() {
            continue;
        }
        if same_dir(dir, out) {
            locks.push(Some(crate::lock::FolderLock::exclusive(dir)?));
        } else {
            locks.push(crate::lock::FolderLock::shared(dir)?);
        }
        held_dirs.push(dir);
    }
    let manifest = Manifest::load(first)?;
    let mut records = Vec::new();
    for dir in dirs {
        let m = Manifest::load(dir)?;
        manifest.check_same(
            &m,
            dir,
            &format!(
                "holds runs of another configuration than {}: refusing to mix them",
                first.display()
            ),
        )?;
        records.extend(read_runs(dir, &manifest)?);
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let _held = locks;
    let _out_lock = if held_dirs.iter().any(|d| same_dir(d, out)) {
        None
    } else {
        Some(crate::lock::FolderLock::exclusive(out)?)
    };
    refuse_losing_results(dirs, out, &manifest, &records)?;
    manifest.save(out)?;
    write_outputs(out, &manifest, &records)
}

/// The records of `dir/runs.jsonl` (none when it does not exist), refused when one of them is
/// not of `manifest`'s configuration.
pub(crate) fn read_runs(dir: &Path, manifest: &Manifest) -> Result<Vec<RunRecord>> {
    let path = dir.join("runs.jsonl");
    let file = records::read(&path)?;
    refuse_foreign_runs(&path, &file.records, manifest, "refusing to mix them")?;
    Ok(file.records)
}

/// Refuse `records` (read from `path`) when one of them is of another configuration than
/// `manifest`'s, naming it and ending the message with `advice`.
pub(crate) fn refuse_foreign_runs(
    path: &Path,
    records: &[RunRecord],
    manifest: &Manifest,
    advice: &str,
) -> Result<()> {
    match records.iter().find(|r| r.config_id != manifest.config_id) {
        None => Ok(()),
        Some(r) => Err(ExperimentError::Mismatch {
            path: path.display().to_string(),
            message: format!(
                "holds a run of config {} (run {}), not {}: {advice}",
                r.config_id,
                r.identity(),
                manifest.config_id
            ),
        }
        .into()),
    }
}

pub(crate) fn same_dir(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// Refuse to write a summary into `out` that would replace results it cannot rebuild: `out`
/// holding another configuration, runs of its own that are not among the inputs, or a summary of
/// more runs than the inputs have.
fn refuse_losing_results(
    dirs: &[PathBuf],
    out: &Path,
    manifest: &Manifest,
    records: &[RunRecord],
) -> Result<()> {
    let refuse = |message: String| -> Result<()> {
        Err(ExperimentError::Mismatch {
            path: out.display().to_string(),
            message,
        }
        .into())
    };
    if out.join("config.json").exists() {
        Manifest::load(out)?.check_same(
            manifest,
            out,
            "holds another configuration: refusing to replace its results (use another --out)",
        )?;
    }
    let is_input = dirs.iter().any(|d| same_dir(d, out));
    if !is_input && out.join("runs.jsonl").exists() {
        return refuse(
            "holds runs (runs.jsonl) that are not among the folders given: add it to them, or use another --out".into(),
        );
    }
    let summary_path = out.join("summary.json");
    if summary_path.exists() {
        let text = crate::limits::read_text(&summary_path, crate::limits::MAX_FILE_BYTES)?;
        let old: Value = serde_json::from_str(&text).map_err(|source| Error::Json {
            context: summary_path.display().to_string(),
            source,
        })?;
        let had = old
            .get("finished_runs")
            .and_then(Value::as_u64)
            .unwrap_or(0);
        let have = settle(records)?.len() as u64;
        if had > have {
            return refuse(format!(
                "holds a summary of {had} runs and the folders given have {have}: refusing to replace it with a summary of fewer runs (give every folder, e.g. every shard)"
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn population_std() {
        // 0, 1/3, 1/3, 0: mean 1/6, deviations all 1/6, std 1/6.
        let (m, s) = mean_std(&[0.0, 1.0 / 3.0, 1.0 / 3.0, 0.0]);
        approx::assert_abs_diff_eq!(m.unwrap(), 1.0 / 6.0, epsilon = 1e-15);
        approx::assert_abs_diff_eq!(s.unwrap(), 1.0 / 6.0, epsilon = 1e-15);
        assert_eq!(mean_std(&[]), (None, None));
    }
}
