//! The fault report of a run (issue 8): what the supervisor saw of each fault
//! ([`Observed`]), and the entry of `faults.json` built from it and the recording
//! ([`FaultEntry`], by [`report::analyse`]). `auv faults` runs the standard campaign
//! (`auv_studies::campaign`).

pub mod report;
pub mod table;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// What the supervisor saw of one fault: an injected one (`planned`), or a death nobody
/// injected (`action = "died"`, `planned = false`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Observed {
    pub service: String,
    /// kill, term, stop, hang, silent, late, nan, stuck, reset; `died` for an unplanned death.
    pub action: String,
    /// Run time (s from the epoch) of the injection, or of the death.
    pub at_s: f64,
    pub duration_s: Option<f64>,
    pub planned: bool,
    /// From `at_s` to the supervisor seeing the process gone (exit, or heartbeat timeout).
    pub detected_after_ms: Option<f64>,
    /// `supervisor` (the exit), `heartbeat timeout`; None when the supervisor saw nothing
    /// (the report then looks at the plant: `plant failsafe`, `plant refusal`).
    pub detected_by: Option<String>,
    /// From `at_s` to the first tick of the new process (in run time: tick - at tick).
    pub restarted_after_ms: Option<f64>,
    /// pid before and after.
    pub pid: Option<u32>,
    pub new_pid: Option<u32>,
    /// How the process ended, as the supervisor saw it ("was killed by signal 9 (SIGKILL)").
    pub exit: Option<String>,
}

/// One entry of `faults.json` (and of `summary.json`'s `faults`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FaultEntry {
    pub service: String,
    pub action: String,
    pub at_s: f64,
    pub duration_s: Option<f64>,
    pub planned: bool,
    pub detected_after_ms: Option<f64>,
    pub detected_by: Option<String>,
    /// First plant tick at or after the fault with tau held or zeroed because of it (held,
    /// zeroed, refused), in ms after `at_s`.
    pub failsafe_after_ms: Option<f64>,
    /// First plant tick with tau zeroed (`FAILSAFE`), in ms after `at_s`.
    pub zeroed_after_ms: Option<f64>,
    pub restarted_after_ms: Option<f64>,
    /// Until the pose is back within the settle band of the fault-free run on every axis
    /// and stays there for 1 s (s after `at_s`); 0 if it never left; None if never back.
    pub recovered_after_s: Option<f64>,
    /// Per axis (x, y, z, phi, theta, psi), the largest |eta - eta_fault_free| from `at_s`
    /// to the recovery (or the end).
    pub peak_error: [f64; 6],
    /// Ticks of `[at_s - 200 ms, end)` missing from trajectory.csv (a process killed at
    /// `at_s` takes with it the rows it had not handed on yet).
    pub rows_lost: u64,
    /// Ticks of the fault's span (to recovery or end) with a command refused at the plant.
    pub refused: u64,
    pub pid: Option<u32>,
    pub new_pid: Option<u32>,
    pub exit: Option<String>,
}

/// `faults.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    pub scenario: String,
    pub clock: String,
    pub faults: Vec<FaultEntry>,
    /// Restarts per service.
    pub restarts: BTreeMap<String, u32>,
    /// Every tick range of the run missing from `trajectory.csv` (`[from, to)`), whichever
    /// fault it belongs to: the entries' `rows_lost` count the ones near each fault.
    #[serde(default)]
    pub lost: Vec<[u64; 2]>,
    #[serde(default)]
    pub lost_ticks: u64,
}
