//! The end of a run: `summary.json`'s account of what happened (complete or what was
//! lost, the fault report), the exit status and the line that says why.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Result};
use auv_shared::input_faults;
use auv_shared::messages::Heartbeat;
use auv_shared::rundir::RunDir;
use auv_shared::runtime::clock::ClockMode;
use auv_shared::summary::RunSummary;

use crate::children::{Child, Exit};
use crate::plan::RunPlan;
use crate::{excuse, inject, ledger, salvage, Ending};
use crate::{
    EXIT_DEGRADED, EXIT_DIVERGED, EXIT_INTERRUPTED, EXIT_PREFLIGHT, EXIT_SERVICE_DIED,
    MAX_NO_POSITION,
};

/// What the report needs to know of how far the run got.
pub(crate) struct RunEnd {
    /// The epoch was published.
    pub(crate) started: bool,
    /// The recorder claimed the run directory.
    pub(crate) claimed: bool,
    /// The last heartbeat of each service.
    pub(crate) beats: Vec<Heartbeat>,
    /// From the epoch to the end of supervision (the shutdown excluded).
    pub(crate) wall_s: f64,
    /// What was seen of the faults.
    pub(crate) driver: inject::FaultDriver,
    /// Restarts per service.
    pub(crate) restarts: std::collections::BTreeMap<String, u32>,
}

pub(crate) fn report(
    plan: &RunPlan,
    kids: &[Child],
    ending: &Ending,
    planned_ticks: u64,
    run: &RunEnd,
) -> Result<ExitCode> {
    let out = &plan.out;
    if !run.started {
        // Nothing ran: leave the directory as it was (without the recorder's empty files,
        // if it claimed it), so the same --out works next time.
        if run.claimed {
            if let Ok(dir) = RunDir::reopen(out) {
                dir.discard();
            }
        }
        return ending_status(ending, false);
    }
    if !run.claimed {
        eprintln!(
            "auv: no recording: the recorder never claimed {}",
            out.display()
        );
        return ending_status(ending, true);
    }
    let recorder = kids.iter().find(|k| k.name == "recorder");
    let recorder_clean = recorder.is_some_and(|k| k.exit == Some(Exit::Code(0)));
    let written: Option<RunSummary> = auv_shared::summary::read_summary(out).ok();
    let mut salvaged = false;
    let mut sum = match written {
        // Written whole by the recorder (which may still have been killed in teardown).
        Some(sum) if recorder_clean || sum.complete => sum,
        _ => {
            salvaged = true;
            let why = match recorder.and_then(|k| k.exit) {
                Some(Exit::Code(0)) | None => "the recorder wrote no summary".to_string(),
                Some(e) => format!("the recorder {e}"),
            };
            salvage::summary_from_disk(out, &plan.scenario, &run.beats, run.wall_s, why)
        }
    };
    // The kernel's account of each process's CPU time (and its peak memory) is better
    // than its own.
    if let Some(services) = sum.services.as_mut() {
        for k in kids {
            if let Some(st) = services.get_mut(k.name) {
                st.cpu_s = k.total_cpu_s();
                st.max_rss_kib = (k.max_rss_kib > 0).then_some(k.max_rss_kib);
            }
        }
    }
    // Each recorder restart left a part of the MCAP cut short: make each readable.
    let parts: Vec<PathBuf> = (1..)
        .map(|n| out.join(auv_recorder::resume::before_name(n)))
        .take_while(|p| p.exists())
        .collect();
    let mut readable = true;
    for before in &parts {
        if let Err(e) = auv_recorder::recover::recover(before, before) {
            eprintln!("auv: {}: {e:#}", before.display());
            readable = false;
        }
    }
    // Then one file of them all (the parts are kept if that fails).
    let recording = out.join("recording.mcap");
    if !parts.is_empty() && readable && recording.exists() {
        let mut all = parts.clone();
        all.push(recording.clone());
        match auv_recorder::mcap_out::merge::merge(
            &all,
            &recording,
            auv_recorder::recover::MAX_MCAP,
        )
        .and_then(|m| auv_recorder::recover::bag_metadata(&recording).map(|_| m))
        {
            Ok(m) => {
                for p in &parts {
                    let _ = std::fs::remove_file(p);
                }
                println!(
                    "the recorder restarted: {} holds the {} messages of the {} recorders, merged ({} written twice taken once)",
                    recording.display(),
                    m.messages,
                    parts.len() + 1,
                    m.duplicates
                );
            }
            Err(e) => eprintln!(
                "auv: the recorder restarted and its {} parts could not be merged ({e:#}): they are {} and recording.mcap",
                parts.len() + 1,
                parts
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }
    // What the run holds, from the file itself: every tick once, or the loss named.
    let expected = sum.diverged_at_s.map_or(planned_ticks, |t| {
        ((t / auv_shared::DT).round() as u64 + 1).min(planned_ticks)
    });
    let ledger = ledger::scan(&out.join("trajectory.csv"), expected);
    account(&mut sum, &ledger, expected, ending);
    let faults = fault_report(plan, run, &ledger);
    if let Some(r) = &faults {
        sum.faults = serde_json::to_value(&r.faults).ok();
    }
    if plan.vehicle_link.is_some() {
        sum.preflight = read_preflight(out);
        match &sum.preflight {
            Some(p) if p.outcome == "skipped" => eprintln!(
                "auv: warning: the vehicle was flown without its preflight (--skip-preflight): nobody checked its parameters"
            ),
            None => eprintln!(
                "auv: warning: no preflight.json in the run directory: what the preflight found is not known"
            ),
            _ => {}
        }
    }
    // How the run ended, decided before anything is written: summary.json carries it
    // (`exit_status`, `exit_reason`), so what reads the run later (`auv compare`) says
    // what the run's exit said. Its lines go out after the tables.
    let no_command = sum
        .inputs
        .as_ref()
        .and_then(|i| i.get("no_command"))
        .map_or(0, |e| e.ticks);
    let (code, said) = match ending {
        Ending::Completed => {
            completed_status(plan, run, kids, &sum, &ledger, expected, no_command, out)
        }
        other => (
            ending_code(other, true),
            ending_reason(other).into_iter().collect(),
        ),
    };
    if let Ok(c) = &code {
        sum.exit_status = Some(*c);
        sum.exit_reason = said.first().cloned();
    }
    // Written where possible; a full disk still gets the report on the terminal, and
    // the run exits 3 (what is on disk is not the run's whole account).
    let mut unwritten = false;
    match RunDir::reopen(out) {
        Ok(dir) => {
            // faults.json first: a run whose fault report could not be written exits 3,
            // and the summary written after it says so.
            if let Some(r) = &faults {
                let json = serde_json::to_string_pretty(r).expect("a report serialises");
                if let Err(e) = dir.write_atomic("faults.json", json.as_bytes()) {
                    eprintln!("auv: {e}");
                    unwritten = true;
                    if matches!(ending, Ending::Completed) {
                        sum.exit_status = Some(EXIT_SERVICE_DIED);
                        sum.exit_reason = Some(format!("faults.json not written: {e}"));
                    }
                }
            }
            if let Err(e) = dir.write_atomic("summary.json", sum.to_json().as_bytes()) {
                eprintln!("auv: {e}; the summary below is the only account of the run");
                unwritten = true;
            }
        }
        Err(e) => {
            eprintln!("auv: summary.json not updated: {e}");
            unwritten = true;
        }
    }
    print!("{}", sum.table());
    if let Some(r) = &faults {
        print!("{}", crate::faults::table::table(r));
    }
    let cpu: f64 = kids.iter().map(|k| k.total_cpu_s()).sum();
    if sum.wall_s > 0.0 {
        println!(
            "stack CPU: {:.3} s over {:.3} s wall = {:.1}% of one core",
            cpu,
            sum.wall_s,
            100.0 * cpu / sum.wall_s
        );
    }
    if let Some(line) = real_time_line(&sum) {
        println!("{line}");
    }
    match &sum.incomplete_reason {
        None => println!("wrote {}", out.display()),
        Some(why) => println!(
            "wrote {} INCOMPLETE ({why}){}",
            out.display(),
            if salvaged {
                "; summary.json rebuilt from the rows on disk"
            } else {
                ""
            }
        ),
    }
    input_warnings(&sum);
    if let Some(note) = auv_shared::summary::attitude_note(&sum, &plan.scenario) {
        eprintln!("{note}");
    }
    for line in &said {
        eprintln!("auv: {line}");
    }
    if unwritten && matches!(ending, Ending::Completed) {
        return Ok(ExitCode::from(EXIT_SERVICE_DIED));
    }
    code.map(ExitCode::from)
}

/// The exit status of a run that ran to its end, and why it is not 0 (the lines to say,
/// first the one that decided it).
#[allow(clippy::too_many_arguments)]
pub(crate) fn completed_status(
    plan: &RunPlan,
    run: &RunEnd,
    kids: &[Child],
    sum: &RunSummary,
    ledger: &ledger::Ledger,
    expected: u64,
    no_command: u64,
    out: &Path,
) -> (Result<u8>, Vec<String>) {
    let unclean: Vec<&Child> = kids
        .iter()
        .filter(|k| k.name != "bridge" && k.exit != Some(Exit::Code(0)))
        .collect();
    if !unclean.is_empty() {
        let said = unclean
            .iter()
            .map(|k| {
                let how = k
                    .exit
                    .map(|e| e.to_string())
                    .unwrap_or_else(|| "did not exit".into());
                format!(
                    "the {} service (pid {}) {how} at the end of the run",
                    k.name, k.pid
                )
            })
            .collect();
        return (Ok(EXIT_SERVICE_DIED), said);
    }
    if let Some(t) = sum.diverged_at_s {
        let said = vec![format!(
            "scenario {} diverged at t = {t:.3} s",
            sum.scenario
        )];
        return (Ok(EXIT_DIVERGED), said);
    }
    if !ledger.whole() {
        let said = vec![format!(
            "the recording is not whole: {} of {expected} ticks missing from trajectory.csv ({}){}",
            ledger.lost_ticks(),
            ledger.describe(expected),
            if ledger.repeated > 0 {
                format!(", {} rows repeated", ledger.repeated)
            } else {
                String::new()
            }
        )];
        return (Ok(EXIT_SERVICE_DIED), said);
    }
    let unplanned = run.driver.unplanned();
    if !unplanned.is_empty() {
        let said = unplanned
            .iter()
            .map(|o| {
                format!(
                    "the {} service (pid {}) {} at t = {:.3} s, which no fault injected",
                    o.service,
                    o.pid.unwrap_or(0),
                    o.exit.as_deref().unwrap_or("died"),
                    o.at_s
                )
            })
            .collect();
        return (Ok(EXIT_SERVICE_DIED), said);
    }
    let spans = run.driver.planned_spans();
    let excused = if spans.is_empty() {
        0
    } else {
        excuse::excused(&excuse::status_column(out), &spans)
    };
    if plan.vehicle_link.is_some() {
        if let Some(said) = vehicle_degraded(sum) {
            return (Ok(EXIT_DEGRADED), vec![said]);
        }
    }
    let fraction = no_command.saturating_sub(excused) as f64 / sum.ticks.max(1) as f64;
    if fraction > plan.max_no_command {
        let said = vec![format!(
            "the plant had no admitted command on {:.2}% of the ticks (limit {:.2}%, --max-no-command): the run does not count as a success",
            100.0 * fraction,
            100.0 * plan.max_no_command
        )];
        return (Ok(EXIT_DEGRADED), said);
    }
    (Ok(0), Vec::new())
}

/// A vehicle run that did not fly what it was asked to: a significant share of its ticks
/// without a position estimate, or its attitude lost. Never a success.
pub(crate) fn vehicle_degraded(sum: &RunSummary) -> Option<String> {
    let no_position = sum
        .inputs
        .as_ref()
        .and_then(|i| i.get("vehicle_no_position"))
        .map_or(0, |e| e.ticks);
    let share = no_position as f64 / sum.ticks.max(1) as f64;
    if share > MAX_NO_POSITION {
        return Some(format!(
            "the vehicle flew {:.1}% of the ticks without a position estimate (x and y not controlled; limit {:.0}%): the run does not count as a success",
            100.0 * share,
            100.0 * MAX_NO_POSITION
        ));
    }
    let stale = sum
        .inputs
        .as_ref()
        .and_then(|i| i.get("vehicle_stale"))
        .map_or(0.0, |e| e.longest_s);
    // Stale from STALE_NS after the last state on; lost (blind) from STATE_LOST_NS.
    let lost_s = (auv_vehicle::service::authority::STATE_LOST_NS - auv_vehicle::estimate::STALE_NS)
        as f64
        / 1e9;
    if stale >= lost_s {
        return Some(format!(
            "the vehicle's state was stale for {stale:.1} s at once (lost: disarmed, and not armed or commanded again in this run): the run does not count as a success"
        ));
    }
    if let Some(e) = sum
        .inputs
        .as_ref()
        .and_then(|i| i.get("vehicle_overridden"))
        .filter(|e| e.ticks > 0)
    {
        return Some(format!(
            "someone else flew the vehicle: ArduSub's motor outputs were not what we commanded on {:.1} s of the run in {} episode(s), from t = {:.1} s (a second ground station or joystick on system 255?): the run does not count as a success",
            e.ticks as f64 * 1e-3,
            e.episodes,
            e.first_s.unwrap_or(0.0)
        ));
    }
    auv_shared::summary::lost_attitude(sum).map(|(axis, worst)| {
        format!(
            "the vehicle lost its attitude (error {worst:.2} rad in {axis}): the run does not count as a success"
        )
    })
}

/// The summary says exactly what the run did: `complete` only when the run ran to its
/// end and every tick is in `trajectory.csv` once; else why not, the loss by tick range.
pub(crate) fn account(
    sum: &mut RunSummary,
    ledger: &ledger::Ledger,
    expected: u64,
    ending: &Ending,
) {
    sum.planned_ticks = Some(expected);
    sum.lost = ledger.lost.clone();
    sum.repeated = ledger.repeated;
    let mut why: Vec<String> = Vec::new();
    if let Some(cut) = cut_short(ending, expected) {
        why.push(cut);
    }
    if !sum.complete {
        if let Some(w) = sum.incomplete_reason.take() {
            // The files' own account (below) replaces the recorder's count.
            if !w.starts_with(auv_shared::summary::OWN_ACCOUNT) {
                why.push(w);
            }
        }
    }
    if !ledger.lost.is_empty() {
        why.push(format!(
            "{} of {expected} ticks missing from trajectory.csv: {}",
            ledger.lost_ticks(),
            ledger.describe(expected)
        ));
    }
    if ledger.repeated > 0 {
        why.push(format!(
            "{} rows of trajectory.csv repeated",
            ledger.repeated
        ));
    }
    sum.complete = why.is_empty();
    sum.incomplete_reason = (!why.is_empty()).then(|| why.join("; "));
}

/// How the run was cut short, if it was.
pub(crate) fn cut_short(ending: &Ending, expected: u64) -> Option<String> {
    match ending {
        Ending::Completed => None,
        Ending::Died {
            name, exit, t_s, ..
        } if *t_s * 1e3 >= expected as f64 => Some(format!(
            "the {name} service {exit} at the end of the run (t = {t_s:.3} s)"
        )),
        Ending::Died {
            name, exit, t_s, ..
        } => Some(format!(
            "the run was stopped at t = {t_s:.3} s: the {name} service {exit} and was not restarted"
        )),
        Ending::Hung { name, t_s, .. } => Some(format!(
            "the run was stopped at t = {t_s:.3} s: the {name} service stopped ticking"
        )),
        Ending::Interrupted => Some("the run was interrupted (SIGINT or SIGTERM)".into()),
        Ending::Timeout => Some("the run did not finish in time".into()),
        Ending::Overrun { plant_t_s } => Some(format!(
            "the run's planned time was over with the plant at t = {plant_t_s:.3} s"
        )),
        Ending::BridgeFailed(why) => Some(why.clone()),
    }
}

/// `faults.json` of a run with faults (scheduled, or deaths nobody injected).
pub(crate) fn fault_report(
    plan: &RunPlan,
    run: &RunEnd,
    ledger: &ledger::Ledger,
) -> Option<crate::faults::FaultReport> {
    let observed = run.driver.observed();
    if observed.is_empty() && plan.scenario.faults.is_empty() {
        return None;
    }
    if run.driver.unfired() > 0 {
        eprintln!(
            "auv: note: {} fault(s) of the schedule never fired (the run ended first)",
            run.driver.unfired()
        );
    }
    let mut clean = plan.scenario.clone();
    clean.faults.clear();
    let faults = match crate::faults::report::analyse(&clean, &plan.out, &observed) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("auv: the fault report could not read the recording: {e:#}");
            Vec::new()
        }
    };
    Some(crate::faults::FaultReport {
        scenario: plan.scenario.name.clone(),
        clock: match plan.clock {
            ClockMode::Realtime => "realtime".into(),
            ClockMode::Lockstep => "lockstep".into(),
        },
        faults,
        restarts: run.restarts.clone(),
        lost: ledger.lost.clone(),
        lost_ticks: ledger.lost_ticks(),
    })
}

/// Why a run that did not complete ended, for `summary.json`'s `exit_reason` (what
/// [`ending_code`] says on the terminal).
pub(crate) fn ending_reason(ending: &Ending) -> Option<String> {
    match ending {
        Ending::Completed | Ending::Timeout | Ending::BridgeFailed(_) => None,
        Ending::Died {
            name,
            pid,
            exit,
            t_s,
        } => Some(format!(
            "the {name} service (pid {pid}) {exit} at t = {t_s:.3} s; the rest of the stack was stopped"
        )),
        Ending::Hung { name, pid, t_s } => Some(format!(
            "the {name} service (pid {pid}) stopped ticking (no heartbeat for 2 s) at t = {t_s:.3} s; it was killed and the rest of the stack stopped"
        )),
        Ending::Interrupted => Some("interrupted; the stack was stopped".into()),
        Ending::Overrun { plant_t_s } => Some(format!(
            "the run's planned time is over, but the plant got only to t = {plant_t_s:.3} s; the stack was stopped"
        )),
    }
}

/// [`ending_code`] as the process's exit status.
/// The vehicle service's `preflight.json`: its outcome and counts, for the summary.
fn read_preflight(out: &Path) -> Option<auv_shared::summary::Preflight> {
    let bytes = auv_shared::fs_bounded::read_bounded(&out.join("preflight.json"), 1 << 20).ok()?;
    serde_json::from_slice(&bytes).ok()
}

pub(crate) fn ending_status(ending: &Ending, started: bool) -> Result<ExitCode> {
    ending_code(ending, started).map(ExitCode::from)
}

/// The exit status of a run that did not complete (`started`: after the epoch).
pub(crate) fn ending_code(ending: &Ending, started: bool) -> Result<u8> {
    let what = if started {
        ""
    } else {
        "; the run was not started"
    };
    match ending {
        Ending::Completed => Ok(0),
        Ending::Died {
            name,
            pid,
            exit,
            t_s,
        } => {
            eprintln!("auv: the {name} service (pid {pid}) {exit} at t = {t_s:.3} s; the rest of the stack was stopped{what}");
            // Status 1 before the start: the service refused to start (its line above
            // says why: a bad option, no vehicle at the link), not a crash.
            if !started && matches!(exit, Exit::Code(1)) {
                return Ok(1);
            }
            // The vehicle service's preflight failed (its table above, preflight.json in
            // the run directory): nothing was armed.
            if !started && matches!(exit, Exit::Code(6)) {
                eprintln!("auv: the {name} service was not granted its real time (--rt strict; its line above says what it lacked): nothing was armed (grant CAP_SYS_NICE and CAP_IPC_LOCK, or --rt warn)");
                return Ok(EXIT_PREFLIGHT);
            }
            if !started && *name == "plant" && matches!(exit, Exit::Code(5)) {
                eprintln!("auv: the preflight failed: nothing was armed (the table above, and preflight.json in the run directory, say what to change; --skip-preflight flies anyway)");
                return Ok(EXIT_PREFLIGHT);
            }
            Ok(EXIT_SERVICE_DIED)
        }
        Ending::Hung { name, pid, t_s } => {
            eprintln!("auv: the {name} service (pid {pid}) stopped ticking (no heartbeat for 2 s) at t = {t_s:.3} s; it was killed and the rest of the stack stopped{what}");
            Ok(EXIT_SERVICE_DIED)
        }
        Ending::Interrupted => {
            eprintln!("auv: interrupted; the stack was stopped{what}");
            Ok(EXIT_INTERRUPTED)
        }
        Ending::Overrun { plant_t_s } => {
            eprintln!("auv: the run's planned time is over, but the plant got only to t = {plant_t_s:.3} s; the stack was stopped");
            Ok(EXIT_SERVICE_DIED)
        }
        Ending::Timeout if started => {
            bail!("the run did not finish in time; the stack was stopped")
        }
        Ending::Timeout => bail!("the services were not all ready in time{what}"),
        Ending::BridgeFailed(why) => {
            bail!("{why}{what} (--no-bridge, or [bridge] required = false, runs without it)")
        }
    }
}

/// One warning line per kind of input fault the plant saw; returns the ticks without an
/// admitted command.
pub(crate) fn input_warnings(sum: &RunSummary) {
    let Some(inputs) = &sum.inputs else { return };
    for (name, e) in inputs.iter().filter(|(n, _)| n.as_str() != "no_command") {
        // A held input for a tick or two is the jitter of a realtime run; the rest is not.
        let level = if name.starts_with("stale") {
            "note"
        } else {
            "warning"
        };
        eprintln!(
            "auv: {level}: {} on {} of {} ticks ({:.2}%), in {} episode{} from t = {:.3} s to {:.3} s (longest {:.3} s)",
            input_faults::describe(name),
            e.ticks,
            sum.ticks,
            100.0 * e.ticks as f64 / sum.ticks.max(1) as f64,
            e.episodes,
            if e.episodes == 1 { "" } else { "s" },
            e.first_s.unwrap_or(0.0),
            e.last_s.unwrap_or(0.0),
            e.longest_s
        );
    }
}

/// One line of the real time each 1 kHz service ran with (from its last heartbeat).
pub fn real_time_line(sum: &RunSummary) -> Option<String> {
    let services = sum.services.as_ref()?;
    let mut by: std::collections::BTreeMap<&str, Vec<&str>> = Default::default();
    for (name, st) in services {
        if name == "bridge" {
            continue;
        }
        if let Some(rt) = st.real_time.as_deref() {
            by.entry(rt).or_default().push(name);
        }
    }
    if by.is_empty() {
        return None;
    }
    let part = |k: &str, what: &str| by.get(k).map(|v| format!("{what} {}", v.join(", ")));
    let parts: Vec<String> = [
        part("granted", "SCHED_FIFO and mlockall granted to"),
        part(
            "degraded",
            "not all granted to (each one's warning says what)",
        ),
        part("not asked", "not asked by"),
    ]
    .into_iter()
    .flatten()
    .collect();
    Some(format!("real time: {}", parts.join("; ")))
}
