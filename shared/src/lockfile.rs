//! An exclusive advisory lock on a file that names its holder: `flock(2)`, which the
//! kernel releases when the holder exits however it exits (SIGKILL included), so a lock
//! never goes stale, and taking it is atomic. The run directories and the instance locks
//! are both this.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{self, Read, Seek, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

#[derive(Debug)]
pub enum LockError {
    /// Another process holds it; its pid as it wrote it ("unknown" if it wrote none).
    Held(String),
    /// The lock file is a symbolic link (never followed).
    Symlink,
    Io(io::Error),
}

/// Take the lock on `path` (created if needed, never through a symlink) and write our pid
/// into it. The lock lasts as long as the returned file.
pub fn lock_exclusive(path: &Path) -> Result<File, LockError> {
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| match e.raw_os_error() {
            Some(libc::ELOOP) => LockError::Symlink,
            _ => LockError::Io(e),
        })?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut pid = String::new();
            // A pid is a few digits: never read more than a line of them.
            let _ = (&mut file).take(64).read_to_string(&mut pid);
            let pid = match pid.trim() {
                "" => "unknown".to_string(),
                p => p.to_string(),
            };
            return Err(LockError::Held(pid));
        }
        Err(TryLockError::Error(e)) => return Err(LockError::Io(e)),
    }
    file.set_len(0).map_err(LockError::Io)?;
    file.rewind().map_err(LockError::Io)?;
    writeln!(file, "{}", std::process::id()).map_err(LockError::Io)?;
    Ok(file)
}
