//! Heartbeats published from the tick loop itself: every 100 ticks, and a final one.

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
}

impl Heart {
    pub fn new(bus: &Bus, kind: ServiceKind) -> Result<Self> {
        Ok(Self {
            publisher: bus.publisher::<Heartbeat>(names::HEARTBEAT)?,
            kind,
            failed: Cell::new(0),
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
    /// restarted process tick at once) and every [`EVERY`] ticks.
    #[inline]
    pub fn tick(&self, stats: &TickStats) {
        if stats.ticks % EVERY == 0 || stats.ticks == 1 {
            self.send(stats, phase::RUNNING);
        }
    }
}
