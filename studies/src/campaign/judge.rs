//! The expectations of a case (the module doc's table) and the verdict on what its run
//! wrote.

use auv_shared::faults::FaultAction;
use auv_shared::runtime::clock::ClockMode;

use auv_supervisor::faults::table::{label, opt, peak_pos_att};
use auv_supervisor::faults::{FaultEntry, FaultReport};

use super::cases::{Case, Exit};

/// The expectations of a case (the module doc's table).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Expect {
    pub detected: bool,
    pub restarted: bool,
    /// `failsafe_after_ms` within `T + 2` ticks (and `zeroed_after_ms`, if any).
    pub failsafe: bool,
    pub refused: bool,
    pub plant_refusal: bool,
    /// `recovered_after_s` set.
    pub recovered: bool,
    /// `recovered_after_s == 0`.
    pub untouched: bool,
    /// `recovered_after_s == 0` and no peak error.
    pub no_trace: bool,
}

pub fn expect(case: &Case, clock: ClockMode) -> Expect {
    use FaultAction::*;
    let realtime = clock == ClockMode::Realtime;
    let action = case.action();
    let long_stop = action == Some(Stop) && case.name.ends_with("-3s");
    let short_stop = action == Some(Stop) && !long_stop;
    let vehicle = matches!(
        case.service.as_str(),
        "plant" | "controller" | "disturbance"
    );
    let controller = case.service == "controller";
    let mut e = Expect {
        // In lockstep no heartbeat times out: a long stop is waited out (and leaves no trace).
        detected: action == Some(Kill) || (long_stop && realtime),
        restarted: action == Some(Kill) || (long_stop && realtime),
        recovered: vehicle,
        untouched: !vehicle,
        no_trace: !realtime && matches!(action, Some(Kill | Stop)),
        ..Default::default()
    };
    if short_stop && realtime && matches!(case.service.as_str(), "controller" | "disturbance") {
        e.detected = true;
    }
    if controller {
        match action {
            Some(Kill | Stop) if realtime => e.failsafe = true,
            Some(Silent) => {
                e.detected = true;
                e.failsafe = true;
            }
            Some(Nan) => {
                e.detected = true;
                e.plant_refusal = true;
                e.refused = true;
                e.failsafe = true;
            }
            Some(Late) if realtime => e.detected = true,
            _ => {}
        }
    }
    e
}

/// Judge one case: its planned entry, the others, and why it failed (empty: it passed).
/// `report` is the run's `faults.json`, or why there is none.
pub fn judge(
    case: &Case,
    clock: ClockMode,
    command_timeout_ms: f64,
    exit: &Exit,
    report: Result<&FaultReport, String>,
) -> (Option<FaultEntry>, Vec<FaultEntry>, Vec<String>) {
    let mut why = Vec::new();
    if exit.code != Some(0) {
        why.push(format!("exit {}", exit.text));
    }
    let report = match report {
        Ok(r) => r,
        Err(e) => {
            why.push(format!("no faults.json: {e}"));
            return (None, Vec::new(), why);
        }
    };
    let (mine, others): (Vec<&FaultEntry>, Vec<&FaultEntry>) = report
        .faults
        .iter()
        .partition(|f| f.planned && f.service == case.service && f.action == case.action);
    let others: Vec<FaultEntry> = others.into_iter().cloned().collect();
    for o in &others {
        if !o.planned {
            why.push(format!("an unplanned fault: {}", label(o)));
        }
    }
    let Some(e) = mine.first().map(|e| (*e).clone()) else {
        why.push("the planned fault is not in faults.json".into());
        return (None, others, why);
    };
    if e.rows_lost > 0 {
        why.push(format!("{} rows lost", e.rows_lost));
    }
    let x = expect(case, clock);
    let bound = command_timeout_ms + 2.0;
    if x.detected && e.detected_by.is_none() {
        why.push("not detected".into());
    }
    if x.plant_refusal
        && e.detected_by
            .as_deref()
            .is_some_and(|b| b != "plant refusal")
    {
        why.push(format!(
            "detected by {}, not by a plant refusal",
            e.detected_by.as_deref().unwrap_or("-")
        ));
    }
    if x.restarted && e.restarted_after_ms.is_none() {
        why.push("not restarted".into());
    }
    if x.failsafe {
        match e.failsafe_after_ms {
            None => why.push("no failsafe at the plant".into()),
            Some(ms) if ms > bound => why.push(format!("failsafe after {ms} ms > {bound} ms")),
            Some(_) => {}
        }
        if let Some(ms) = e.zeroed_after_ms.filter(|ms| *ms > bound) {
            why.push(format!("tau zeroed after {ms} ms > {bound} ms"));
        }
    }
    if x.refused && e.refused == 0 {
        why.push("no command refused".into());
    }
    if x.recovered && e.recovered_after_s.is_none() {
        why.push("not recovered within the run".into());
    }
    if (x.untouched || x.no_trace) && e.recovered_after_s.is_some_and(|r| r > 0.0) {
        why.push(format!(
            "the pose left the fault-free band for {} s",
            opt(e.recovered_after_s, 3)
        ));
    }
    if (x.untouched || x.no_trace) && e.recovered_after_s.is_none() {
        why.push("the pose left the fault-free band for good".into());
    }
    if x.no_trace && e.peak_error.iter().any(|p| *p != 0.0) {
        let (pos, att) = peak_pos_att(&e);
        why.push(format!(
            "a trace in lockstep: peak error {pos:.3e} m, {att:.3e} rad"
        ));
    }
    (Some(e), others, why)
}
