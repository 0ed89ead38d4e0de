//! Heartbeats published from the tick loop itself: every 100 ticks of the run, and a final
//! one.

use std::cell::Cell;

use anyhow::Result;

use crate::alloc_count;
use crate::messages::{phase, Heartbeat, ServiceKind};
use crate::runtime::bus::{publish, Bus, Pub};
use crate::runtime::names;
use crate::runtime::stats::TickStats;

/// Ticks between two heartbeats (10 Hz).
pub const EVERY: u64 = 100;

pub struct Heart {
    publisher: Pub<Heartbeat>,
    kind: ServiceKind,
    /// Heartbeats that could not be published, added to the tick's own publish failures.
    failed: Cell<u64>,
    /// `tick / EVERY` at the last heartbeat.
    beat_at: Cell<u64>,
    /// When the last heartbeat went out (ns, realtime runs).
    beat_ns: Cell<u64>,
}

/// In realtime a live loop beats at least this often of wall time, whatever its ticks
/// do: a recorder whose rows stand still while the plant is stopped, a `late` service
/// whose tick takes a second, are alive and must not look hung.
pub const AT_LEAST_EVERY_NS: u64 = 100_000_000;

impl Heart {
    pub fn new(bus: &Bus, kind: ServiceKind) -> Result<Self> {
        Ok(Self {
            publisher: bus.publisher::<Heartbeat>(names::HEARTBEAT)?,
            kind,
            failed: Cell::new(0),
            beat_at: Cell::new(0),
            beat_ns: Cell::new(0),
        })
    }

    pub fn send(&self, stats: &TickStats, phase: u32) {
        let mut hb = stats.heartbeat(self.kind as u32, phase, alloc_count::counted());
        hb.publish_failures += self.failed.get();
        if !publish(&self.publisher, hb) {
            self.failed.set(self.failed.get() + 1);
        }
        self.beat_ns.set(crate::runtime::clock::now_ns());
    }

    /// Call once per tick: publishes after the first tick (the supervisor sees a
    /// restarted process tick at once) and whenever the run's tick passes a multiple of
    /// [`EVERY`] (10 Hz of run time, also for the lockstep recorder, whose one wake-up
    /// takes tens of ticks). `now_ns` (realtime only; lockstep heartbeats follow the run's
    /// ticks alone, so a lockstep recording is the same every time): also when
    /// [`AT_LEAST_EVERY_NS`] have passed since the last one.
    #[inline]
    pub fn tick(&self, stats: &TickStats, now_ns: Option<u64>) {
        let at = stats.tick / EVERY;
        let overdue =
            now_ns.is_some_and(|n| n.saturating_sub(self.beat_ns.get()) >= AT_LEAST_EVERY_NS);
        if at != self.beat_at.get() || stats.ticks == 1 || overdue {
            self.beat_at.set(at);
            self.send(stats, phase::RUNNING);
        }
    }
}
