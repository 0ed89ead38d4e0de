//! When the recorder died, the run still gets a `summary.json`: rebuilt from the rows the
//! recorder had written (`trajectory.csv`, `status.csv`; it flushes every 50 ms) and the
//! services' last heartbeats, and marked incomplete.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;

use auv_shared::input_faults::InputFaults;
use auv_shared::messages::{Heartbeat, ServiceKind};
use auv_shared::metrics::MetricsAccumulator;
use auv_shared::scenario::Scenario;
use auv_shared::summary::{RunSummary, ServiceStats};
use auv_shared::trajectory::parse_row;
use auv_shared::{AXES, DT};

/// A summary from the files in `dir`. Rows that do not parse (the last one, cut by the
/// kill) are left out; rows must follow each other tick by tick, and the first gap ends
/// what is used.
pub fn summary_from_disk(
    dir: &Path,
    s: &Scenario,
    beats: &[Heartbeat],
    wall_s: f64,
    why: String,
) -> RunSummary {
    let m = &s.metrics;
    let mut metrics = MetricsAccumulator::new(m.window_s, m.settle_band, DT)
        .with_thrusters(auv_shared::trajectory::Extras::of(s).thrust);
    let mut ticks = 0u64;
    let mut diverged_at_s = None;
    for line in lines(&dir.join("trajectory.csv")).skip(1) {
        let Some(row) = parse_row(&line) else { break };
        if (row.t / DT).round() as u64 != ticks {
            break;
        }
        if !row.eta.iter().chain(row.nu.iter()).all(|v| v.is_finite()) {
            diverged_at_s = Some(row.t);
            break;
        }
        metrics.push(row.t, &(row.eta - row.eta_ref), &row.nu, &row.tau);
        metrics.push_thrust(row.t, &row.thrust);
        ticks += 1;
    }
    let mut inputs = InputFaults::default();
    for (k, line) in lines(&dir.join("status.csv")).skip(1).enumerate() {
        let mut f = line.split(',');
        let (Some(tick), Some(_t), Some(status)) = (f.next(), f.next(), f.next()) else {
            break;
        };
        match (tick.parse::<u64>(), status.parse::<u32>()) {
            (Ok(tick), Ok(status)) if tick == k as u64 && (tick < ticks) => {
                inputs.push(tick, status, DT)
            }
            _ => break,
        }
    }
    let services: BTreeMap<String, ServiceStats> = beats
        .iter()
        .filter_map(|hb| {
            ServiceKind::from_u32(hb.service)
                .map(|k| (k.name().to_string(), ServiceStats::from_heartbeat(hb)))
        })
        .collect();
    RunSummary {
        scenario: s.name.clone(),
        controller: s.controller.kind.as_str().to_string(),
        evaluation: s.evaluation.as_str().to_string(),
        ticks,
        duration_s: ticks as f64 * DT,
        diverged_at_s,
        axes: AXES,
        metrics: metrics.finish(),
        wall_s,
        ticks_per_s: ticks as f64 / wall_s.max(1e-9),
        services: Some(services),
        recording: None,
        inputs: Some(inputs.finish()),
        complete: false,
        incomplete_reason: Some(why),
        faults: None,
        planned_ticks: None,
        lost: Vec::new(),
        repeated: 0,
        exit_status: None,
        exit_reason: None,
        preflight: None,
    }
}

/// The complete lines of a file, streamed (a recording can be hours long), none if it
/// cannot be read: a last line without its newline was cut by the kill and is left out.
fn lines(path: &Path) -> impl Iterator<Item = String> {
    let mut reader = std::fs::File::open(path).ok().map(BufReader::new);
    let mut buf = Vec::new();
    std::iter::from_fn(move || {
        let r = reader.as_mut()?;
        buf.clear();
        match r.read_until(b'\n', &mut buf) {
            Ok(_) if buf.last() == Some(&b'\n') => {
                buf.pop();
                Some(String::from_utf8_lossy(&buf).into_owned())
            }
            _ => None,
        }
    })
}
