//! Safe output files: every file rcal writes goes to a temporary file in the target's folder,
//! is flushed to disk, and is then renamed over the target, so a crash or a full disk leaves the
//! previous file intact (or no file), never a truncated one.
//!
//! A target must be absent or a regular file: a symbolic link, a FIFO, a device, a socket or a
//! directory is refused (rcal never writes through a link or into a special file), and so is a
//! target that is one of the command's inputs ([`check_not_input`], by file identity, so a hard
//! link or another spelling of the same path is caught too).
//!
//! This module depends on nothing else in the crate.

use std::ffi::OsString;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// An output file that cannot be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The target exists and is not a regular file.
    #[error("{path}: refusing to write: it is {kind} (rcal writes regular files only)")]
    NotRegular {
        /// The target.
        path: String,
        /// `a symbolic link`, `a directory`, `a FIFO`, `a device`, `a socket`.
        kind: &'static str,
    },
    /// The target is one of the command's input files.
    #[error("{path}: refusing to write: it is the input {input}")]
    IsInput {
        /// The target.
        path: String,
        /// The input it is.
        input: String,
    },
    /// A write, flush or rename failed (the target is left as it was).
    #[error("{path}: {source}")]
    Io {
        /// The target.
        path: String,
        /// The underlying error.
        source: io::Error,
    },
}

fn io_error(path: &Path, source: io::Error) -> OutputError {
    OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// `Ok(())` when `path` is absent or a regular file (checked without following a link).
pub fn check_target(path: &Path) -> Result<(), OutputError> {
    if path.file_name().is_none() {
        return Err(io_error(
            path,
            io::Error::new(io::ErrorKind::InvalidInput, "not a file path"),
        ));
    }
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io_error(path, e)),
    };
    let t = meta.file_type();
    if t.is_file() {
        return Ok(());
    }
    let kind = if t.is_symlink() {
        "a symbolic link"
    } else if t.is_dir() {
        "a directory"
    } else {
        special_kind(&t)
    };
    Err(OutputError::NotRegular {
        path: path.display().to_string(),
        kind,
    })
}

#[cfg(unix)]
fn special_kind(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_fifo() {
        "a FIFO"
    } else if t.is_block_device() || t.is_char_device() {
        "a device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: &std::fs::FileType) -> &'static str {
    "not a regular file"
}

/// `Ok(())` when `path` is none of `inputs` (compared by file identity when both exist, else by
/// their absolute paths).
pub fn check_not_input(path: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    for input in inputs {
        if same_file(path, input) {
            return Err(OutputError::IsInput {
                path: path.display().to_string(),
                input: input.display().to_string(),
            });
        }
    }
    Ok(())
}

fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    match (std::path::absolute(a), std::path::absolute(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A file being written: a temporary file next to the target, renamed over it by
/// [`commit`](Self::commit). Dropped without a commit, it removes the temporary file and leaves
/// the target untouched.
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Check `target` ([`check_target`]) and create the temporary file beside it: a hidden file
    /// whose name ends with the target's name (so its extension is the target's).
    pub fn create(target: impl AsRef<Path>) -> Result<Self, OutputError> {
        let target = target.as_ref();
        check_target(target)?;
        let name = target.file_name().expect("checked");
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let mut last = None;
        for _ in 0..64 {
            let k = COUNTER.fetch_add(1, Ordering::Relaxed);
            let mut temp_name = OsString::from(format!(".rcal-{}-{k}.", std::process::id()));
            temp_name.push(name);
            let temp = dir.join(temp_name);
            match OpenOptions::new().write(true).create_new(true).open(&temp) {
                Ok(file) => {
                    if let Ok(meta) = std::fs::metadata(target) {
                        let _ = file.set_permissions(meta.permissions());
                    }
                    return Ok(AtomicFile {
                        target: target.to_path_buf(),
                        temp,
                        writer: Some(BufWriter::new(file)),
                    });
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last = Some(e),
                Err(e) => return Err(io_error(target, e)),
            }
        }
        Err(io_error(target, last.expect("at least one attempt")))
    }

    /// The temporary file's path (for writers that open a path themselves, like plotters; they
    /// must write there before [`commit`](Self::commit)).
    pub fn temp_path(&self) -> &Path {
        &self.temp
    }

    /// The target.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Write `bytes` to the temporary file.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), OutputError> {
        let w = self.writer.as_mut().expect("open until commit");
        w.write_all(bytes).map_err(|e| io_error(&self.target, e))
    }

    /// The buffered writer of the temporary file, for streaming.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.writer.as_mut().expect("open until commit")
    }

    /// Flush the temporary file to disk and rename it over the target (checked again: a target
    /// that became a link or a special file meanwhile is refused).
    pub fn commit(mut self) -> Result<(), OutputError> {
        let target = self.target.clone();
        let writer = self.writer.take().expect("open until commit");
        let file = writer
            .into_inner()
            .map_err(|e| io_error(&target, e.into_error()))?;
        drop(file);
        // Reopen: a path-based writer may have replaced the file we created.
        File::options()
            .write(true)
            .open(&self.temp)
            .and_then(|f| f.sync_all())
            .map_err(|e| io_error(&target, e))?;
        check_target(&target)?;
        std::fs::rename(&self.temp, &target).map_err(|e| io_error(&target, e))?;
        self.temp = PathBuf::new();
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.temp.as_os_str().is_empty() {
            self.writer.take();
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Write `bytes` to `path` safely (see the [module docs](self)).
pub fn write(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), OutputError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}

/// Write `path` safely through `fill`, which streams into the temporary file.
pub fn write_with(
    path: impl AsRef<Path>,
    fill: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), OutputError> {
    let mut f = AtomicFile::create(path)?;
    let target = f.target.clone();
    fill(f.writer()).map_err(|e| io_error(&target, e))?;
    f.commit()
}

impl From<OutputError> for crate::base::IoError {
    /// The same one-line message, in the comparable form the area errors hold.
    fn from(e: OutputError) -> Self {
        let (path, kind) = match &e {
            OutputError::Io { path, source } => (path.clone(), source.kind()),
            OutputError::NotRegular { path, .. } | OutputError::IsInput { path, .. } => {
                (path.clone(), io::ErrorKind::InvalidInput)
            }
        };
        crate::base::IoError::from_message(path, kind, e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rcal-outfile-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_replace_regular_files_and_leave_no_temporary() {
        let d = dir("regular");
        let p = d.join("a.json");
        write(&p, b"one").unwrap();
        write(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(names(&d), vec!["a.json"]);
        // A failed fill leaves the old content and no temporary.
        let e = write_with(&p, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(names(&d), vec!["a.json"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn links_directories_and_inputs_are_refused() {
        let d = dir("refused");
        let real = d.join("real.json");
        std::fs::write(&real, "keep").unwrap();
        let link = d.join("link.json");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let e = write(&link, b"x").unwrap_err();
        assert!(e.to_string().contains("a symbolic link"), "{e}");
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&real).unwrap(), b"keep");
        let e = write(&d, b"x").unwrap_err();
        assert!(e.to_string().contains("a directory"), "{e}");
        let e = write(Path::new("/dev/null"), b"x").unwrap_err();
        assert!(e.to_string().contains("a device"), "{e}");
        // The same file under another name is an input.
        let other = d.join(".").join("real.json");
        let e = check_not_input(&other, &[&real]).unwrap_err();
        assert!(e.to_string().contains("it is the input"), "{e}");
        check_not_input(&d.join("new.json"), &[&real]).unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }
}
