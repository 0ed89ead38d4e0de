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

/// `--rt strict` and a 1 kHz service not granted SCHED_FIFO, mlockall or its affinity:
/// it does not start (exit [`EXIT_RT_REFUSED`]).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RtRefused(pub String);

/// The exit status of a service that `--rt strict` kept from starting.
pub const EXIT_RT_REFUSED: u8 = 6;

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
        let items = rt_setup::apply_items(rt);
        let refused = rt_setup::refusals(&items);
        if rt.rt_strict && !refused.is_empty() {
            return Err(RtRefused(format!(
                "the {} service was not granted its real time (--rt strict): {}; nothing is armed (grant CAP_SYS_NICE and CAP_IPC_LOCK, or run with --rt warn)",
                kind.name(),
                refused.join("; ")
            ))
            .into());
        }
        for (_, w) in &items {
            tracing::warn!("{}: {w}", kind.name());
            stats.status |= heartbeat_status::RT_DEGRADED;
        }
        if rt.sched_fifo && rt.lock_memory && refused.is_empty() {
            stats.status |= heartbeat_status::RT_GRANTED;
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
