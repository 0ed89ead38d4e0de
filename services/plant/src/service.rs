//! The plant as a 1 kHz process: publishes `x_k`, integrates `x_k -> x_k+1` with `tau_k`
//! and `d_k`.
//!
//! - lockstep: waits for the command and the disturbance of tick k (and for the recorder
//!   when it falls more than [`RECORDER_WINDOW`] ticks behind), so the numbers are those of
//!   `auv sim`.
//! - realtime: tick k at `epoch + k ms + phase`. An input that has not arrived by then is
//!   stale: the last one is held (zero-order hold) and a deadline miss is counted. After
//!   `command_timeout` without a fresh command, failsafe: tau = 0, flagged, until fresh
//!   commands return. A stale disturbance becomes zero after the same timeout. A command
//!   that is non-finite or flagged faulty is rejected and counted, never integrated.

use std::time::Duration;

use anyhow::Result;
use auv_shared::alloc_count;
use auv_shared::limits::{admit_wrench, AdmittedTau, AdmittedWrench};
use auv_shared::messages::{
    command_status, input_status, phase, plant_status, Command, DisturbanceWrench, PlantState,
    Progress, ServiceKind,
};
use auv_shared::model::Model;
use auv_shared::runtime::bus::{publish, Bus, Sub};
use auv_shared::runtime::clock::{now_ns, sleep_until_ns, ClockMode, TICK_NS};
use auv_shared::runtime::handshake::{await_start, linger_until_recorded};
use auv_shared::runtime::heart::Heart;
use auv_shared::runtime::stats::TickStats;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::wait::{wait_any, Woke};
use auv_shared::runtime::{names, rt_setup};
use auv_shared::scenario::Scenario;
use auv_shared::{State, Vector6};

use crate::{Plant, PlantError};

/// In lockstep the plant waits when the recorder is this many ticks behind (its buffer
/// holds 4096).
pub const RECORDER_WINDOW: u64 = 1024;

/// How long lockstep waits for an input before it looks at the stop flag again.
const POLL_NS: u64 = 100_000_000;

/// Ticks after which allocation counting starts (connections are set up by then).
const WARMUP_TICKS: u64 = 3;

/// The latest admitted input of one kind and the tick it belongs to.
struct Latest<T> {
    value: T,
    tick: Option<u64>,
}

pub fn run(scenario: &Scenario, stop: &StopFlag) -> Result<()> {
    let rt = &scenario.runtime;
    let bus = Bus::new(&rt.vehicle_id, "plant")?;
    let state_pub = bus.publisher::<PlantState>(names::STATE)?;
    let state_ev = bus.notifier(names::STATE)?;
    let cmd_sub = bus.subscriber::<Command>(names::COMMAND, 64)?;
    let cmd_ev = bus.listener(names::COMMAND)?;
    let dist_sub = bus.subscriber::<DisturbanceWrench>(names::DISTURBANCE, 64)?;
    let dist_ev = bus.listener(names::DISTURBANCE)?;
    let progress_sub = bus.subscriber::<Progress>(names::PROGRESS, 64)?;
    let progress_ev = bus.listener(names::PROGRESS)?;
    let heart = Heart::new(&bus, ServiceKind::Plant)?;
    let mut stats = TickStats::new();
    for w in rt_setup::apply(rt) {
        tracing::warn!("plant: {w}");
        stats.status |= auv_shared::messages::heartbeat_status::RT_DEGRADED;
    }
    let model = Model::new(scenario.vehicle.clone())?;
    let limits = scenario.actuator.limits();
    let x0 = State::new(
        Vector6::from(scenario.initial.eta),
        Vector6::from(scenario.initial.nu),
    );
    let mut plant = Plant::new(model, limits, x0);
    let timeout_ticks = (rt.command_timeout_ms * 1e-3 / auv_shared::DT).round() as u64;
    let phase_ns = rt.phase_us.plant as u64 * 1000;

    let start = await_start(
        &bus,
        &heart,
        &stats,
        stop,
        Duration::from_secs_f64(rt.start_timeout_s),
    )?;
    let mut cmd = Latest {
        value: AdmittedTau::ZERO,
        tick: None,
    };
    let mut dist = Latest {
        value: AdmittedWrench::ZERO,
        tick: None,
    };
    let mut recorded: Option<u64> = None;
    let mut msg = PlantState {
        command_tick: u64::MAX,
        ..Default::default()
    };
    fill(&mut msg, &plant, 0);
    msg.publish_ns = now_ns();
    publish(&state_pub, msg);
    let _ = state_ev.notify();

    let mut k = 1;
    while k <= start.ticks && !stop.is_set() {
        if k == WARMUP_TICKS {
            alloc_count::start_counting();
        }
        // 1. Wait for tick k: the wall clock, or the inputs of tick k-1.
        match start.mode {
            ClockMode::Realtime => {
                let due = start.epoch_ns + k * TICK_NS + phase_ns;
                sleep_until_ns(due);
                let now = now_ns();
                if now < due {
                    continue; // woken by a signal: look at the stop flag
                }
                stats.record_lateness(now - due);
                if now - due > TICK_NS {
                    stats.deadline_misses += 1;
                }
                drain(
                    &limits,
                    &cmd_sub,
                    &dist_sub,
                    &progress_sub,
                    &mut cmd,
                    &mut dist,
                    &mut recorded,
                    &mut stats,
                    &mut msg,
                );
            }
            ClockMode::Lockstep => loop {
                drain(
                    &limits,
                    &cmd_sub,
                    &dist_sub,
                    &progress_sub,
                    &mut cmd,
                    &mut dist,
                    &mut recorded,
                    &mut stats,
                    &mut msg,
                );
                let inputs = cmd.tick >= Some(k - 1) && dist.tick >= Some(k - 1);
                let recorder_ok =
                    k <= RECORDER_WINDOW || recorded.is_some_and(|r| r + RECORDER_WINDOW >= k);
                if (inputs && recorder_ok) || stop.is_set() {
                    break;
                }
                if wait_any(&[&cmd_ev, &dist_ev, &progress_ev], now_ns() + POLL_NS) == Woke::Timeout
                {
                    continue;
                }
            },
        }
        if stop.is_set() {
            break;
        }
        // 2. Choose the inputs of the step k-1 -> k.
        msg.input_status &= input_status::COMMAND_REJECTED;
        let tau = select(
            &cmd,
            k,
            timeout_ticks,
            &mut msg.input_status,
            input_status::STALE_COMMAND,
            input_status::FAILSAFE,
            AdmittedTau::ZERO,
        );
        let d = select(
            &dist,
            k,
            timeout_ticks,
            &mut msg.input_status,
            input_status::STALE_DISTURBANCE,
            input_status::DISTURBANCE_TIMEOUT,
            AdmittedWrench::ZERO,
        );
        if msg.input_status & (input_status::STALE_COMMAND | input_status::STALE_DISTURBANCE) != 0 {
            stats.deadline_misses += 1;
        }
        msg.command_tick = cmd.tick.unwrap_or(u64::MAX);
        msg.tau_applied = (*tau.get()).into();
        msg.d_applied = (*d.get()).into();
        // 3. Integrate and publish x_k.
        let result = plant.step(&tau, &d);
        fill(&mut msg, &plant, k);
        match result {
            Ok(()) => {}
            Err(PlantError::Diverged) => msg.status |= plant_status::DIVERGED | plant_status::FINAL,
            Err(PlantError::Singular(_)) => {
                msg.status |= plant_status::SINGULAR | plant_status::DIVERGED | plant_status::FINAL
            }
        }
        if k == start.ticks {
            msg.status |= plant_status::FINAL;
        }
        msg.publish_ns = now_ns();
        publish(&state_pub, msg);
        let _ = state_ev.notify();
        stats.ticks += 1;
        stats.tick = k;
        heart.tick(&stats);
        msg.input_status &= !input_status::COMMAND_REJECTED;
        if msg.status & plant_status::FINAL != 0 {
            break;
        }
        k += 1;
    }
    alloc_count::stop_counting();
    if msg.status & plant_status::FINAL == 0 {
        // Stopped early: the last state says so.
        msg.status |= plant_status::FINAL;
        publish(&state_pub, msg);
        let _ = state_ev.notify();
    }
    heart.send(&stats, phase::FINAL);
    linger_until_recorded(&progress_sub, &progress_ev, &heart, &stats);
    Ok(())
}

fn fill(msg: &mut PlantState, plant: &Plant, k: u64) {
    msg.tick = k;
    msg.eta = plant.state().eta.into();
    msg.nu = plant.state().nu.into();
}

/// Take every queued input; keep the newest admitted one of each kind.
#[allow(clippy::too_many_arguments)]
fn drain(
    limits: &auv_shared::limits::ActuatorLimits,
    cmd_sub: &Sub<Command>,
    dist_sub: &Sub<DisturbanceWrench>,
    progress_sub: &Sub<Progress>,
    cmd: &mut Latest<AdmittedTau>,
    dist: &mut Latest<AdmittedWrench>,
    recorded: &mut Option<u64>,
    stats: &mut TickStats,
    msg: &mut PlantState,
) {
    while let Ok(Some(s)) = cmd_sub.receive() {
        let c = s.payload();
        if cmd.tick.is_some_and(|t| c.tick <= t) {
            continue;
        }
        // The plant enforces the actuator box whatever it is told (thrusters cannot do more).
        match limits.admit(&Vector6::from(c.tau)) {
            Ok(tau) if c.status & command_status::FAULT == 0 => {
                *cmd = Latest {
                    value: tau,
                    tick: Some(c.tick),
                };
                stats.record_loop_latency(c.publish_ns.saturating_sub(c.state_publish_ns));
            }
            _ => {
                stats.rejected += 1;
                msg.input_status |= input_status::COMMAND_REJECTED;
                // A refused command still ends the lockstep wait for its tick; the last
                // admitted command is held.
                cmd.tick = Some(c.tick);
            }
        }
    }
    while let Ok(Some(s)) = dist_sub.receive() {
        let d = s.payload();
        if dist.tick.is_some_and(|t| d.tick <= t) {
            continue;
        }
        match admit_wrench(&Vector6::from(d.wrench)) {
            Ok(w) => {
                *dist = Latest {
                    value: w,
                    tick: Some(d.tick),
                }
            }
            Err(_) => {
                stats.rejected += 1;
                dist.tick = Some(d.tick);
            }
        }
    }
    while let Ok(Some(s)) = progress_sub.receive() {
        *recorded = Some(s.payload().tick);
    }
}

/// The input for the step k-1 -> k: fresh if it belongs to tick k-1, else held, else (after
/// the timeout) `zero`.
fn select<T: Copy>(
    latest: &Latest<T>,
    k: u64,
    timeout_ticks: u64,
    status: &mut u32,
    stale: u32,
    timed_out: u32,
    zero: T,
) -> T {
    match latest.tick {
        Some(t) if t + 1 == k => latest.value,
        Some(t) if k - 1 - t.min(k - 1) <= timeout_ticks => {
            *status |= stale;
            latest.value
        }
        None if k <= timeout_ticks => {
            *status |= stale;
            zero
        }
        _ => {
            *status |= stale | timed_out;
            zero
        }
    }
}
