//! The recorder as a 1 kHz process, on the clock trigger of the tick loop: in realtime it
//! wakes at its phase in every tick and drains every topic; in lockstep it wakes on the
//! state event and reports its progress, which the plant waits for when the recorder falls
//! behind. Rows go to a writer thread: file I/O never blocks the tick loop.

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::{Context, Result};
use auv_shared::alloc_count;
use auv_shared::messages::{phase, ServiceKind};
use auv_shared::rundir::RunDir;
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::core::ServiceCore;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::tick_loop::{TickLoop, Trigger};
use auv_shared::scenario::Scenario;
use auv_shared::summary::{RunSummary, ServiceStats, TopicStats};
use auv_shared::{AXES, DT};

use auv_shared::runtime::rejoin::Join;

use crate::resume;
use crate::ticker::Recorder;
use crate::writer;

/// `join`: a recorder restarted by `auv run` goes on with the files on disk (see
/// [`crate::resume`]).
pub fn run(scenario: &Scenario, out_dir: &RunDir, stop: &StopFlag, join: Join) -> Result<()> {
    let rt = &scenario.runtime;
    // A restarted recorder stamps as its predecessor did (its clocks, read again, would
    // differ by some hundred ns).
    let mut stamp_of_0 = None;
    let on_disk = match join {
        Join::Start => None,
        Join::Rejoin => {
            let mut mcap_from = None;
            if out_dir.path().join("recording.mcap").exists() {
                let before = resume::next_before_name(out_dir.path());
                out_dir.rename("recording.mcap", &before)?;
                let (tick, stamp0) = resume::mcap_resume(&out_dir.path().join(&before));
                mcap_from = Some(tick);
                stamp_of_0 = stamp0;
            }
            // Killed before its files had a header: start them afresh.
            resume::read(out_dir, scenario, mcap_from).ok()
        }
    };
    let encoding = crate::mcap_out::Encoding::of(&scenario.recording);
    let (spool, mcap, write_failure) = writer::start(
        out_dir,
        encoding.map(|e| (e, crate::mcap_out::BagOptions::of(scenario, true, 0))),
        auv_shared::trajectory::Extras::of(scenario),
        on_disk.as_ref().map(|d| writer::Resume {
            trajectory_len: d.trajectory_len,
            status_len: d.status_len,
        }),
    )?;
    let core = ServiceCore::new(rt, ServiceKind::Recorder)?;
    let mut rec = Recorder::open(&core.bus, scenario, spool)?;
    rec.write_failure = Some(std::sync::Arc::clone(&write_failure));
    let mut backfill = Vec::new();
    if let Some(mut d) = on_disk {
        backfill = std::mem::take(&mut d.backfill);
        rec.go_on_from(d);
    }
    let start = core.await_start(stop)?;
    // Not on the tick path: before the first tick.
    mcap.begin(
        stamp_of_0.unwrap_or_else(|| crate::mcap_out::bag::unix_of_monotonic(start.epoch_ns)),
        &backfill,
    )?;
    let heart = &core.heart;
    let mut stats = core.stats;
    let trigger = Trigger::Clock {
        phase_ns: rt.phase_us.recorder as u64 * 1000,
        first_tick: 0,
        last_tick: None,
    };
    let faults = auv_shared::faults::resolve_all(&scenario.faults, scenario.duration_s)
        .map_err(anyhow::Error::msg)?;
    TickLoop::new(trigger, start, stop, &mut stats, heart)
        .with_faults(auv_shared::faults::Injector::for_service(
            &faults,
            ServiceKind::Recorder,
        ))
        .run(&mut rec);
    let wall_s = now_ns().saturating_sub(start.epoch_ns) as f64 * 1e-9;
    if stop.is_term_fault() {
        // A `term` fault under `auv run`: the rows so far to disk, and leave without
        // saying "everything is recorded" (the plant would run on unrecorded) or writing
        // a summary: the successor goes on from the files.
        let spooled = rec.spool.finish();
        let finished = mcap.finish(out_dir);
        heart.send(&stats, phase::FINAL);
        spooled.context("cannot write the recording")?;
        return finished;
    }

    // Collect the final heartbeats (the services wait for our "done" to exit). When the
    // supervisor stops the run early it has stopped the others first: their final
    // heartbeats are there at once, and a dead one's never comes.
    let until = now_ns()
        + if stop.is_set() {
            200_000_000
        } else {
            1_000_000_000
        };
    let wanted = [
        ServiceKind::Plant,
        ServiceKind::Controller,
        ServiceKind::Disturbance,
    ];
    while now_ns() < until {
        rec.take_heartbeats();
        if rec.all_final(&wanted) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    rec.take_sequences();
    stats.gaps = rec.gaps();
    let mine = stats.heartbeat(
        ServiceKind::Recorder as u32,
        phase::FINAL,
        alloc_count::counted(),
    );
    rec.keep_beat(mine);
    rec.release_beats(None);
    heart.send(&stats, phase::FINAL);
    rec.publish_done(&mut stats);

    // A write that failed loses what follows it, not what is in memory of the run: the
    // summary still says what the run did, and what is missing.
    let spooled = rec.spool.finish();
    let written = rec.rows;
    let finished = mcap.finish(out_dir);
    let failed = match (&spooled, &finished, write_failure.what()) {
        (_, _, Some(what)) => Some(format!(
            "the recorder could not write its files from tick {}: {what}",
            write_failure.from_tick().unwrap_or(0)
        )),
        (Err(e), _, None) => Some(format!("the recorder could not write its files: {e}")),
        (_, Err(e), None) => Some(format!(
            "the recorder could not finish recording.mcap: {e:#}"
        )),
        _ => None,
    };
    let mut services = BTreeMap::new();
    for hb in rec.beats.iter().flatten() {
        let Some(kind) = ServiceKind::from_u32(hb.service) else {
            continue;
        };
        services.insert(kind.name().to_string(), ServiceStats::from_heartbeat(hb));
    }
    let a = &rec.assembler;
    // A diverged run ends at its divergence: the ticks to it are all there were.
    let planned = a.diverged_at_s.map_or(start.ticks, |t| {
        ((t / DT).round() as u64 + 1).min(start.ticks)
    });
    let summary = RunSummary {
        scenario: scenario.name.clone(),
        controller: scenario.controller.kind.as_str().to_string(),
        evaluation: scenario.evaluation.as_str().to_string(),
        ticks: written,
        duration_s: written as f64 * DT,
        diverged_at_s: a.diverged_at_s,
        axes: AXES,
        metrics: rec.metrics.finish(),
        wall_s,
        ticks_per_s: written as f64 / wall_s.max(1e-9),
        services: Some(services),
        recording: Some(
            [
                ("state", a.received, a.gaps),
                ("command", rec.cmd_seq.received, rec.cmd_seq.gaps),
                ("disturbance", rec.dist_seq.received, rec.dist_seq.gaps),
                ("telemetry", rec.tel_seq.received, rec.tel_seq.gaps),
            ]
            .into_iter()
            .map(|(n, received, gaps)| (n.to_string(), TopicStats { received, gaps }))
            .collect(),
        ),
        inputs: Some(rec.inputs.finish()),
        complete: true,
        incomplete_reason: None,
        faults: None,
        planned_ticks: Some(planned),
        lost: Vec::new(),
        repeated: 0,
        exit_status: None,
        exit_reason: None,
        preflight: None,
    };
    // What this recorder can see of a loss (a supervisor reads the files themselves and
    // names every range): rows short of the run, states missing in the sequence.
    let mut summary = summary.with_own_account(planned, a.gaps);
    if let Some(why) = &failed {
        summary.complete = false;
        summary.incomplete_reason = Some(match summary.incomplete_reason.take() {
            Some(other) => format!("{why}; {other}"),
            None => why.clone(),
        });
    }
    out_dir.write_atomic("summary.json", summary.to_json().as_bytes())?;
    if let Some(why) = failed {
        anyhow::bail!("{why}");
    }
    if a.gaps > 0 {
        tracing::warn!(
            "recorder: {} plant states missing from the recording",
            a.gaps
        );
    }
    Ok(())
}
