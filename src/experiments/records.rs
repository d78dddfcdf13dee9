//! `runs.jsonl`: one line per finished run, appended and flushed as each run ends, read back on a
//! restart and by `summarize`.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::ExperimentError;
use super::plan::identity;
use crate::error::{Error, Result};

/// One finished run, as a line of `runs.jsonl` (protocol.md's fields, plus `sweep`, `error` and
/// `config_id`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The experiment (`highway`, ...).
    pub experiment: String,
    /// The algorithm.
    pub algorithm: String,
    /// The expert trajectory length.
    pub h_e: usize,
    /// The dataset, from 0.
    pub dataset: usize,
    /// The Garnet, from 0 (`null` on the Highway).
    pub garnet: Option<usize>,
    /// The experiment's seed (the run's streams derive from it and the coordinates).
    pub seed: u64,
    /// The criterion `T` (`null` when the run failed).
    pub t: Option<f64>,
    /// Wall-clock seconds of the run (data, fit, evaluation).
    pub seconds: f64,
    /// The swept parameters and their values in this run (`{}` without sweeps).
    #[serde(default)]
    pub sweep: Map<String, Value>,
    /// The algorithm's parameters, as it reports them.
    pub parameters: Value,
    /// Why the run failed, when it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The id of the configuration the run belongs to.
    pub config_id: String,
}

impl RunRecord {
    /// What makes the run unique within its configuration.
    pub fn identity(&self) -> String {
        identity(
            self.garnet,
            self.h_e,
            self.dataset,
            &self.algorithm,
            &self.sweep,
        )
    }
}

/// The records of a `runs.jsonl`, and where the valid part of the file ends.
#[derive(Debug)]
pub(crate) struct RunsFile {
    pub records: Vec<RunRecord>,
    /// Bytes of complete lines; anything after is a fragment left by a kill.
    pub valid_len: u64,
    /// The file ends in a complete record without a final newline.
    pub missing_newline: bool,
}

/// Read `path` (an absent file has no records).
///
/// Every complete line must be a record; the last line, when it does not end in a newline, is a
/// run cut off by a kill: it is dropped unless it is a whole record.
pub(crate) fn read(path: &Path) -> Result<RunsFile> {
    let bytes = match read_bounded(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(RunsFile {
                records: Vec::new(),
                valid_len: 0,
                missing_newline: false,
            });
        }
        Err(e) => return Err(Error::io(path, e)),
    };
    let mut records = Vec::new();
    let mut start = 0;
    let mut line_no = 0;
    let mut valid_len = 0;
    let mut missing_newline = false;
    while start < bytes.len() {
        line_no += 1;
        let (end, complete) = match bytes[start..].iter().position(|&b| b == b'\n') {
            Some(p) => (start + p, true),
            None => (bytes.len(), false),
        };
        let line = &bytes[start..end];
        let parsed = std::str::from_utf8(line)
            .map_err(|e| e.to_string())
            .and_then(|s| {
                if s.trim().is_empty() {
                    Ok(None)
                } else {
                    serde_json::from_str::<RunRecord>(s)
                        .map(Some)
                        .map_err(|e| e.to_string())
                }
            });
        match (parsed, complete) {
            (Ok(r), true) => {
                records.extend(r);
                valid_len = end as u64 + 1;
            }
            (Ok(r), false) => {
                missing_newline = r.is_some();
                records.extend(r);
                valid_len = end as u64;
            }
            (Err(_), false) => {} // a run cut off mid-line: dropped
            (Err(message), true) => {
                return Err(ExperimentError::RunsFile {
                    path: path.display().to_string(),
                    line: line_no,
                    message,
                }
                .into());
            }
        }
        start = end + 1;
    }
    Ok(RunsFile {
        records,
        valid_len,
        missing_newline,
    })
}

/// The bytes of `path`, refused over [`crate::limits::MAX_FILE_BYTES`].
fn read_bounded(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let limit = crate::limits::MAX_FILE_BYTES;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::other(format!(
            "the file is over the limit of {limit} bytes"
        )));
    }
    Ok(bytes)
}

/// Appends records to a `runs.jsonl`, one flushed line each.
pub(crate) struct Writer {
    file: File,
    path: PathBuf,
}

impl Writer {
    /// Open `path` for appending after `existing` (as [`read`] found it): a cut-off last line is
    /// cut away and a missing final newline added, so new lines start clean.
    pub fn open(path: &Path, existing: &RunsFile) -> Result<Self> {
        let io = |e| Error::io(path, e);
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        if len > existing.valid_len {
            file.set_len(existing.valid_len).map_err(io)?;
        }
        if existing.missing_newline {
            file.write_all(b"\n").map_err(io)?;
        }
        Ok(Writer {
            file,
            path: path.to_path_buf(),
        })
    }

    /// Append `record` as one line, written in one call and flushed.
    pub fn append(&mut self, record: &RunRecord) -> Result<()> {
        let mut line = serde_json::to_string(record).map_err(|source| Error::Json {
            context: "writing a run".into(),
            source,
        })?;
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .and_then(|()| self.file.flush())
            .map_err(|e| Error::io(&self.path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn record(dataset: usize, t: f64) -> RunRecord {
        RunRecord {
            experiment: "highway".into(),
            algorithm: "rcal".into(),
            h_e: 5,
            dataset,
            garnet: None,
            seed: 0,
            t: Some(t),
            seconds: 0.5,
            sweep: Map::new(),
            parameters: json!({"lambda": 0.1}),
            error: None,
            config_id: "abc".into(),
        }
    }

    #[test]
    fn a_cut_off_line_is_dropped_and_cut_away() {
        let dir = std::env::temp_dir().join(format!("rcal-records-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("runs.jsonl");
        let _ = std::fs::remove_file(&path);
        let mut w = Writer::open(&path, &read(&path).unwrap()).unwrap();
        w.append(&record(0, 0.25)).unwrap();
        w.append(&record(1, 0.5)).unwrap();
        drop(w);
        let full = std::fs::read_to_string(&path).unwrap();
        let first_len = full.find('\n').unwrap() + 1;
        // Kill in the middle of the second line.
        std::fs::write(&path, &full[..first_len + 10]).unwrap();
        let f = read(&path).unwrap();
        assert_eq!(f.records, vec![record(0, 0.25)]);
        assert_eq!(f.valid_len, first_len as u64);
        let mut w = Writer::open(&path, &f).unwrap();
        w.append(&record(2, 0.75)).unwrap();
        drop(w);
        let f = read(&path).unwrap();
        assert_eq!(f.records, vec![record(0, 0.25), record(2, 0.75)]);
        // A whole record without its newline is kept, and the newline restored.
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, text.trim_end()).unwrap();
        let f = read(&path).unwrap();
        assert!(f.missing_newline);
        assert_eq!(f.records.len(), 2);
        let mut w = Writer::open(&path, &f).unwrap();
        w.append(&record(3, 1.0)).unwrap();
        drop(w);
        assert_eq!(read(&path).unwrap().records.len(), 3);
        // A broken line in the middle is an error naming it.
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, format!("{{\"oops\n{text}")).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn identity_separates_coordinates() {
        let a = record(0, 0.1);
        let mut b = a.clone();
        b.sweep.insert("lambda".into(), json!(0.1));
        assert_ne!(a.identity(), b.identity());
        let mut c = a.clone();
        c.t = Some(0.9);
        c.seconds = 2.0;
        assert_eq!(a.identity(), c.identity());
        let mut d = a.clone();
        d.garnet = Some(0);
        assert_ne!(a.identity(), d.identity());
    }
}
