//! The directory a study writes: owned as a run directory is (a lock, no symlinks), and
//! never silently over an earlier study's files.

use std::path::Path;

use auv_shared::rundir::RunDir;

/// Take `dir` for a study that writes `files`: refused if another process writes into it,
/// or if it holds one of `files` (unless `overwrite`).
pub fn claim(dir: &Path, files: &[&str], overwrite: bool) -> anyhow::Result<RunDir> {
    if !overwrite {
        if let Some(f) = files.iter().find(|f| dir.join(f).exists()) {
            anyhow::bail!(
                "{}: holds the files of an earlier study ({f}); choose another --out, or pass --overwrite",
                dir.display()
            );
        }
    }
    Ok(RunDir::claim(dir, overwrite)?)
}
