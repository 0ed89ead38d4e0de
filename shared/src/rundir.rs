//! A run directory that one run owns: an exclusive advisory lock while it is written, no
//! silent reuse of another run's files, and no file created through a symlink.
//!
//! The lock is `flock(2)` on `DIR/.auv-run.lock` (holding the owner's pid for messages):
//! the kernel releases it when the owner exits, however it exits (SIGKILL included), so a
//! stale lock cannot outlive its process. A second run given the same directory is refused
//! with the owner's pid while the first writes; afterwards it is refused because the
//! directory holds a run's files, unless told to overwrite. Files are opened with
//! `O_NOFOLLOW`: a symlink planted in the directory is an error, never followed.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use crate::lockfile::{lock_exclusive, LockError};

/// The lock file inside a run directory.
pub const LOCK_FILE: &str = ".auv-run.lock";

/// The files a run writes: a directory holding any of them holds a run.
pub const RUN_FILES: [&str; 6] = [
    "trajectory.csv",
    "status.csv",
    "summary.json",
    "faults.json",
    "recording.mcap",
    "incomplete.json",
];

#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("{}: another run is writing into this directory (pid {pid})", dir.display())]
    Busy { dir: PathBuf, pid: String },
    #[error("{}: holds the files of an earlier run ({file}); choose another --out, or pass --overwrite", dir.display())]
    Occupied { dir: PathBuf, file: &'static str },
    #[error("{}: {file} is a symbolic link; a run never writes through one", dir.display())]
    Symlink { dir: PathBuf, file: String },
    #[error("{}: {what}", dir.display())]
    Io {
        dir: PathBuf,
        what: String,
        #[source]
        source: io::Error,
    },
}

/// An owned run directory; the lock is held until this is dropped.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    _lock: File,
}

/// What [`RunDir::take`] does with the run files it finds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Existing {
    /// Refuse the directory.
    Refuse,
    /// Remove them (`--overwrite`).
    Remove,
    /// Leave them: they are this run's (the supervisor writing after the recorder).
    Keep,
}

impl RunDir {
    /// Create `path` if needed and take it for a new run: refused if another process holds
    /// it, or (unless `overwrite`, which removes them) if it holds a run's files.
    pub fn claim(path: &Path, overwrite: bool) -> Result<Self, RunDirError> {
        Self::take(
            path,
            if overwrite {
                Existing::Remove
            } else {
                Existing::Refuse
            },
        )
    }

    /// What [`claim`](Self::claim) would say, without keeping the lock or removing
    /// anything: for a supervisor that checks before it starts the process that claims.
    pub fn check(path: &Path, overwrite: bool) -> Result<(), RunDirError> {
        Self::take(
            path,
            if overwrite {
                Existing::Keep
            } else {
                Existing::Refuse
            },
        )
        .map(drop)
    }

    /// Take the directory of this run again, its files as they are (after the recorder
    /// has exited, to complete `summary.json`).
    pub fn reopen(path: &Path) -> Result<Self, RunDirError> {
        Self::take(path, Existing::Keep)
    }

    fn take(path: &Path, existing: Existing) -> Result<Self, RunDirError> {
        let io_err = |what: &str, source| RunDirError::Io {
            dir: path.to_path_buf(),
            what: what.to_string(),
            source,
        };
        std::fs::create_dir_all(path).map_err(|e| io_err("cannot create the directory", e))?;
        let lock = lock_exclusive(&path.join(LOCK_FILE)).map_err(|e| match e {
            LockError::Held(pid) => RunDirError::Busy {
                dir: path.to_path_buf(),
                pid,
            },
            LockError::Symlink => RunDirError::Symlink {
                dir: path.to_path_buf(),
                file: LOCK_FILE.to_string(),
            },
            LockError::Io(e) => io_err("cannot lock", e),
        })?;
        for file in RUN_FILES {
            match std::fs::symlink_metadata(path.join(file)) {
                Ok(m) if m.file_type().is_symlink() => {
                    return Err(RunDirError::Symlink {
                        dir: path.to_path_buf(),
                        file: file.to_string(),
                    })
                }
                Ok(_) if existing == Existing::Refuse => {
                    return Err(RunDirError::Occupied {
                        dir: path.to_path_buf(),
                        file,
                    })
                }
                _ => {}
            }
        }
        if existing == Existing::Remove {
            for file in RUN_FILES {
                let _ = std::fs::remove_file(path.join(file));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            _lock: lock,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Create (or truncate) `name` in the directory, never through a symlink.
    pub fn create(&self, name: &str) -> Result<File, RunDirError> {
        create_no_follow(&self.path.join(name)).map_err(|e| match e.raw_os_error() {
            Some(libc::ELOOP) => RunDirError::Symlink {
                dir: self.path.clone(),
                file: name.to_string(),
            },
            _ => RunDirError::Io {
                dir: self.path.clone(),
                what: format!("cannot create {name}"),
                source: e,
            },
        })
    }

    /// Open `name` to append to it, cut to its first `len` bytes (a restarted recorder
    /// going on with the rows its predecessor wrote), never through a symlink.
    pub fn append(&self, name: &str, len: u64) -> Result<File, RunDirError> {
        let io_err = |what: String, source| RunDirError::Io {
            dir: self.path.clone(),
            what,
            source,
        };
        let f = OpenOptions::new()
            .write(true)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(self.path.join(name))
            .map_err(|e| io_err(format!("cannot open {name}"), e))?;
        f.set_len(len)
            .map_err(|e| io_err(format!("cannot cut {name}"), e))?;
        drop(f);
        OpenOptions::new()
            .append(true)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(self.path.join(name))
            .map_err(|e| io_err(format!("cannot open {name}"), e))
    }

    /// Rename `from` to `to` inside the directory (`to` must not be a run file).
    pub fn rename(&self, from: &str, to: &str) -> Result<(), RunDirError> {
        std::fs::rename(self.path.join(from), self.path.join(to)).map_err(|e| RunDirError::Io {
            dir: self.path.clone(),
            what: format!("cannot rename {from}"),
            source: e,
        })
    }

    /// Remove the run files (of a run that never started).
    pub fn discard(&self) {
        for file in RUN_FILES {
            let _ = std::fs::remove_file(self.path.join(file));
        }
    }

    /// Write `name` whole: into a temporary file, then renamed over it (a rename replaces a
    /// symlink, it does not follow it), so a reader never sees half a file.
    pub fn write_atomic(&self, name: &str, bytes: &[u8]) -> Result<(), RunDirError> {
        let tmp = format!(".{name}.tmp");
        let mut f = self.create(&tmp)?;
        let io_err = |source| RunDirError::Io {
            dir: self.path.clone(),
            what: format!("cannot write {name}"),
            source,
        };
        let written = f
            .write_all(bytes)
            .and_then(|_| f.sync_data())
            .and_then(|_| std::fs::rename(self.path.join(&tmp), self.path.join(name)));
        if written.is_err() {
            // A full disk leaves no half-written temporary file behind.
            let _ = std::fs::remove_file(self.path.join(&tmp));
        }
        written.map_err(io_err)
    }
}

/// Create (or truncate) the file at `path`, never through a symbolic link (`ELOOP` if one
/// is there): how every file of a run directory is opened for writing, by [`RunDir`] and
/// by what writes one outside it (the recorder's end-of-run merge, `auv recover`). A link
/// planted under a temporary file's name is an error, never followed.
pub fn create_no_follow(path: &Path) -> std::io::Result<File> {
    OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("auv-rundir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_held_directory_is_refused_with_the_owners_pid() {
        let d = tmp("busy");
        let first = RunDir::claim(&d, false).unwrap();
        match RunDir::claim(&d, true) {
            Err(RunDirError::Busy { pid, .. }) => assert_eq!(pid, std::process::id().to_string()),
            other => panic!("expected Busy, got {other:?}"),
        }
        drop(first);
        RunDir::claim(&d, false).expect("free again once dropped");
    }

    #[test]
    fn an_earlier_runs_files_need_overwrite() {
        let d = tmp("occupied");
        let r = RunDir::claim(&d, false).unwrap();
        r.create("trajectory.csv").unwrap();
        drop(r);
        assert!(matches!(
            RunDir::claim(&d, false),
            Err(RunDirError::Occupied {
                file: "trajectory.csv",
                ..
            })
        ));
        let r = RunDir::claim(&d, true).unwrap();
        assert!(!d.join("trajectory.csv").exists(), "overwrite starts clean");
        drop(r);
    }

    #[test]
    fn symlinks_are_never_followed() {
        let d = tmp("symlink");
        std::fs::create_dir_all(&d).unwrap();
        let target = d.join("precious.txt");
        std::fs::write(&target, "keep me").unwrap();
        std::os::unix::fs::symlink(&target, d.join("trajectory.csv")).unwrap();
        assert!(matches!(
            RunDir::claim(&d, true),
            Err(RunDirError::Symlink { .. })
        ));
        std::fs::remove_file(d.join("trajectory.csv")).unwrap();
        let r = RunDir::claim(&d, false).unwrap();
        std::os::unix::fs::symlink(&target, d.join("status.csv")).unwrap();
        assert!(matches!(
            r.create("status.csv"),
            Err(RunDirError::Symlink { .. })
        ));
        r.write_atomic("summary.json", b"{}").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me");
    }
}
