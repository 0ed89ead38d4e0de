//! One input of a service: a subscriber and the listener of its event, opened together
//! (the shape of iceoryx2's `event_based_communication` example). The publisher notifies
//! after each sample, so a service can sleep on the event instead of polling the topic.

use anyhow::Result;
use iceoryx2::port::listener::Listener;

use crate::messages::{PlantState, Progress};
use crate::runtime::bus::{Bus, Sub, Svc, ZeroCopySend};
use crate::runtime::names;
use crate::runtime::wait::{wait_any, Woke};

pub struct Input<T: std::fmt::Debug + ZeroCopySend + 'static> {
    sub: Sub<T>,
    event: Listener<Svc>,
}

/// The plant's state, as the followers and the recorder read it.
pub type StateInput = Input<PlantState>;
/// The recorder's progress, which the plant waits on in lockstep and every service waits
/// for at the end (see [`crate::runtime::handshake::linger_until_recorded`]).
pub type ProgressInput = Input<Progress>;

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Input<T> {
    /// The subscriber of `topic` holding up to `buffer` samples, and its event's listener.
    pub fn open(bus: &Bus, topic: &str, buffer: usize) -> Result<Self> {
        Ok(Self {
            sub: bus.subscriber::<T>(topic, buffer)?,
            event: bus.listener(topic)?,
        })
    }

    /// The next queued sample, copied out (a receive error is treated as "nothing").
    #[inline]
    pub fn next(&self) -> Option<T> {
        match self.sub.receive() {
            Ok(Some(s)) => Some(*s.payload()),
            _ => None,
        }
    }

    /// Drain the queue and keep the newest sample.
    #[inline]
    pub fn newest(&self) -> Option<T> {
        let mut newest = None;
        while let Some(v) = self.next() {
            newest = Some(v);
        }
        newest
    }

    /// Whether a sample is queued (without taking it).
    #[inline]
    pub fn has_samples(&self) -> bool {
        self.sub.has_samples().unwrap_or(false)
    }

    /// The listener, to wait on several inputs at once with [`wait_any`].
    pub fn event(&self) -> &Listener<Svc> {
        &self.event
    }

    /// Wait for this input's event until `deadline_ns` (CLOCK_MONOTONIC).
    pub fn wait(&self, deadline_ns: u64) -> Woke {
        wait_any(&[&self.event], deadline_ns)
    }
}

impl StateInput {
    /// The followers' state input (64 samples: they only want the newest).
    pub fn open_state(bus: &Bus) -> Result<Self> {
        Self::open(bus, names::STATE, 64)
    }
}

impl ProgressInput {
    pub fn open_progress(bus: &Bus) -> Result<Self> {
        Self::open(bus, names::PROGRESS, 64)
    }
}
