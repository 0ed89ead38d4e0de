//! Where a run's files go (see `auv_shared::rundir` for who may write them).

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

use auv_shared::rundir::RunDir;

/// `runs/<scenario>-<UTC timestamp>`, with a suffix if that exists already.
pub fn default_run_dir(scenario: &str) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace(['-', ':'], "");
    let base = PathBuf::from("runs").join(format!("{scenario}-{stamp}"));
    let mut dir = base.clone();
    let mut n = 1;
    while dir.exists() {
        n += 1;
        dir = PathBuf::from(format!("{}-{n}", base.display()));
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
