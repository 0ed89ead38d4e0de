//! One recorder tick: take every state (rows to the writer, metrics, input episodes),
//! count the other topics' gaps, keep the last heartbeat of each service, report progress
//! (lockstep) and hand rows to the writer every [`FLUSH_EVERY_NS`].

use std::collections::VecDeque;

use anyhow::Result;
use auv_shared::input_faults::InputFaults;
use auv_shared::messages::{
    Command, DisturbanceWrench, Heartbeat, PlantState, Progress, ServiceKind, Telemetry,
};
use auv_shared::metrics::MetricsAccumulator;
use auv_shared::reference::AnyReference;
use auv_shared::runtime::bus::{Bus, Sub, ZeroCopySend};
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::names;
use auv_shared::runtime::output::Output;
use auv_shared::runtime::tick_loop::{Flow, Poll, TickContext, Ticker};
use auv_shared::runtime::wait::Woke;
use auv_shared::scenario::Scenario;
use auv_shared::DT;

use crate::assemble::Assembler;
use crate::writer::{Item, Rows};

/// Progress is reported every this many ticks in lockstep.
const PROGRESS_EVERY: u64 = 64;
/// The recorder's longest sleep in lockstep (it is never woken by a state).
pub const LOCKSTEP_POLL_NS: u64 = 1_000_000;
/// Heartbeats held for their rows at most (2048 ticks ahead: 21 a service at 10 Hz).
const BEATS_DUE: usize = 256;

/// Rows are handed to the writer at least this often, so a recorder killed with SIGKILL
/// loses at most about this much of the recording (the writer writes each batch to the
/// kernel at once).
pub const FLUSH_EVERY_NS: u64 = 50_000_000;

/// Counts gaps in the tick sequence of one topic.
pub struct Sequence {
    next: Option<u64>,
    pub gaps: u64,
    pub received: u64,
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

fn drain_seq<T: std::fmt::Debug + ZeroCopySend>(
    sub: &Sub<T>,
    seq: &mut Sequence,
    tick: impl Fn(&T) -> u64,
) {
    while let Ok(Some(s)) = sub.receive() {
        seq.see(tick(s.payload()));
    }
}

pub struct Recorder {
    /// No listener: the recorder is never woken by a state (see [`Recorder::wait`]), so
    /// the plant notifies one process fewer on every tick.
    state: Sub<PlantState>,
    cmd_sub: Sub<Command>,
    dist_sub: Sub<DisturbanceWrench>,
    tel_sub: Sub<Telemetry>,
    hb_sub: Sub<Heartbeat>,
    progress: Output<Progress>,
    pub assembler: Assembler,
    pub metrics: MetricsAccumulator,
    pub cmd_seq: Sequence,
    pub dist_seq: Sequence,
    pub tel_seq: Sequence,
    /// The last heartbeat of each service, indexed by ServiceKind.
    pub beats: [Option<Heartbeat>; 5],
    /// Heartbeats received and not yet written: each goes to the writer with the first
    /// row of its tick or later, so the recording's chunks stay in time order (in lockstep
    /// the plant runs up to 2048 ticks ahead of the rows, and its heartbeats with it).
    beats_due: VecDeque<Heartbeat>,
    pub inputs: InputFaults,
    pub spool: Rows,
    /// Rows handed to the writer.
    pub rows: u64,
    last_progress: u64,
    last_flush_ns: u64,
    /// The writer's first failure (read each tick: one atomic load).
    pub write_failure: Option<std::sync::Arc<crate::writer::WriteFailure>>,
}

impl Recorder {
    /// Every topic with a buffer of 4 s (the recorder never drops a sample).
    pub fn open(bus: &Bus, scenario: &Scenario, spool: Rows) -> Result<Self> {
        let m = &scenario.metrics;
        Ok(Self {
            state: bus.subscriber(names::STATE, 4096)?,
            cmd_sub: bus.subscriber(names::COMMAND, 4096)?,
            dist_sub: bus.subscriber(names::DISTURBANCE, 4096)?,
            tel_sub: bus.subscriber(names::TELEMETRY, 4096)?,
            hb_sub: bus.subscriber(names::HEARTBEAT, 256)?,
            progress: Output::notifying(bus, names::PROGRESS)?,
            assembler: Assembler::new(AnyReference::from_scenario(scenario)),
            metrics: MetricsAccumulator::new(m.window_s, m.settle_band, DT)
                .with_thrusters(auv_shared::trajectory::Extras::of(scenario).thrust),
            cmd_seq: Sequence::new(),
            dist_seq: Sequence::new(),
            tel_seq: Sequence::new(),
            beats: [None; 5],
            beats_due: VecDeque::with_capacity(BEATS_DUE),
            inputs: InputFaults::default(),
            spool,
            rows: 0,
            last_progress: 0,
            last_flush_ns: now_ns(),
            write_failure: None,
        })
    }

    pub fn take_heartbeats(&mut self) {
        while let Ok(Some(s)) = self.hb_sub.receive() {
            let hb = *s.payload();
            self.keep_beat(hb);
        }
    }

    /// The last heartbeat of its service, and (see [`Recorder::release_beats`]) to the
    /// writer for `/auv/health/<service>`.
    pub fn keep_beat(&mut self, hb: Heartbeat) {
        if let Some(slot) = self.beats.get_mut(hb.service as usize) {
            *slot = Some(hb);
            if self.beats_due.len() == BEATS_DUE {
                if let Some(old) = self.beats_due.pop_front() {
                    self.spool.push(Item::Health(old));
                }
            }
            self.beats_due.push_back(hb);
        }
    }

    /// Hand the writer the heartbeats due by `tick` (all of them: None), in the order
    /// they came.
    pub fn release_beats(&mut self, tick: Option<u64>) {
        let spool = &mut self.spool;
        self.beats_due.retain(|hb| {
            let due = tick.is_none_or(|t| hb.tick <= t);
            if due {
                spool.push(Item::Health(*hb));
            }
            !due
        });
    }

    /// Count what arrived on the topics the rows are not made of.
    pub fn take_sequences(&mut self) {
        drain_seq(&self.cmd_sub, &mut self.cmd_seq, |c| c.tick);
        drain_seq(&self.dist_sub, &mut self.dist_seq, |d| d.tick);
        drain_seq(&self.tel_sub, &mut self.tel_seq, |t| t.tick);
    }

    pub fn gaps(&self) -> u64 {
        self.assembler.gaps + self.cmd_seq.gaps + self.dist_seq.gaps + self.tel_seq.gaps
    }

    /// Whether every service of `wanted` has sent its final heartbeat.
    pub fn all_final(&self, wanted: &[ServiceKind]) -> bool {
        use auv_shared::messages::phase;
        wanted
            .iter()
            .all(|w| self.beats[*w as usize].is_some_and(|b| b.phase == phase::FINAL))
    }

    /// Go on from the rows a predecessor wrote: the next state wanted is the one of row
    /// `rows` (older ones from the publishers' history are duplicates).
    pub fn go_on_from(&mut self, d: crate::resume::OnDisk) {
        self.assembler.resume_at(d.rows);
        self.assembler.diverged_at_s = d.diverged_at_s;
        self.metrics = d.metrics;
        self.inputs = d.inputs;
        self.rows = d.rows;
        self.last_progress = d.rows;
    }

    /// Tell the plant and the services that everything is recorded.
    pub fn publish_done(&self, stats: &mut auv_shared::runtime::stats::TickStats) {
        self.progress.publish(Progress { tick: u64::MAX }, stats);
    }
}

impl Ticker for Recorder {
    /// Realtime: every tick of the clock. Lockstep: after every wake-up (at most
    /// [`LOCKSTEP_POLL_NS`] apart), at the tick of the rows recorded so far: its heartbeat's
    /// `tick` is its progress, its `ticks` its wake-ups.
    fn poll(&mut self, ctx: &mut TickContext) -> Poll {
        if !ctx.lockstep() {
            Poll::Ready(ctx.tick)
        } else if ctx.woke.is_some() {
            Poll::Ready(ctx.tick.max(self.rows))
        } else if ctx.stop.is_set() {
            Poll::End
        } else {
            Poll::Wait
        }
    }

    /// Lockstep: a sleep of at most [`LOCKSTEP_POLL_NS`], then whatever the plant
    /// published meanwhile (tens of states at lockstep speed, well inside the plant's
    /// window). Woken per state, the recorder took as much CPU as the plant, on the cores
    /// the lockstep chain needs (21k ticks/s then on this 2-core machine).
    fn wait(&self, deadline_ns: u64) -> Woke {
        let now = now_ns();
        let until = deadline_ns.min(now + LOCKSTEP_POLL_NS);
        std::thread::sleep(std::time::Duration::from_nanos(until.saturating_sub(now)));
        Woke::Timeout
    }

    fn refresh(&self) {
        self.progress.refresh();
    }

    fn tick(&mut self, ctx: &mut TickContext, _tick: u64) -> Flow {
        self.take_heartbeats();
        while let Ok(Some(s)) = self.state.receive() {
            let x = *s.payload();
            drop(s);
            if let Some((row, status)) = self.assembler.push(&x) {
                if !self.beats_due.is_empty() {
                    self.release_beats(Some(status.tick));
                }
                let e = row.eta - row.eta_ref;
                self.metrics.push(row.t, &e, &row.nu, &row.tau);
                self.metrics.push_thrust(row.t, &row.thrust);
                self.inputs.push(status.tick, status.input_status, DT);
                self.spool.push(Item::Row(row, status));
                self.rows += 1;
            }
        }
        self.take_sequences();
        if self.assembler.finished {
            self.release_beats(None);
        }
        if ctx.lockstep() && self.rows >= self.last_progress + PROGRESS_EVERY {
            self.last_progress = self.rows;
            let tick = self.rows.saturating_sub(1);
            ctx.publish(&self.progress, Progress { tick });
        }
        let now = now_ns();
        if now.saturating_sub(self.last_flush_ns) >= FLUSH_EVERY_NS {
            self.spool.flush();
            self.last_flush_ns = now;
        }
        ctx.stats.tick = self.rows;
        ctx.stats.gaps = self.gaps();
        if self
            .write_failure
            .as_ref()
            .is_some_and(|f| f.from_tick().is_some())
        {
            ctx.stats.status |= auv_shared::messages::heartbeat_status::WRITE_FAILED;
        }
        if self.assembler.finished {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}
