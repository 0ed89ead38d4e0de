//! The one tick loop of every service: when a tick runs (the trigger), the warm-up before
//! allocations are counted, the end of the run, the deadline accounting and the heartbeat.
//! A service only says what it reads ([`Ticker::poll`]), how it sleeps ([`Ticker::wait`])
//! and what one tick does ([`Ticker::tick`]).
//!
//! Two triggers (see [`Trigger`]):
//! - [`Trigger::Clock`] (plant, recorder): in realtime tick k runs at
//!   `epoch + k ms + phase`, an absolute-deadline sleep; a wake-up past the next tick is a
//!   deadline miss. In lockstep there is no wall clock: the service waits on its inputs'
//!   events until [`Ticker::poll`] says the tick may run.
//! - [`Trigger::Event`] (controller, disturbance): one tick per input, as soon as it
//!   arrives. In realtime the input of tick k is due by `epoch + (k+1) ms` (the plant's
//!   next tick): later is a deadline miss, and nothing for `input_timeout` sets
//!   `STATE_MISSING` in the heartbeat. In lockstep it waits as long as it takes.
//!
//! Every wait looks at the stop flag at least every [`POLL_NS`]; nothing busy-spins. The
//! tick path must not allocate: allocations are counted from the [`WARMUP_TICKS`]-th tick
//! on (the counting allocator of [`crate::alloc_count`]) and reported in the heartbeat.
//!
//! **The fault hook.** Every tick of every service goes through [`TickLoop::before_tick`]
//! and every publish of a tick through [`TickContext::publish`]: the in-service faults
//! (`hang`, `late`, `silent`, `stuck`, `nan`, `reset`; see [`crate::faults::inject`]) are
//! applied there, at the exact tick of the schedule, so a lockstep run with a fault stays
//! deterministic. `reset` is the ticker's to do (`ctx.fault.reset`).

use crate::alloc_count;
use crate::faults::{Active, Faultable, Injector};
use crate::messages::heartbeat_status;
use crate::runtime::bus::ZeroCopySend;
use crate::runtime::clock::{now_ns, ClockMode, TICK_NS};
use crate::runtime::handshake::Start;
use crate::runtime::heart::Heart;
use crate::runtime::output::Output;
use crate::runtime::stats::TickStats;
use crate::runtime::stop::StopFlag;
use crate::runtime::wait::Woke;

/// The longest wait without looking at the stop flag (lockstep).
pub const POLL_NS: u64 = 100_000_000;
/// A follower with no input sends a heartbeat this often (realtime).
pub const HEART_WHILE_WAITING_NS: u64 = 100_000_000;
/// Ticks after which allocation counting starts (connections are set up by then).
pub const WARMUP_TICKS: u64 = 3;
/// Realtime: a loop with no last tick of its own gives up this many ticks after the run's
/// last tick (the plant went away without a final state).
pub const END_GRACE_TICKS: u64 = 500;

/// When a tick runs.
#[derive(Clone, Copy, Debug)]
pub enum Trigger {
    /// Realtime: tick k at `epoch + k ms + phase_ns`, for k from `first_tick` to
    /// `last_tick` (`None`: until the ticker stops or [`END_GRACE_TICKS`] after the run).
    /// Lockstep: tick k when [`Ticker::poll`] says so, woken by the inputs' events.
    Clock {
        phase_ns: u64,
        first_tick: u64,
        last_tick: Option<u64>,
    },
    /// One tick per input, the tick number it carries. `input_timeout_ns`: realtime, no
    /// input for that long sets `STATE_MISSING`.
    Event { input_timeout_ns: u64 },
}

/// What [`Ticker::poll`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Poll {
    /// Run this tick now.
    Ready(u64),
    /// Not yet: wait for an event (or the next deadline) and poll again.
    Wait,
    /// The run is over for this service (final input, stop flag).
    End,
}

/// What a tick says about the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// This was the last tick.
    Stop,
}

/// What a ticker sees of the loop.
pub struct TickContext<'a> {
    pub start: Start,
    pub stop: &'a StopFlag,
    pub stats: &'a mut TickStats,
    /// Clock trigger: the tick the loop is at (the one a `Ready` should name).
    pub tick: u64,
    /// Clock trigger, realtime: this wake-up came after the next tick was due (the loop
    /// has counted the deadline miss).
    pub overran: bool,
    /// What the last wait returned; `None` if there was no wait since the last tick.
    pub woke: Option<Woke>,
    /// The faults acting on this tick.
    pub fault: Active,
}

impl TickContext<'_> {
    /// Publish one sample of this tick (and notify its event). The one place a tick's data
    /// leaves the service: failures are counted in the heartbeat.
    #[inline]
    pub fn publish<T: std::fmt::Debug + ZeroCopySend + Faultable + 'static>(
        &mut self,
        out: &Output<T>,
        v: T,
    ) {
        let f = self.fault;
        if !(f.silent || f.nan || f.stuck) {
            out.publish(v, self.stats);
        } else if f.silent {
            // Realtime: nothing. Lockstep: "nothing this tick", so the lockstep goes on.
            if self.lockstep() {
                out.send(v.withheld(), self.stats);
            }
        } else if f.nan {
            out.send(v.poisoned(), self.stats);
        } else {
            let tick = v.tick_of();
            out.send(out.last().unwrap_or(v).with_tick(tick), self.stats);
        }
    }

    pub fn lockstep(&self) -> bool {
        self.start.mode == ClockMode::Lockstep
    }
}

/// One service's part of the loop. None of these may allocate.
pub trait Ticker {
    /// Take what has arrived and say whether a tick runs. This is where a ticker looks at
    /// the stop flag (`ctx.stop`): `End` when it is set. (A `Wait` with the flag set ends
    /// the loop as well.)
    fn poll(&mut self, ctx: &mut TickContext) -> Poll;
    /// Sleep until one of the inputs has an event or CLOCK_MONOTONIC reaches `deadline_ns`.
    fn wait(&self, deadline_ns: u64) -> Woke;
    /// Run tick `tick`.
    fn tick(&mut self, ctx: &mut TickContext, tick: u64) -> Flow;
    /// Event trigger, realtime: whether an input is queued (a timeout with one is not a
    /// miss: it came in meanwhile).
    fn pending(&self) -> bool {
        false
    }
    /// After each wait: let the outputs connect subscribers that came meanwhile (and hand
    /// them their history; see [`Output::refresh`]).
    fn refresh(&self) {}
}

pub struct TickLoop<'a> {
    trigger: Trigger,
    heart: &'a Heart,
    ctx: TickContext<'a>,
    faults: Injector,
}

impl<'a> TickLoop<'a> {
    pub fn new(
        trigger: Trigger,
        start: Start,
        stop: &'a StopFlag,
        stats: &'a mut TickStats,
        heart: &'a Heart,
    ) -> Self {
        Self {
            trigger,
            heart,
            ctx: TickContext {
                start,
                stop,
                stats,
                tick: 0,
                overran: false,
                woke: None,
                fault: Active::default(),
            },
            faults: Injector::default(),
        }
    }

    /// The in-service faults this loop applies.
    pub fn with_faults(mut self, faults: Injector) -> Self {
        // Realtime: a hang whose tick has already passed on the clock when this loop
        // starts was its predecessor's (the process the supervisor killed for it and
        // restarted as this one), however the loop then catches up its ticks.
        self.faults = match self.ctx.start.mode {
            ClockMode::Realtime => {
                let s = &self.ctx.start;
                faults.joined_at(now_ns().saturating_sub(s.epoch_ns) / TICK_NS)
            }
            ClockMode::Lockstep => faults,
        };
        self
    }

    /// Tick until the ticker stops, the stop flag, or the end of the run. Allocation
    /// counting is stopped on return; the final heartbeat is the caller's (some have
    /// something to publish first).
    pub fn run(mut self, ticker: &mut impl Ticker) {
        match (self.trigger, self.ctx.start.mode) {
            (
                Trigger::Clock {
                    phase_ns,
                    first_tick,
                    last_tick,
                },
                ClockMode::Realtime,
            ) => self.run_clock(ticker, phase_ns, first_tick, last_tick),
            (
                Trigger::Clock {
                    first_tick,
                    last_tick,
                    ..
                },
                ClockMode::Lockstep,
            ) => self.run_events(ticker, first_tick, last_tick, None),
            (Trigger::Event { input_timeout_ns }, mode) => {
                let timeout = (mode == ClockMode::Realtime).then_some(input_timeout_ns);
                // Realtime: the ticks already gone on the clock when this loop starts were
                // never this process's to miss (a restarted follower joins where the run
                // is; the supervisor's fault report names how long it was down).
                let first = match mode {
                    ClockMode::Realtime => {
                        now_ns().saturating_sub(self.ctx.start.epoch_ns) / TICK_NS
                    }
                    ClockMode::Lockstep => 0,
                };
                self.run_events(ticker, first, None, timeout)
            }
        }
        alloc_count::stop_counting();
    }

    fn end_ns(&self) -> u64 {
        let s = &self.ctx.start;
        s.epoch_ns + (s.ticks + END_GRACE_TICKS) * TICK_NS
    }

    /// Realtime clock: absolute-deadline sleeps to `epoch + k ms + phase`.
    fn run_clock(
        &mut self,
        ticker: &mut impl Ticker,
        phase_ns: u64,
        mut k: u64,
        last: Option<u64>,
    ) {
        let end_ns = self.end_ns();
        let epoch_ns = self.ctx.start.epoch_ns;
        while !self.ctx.stop.is_set() {
            if last.is_some_and(|l| k > l) {
                break;
            }
            let Some(late) = self
                .ctx
                .stats
                .sleep_to_tick(epoch_ns + k * TICK_NS + phase_ns)
            else {
                continue; // woken by a signal: look at the stop flag
            };
            self.ctx.overran = late > TICK_NS;
            if self.ctx.overran {
                self.ctx.stats.deadline_misses += 1;
            }
            if last.is_none() && now_ns() > end_ns {
                break;
            }
            self.ctx.tick = k;
            let flow = match ticker.poll(&mut self.ctx) {
                Poll::End => break,
                Poll::Wait => Flow::Continue,
                Poll::Ready(tick) => self.run_tick(ticker, tick),
            };
            k += 1;
            if flow == Flow::Stop {
                break;
            }
        }
    }

    /// Lockstep (either trigger) and realtime event trigger: poll, tick when ready, else
    /// wait for an event. `timeout`: realtime only, the input timeout (and with it the
    /// deadline of each input: the next tick).
    fn run_events(
        &mut self,
        ticker: &mut impl Ticker,
        mut k: u64,
        last: Option<u64>,
        timeout: Option<u64>,
    ) {
        let epoch_ns = self.ctx.start.epoch_ns;
        let end_ns = self.end_ns();
        let mut last_input_ns = now_ns().max(epoch_ns);
        let mut last_beat_ns = 0u64;
        loop {
            if last.is_some_and(|l| k > l) {
                break;
            }
            self.ctx.tick = k;
            match ticker.poll(&mut self.ctx) {
                Poll::End => break,
                Poll::Ready(tick) => {
                    let now = now_ns();
                    last_input_ns = now;
                    let stats = &mut *self.ctx.stats;
                    stats.status &= !heartbeat_status::STATE_MISSING;
                    if timeout.is_some() {
                        stats.record_lateness(
                            now.saturating_sub(
                                epoch_ns.saturating_add(tick.saturating_mul(TICK_NS)),
                            ),
                        );
                        stats.deadline_misses += tick.saturating_sub(k);
                    }
                    let flow = self.run_tick(ticker, tick);
                    k = k.max(tick.saturating_add(1));
                    if flow == Flow::Stop {
                        break;
                    }
                    continue;
                }
                Poll::Wait if self.ctx.stop.is_set() => break,
                Poll::Wait => {}
            }
            let deadline = match timeout {
                Some(_) => (epoch_ns + (k + 1) * TICK_NS).max(now_ns() + 1000),
                None => now_ns() + POLL_NS,
            };
            let woke = ticker.wait(deadline);
            ticker.refresh();
            self.ctx.woke = Some(woke);
            if let (Woke::Timeout, Some(timeout_ns)) = (woke, timeout) {
                let now = now_ns();
                if now >= epoch_ns + (k + 1) * TICK_NS && !ticker.pending() {
                    // Declared missed only if nothing arrived in the meantime.
                    self.ctx.stats.deadline_misses += 1;
                    k += 1;
                }
                if now.saturating_sub(last_input_ns) > timeout_ns {
                    self.ctx.stats.status |= heartbeat_status::STATE_MISSING;
                    // Alive, waiting for its input: say so (the supervisor would take a
                    // silent follower for a hung one while the plant is stopped).
                    if now.saturating_sub(last_beat_ns) >= HEART_WHILE_WAITING_NS {
                        last_beat_ns = now;
                        self.heart
                            .send(self.ctx.stats, crate::messages::phase::RUNNING);
                    }
                }
                if now > end_ns {
                    break;
                }
            }
        }
    }

    /// One tick: warm-up, the fault hook, the ticker's tick, the count and the heartbeat.
    #[inline]
    fn run_tick(&mut self, ticker: &mut impl Ticker, tick: u64) -> Flow {
        if self.ctx.stats.ticks == WARMUP_TICKS {
            alloc_count::start_counting();
        }
        self.before_tick(tick);
        self.ctx.stats.tick = tick;
        let flow = ticker.tick(&mut self.ctx, tick);
        self.ctx.stats.ticks += 1;
        let now = (self.ctx.start.mode == ClockMode::Realtime).then(now_ns);
        self.heart.tick(self.ctx.stats, now);
        self.ctx.woke = None;
        self.ctx.overran = false;
        flow
    }

    /// Where in-service faults act: `hang` stops here, `late` sleeps here, and
    /// `silent`/`stuck`/`nan`/`reset` set what [`TickContext::publish`] and the ticker do
    /// with this tick. Called before every tick of every service with the tick number, so
    /// a fault scheduled for tick k hits exactly tick k.
    #[inline]
    fn before_tick(&mut self, tick: u64) {
        if self.faults.is_empty() {
            return;
        }
        let f = self.faults.at(tick);
        self.ctx.fault = f;
        if let Some(until) = f.hang_until {
            let s = &self.ctx.start;
            let end_ns = if s.mode == ClockMode::Realtime {
                if until == u64::MAX {
                    u64::MAX
                } else {
                    s.epoch_ns.saturating_add(until.saturating_mul(TICK_NS))
                }
            } else {
                now_ns().saturating_add(f.hang_ns)
            };
            // No tick, no heartbeat: only the stop flag ends it early.
            while now_ns() < end_ns && !self.ctx.stop.is_set() {
                let left = end_ns.saturating_sub(now_ns()).min(10_000_000);
                std::thread::sleep(std::time::Duration::from_nanos(left));
            }
        }
        if f.late_ns > 0 {
            std::thread::sleep(std::time::Duration::from_nanos(f.late_ns));
        }
    }
}
