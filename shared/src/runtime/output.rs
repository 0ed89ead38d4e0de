//! One output of a service: a publisher and (for topics that wake someone) the notifier of
//! its event. A failed publish is counted in [`TickStats::publish_failures`] (and so in the
//! heartbeat), never ignored and never panicked on.

use std::cell::Cell;

use anyhow::Result;

use crate::runtime::bus::{publish, Bus, Notify, Pub, ZeroCopySend};
use crate::runtime::stats::TickStats;

pub struct Output<T: std::fmt::Debug + ZeroCopySend + 'static> {
    publisher: Pub<T>,
    notifier: Option<Notify>,
    /// The last value published (a `stuck` fault publishes it again).
    last: Cell<Option<T>>,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Output<T> {
    /// A publisher on `topic` and the notifier of its event: subscribers wait on it.
    pub fn notifying(bus: &Bus, topic: &str) -> Result<Self> {
        Ok(Self {
            publisher: bus.publisher::<T>(topic)?,
            notifier: Some(bus.notifier(topic)?),
            last: Cell::new(None),
        })
    }

    /// A publisher only (nobody waits on this topic's event).
    pub fn silent(bus: &Bus, topic: &str) -> Result<Self> {
        Ok(Self {
            publisher: bus.publisher::<T>(topic)?,
            notifier: None,
            last: Cell::new(None),
        })
    }

    /// Take `value` as the last one published (a restarted service's predecessor's, which
    /// a `stuck` fault still acting republishes).
    pub fn seed_last(&self, value: T) {
        self.last.set(Some(value));
    }

    /// Publish `value` (zero copy) and notify; a failed publish is counted in `stats`.
    /// The notification goes out either way (a waiting subscriber then sees nothing new
    /// and waits again).
    #[inline]
    pub fn publish(&self, value: T, stats: &mut TickStats) {
        self.last.set(Some(value));
        self.send(value, stats);
    }

    /// Publish `value` without making it the last value (what a fault publishes).
    #[inline]
    pub fn send(&self, value: T, stats: &mut TickStats) {
        if !publish(&self.publisher, value) {
            stats.publish_failures += 1;
        }
        if let Some(n) = &self.notifier {
            let _ = n.notify();
        }
    }

    /// The last value given to [`publish`](Self::publish).
    pub fn last(&self) -> Option<T> {
        self.last.get()
    }

    /// Connect subscribers that came meanwhile and hand them the history (iceoryx2 does
    /// this on a send; a publisher that waits, as in lockstep, must do it itself).
    pub fn refresh(&self) {
        crate::runtime::bus::refresh(&self.publisher);
    }

    /// Wake the subscribers (with no sample): a restarted service does this so that the
    /// others look at their connections at once.
    pub fn nudge(&self) {
        if let Some(n) = &self.notifier {
            let _ = n.notify();
        }
    }
}
