//! The fault report: each observed fault with what the recording says of it.
//! (Stub: filled in by the report work.)

use std::path::Path;

use anyhow::Result;
use auv_shared::scenario::Scenario;

use super::{FaultEntry, Observed};

/// One entry per observed fault, from the run directory `dir` (`trajectory.csv`,
/// `status.csv`) and a fault-free in-process run of `scenario`.
pub fn analyse(_scenario: &Scenario, _dir: &Path, observed: &[Observed]) -> Result<Vec<FaultEntry>> {
    Ok(observed
        .iter()
        .map(|o| FaultEntry {
            service: o.service.clone(),
            action: o.action.clone(),
            at_s: o.at_s,
            duration_s: o.duration_s,
            planned: o.planned,
            detected_after_ms: o.detected_after_ms,
            detected_by: o.detected_by.clone(),
            restarted_after_ms: o.restarted_after_ms,
            pid: o.pid,
            new_pid: o.new_pid,
            exit: o.exit.clone(),
            ..Default::default()
        })
        .collect())
}

/// One line per fault, for the end of `auv run`.
pub fn table(r: &super::FaultReport) -> String {
    let mut out = String::from("faults:\n");
    for f in &r.faults {
        out += &format!(
            "  {}:{} at {:.3} s planned={} detected_by={:?} after {:?} ms, restarted after {:?} ms\n",
            f.service, f.action, f.at_s, f.planned, f.detected_by, f.detected_after_ms, f.restarted_after_ms
        );
    }
    out
}
