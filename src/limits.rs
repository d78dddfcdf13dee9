//! Documented limits on every count that sizes an allocation or a loop, checked arithmetic to
//! compare with them, bounded file reads, and the one spelling of numbers in error messages.
//!
//! A count over its limit is refused before anything is allocated, with a one-line
//! [`LimitError`] that names the flag or parameter, the value and the limit. The limits are far
//! above the paper's protocol (its largest experiment has 300,000 runs of at most 400 expert
//! transitions plus 1,000 random ones) and far below what would exhaust a workstation.
//!
//! | limit | value | what it bounds |
//! |---|---|---|
//! | [`MAX_TRANSITIONS`] | 10,000,000 | transitions of one demonstration file or one dataset (trajectories x length) |
//! | [`MAX_RUNS`] | 1,000,000 | runs of one experiment (MDPs x `H_E` x datasets x series) |
//! | [`MAX_ROUNDS`] | 100,000 | boosting rounds; IRL and LSPI iterations |
//! | [`MAX_THREADS`] | 1,024 | worker threads (and never more than the runs to do) |
//! | [`MAX_FILE_BYTES`] | 1 GiB | any file rcal reads (MDP, demonstrations, model, configuration, runs); a file with a NUL byte is refused at its first 64 KiB chunk holding one |
//!
//! This module depends on nothing else in the crate.

use std::fmt;
use std::io::Read;
use std::path::Path;

/// Transitions of one demonstration file or one dataset.
pub const MAX_TRANSITIONS: usize = 10_000_000;
/// Runs of one experiment (its plan, every shard).
pub const MAX_RUNS: usize = 1_000_000;
/// Boosting rounds, and the iterations of the IRL baselines and of LSPI.
pub const MAX_ROUNDS: usize = 100_000;
/// Worker threads.
pub const MAX_THREADS: usize = 1_024;
/// Bytes of any file rcal reads.
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// A count over its documented limit (or one whose computation overflows).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} = {value} is over the limit of {limit}{unit}")]
pub struct LimitError {
    /// The flag or parameter, or the product of them (`--trajectories x --length`).
    pub what: String,
    /// The value, or `more than 2^64` when the product overflows.
    pub value: String,
    /// The limit.
    pub limit: String,
    /// What the limit counts, with its leading space (` transitions`), or empty.
    pub unit: String,
}

impl LimitError {
    fn new(what: &str, value: impl fmt::Display, limit: u128, unit: &str) -> Self {
        LimitError {
            what: what.to_string(),
            value: value.to_string(),
            limit: limit.to_string(),
            unit: if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            },
        }
    }
}

/// `Ok(value)` when `value <= limit`, else an error naming `what`.
pub fn at_most(what: &str, value: usize, limit: usize, unit: &str) -> Result<usize, LimitError> {
    if value <= limit {
        Ok(value)
    } else {
        Err(LimitError::new(what, value, limit as u128, unit))
    }
}

/// The product of `factors` when it is at most `limit`, computed without overflow; else an error
/// naming the factors (`--trajectories x --length = 10000000000 is over the limit of ...`).
pub fn product(factors: &[(&str, usize)], limit: usize, unit: &str) -> Result<usize, LimitError> {
    let what: Vec<&str> = factors.iter().map(|(n, _)| *n).collect();
    let what = what.join(" x ");
    let mut p: u128 = 1;
    for &(_, v) in factors {
        p = match p.checked_mul(v as u128) {
            Some(p) => p,
            None => {
                return Err(LimitError::new(
                    &what,
                    "more than 2^128",
                    limit as u128,
                    unit,
                ));
            }
        };
    }
    if p <= limit as u128 {
        Ok(p as usize)
    } else {
        Err(LimitError::new(&what, p, limit as u128, unit))
    }
}

/// A file that could not be read, or is over [`MAX_FILE_BYTES`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is larger than the limit.
    #[error("{path}: the file is over the limit of {limit} bytes")]
    TooLarge {
        /// The file.
        path: String,
        /// The limit.
        limit: u64,
    },
    /// The file holds a NUL byte: it is binary, not text.
    #[error("{path}: not a text file (a NUL byte at offset {offset})")]
    NotText {
        /// The file.
        path: String,
        /// The offset of the first NUL byte.
        offset: usize,
    },
    /// The file is not UTF-8 text.
    #[error("{path}: not UTF-8 text (invalid byte at offset {offset})")]
    NotUtf8 {
        /// The file.
        path: String,
        /// The offset of the first invalid byte.
        offset: usize,
    },
}

/// Read `path` as text, refusing files over `limit` bytes without reading more than `limit + 1`
/// of them (a FIFO or an endless device stops there too).
pub fn read_text(path: &Path, limit: u64) -> Result<String, ReadError> {
    let io = |source| ReadError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let hint = file.metadata().map(|m| m.len()).unwrap_or(0);
    if hint > limit {
        return Err(ReadError::TooLarge {
            path: path.display().to_string(),
            limit,
        });
    }
    let mut bytes = Vec::with_capacity(hint as usize);
    let mut reader = file.take(limit.saturating_add(1));
    let mut chunk = vec![0u8; 1 << 16];
    loop {
        let n = match reader.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(io(e)),
        };
        // Text never holds a NUL byte: a binary file or a device is refused at its first chunk.
        if let Some(i) = chunk[..n].iter().position(|&b| b == 0) {
            return Err(ReadError::NotText {
                path: path.display().to_string(),
                offset: bytes.len() + i,
            });
        }
        bytes.extend_from_slice(&chunk[..n]);
    }
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge {
            path: path.display().to_string(),
            limit,
        });
    }
    String::from_utf8(bytes).map_err(|e| ReadError::NotUtf8 {
        path: path.display().to_string(),
        offset: e.utf8_error().valid_up_to(),
    })
}

/// A number as every error message spells it: `NaN`, `infinity`, `-infinity`, plain decimals
/// for moderate magnitudes (`0.25`, `-3`, `100000`), and the shortest exponent form outside
/// `[1e-5, 1e16)` (`1e300`, `2.5e-8`), never a 300-digit integer.
pub fn number(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "infinity" } else { "-infinity" }.into()
    } else if x != 0.0 && !(1e-5..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `Some("NaN")`, `Some("infinity")` or `Some("-infinity")` when `x` is not finite.
pub fn non_finite(x: f64) -> Option<&'static str> {
    if x.is_nan() {
        Some("NaN")
    } else if x == f64::INFINITY {
        Some("infinity")
    } else if x == f64::NEG_INFINITY {
        Some("-infinity")
    } else {
        None
    }
}

/// What is wrong with a JSON document or line before a parser sees it: a byte-order mark, or a
/// value of the wrong kind (`expected` names the kind wanted, e.g. `"an object"`). `None` when
/// the text starts like a value of the expected kind (or is not JSON at all: the parser names it).
pub fn json_shape(text: &str, expected: &str) -> Option<String> {
    if text.starts_with('\u{feff}') {
        return Some(
            "starts with a byte-order mark (U+FEFF): save the file as UTF-8 without a BOM".into(),
        );
    }
    let found = match text.trim_start().chars().next()? {
        '{' => "an object",
        '[' => "an array",
        '"' => "a string",
        '-' | '0'..='9' => "a number",
        _ => {
            let t = text.trim_start();
            if t.starts_with("true") || t.starts_with("false") {
                "a boolean"
            } else if t.starts_with("null") {
                "null"
            } else {
                return None;
            }
        }
    };
    (found != expected).then(|| format!("expected {expected}, found {found}"))
}

impl From<ReadError> for crate::base::IoError {
    /// The same one-line message, in the comparable form the area errors hold.
    fn from(e: ReadError) -> Self {
        let (path, kind) = match &e {
            ReadError::Io { path, source } => (path.clone(), source.kind()),
            ReadError::TooLarge { path, .. }
            | ReadError::NotText { path, .. }
            | ReadError::NotUtf8 { path, .. } => (path.clone(), std::io::ErrorKind::InvalidData),
        };
        crate::base::IoError::from_message(path, kind, e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_are_checked_without_overflow() {
        assert_eq!(product(&[("a", 3), ("b", 4)], 12, "x"), Ok(12));
        let e = product(
            &[("--trajectories", usize::MAX), ("--length", 5)],
            10,
            "transitions",
        )
        .unwrap_err();
        // 5 * (2^64 - 1) = 92233720368547758075, exact in u128.
        assert_eq!(
            e.to_string(),
            "--trajectories x --length = 92233720368547758075 is over the limit of 10 transitions"
        );
        let e = product(&[("a", usize::MAX), ("b", usize::MAX), ("c", 2)], 1, "").unwrap_err();
        assert_eq!(e.value, "more than 2^128");
        assert_eq!(at_most("--threads", 7, 8, ""), Ok(7));
        assert_eq!(
            at_most("--threads", 9, 8, "").unwrap_err().to_string(),
            "--threads = 9 is over the limit of 8"
        );
    }

    #[test]
    fn numbers_have_one_spelling() {
        assert_eq!(number(f64::NAN), "NaN");
        assert_eq!(number(f64::INFINITY), "infinity");
        assert_eq!(number(f64::NEG_INFINITY), "-infinity");
        assert_eq!(number(1e300), "1e300");
        assert_eq!(number(-2.5e-8), "-2.5e-8");
        assert_eq!(number(0.25), "0.25");
        assert_eq!(number(-3.0), "-3");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(123456.0), "123456");
    }

    #[test]
    fn json_shapes_are_named() {
        assert_eq!(json_shape("{\"a\": 1}", "an object"), None);
        assert_eq!(
            json_shape(" [1, 2]", "an object").as_deref(),
            Some("expected an object, found an array")
        );
        assert_eq!(
            json_shape("42", "an object").as_deref(),
            Some("expected an object, found a number")
        );
        assert!(
            json_shape("\u{feff}{}", "an object")
                .unwrap()
                .contains("byte-order mark")
        );
        assert_eq!(json_shape("oops", "an object"), None);
    }

    #[test]
    fn reads_are_bounded() {
        let dir = std::env::temp_dir().join(format!("rcal-limits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.txt");
        std::fs::write(&p, "hello").unwrap();
        assert_eq!(read_text(&p, 5).unwrap(), "hello");
        assert!(matches!(read_text(&p, 4), Err(ReadError::TooLarge { .. })));
        std::fs::write(&p, [0x66, 0xff]).unwrap();
        assert!(
            read_text(&p, 5)
                .unwrap_err()
                .to_string()
                .contains("offset 1")
        );
        // An endless device is refused at its first chunk.
        let e = read_text(Path::new("/dev/zero"), 1 << 30).unwrap_err();
        assert!(matches!(e, ReadError::NotText { offset: 0, .. }), "{e}");
        std::fs::write(&p, "ab\0").unwrap();
        assert!(
            read_text(&p, 5)
                .unwrap_err()
                .to_string()
                .contains("NUL byte at offset 2")
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
