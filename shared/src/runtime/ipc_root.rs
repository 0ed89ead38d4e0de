//! Each local user its own iceoryx2: its root directory `/tmp/iceoryx2-<uid>/` (node and
//! service records) and the prefix `iox2_<uid>_` of its shared-memory files in `/dev/shm`.
//!
//! iceoryx2's defaults (`/tmp/iceoryx2/`, `iox2_`) are one per machine: the first user to
//! run anything creates the root, mode 0750, and every other user's node creation then
//! fails with `NodeCreationFailure::InternalError` (after root ran a vehicle, no one
//! else could). Per user, vehicles of different users never meet in shared memory (as
//! their instance locks never meet: `/dev/shm/auv-locks-<euid>`); processes of one
//! vehicle are one user's. The root must be a private directory of the user (0700, its
//! own): in one that another user made, that user could see or plant node records.

use std::path::PathBuf;
use std::sync::OnceLock;

use anyhow::{Context, Result};
use iceoryx2::prelude::{Config, SemanticString};
use iceoryx2_bb_system_types::file_name::FileName;
use iceoryx2_bb_system_types::path::Path as IoxPath;

/// The iceoryx2 root directory of `uid`.
pub fn root_of(uid: u32) -> PathBuf {
    PathBuf::from(format!("/tmp/iceoryx2-{uid}/"))
}

/// The prefix of `uid`'s iceoryx2 files in `/dev/shm`.
pub fn prefix_of(uid: u32) -> String {
    format!("iox2_{uid}_")
}

fn euid() -> u32 {
    // SAFETY: geteuid cannot fail and touches no memory.
    unsafe { libc::geteuid() }
}

/// iceoryx2's configuration (its config file's if it has one, iceoryx2's defaults
/// otherwise) with this user's root and prefix.
fn config_of(uid: u32) -> Result<Config> {
    let mut c = Config::global_config().clone();
    let root = root_of(uid);
    let path = IoxPath::new(root.to_string_lossy().as_bytes())
        .map_err(|e| anyhow::anyhow!("iceoryx2 root {}: {e:?}", root.display()))?;
    c.global.set_root_path(&path);
    c.global.prefix = FileName::new(prefix_of(uid).as_bytes())
        .map_err(|e| anyhow::anyhow!("iceoryx2 prefix {}: {e:?}", prefix_of(uid)))?;
    Ok(c)
}

/// This user's configuration, for every node and every listing of nodes and services.
pub fn config() -> &'static Config {
    static CONFIG: OnceLock<Config> = OnceLock::new();
    CONFIG.get_or_init(|| {
        // iceoryx2 warns on stderr when it finds no config file of its own (the usual case).
        iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
        config_of(euid()).unwrap_or_else(|e| {
            // A uid always makes a valid path and file name; this cannot happen.
            tracing::warn!("{e:#}: iceoryx2's defaults used");
            Config::global_config().clone()
        })
    })
}

/// Make sure this user's root is a private directory of this user (creating it 0700), or
/// say exactly what is wrong with it.
pub fn ensure() -> Result<()> {
    let root = root_of(euid());
    super::instance::private_dir(&root).context("the iceoryx2 root of this user")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_user_has_a_root_and_a_prefix_of_its_own() {
        assert_ne!(root_of(0), root_of(1000));
        assert_ne!(prefix_of(0), prefix_of(1000));
        let c = config_of(1000).unwrap();
        assert_eq!(c.global.root_path().to_string(), "/tmp/iceoryx2-1000/");
        assert_eq!(c.global.prefix.to_string(), "iox2_1000_");
        let mine = config();
        assert_eq!(
            mine.global.root_path().to_string(),
            root_of(euid()).to_string_lossy()
        );
    }

    #[test]
    fn a_root_made_by_another_user_is_refused_with_what_to_do() {
        // As a user whose root another user made (mode 0750, as iceoryx2 makes it).
        let d = std::env::temp_dir().join(format!("auv-ipc-root-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = format!(
            "{:#}",
            super::super::instance::private_dir(&d)
                .context("the iceoryx2 root of this user")
                .unwrap_err()
        );
        assert!(
            e.starts_with("the iceoryx2 root of this user: ")
                && e.contains("is not a private directory of this user")
                && e.contains("remove it"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}
