//! One instance per service per vehicle, on this machine.
//!
//! Each service process (and the supervisor of a run) holds an exclusive `flock(2)` on
//! `<lock dir>/<vehicle>.<service>.lock`, which holds its pid. The kernel releases the lock
//! when the process exits however it exits (SIGKILL included), so a lock cannot go stale,
//! and taking it is atomic: of two processes started in the same instant exactly one gets
//! it. The second is told `already running: pid N`, whatever the service (iceoryx2's own
//! refusal of a second publisher came later and said less, and never covered the recorder
//! or the bridge, which only subscribe).
//!
//! The lock dir is `$AUV_LOCK_DIR` (the systemd units use `/run/auv`), else
//! `/dev/shm/auv-locks-<euid>`. It must be a directory of the user's own, mode 0700: in a
//! directory that others can write, any local user could hold or plant a lock and keep
//! the vehicle's services from starting.

use std::fs::File;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use crate::lockfile::{lock_exclusive, LockError};

/// The directory of the instance locks.
pub fn lock_dir() -> PathBuf {
    std::env::var_os("AUV_LOCK_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            // SAFETY: geteuid cannot fail and touches no memory.
            PathBuf::from(format!("/dev/shm/auv-locks-{}", unsafe { libc::geteuid() }))
        })
}

/// Create `dir` (0700) if needed; refuse one that is not a directory of ours, or that
/// others may write. Also the iceoryx2 root of this user (`super::ipc_root`).
pub(super) fn private_dir(dir: &Path) -> Result<()> {
    match std::fs::symlink_metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create the directory {}", dir.display()))?;
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
                .with_context(|| format!("cannot make {} private", dir.display()))?;
            private_dir(dir)
        }
        Err(e) => Err(e).with_context(|| format!("directory {}", dir.display())),
        Ok(m) => {
            // SAFETY: geteuid cannot fail and touches no memory.
            let me = unsafe { libc::geteuid() };
            if !m.file_type().is_dir() || m.uid() != me || m.mode() & 0o022 != 0 {
                bail!(
                    "{} is not a private directory of this user (uid {me}; it is owned by uid {}, mode {:o}): remove it{}",
                    dir.display(),
                    m.uid(),
                    m.mode() & 0o7777,
                    if dir == lock_dir() { ", or set AUV_LOCK_DIR" } else { "" }
                );
            }
            Ok(())
        }
    }
}

/// Held for as long as the process runs as `service` of `vehicle`.
#[derive(Debug)]
pub struct InstanceLock {
    _file: File,
}

impl InstanceLock {
    /// Take the lock of `service` of `vehicle`, or say who holds it. `what` names the holder
    /// in the message (e.g. "the recorder service", "a run").
    pub fn acquire(vehicle: &str, service: &str, what: &str) -> Result<Self> {
        let dir = lock_dir();
        private_dir(&dir)?;
        let path = dir.join(format!("{vehicle}.{service}.lock"));
        let file = lock_exclusive(&path).map_err(|e| match e {
            LockError::Held(pid) => {
                anyhow::anyhow!("vehicle {vehicle}: {what} is already running: pid {pid}")
            }
            LockError::Symlink => anyhow::anyhow!("{} is a symbolic link", path.display()),
            LockError::Io(e) => anyhow::anyhow!("cannot lock {}: {e}", path.display()),
        })?;
        Ok(Self { _file: file })
    }

    /// The lock of one service process of `vehicle`.
    pub fn service(vehicle: &str, service: &str) -> Result<Self> {
        Self::acquire(vehicle, service, &format!("the {service} service"))
    }

    /// The lock of a run (`auv run`, `auv start`) of `vehicle`.
    pub fn run(vehicle: &str) -> Result<Self> {
        Self::acquire(vehicle, "run", "a run")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_instance_is_refused_with_the_pid_of_the_first() {
        let v = format!("test-instance-{}", std::process::id());
        let first = InstanceLock::service(&v, "recorder").unwrap();
        let e = InstanceLock::service(&v, "recorder")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "vehicle {v}: the recorder service is already running: pid {}",
                std::process::id()
            )
        );
        // Another service of the same vehicle is another lock.
        let _plant = InstanceLock::service(&v, "plant").unwrap();
        drop(first);
        InstanceLock::service(&v, "recorder").expect("free once the first is gone");
    }

    #[test]
    fn a_lock_directory_others_can_write_is_refused() {
        let base = std::env::temp_dir().join(format!("auv-lockdir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let open = base.join("open");
        std::fs::create_dir_all(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = private_dir(&open).unwrap_err().to_string();
        assert!(e.contains("not a private directory"), "{e}");
        let link = base.join("link");
        std::os::unix::fs::symlink(&open, &link).unwrap();
        assert!(
            private_dir(&link).is_err(),
            "a symlink is not a directory of ours"
        );
        let fresh = base.join("fresh");
        private_dir(&fresh).unwrap();
        let mode = std::fs::metadata(&fresh).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700);
        let _ = std::fs::remove_dir_all(&base);
    }
}
