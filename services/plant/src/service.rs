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

use anyhow::Result;
use auv_shared::alloc_count;
use auv_shared::limits::{admit_wrench, ActuatorLimits, AdmittedTau, AdmittedWrench};
use auv_shared::messages::{
    command_status, input_status, phase, plant_status, Command, DisturbanceWrench, PlantState,
    ServiceKind,
};
use auv_shared::model::Model;
use auv_shared::runtime::bus::{publish, Bus, Sub, Svc};
use auv_shared::runtime::clock::{now_ns, ClockMode, TICK_NS};
use auv_shared::runtime::core::ServiceCore;
use auv_shared::runtime::handshake::ProgressInput;
use auv_shared::runtime::names;
use auv_shared::runtime::stats::TickStats;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::wait::wait_any;
use auv_shared::scenario::Scenario;
use auv_shared::{State, Vector6, DT};
use iceoryx2::port::listener::Listener;

use crate::{Plant, PlantError};

/// In lockstep the plant waits when the recorder is this many ticks behind (its buffer
/// holds 4096).
pub const RECORDER_WINDOW: u64 = 1024;

/// How long lockstep waits for an input before it looks at the stop flag again.
const POLL_NS: u64 = 100_000_000;

/// Ticks after which allocation counting starts (connections are set up by then).
const WARMUP_TICKS: u64 = 3;

/// The latest admitted input of one kind and the tick it belongs to (the tick of a refused
/// one too: it ends the lockstep wait for that tick, and the last admitted value is held).
struct Latest<T> {
    value: T,
    tick: Option<u64>,
}

/// The plant's inputs: commands, disturbances, and the recorder's progress.
struct Inputs {
    cmd_sub: Sub<Command>,
    cmd_ev: Listener<Svc>,
    dist_sub: Sub<DisturbanceWrench>,
    dist_ev: Listener<Svc>,
    progress: ProgressInput,
    cmd: Latest<AdmittedTau>,
    dist: Latest<AdmittedWrench>,
    recorded: Option<u64>,
}

impl Inputs {
    fn open(bus: &Bus) -> Result<Self> {
        Ok(Self {
            cmd_sub: bus.subscriber::<Command>(names::COMMAND, 64)?,
            cmd_ev: bus.listener(names::COMMAND)?,
            dist_sub: bus.subscriber::<DisturbanceWrench>(names::DISTURBANCE, 64)?,
            dist_ev: bus.listener(names::DISTURBANCE)?,
            progress: ProgressInput::open(bus)?,
            cmd: Latest {
                value: AdmittedTau::ZERO,
                tick: None,
            },
            dist: Latest {
                value: AdmittedWrench::ZERO,
                tick: None,
            },
            recorded: None,
        })
    }

    /// Take every queued input; keep the newest admitted one of each kind. The plant
    /// enforces the actuator box whatever it is told (thrusters cannot do more).
    fn drain(&mut self, limits: &ActuatorLimits, stats: &mut TickStats, msg: &mut PlantState) {
        while let Ok(Some(s)) = self.cmd_sub.receive() {
            let c = s.payload();
            if self.cmd.tick.is_some_and(|t| c.tick <= t) {
                continue;
            }
            match limits.admit(&Vector6::from(c.tau)) {
                Ok(tau) if c.status & command_status::FAULT == 0 => {
                    self.cmd = Latest {
                        value: tau,
                        tick: Some(c.tick),
                    };
                    stats.record_loop_latency(c.publish_ns.saturating_sub(c.state_publish_ns));
                }
                _ => {
                    stats.rejected += 1;
                    msg.input_status |= input_status::COMMAND_REJECTED;
                    self.cmd.tick = Some(c.tick);
                }
            }
        }
        while let Ok(Some(s)) = self.dist_sub.receive() {
            let d = s.payload();
            if self.dist.tick.is_some_and(|t| d.tick <= t) {
                continue;
            }
            match admit_wrench(&Vector6::from(d.wrench)) {
                Ok(w) => {
                    self.dist = Latest {
                        value: w,
                        tick: Some(d.tick),
                    }
                }
                Err(_) => {
                    stats.rejected += 1;
                    self.dist.tick = Some(d.tick);
                }
            }
        }
        while let Ok(Some(s)) = self.progress.sub.receive() {
            self.recorded = Some(s.payload().tick);
        }
    }

    /// Lockstep: the command and the disturbance of tick k-1 are in, and the recorder is
    /// at most [`RECORDER_WINDOW`] ticks behind.
    fn ready_for(&self, k: u64) -> bool {
        let inputs = self.cmd.tick >= Some(k - 1) && self.dist.tick >= Some(k - 1);
        inputs && (k <= RECORDER_WINDOW || self.recorded.is_some_and(|r| r + RECORDER_WINDOW >= k))
    }

    fn wait(&self, deadline_ns: u64) {
        wait_any(
            &[&self.cmd_ev, &self.dist_ev, &self.progress.event],
            deadline_ns,
        );
    }
}

pub fn run(scenario: &Scenario, stop: &StopFlag) -> Result<()> {
    let rt = &scenario.runtime;
    let mut core = ServiceCore::new(rt, ServiceKind::Plant)?;
    let state_pub = core.bus.publisher::<PlantState>(names::STATE)?;
    let state_ev = core.bus.notifier(names::STATE)?;
    let mut inputs = Inputs::open(&core.bus)?;
    let model = Model::new(scenario.vehicle.clone())?;
    let limits = scenario.actuator.limits();
    let x0 = State::new(
        Vector6::from(scenario.initial.eta),
        Vector6::from(scenario.initial.nu),
    );
    let mut plant = Plant::new(model, limits, x0);
    let timeout_ticks = (rt.command_timeout_ms * 1e-3 / DT).round() as u64;
    let phase_ns = rt.phase_us.plant as u64 * 1000;
    let start = core.await_start(stop)?;
    let stats = &mut core.stats;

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
                if !stats.sleep_to_tick(start.epoch_ns + k * TICK_NS + phase_ns) {
                    continue; // woken by a signal: look at the stop flag
                }
                inputs.drain(&limits, stats, &mut msg);
            }
            ClockMode::Lockstep => loop {
                inputs.drain(&limits, stats, &mut msg);
                if inputs.ready_for(k) || stop.is_set() {
                    break;
                }
                inputs.wait(now_ns() + POLL_NS);
            },
        }
        if stop.is_set() {
            break;
        }
        // 2. Choose the inputs of the step k-1 -> k.
        msg.input_status &= input_status::COMMAND_REJECTED;
        let tau = select(
            &inputs.cmd,
            k,
            timeout_ticks,
            &mut msg.input_status,
            input_status::STALE_COMMAND,
            input_status::FAILSAFE,
            AdmittedTau::ZERO,
        );
        let d = select(
            &inputs.dist,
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
        msg.command_tick = inputs.cmd.tick.unwrap_or(u64::MAX);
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
        core.heart.tick(stats);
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
    core.heart.send(stats, phase::FINAL);
    inputs.progress.linger(&core.heart, stats);
    Ok(())
}

fn fill(msg: &mut PlantState, plant: &Plant, k: u64) {
    msg.tick = k;
    msg.eta = plant.state().eta.into();
    msg.nu = plant.state().nu.into();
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
