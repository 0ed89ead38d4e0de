//! One output of a service: a publisher and (for topics that wake someone) the notifier of
//! its event. A failed publish is counted in [`TickStats::publish_failures`] (and so in the
//! heartbeat), never ignored and never panicked on.

use anyhow::Result;

use crate::runtime::bus::{publish, Bus, Notify, Pub, ZeroCopySend};
use crate::runtime::stats::TickStats;

pub struct Output<T: std::fmt::Debug + ZeroCopySend + 'static> {
    publisher: Pub<T>,
    notifier: Option<Notify>,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Output<T> {
    /// A publisher on `topic` and the notifier of its event: subscribers wait on it.
    pub fn notifying(bus: &Bus, topic: &str) -> Result<Self> {
        Ok(Self {
            publisher: bus.publisher::<T>(topic)?,
            notifier: Some(bus.notifier(topic)?),
        })
    }

    /// A publisher only (nobody waits on this topic's event).
    pub fn silent(bus: &Bus, topic: &str) -> Result<Self> {
        Ok(Self {
            publisher: bus.publisher::<T>(topic)?,
            notifier: None,
        })
    }

    /// Publish `value` (zero copy) and notify; a failed publish is counted in `stats`.
    /// The notification goes out either way (a waiting subscriber then sees nothing new
    /// and waits again).
    #[inline]
    pub fn publish(&self, value: T, stats: &mut TickStats) {
        if !publish(&self.publisher, value) {
            stats.publish_failures += 1;
        }
        if let Some(n) = &self.notifier {
            let _ = n.notify();
        }
    }
}
