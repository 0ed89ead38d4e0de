//! The recorder as a 1 kHz process. In realtime it wakes at its phase in every tick and
//! drains every topic; in lockstep it wakes on the state event and reports its progress,
//! which the plant waits for when the recorder falls behind. Rows go to a writer thread:
//! file I/O never blocks the tick loop.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::time::Duration;

use anyhow::{Context, Result};
use auv_shared::alloc_count;
use auv_shared::input_faults::InputFaults;
use auv_shared::messages::{
    input_status, phase, Command, DisturbanceWrench, Heartbeat, PlantState, Progress, ServiceKind,
    Telemetry,
};
use auv_shared::metrics::MetricsAccumulator;
use auv_shared::reference::AnyReference;
use auv_shared::rundir::RunDir;
use auv_shared::runtime::bus::{publish, Sub};
use auv_shared::runtime::clock::{now_ns, ClockMode, TICK_NS};
use auv_shared::runtime::core::ServiceCore;
use auv_shared::runtime::names;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::wait::wait_any;
use auv_shared::scenario::Scenario;
use auv_shared::spool::Spool;
use auv_shared::summary::{RunSummary, ServiceStats, TopicStats};
use std::sync::{Arc, Mutex};

use crate::mcap_out::McapRecording;
use auv_shared::trajectory::{TrajectoryRow, TrajectoryWriter};
use auv_shared::{AXES, DT};

use crate::assemble::{Assembler, StatusRow};

/// Progress is reported every this many ticks in lockstep.
const PROGRESS_EVERY: u64 = 64;
const WARMUP_TICKS: u64 = 3;

/// Counts gaps in the tick sequence of one topic.
struct Sequence {
    next: Option<u64>,
    gaps: u64,
    received: u64,
}

impl Sequence {
    fn new() -> Self {
        Self {
            next: None,
            gaps: 0,
            received: 0,
        }
    }
    fn see(&mut self, tick: u64) {
        if let Some(n) = self.next {
            self.gaps += tick.saturating_sub(n);
        }
        self.next = Some(tick.saturating_add(1));
        self.received += 1;
    }
}

fn drain_seq<T: std::fmt::Debug + auv_shared::runtime::bus::ZeroCopySend>(
    sub: &Sub<T>,
    seq: &mut Sequence,
    tick: impl Fn(&T) -> u64,
) {
    while let Ok(Some(s)) = sub.receive() {
        seq.see(tick(s.payload()));
    }
}

/// Rows are handed to the writer at least this often, so a recorder killed with SIGKILL
/// loses at most about this much of the recording (the writer writes each batch to the
/// kernel at once).
const FLUSH_EVERY_NS: u64 = 50_000_000;

pub fn run(scenario: &Scenario, out_dir: &RunDir, stop: &StopFlag) -> Result<()> {
    let rt = &scenario.runtime;
    let csv = out_dir.create("trajectory.csv")?;
    let status_csv = out_dir.create("status.csv")?;
    let mut traj = TrajectoryWriter::new(BufWriter::with_capacity(1 << 20, csv))?;
    let mut status_out = BufWriter::with_capacity(1 << 18, status_csv);
    writeln!(status_out, "{}", StatusRow::HEADER)?;
    // recording.mcap is written by the writer thread too; shared with this thread only to
    // be finished after the spool (the tick loop never touches it).
    let mcap = Arc::new(Mutex::new(Some(McapRecording::create_with_status(
        out_dir.create("recording.mcap")?,
    )?)));
    let mcap_w = Arc::clone(&mcap);
    // 32 batches of 1024 rows: in realtime a flush every 50 ms sends about 50 rows, so the
    // writer may fall 1.6 s behind before a batch has to be allocated.
    let mut spool = Spool::start(
        "recorder-writer",
        1024,
        32,
        move |rows: &[(TrajectoryRow, StatusRow)]| {
            let mut fmt = ryu::Buffer::new();
            for (r, s) in rows {
                traj.write(r)?;
                writeln!(
                    status_out,
                    "{},{},{},{},{},{}",
                    s.tick,
                    fmt.format(r.t),
                    s.input_status,
                    s.failsafe() as u8,
                    (s.input_status & input_status::STALE_COMMAND != 0) as u8,
                    if s.command_tick == u64::MAX {
                        -1
                    } else {
                        s.command_tick as i64
                    }
                )?;
            }
            traj.flush()?;
            status_out.flush()?;
            let mut m = mcap_w.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(m) = m.as_mut() {
                for (r, s) in rows {
                    m.write_status(r, s).map_err(std::io::Error::other)?;
                    m.write(r).map_err(std::io::Error::other)?;
                }
            }
            Ok(())
        },
    )?;

    let core = ServiceCore::new(rt, ServiceKind::Recorder)?;
    let (bus, heart) = (&core.bus, &core.heart);
    let state_sub = bus.subscriber::<PlantState>(names::STATE, 4096)?;
    let state_ev = bus.listener(names::STATE)?;
    let cmd_sub = bus.subscriber::<Command>(names::COMMAND, 4096)?;
    let dist_sub = bus.subscriber::<DisturbanceWrench>(names::DISTURBANCE, 4096)?;
    let tel_sub = bus.subscriber::<Telemetry>(names::TELEMETRY, 4096)?;
    let hb_sub = bus.subscriber::<Heartbeat>(names::HEARTBEAT, 256)?;
    let progress_pub = bus.publisher::<Progress>(names::PROGRESS)?;
    let progress_ev = bus.notifier(names::PROGRESS)?;
    let reference = AnyReference::from_scenario(scenario);
    let mut assembler = Assembler::new(reference);
    let m = &scenario.metrics;
    let mut metrics = MetricsAccumulator::new(m.window_s, m.settle_band, DT);
    let (mut cmd_seq, mut dist_seq, mut tel_seq) =
        (Sequence::new(), Sequence::new(), Sequence::new());
    // The last heartbeat of each service, indexed by ServiceKind.
    let mut beats: [Option<Heartbeat>; 5] = [None; 5];
    let phase_ns = rt.phase_us.recorder as u64 * 1000;

    let start = core.await_start(stop)?;
    let mut stats = core.stats;
    let end_ns = start.epoch_ns + (start.ticks + 500) * TICK_NS;
    let mut k = 0u64;
    let mut rows = 0u64;
    let mut last_progress = 0u64;
    let mut last_flush_ns = now_ns();
    let mut inputs = InputFaults::default();
    while !assembler.finished && !stop.is_set() {
        if stats.ticks == WARMUP_TICKS {
            alloc_count::start_counting();
        }
        match start.mode {
            ClockMode::Realtime => {
                let Some(late) = stats.sleep_to_tick(start.epoch_ns + k * TICK_NS + phase_ns)
                else {
                    continue;
                };
                if late > TICK_NS {
                    stats.deadline_misses += 1;
                }
                k += 1;
                if now_ns() > end_ns {
                    break;
                }
            }
            ClockMode::Lockstep => {
                wait_any(&[&state_ev], now_ns() + 100_000_000);
            }
        }
        while let Ok(Some(s)) = state_sub.receive() {
            if let Some((row, status)) = assembler.push(s.payload()) {
                let e = row.eta - row.eta_ref;
                metrics.push(row.t, &e, &row.nu, &row.tau);
                inputs.push(status.tick, status.input_status, DT);
                spool.push((row, status));
                rows += 1;
            }
        }
        drain_seq(&cmd_sub, &mut cmd_seq, |c| c.tick);
        drain_seq(&dist_sub, &mut dist_seq, |d| d.tick);
        drain_seq(&tel_sub, &mut tel_seq, |t| t.tick);
        while let Ok(Some(s)) = hb_sub.receive() {
            let hb = *s.payload();
            if let Some(slot) = beats.get_mut(hb.service as usize) {
                *slot = Some(hb);
            }
        }
        if start.mode == ClockMode::Lockstep && rows >= last_progress + PROGRESS_EVERY {
            last_progress = rows;
            publish(
                &progress_pub,
                Progress {
                    tick: rows.saturating_sub(1),
                },
            );
            let _ = progress_ev.notify();
        }
        let now = now_ns();
        if now.saturating_sub(last_flush_ns) >= FLUSH_EVERY_NS {
            spool.flush();
            last_flush_ns = now;
        }
        stats.ticks += 1;
        stats.tick = rows;
        stats.gaps = assembler.gaps + cmd_seq.gaps + dist_seq.gaps + tel_seq.gaps;
        heart.tick(&stats);
    }
    alloc_count::stop_counting();
    let wall_s = now_ns().saturating_sub(start.epoch_ns) as f64 * 1e-9;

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
        while let Ok(Some(s)) = hb_sub.receive() {
            let hb = *s.payload();
            if let Some(slot) = beats.get_mut(hb.service as usize) {
                *slot = Some(hb);
            }
        }
        if wanted
            .iter()
            .all(|w| beats[*w as usize].is_some_and(|b| b.phase == phase::FINAL))
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    drain_seq(&cmd_sub, &mut cmd_seq, |c| c.tick);
    drain_seq(&dist_sub, &mut dist_seq, |d| d.tick);
    drain_seq(&tel_sub, &mut tel_seq, |t| t.tick);
    stats.gaps = assembler.gaps + cmd_seq.gaps + dist_seq.gaps + tel_seq.gaps;
    beats[ServiceKind::Recorder as usize] = Some(stats.heartbeat(
        ServiceKind::Recorder as u32,
        phase::FINAL,
        alloc_count::counted(),
    ));
    heart.send(&stats, phase::FINAL);
    publish(&progress_pub, Progress { tick: u64::MAX });
    let _ = progress_ev.notify();

    let written = spool.finish().context("cannot write the recording")?;
    let finished = mcap.lock().unwrap_or_else(|p| p.into_inner()).take();
    if let Some(m) = finished {
        m.finish().context("cannot write recording.mcap")?;
    }
    let mut services = BTreeMap::new();
    for hb in beats.iter().flatten() {
        let Some(kind) = ServiceKind::from_u32(hb.service) else {
            continue;
        };
        services.insert(kind.name().to_string(), ServiceStats::from_heartbeat(hb));
    }
    let summary = RunSummary {
        scenario: scenario.name.clone(),
        controller: scenario.controller.kind.as_str().to_string(),
        evaluation: scenario.evaluation.as_str().to_string(),
        ticks: written,
        duration_s: written as f64 * DT,
        diverged_at_s: assembler.diverged_at_s,
        axes: AXES,
        metrics: metrics.finish(),
        wall_s,
        ticks_per_s: written as f64 / wall_s.max(1e-9),
        services: Some(services),
        recording: Some(
            [
                ("state", assembler.received, assembler.gaps),
                ("command", cmd_seq.received, cmd_seq.gaps),
                ("disturbance", dist_seq.received, dist_seq.gaps),
                ("telemetry", tel_seq.received, tel_seq.gaps),
            ]
            .into_iter()
            .map(|(n, received, gaps)| (n.to_string(), TopicStats { received, gaps }))
            .collect(),
        ),
        inputs: Some(inputs.finish()),
        complete: true,
        incomplete_reason: None,
    };
    out_dir.write_atomic("summary.json", summary.to_json().as_bytes())?;
    if assembler.gaps > 0 {
        tracing::warn!(
            "recorder: {} plant states missing from the recording",
            assembler.gaps
        );
    }
    Ok(())
}
