//! A finished run directory read back (`auv compare`, `auv plot`): its `summary.json`, and on
//! demand its `trajectory.csv` and `status.csv`. Works on `auv sim` and `auv run` directories
//! alike; a bad file is one error line naming the file and the line.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use auv_shared::fs_bounded::{lines_bounded, BoundedLines, CSV_LINE};
use auv_shared::summary::RunSummary;
use auv_shared::trajectory::{parse_row, Extras, TrajectoryRow};

/// One tick of `status.csv` (multi-process runs only): how the plant obtained its inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatusTick {
    pub t: f64,
    pub failsafe: bool,
    pub stale_command: bool,
    /// Ticks between this tick and the tick of the command applied (0: fresh); `None`
    /// before the first command.
    pub command_age: Option<u64>,
}

/// The one reader of a run's `summary.json`.
pub use auv_shared::summary::read_summary;

/// Every row of `trajectory.csv`, read line by line (each at most [`CSV_LINE`] bytes).
pub fn read_trajectory(dir: &Path) -> Result<Vec<TrajectoryRow>> {
    let path = dir.join("trajectory.csv");
    let mut lines = lines_bounded(&path, CSV_LINE)?;
    let header = lines.next().transpose()?;
    if header
        .as_ref()
        .and_then(|h| Extras::of_header(&h.text))
        .is_none()
    {
        bail!("{}:1: not the trajectory header", path.display());
    }
    parse_lines(&path, lines, "trajectory", parse_row)
}

/// `status.csv` if the run has one (`auv run`), else `None`.
pub fn read_status(dir: &Path) -> Result<Option<Vec<StatusTick>>> {
    let path = dir.join("status.csv");
    let mut lines = match lines_bounded(&path, CSV_LINE) {
        Ok(l) => l,
        Err(e) if e.io_kind() == Some(std::io::ErrorKind::NotFound) => return Ok(None),
        Err(e) => return Err(e.into()),
    };
    lines.next().transpose()?;
    parse_lines(&path, lines, "status", parse_status).map(Some)
}

/// The data lines after the header. A recorder killed mid-write leaves a partial last line
/// (no newline after it): the rows before it are still the run, so it is dropped.
fn parse_lines<T>(
    path: &Path,
    lines: BoundedLines,
    what: &str,
    parse: impl Fn(&str) -> Option<T>,
) -> Result<Vec<T>> {
    let mut out = Vec::new();
    for line in lines {
        let line = line?;
        match parse(&line.text) {
            Some(r) => out.push(r),
            None if !line.ended => break,
            None => bail!("{}:{}: not a {what} row", path.display(), line.number),
        }
    }
    Ok(out)
}

/// `tick,t,input_status,failsafe,stale_command,command_tick`.
fn parse_status(line: &str) -> Option<StatusTick> {
    let f: Vec<&str> = line.split(',').collect();
    if f.len() != 6 {
        return None;
    }
    let tick: u64 = f[0].parse().ok()?;
    let command_tick: i64 = f[5].parse().ok()?;
    Some(StatusTick {
        t: f[1].parse().ok()?,
        failsafe: f[3] == "1",
        stale_command: f[4] == "1",
        command_age: u64::try_from(command_tick)
            .ok()
            .map(|c| tick.saturating_sub(c)),
    })
}

/// The run directories named on a command line, each with its summary.
pub fn read_summaries(dirs: &[PathBuf]) -> Result<Vec<(PathBuf, RunSummary)>> {
    dirs.iter()
        .map(|d| Ok((d.clone(), read_summary(d)?)))
        .collect()
}

/// A label per run: its scenario, and the directory's name where two runs share a scenario.
pub fn labels(runs: &[(PathBuf, RunSummary)]) -> Vec<String> {
    runs.iter()
        .map(|(dir, s)| {
            let shared = runs
                .iter()
                .filter(|(_, o)| o.scenario == s.scenario)
                .count()
                > 1;
            if shared {
                let name = dir.file_name().map(|n| n.to_string_lossy().into_owned());
                format!("{} ({})", s.scenario, name.unwrap_or_default())
            } else {
                s.scenario.clone()
            }
        })
        .collect()
}
