//! What every service process does first: its iceoryx2 node, its heartbeat, its tick
//! statistics, the real-time setup its scenario asks for, and then the wait for the start.

use std::time::Duration;

use anyhow::Result;

use crate::messages::{heartbeat_status, ServiceKind};
use crate::runtime::bus::Bus;
use crate::runtime::handshake::{await_start, Start};
use crate::runtime::heart::Heart;
use crate::runtime::rt_setup;
use crate::runtime::stats::TickStats;
use crate::runtime::stop::StopFlag;
use crate::scenario::RuntimeSection;

pub struct ServiceCore {
    pub bus: Bus,
    pub heart: Heart,
    pub stats: TickStats,
    start_timeout: Duration,
}

impl ServiceCore {
    /// The node `auv-<vehicle>-<service>`, the heartbeat publisher, and the real-time setup
    /// (a refusal is a warning and the `RT_DEGRADED` flag, not an error).
    pub fn new(rt: &RuntimeSection, kind: ServiceKind) -> Result<Self> {
        let bus = Bus::new(&rt.vehicle_id, kind.name())?;
        let heart = Heart::new(&bus, kind)?;
        let mut stats = TickStats::new();
        for w in rt_setup::apply(rt) {
            tracing::warn!("{}: {w}", kind.name());
            stats.status |= heartbeat_status::RT_DEGRADED;
        }
        Ok(Self {
            bus,
            heart,
            stats,
            start_timeout: Duration::from_secs_f64(rt.start_timeout_s),
        })
    }

    /// Say READY and wait for the run to start (see [`await_start`]).
    pub fn await_start(&self, stop: &StopFlag) -> Result<Start> {
        await_start(
            &self.bus,
            &self.heart,
            &self.stats,
            stop,
            self.start_timeout,
        )
    }
}
