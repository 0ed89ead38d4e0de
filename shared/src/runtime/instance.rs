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
//! The lock dir is `$AUV_LOCK_DIR`, else `/dev/shm/auv-locks` (the same tmpfs iceoryx2
//! uses, so every process that can reach the vehicle's shared memory sees the same locks).

use std::fs::File;
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::lockfile::{lock_exclusive, LockError};

/// The directory of the instance locks.
pub fn lock_dir() -> PathBuf {
    std::env::var_os("AUV_LOCK_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/dev/shm/auv-locks"))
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
        if !dir.exists() {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create the lock directory {}", dir.display()))?;
            // Shared by the services of every user of this machine, like /tmp.
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o1777));
        }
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
}
