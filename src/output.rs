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

/// The output directory of a command: `--out`, or a fresh [`default_run_dir`]. A default
/// directory that the command leaves with nothing in it (a run refused before it started:
/// an option, "already running") is removed again, so a refusal leaves no litter; a
/// directory the user named is never removed.
pub struct OutDir {
    pub path: PathBuf,
    made: bool,
}

impl OutDir {
    pub fn resolve(out: Option<PathBuf>, scenario: &str) -> Self {
        match out {
            Some(path) => Self { path, made: false },
            None => Self {
                path: default_run_dir(scenario),
                made: true,
            },
        }
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if !self.made {
            return;
        }
        let unused = std::fs::read_dir(&self.path).is_ok_and(|entries| {
            entries
                .flatten()
                .all(|e| e.file_name() == auv_shared::rundir::LOCK_FILE)
        });
        if unused {
            let _ = std::fs::remove_file(self.path.join(auv_shared::rundir::LOCK_FILE));
            let _ = std::fs::remove_dir(&self.path);
            // `runs/` too, if this was all it held (remove_dir refuses a non-empty one).
            if let Some(parent) = self.path.parent() {
                let _ = std::fs::remove_dir(parent);
            }
        }
    }
}

/// A buffered `trajectory.csv` in the run directory.
pub fn trajectory_file(dir: &RunDir) -> anyhow::Result<BufWriter<File>> {
    Ok(BufWriter::with_capacity(
        1 << 20,
        dir.create("trajectory.csv")?,
    ))
}

/// Colour (ANSI escapes) on stderr: only on a terminal, and not with `NO_COLOR` set to
/// anything but the empty string (no-color.org).
pub fn colour_on_stderr() -> bool {
    use std::io::IsTerminal;
    let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
    !no_color && std::io::stderr().is_terminal()
}
