//! Where a run's files go (see `auv_shared::rundir` for who may write them).

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

use auv_shared::rundir::RunDir;

/// `runs/<scenario>-<UTC timestamp>`, with a suffix if that exists already. The directory
/// is made here, atomically (`mkdir` fails on an existing one), so two runs started in the
/// same second get two directories.
pub fn default_run_dir(scenario: &str) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace(['-', ':'], "");
    let base = PathBuf::from("runs").join(format!("{scenario}-{stamp}"));
    let _ = std::fs::create_dir_all("runs");
    let mut dir = base.clone();
    for n in 2.. {
        match std::fs::create_dir(&dir) {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                dir = PathBuf::from(format!("{}-{n}", base.display()));
            }
            // Made, or an error that claiming the directory will report.
            _ => break,
        }
    }
    dir
}

/// A buffered `trajectory.csv` in the run directory.
pub fn trajectory_file(dir: &RunDir) -> anyhow::Result<BufWriter<File>> {
    Ok(BufWriter::with_capacity(
        1 << 20,
        dir.create("trajectory.csv")?,
    ))
}
