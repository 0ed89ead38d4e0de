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
}

impl Heart {
    pub fn new(bus: &Bus, kind: ServiceKind) -> Result<Self> {
        Ok(Self {
            publisher: bus.publisher::<Heartbeat>(names::HEARTBEAT)?,
            kind,
            failed: Cell::new(0),
            beat_at: Cell::new(0),
        })
    }

    pub fn send(&self, stats: &TickStats, phase: u32) {
        let mut hb = stats.heartbeat(self.kind as u32, phase, alloc_count::counted());
        hb.publish_failures += self.failed.get();
        if !publish(&self.publisher, hb) {
            self.failed.set(self.failed.get() + 1);
        }
    }

    /// Call once per tick: publishes after the first tick (the supervisor sees a
    /// restarted process tick at once) and whenever the run's tick passes a multiple of
    /// [`EVERY`] (10 Hz of run time, also for the lockstep recorder, whose one wake-up
    /// takes tens of ticks).
    #[inline]
    pub fn tick(&self, stats: &TickStats) {
        let at = stats.tick / EVERY;
        if at != self.beat_at.get() || stats.ticks == 1 {
            self.beat_at.set(at);
            self.send(stats, phase::RUNNING);
        }
    }
}
