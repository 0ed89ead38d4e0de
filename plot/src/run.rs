//! A run as the figures need it: its rows, its status ticks, its label and its actuator
//! limits.

use std::path::{Path, PathBuf};

use anyhow::Result;
use auv_shared::summary::RunSummary;
use auv_shared::trajectory::TrajectoryRow;

use crate::run_dir::{read_status, read_summary, read_trajectory, StatusTick};

/// What is known of a run's actuator box.
#[derive(Clone, Debug, PartialEq)]
pub enum Limits {
    /// `|tau_i| <= tau_max_i`.
    Box([f64; 6]),
    /// The paper's unlimited model.
    Unlimited,
    /// The Heavy's eight thrusters, each within `[-reverse, forward]` N (`tau` is `B f`;
    /// its per-axis reach depends on the other axes).
    Thrusters { forward: f64, reverse: f64 },
    /// The run directory does not hold the limits, and the scenario of its name does not
    /// load (a scenario file given by path, since moved): the thrust figure has none.
    Unknown(String),
}

pub struct PlotRun {
    pub dir: PathBuf,
    pub label: String,
    pub summary: RunSummary,
    pub rows: Vec<TrajectoryRow>,
    /// `status.csv` of a multi-process run.
    pub status: Option<Vec<StatusTick>>,
    pub limits: Limits,
    /// `INCOMPLETE: 2.0 of 5.0 s` when the rows fall short of the ticks summary.json
    /// says the run made, or summary.json says the run is not complete.
    pub incomplete: Option<String>,
}

impl PlotRun {
    /// Read a run directory. The limits are not in it (summary.json has only the scenario's
    /// name), so they come from the scenario of that name, `auv_shared::scenario::load`.
    pub fn load(dir: &Path) -> Result<Self> {
        let summary = read_summary(dir)?;
        let rows = read_trajectory(dir)?;
        let status = read_status(dir)?;
        let limits = match auv_shared::scenario::load(&summary.scenario) {
            Ok(s) if s.actuator.model == auv_shared::scenario::ActuatorModel::HeavyT200 => {
                Limits::Thrusters {
                    forward: s.actuator.forward_max_n,
                    reverse: s.actuator.reverse_max_n,
                }
            }
            Ok(s) => match s.actuator.limits().tau_max {
                Some(m) => Limits::Box(m),
                None => Limits::Unlimited,
            },
            Err(e) => Limits::Unknown(e.to_string()),
        };
        let incomplete = incomplete(&summary, rows.len());
        Ok(Self {
            dir: dir.to_path_buf(),
            label: summary.scenario.clone(),
            incomplete,
            summary,
            rows,
            status,
            limits,
        })
    }

    /// The time span of the rows.
    pub fn t_range(&self) -> (f64, f64) {
        match (self.rows.first(), self.rows.last()) {
            (Some(a), Some(b)) => (a.t, b.t),
            _ => (0.0, 0.0),
        }
    }
}

/// `INCOMPLETE: 2.0 of 5.0 s` (and why, if summary.json says) for a run whose
/// `trajectory.csv` holds fewer rows than the ticks its summary counts (a file cut short,
/// a recorder that lost rows), or whose summary says it is not complete; `None` for a
/// whole run. A run that diverged is whole: its summary counts the ticks it made.
pub fn incomplete(summary: &RunSummary, rows: usize) -> Option<String> {
    let cut = (rows as u64) < summary.ticks;
    if !cut && summary.complete {
        return None;
    }
    let have = rows as f64 * auv_shared::DT;
    let mut note = format!("INCOMPLETE: {have:.1} of {:.1} s", summary.duration_s);
    if !summary.complete {
        let why = summary
            .incomplete_reason
            .as_deref()
            .unwrap_or("complete: false");
        note.push_str(&format!(" (summary.json: {why})"));
    }
    Some(note)
}

/// A figure's title, with the note of every incomplete run (so a figure of 2 s of a
/// 5 s run says so where one looks first).
pub fn titled(runs: &[PlotRun], title: &str) -> String {
    let notes: Vec<String> = runs
        .iter()
        .filter_map(|r| r.incomplete.as_ref().map(|n| (r, n)))
        .map(|(r, n)| match runs.len() {
            1 => n.clone(),
            _ => format!("{}: {n}", r.label),
        })
        .collect();
    match notes.is_empty() {
        true => title.to_string(),
        false => format!("{title}  --  {}", notes.join("; ")),
    }
}

/// Labels by scenario; where two runs share one, the directory's name is added.
pub fn relabel(runs: &mut [PlotRun]) {
    let names: Vec<String> = runs.iter().map(|r| r.summary.scenario.clone()).collect();
    for r in runs.iter_mut() {
        if names.iter().filter(|n| **n == r.summary.scenario).count() > 1 {
            let dir = r.dir.file_name().map(|n| n.to_string_lossy().into_owned());
            r.label = format!("{} ({})", r.summary.scenario, dir.unwrap_or_default());
        }
    }
}
