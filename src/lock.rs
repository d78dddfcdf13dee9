//! An advisory lock on a folder, held while a process uses it (an experiment's output folder).
//!
//! The lock is the operating system's file lock (`flock` on Unix, `LockFileEx` on Windows,
//! through [`std::fs::File::try_lock`]) on the file `.rcal.lock` in the folder, which holds the
//! pid of the process that has it. The operating system releases it when the process ends, even
//! by `kill -9`, so a crash never leaves a stale lock. A second process gets
//! [`LockError::InUse`] with the first one's pid at once, never a wait.
//!
//! This module depends on nothing else in the crate.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{self, Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside the folder.
pub const LOCK_FILE: &str = ".rcal.lock";

/// A folder that cannot be locked.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LockError {
    /// Another process holds the lock.
    #[error("{path}: in use by {holder}: wait for it to end, or use another folder")]
    InUse {
        /// The folder.
        path: String,
        /// `pid N` (or `another process` when the lock file does not say).
        holder: String,
    },
    /// The lock file could not be opened or locked.
    #[error("{path}: cannot lock the folder: {source}")]
    Io {
        /// The folder.
        path: String,
        /// The underlying error.
        source: io::Error,
    },
}

/// A held lock; dropping it releases the lock.
#[derive(Debug)]
pub struct FolderLock {
    file: File,
    dir: PathBuf,
}

impl FolderLock {
    /// Take the exclusive lock of `dir` (which must exist), or fail at once with the holder's pid.
    pub fn exclusive(dir: &Path) -> Result<Self, LockError> {
        let mut file = open(dir)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => return Err(in_use(dir, &mut file)),
            Err(TryLockError::Error(e)) => return Err(io_err(dir, e)),
        }
        let pid = format!("{}\n", std::process::id());
        file.set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| file.write_all(pid.as_bytes()))
            .and_then(|()| file.flush())
            .map_err(|e| io_err(dir, e))?;
        Ok(FolderLock {
            file,
            dir: dir.to_path_buf(),
        })
    }

    /// Take a shared lock of `dir` (for reading it while no process writes it). `Ok(None)` when
    /// the folder is read-only (nobody can write it, so there is nothing to wait for).
    pub fn shared(dir: &Path) -> Result<Option<Self>, LockError> {
        let mut file = match open(dir) {
            Ok(f) => f,
            Err(LockError::Io { source, .. })
                if matches!(
                    source.kind(),
                    io::ErrorKind::PermissionDenied | io::ErrorKind::ReadOnlyFilesystem
                ) =>
            {
                return Ok(None);
            }
            Err(e) => return Err(e),
        };
        match file.try_lock_shared() {
            Ok(()) => Ok(Some(FolderLock {
                file,
                dir: dir.to_path_buf(),
            })),
            Err(TryLockError::WouldBlock) => Err(in_use(dir, &mut file)),
            Err(TryLockError::Error(e)) => Err(io_err(dir, e)),
        }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = self.file.unlock();
    }
}

fn open(dir: &Path) -> Result<File, LockError> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(dir.join(LOCK_FILE))
        .map_err(|e| io_err(dir, e))
}

fn io_err(dir: &Path, source: io::Error) -> LockError {
    LockError::Io {
        path: dir.display().to_string(),
        source,
    }
}

fn in_use(dir: &Path, file: &mut File) -> LockError {
    let mut text = String::new();
    let _ = file.take(64).read_to_string(&mut text);
    let holder = match text.trim().parse::<u32>() {
        Ok(pid) => format!("pid {pid}"),
        Err(_) => "another process".into(),
    };
    LockError::InUse {
        path: dir.display().to_string(),
        holder,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_with_the_pid_until_the_first_is_dropped() {
        let d = std::env::temp_dir().join(format!("rcal-lock-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let first = FolderLock::exclusive(&d).unwrap();
        let e = FolderLock::exclusive(&d).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "{}: in use by pid {}: wait for it to end, or use another folder",
                d.display(),
                std::process::id()
            )
        );
        assert!(FolderLock::shared(&d).is_err());
        drop(first);
        let a = FolderLock::shared(&d).unwrap().unwrap();
        let b = FolderLock::shared(&d).unwrap().unwrap();
        assert!(FolderLock::exclusive(&d).is_err());
        drop((a, b));
        FolderLock::exclusive(&d).unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }
}
