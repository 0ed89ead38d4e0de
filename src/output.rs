//! The run directory: `trajectory.csv` and `summary.json`.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;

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

pub fn create_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the run directory {}", dir.display()))
}

/// A buffered `trajectory.csv` in `dir`.
pub fn trajectory_file(dir: &Path) -> anyhow::Result<BufWriter<File>> {
    let path = dir.join("trajectory.csv");
    let f = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
    Ok(BufWriter::with_capacity(1 << 20, f))
}

pub fn write_summary(dir: &Path, json: &str) -> anyhow::Result<()> {
    let path = dir.join("summary.json");
    std::fs::write(&path, json).with_context(|| format!("cannot write {}", path.display()))
}
