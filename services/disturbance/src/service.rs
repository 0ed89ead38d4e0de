//! The disturbance injector as a 1 kHz process: one tick per plant state `x_k`, publishing
//! `d_k` at once.

use std::time::Duration;

use anyhow::Result;
use auv_shared::messages::{heartbeat_status, DisturbanceWrench, ServiceKind};
use auv_shared::runtime::bus::{publish, Bus};
use auv_shared::runtime::follower::{follow, StateInput};
use auv_shared::runtime::handshake::{await_start, ProgressInput};
use auv_shared::runtime::heart::Heart;
use auv_shared::runtime::stats::TickStats;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::{names, rt_setup};
use auv_shared::scenario::Scenario;
use auv_shared::{State, Vector6, DT};

use crate::{AnyDisturbance, Disturbance};

pub fn run(scenario: &Scenario, stop: &StopFlag) -> Result<()> {
    let rt = &scenario.runtime;
    let bus = Bus::new(&rt.vehicle_id, "disturbance")?;
    let input = StateInput::open(&bus)?;
    let d_pub = bus.publisher::<DisturbanceWrench>(names::DISTURBANCE)?;
    let d_ev = bus.notifier(names::DISTURBANCE)?;
    let progress = ProgressInput::open(&bus)?;
    let heart = Heart::new(&bus, ServiceKind::Disturbance)?;
    let mut stats = TickStats::new();
    for w in rt_setup::apply(rt) {
        tracing::warn!("disturbance: {w}");
        stats.status |= heartbeat_status::RT_DEGRADED;
    }
    let mut disturbance = AnyDisturbance::from_scenario(scenario);
    let start = await_start(
        &bus,
        &heart,
        &stats,
        stop,
        Duration::from_secs_f64(rt.start_timeout_s),
    )?;
    let state_timeout_ns = (rt.state_timeout_ms * 1e6) as u64;

    follow(
        &input,
        &start,
        stop,
        &mut stats,
        &heart,
        state_timeout_ns,
        |x| {
            let state = State::new(Vector6::from(x.eta), Vector6::from(x.nu));
            let d = disturbance.wrench(x.tick as f64 * DT, &state);
            publish(
                &d_pub,
                DisturbanceWrench {
                    tick: x.tick,
                    status: 0,
                    _reserved: 0,
                    wrench: d.into(),
                },
            );
            let _ = d_ev.notify();
        },
    );
    progress.linger(&heart, &stats);
    Ok(())
}
