//! The loop of a service that follows the plant's state (controller, disturbance): one
//! tick per state `x_k`, woken by the state event.
//!
//! In realtime the state of tick k is due by `epoch + (k+1) ms` (the plant's next tick);
//! a state that is not there by then is a deadline miss, and no state for
//! `state_timeout` sets `STATE_MISSING` in the heartbeat. In lockstep it waits as long as
//! it takes (looking at the stop flag every 100 ms).

use anyhow::Result;
use iceoryx2::port::listener::Listener;

use crate::alloc_count;
use crate::messages::{heartbeat_status, phase, plant_status, PlantState};
use crate::runtime::bus::{Bus, Sub, Svc};
use crate::runtime::clock::{now_ns, ClockMode, TICK_NS};
use crate::runtime::handshake::Start;
use crate::runtime::heart::Heart;
use crate::runtime::names;
use crate::runtime::stats::TickStats;
use crate::runtime::stop::StopFlag;
use crate::runtime::wait::{wait_any, Woke};

const POLL_NS: u64 = 100_000_000;
const WARMUP_TICKS: u64 = 3;

/// The state input of a follower.
pub struct StateInput {
    sub: Sub<PlantState>,
    event: Listener<Svc>,
}

impl StateInput {
    pub fn open(bus: &Bus) -> Result<Self> {
        Ok(Self {
            sub: bus.subscriber::<PlantState>(names::STATE, 64)?,
            event: bus.listener(names::STATE)?,
        })
    }
}

/// Run `on_state(x_k)` once per state until the plant's final state, a stop, or (realtime)
/// the plant going away (well past the last tick with no final state). `on_state` must not
/// allocate.
pub fn follow(
    input: &StateInput,
    start: &Start,
    stop: &StopFlag,
    stats: &mut TickStats,
    heart: &Heart,
    state_timeout_ns: u64,
    mut on_state: impl FnMut(&PlantState),
) {
    let mut expected = 0u64;
    let mut last_state_ns = now_ns().max(start.epoch_ns);
    let end_ns = start.epoch_ns + (start.ticks + 500) * TICK_NS;
    while !stop.is_set() {
        let mut newest: Option<PlantState> = None;
        while let Ok(Some(s)) = input.sub.receive() {
            newest = Some(*s.payload());
        }
        if let Some(x) = newest {
            if x.status & plant_status::FINAL != 0 {
                break;
            }
            let now = now_ns();
            last_state_ns = now;
            stats.status &= !heartbeat_status::STATE_MISSING;
            if start.mode == ClockMode::Realtime {
                stats.record_lateness(
                    now.saturating_sub(
                        start
                            .epoch_ns
                            .saturating_add(x.tick.saturating_mul(TICK_NS)),
                    ),
                );
                stats.deadline_misses += x.tick.saturating_sub(expected);
            }
            if stats.ticks == WARMUP_TICKS {
                alloc_count::start_counting();
            }
            on_state(&x);
            stats.ticks += 1;
            stats.tick = x.tick;
            expected = expected.max(x.tick.saturating_add(1));
            heart.tick(stats);
            continue;
        }
        let deadline = match start.mode {
            ClockMode::Realtime => (start.epoch_ns + (expected + 1) * TICK_NS).max(now_ns() + 1000),
            ClockMode::Lockstep => now_ns() + POLL_NS,
        };
        if wait_any(&[&input.event], deadline) == Woke::Timeout && start.mode == ClockMode::Realtime
        {
            let now = now_ns();
            if now >= start.epoch_ns + (expected + 1) * TICK_NS {
                // Declared missed only if nothing arrived in the meantime.
                if !input.sub.has_samples().unwrap_or(false) {
                    stats.deadline_misses += 1;
                    expected += 1;
                }
            }
            if now.saturating_sub(last_state_ns) > state_timeout_ns {
                stats.status |= heartbeat_status::STATE_MISSING;
            }
            if now > end_ns {
                break;
            }
        }
    }
    alloc_count::stop_counting();
    heart.send(stats, phase::FINAL);
}
