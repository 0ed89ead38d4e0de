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

/// The latest admitted input of one kind and the tick it belongs to, and the tick of the
/// latest one seen at all (a refused one too: it ends the lockstep wait for its tick, but
/// only admitted inputs are fresh, so a controller that keeps faulting ends in failsafe).
struct Latest<T> {
    value: T,
    tick: Option<u64>,
    seen: Option<u64>,
}

impl<T> Latest<T> {
    fn new(zero: T) -> Self {
        Self {
            value: zero,
            tick: None,
            seen: None,
        }
    }

    /// Whether an input of `tick` is news: newer than anything seen, and not from the
    /// future (only ticks up to k-1 can exist for the step k-1 -> k).
    fn is_news(&self, tick: u64, k: u64) -> bool {
        tick < k && self.seen.is_none_or(|t| tick > t)
    }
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
            cmd: Latest::new(AdmittedTau::ZERO),
            dist: Latest::new(AdmittedWrench::ZERO),
            recorded: None,
        })
    }

    /// Take every queued input for the step k-1 -> k; keep the newest admitted one of each
    /// kind. An input claiming a tick the plant has not published yet is refused. The plant
    /// enforces the actuator box whatever it is told (thrusters cannot do more).
    fn drain(
        &mut self,
        k: u64,
        limits: &ActuatorLimits,
        stats: &mut TickStats,
        msg: &mut PlantState,
    ) {
        while let Ok(Some(s)) = self.cmd_sub.receive() {
            let c = s.payload();
            if c.tick >= k {
                stats.rejected += 1;
                msg.input_status |= input_status::COMMAND_REJECTED;
                continue;
            }
            if !self.cmd.is_news(c.tick, k) {
                continue;
            }
            self.cmd.seen = Some(c.tick);
            match limits.admit(&Vector6::from(c.tau)) {
                Ok(tau) if c.status & command_status::FAULT == 0 => {
                    self.cmd.value = tau;
                    self.cmd.tick = Some(c.tick);
                    stats.record_loop_latency(c.publish_ns.saturating_sub(c.state_publish_ns));
                }
                _ => {
                    stats.rejected += 1;
                    msg.input_status |= input_status::COMMAND_REJECTED;
                }
            }
        }
        while let Ok(Some(s)) = self.dist_sub.receive() {
            let d = s.payload();
            if !self.dist.is_news(d.tick, k) {
                if d.tick >= k {
                    stats.rejected += 1;
                }
                continue;
            }
            self.dist.seen = Some(d.tick);
            match admit_wrench(&Vector6::from(d.wrench)) {
                Ok(w) => {
                    self.dist.value = w;
                    self.dist.tick = Some(d.tick);
                }
                Err(_) => stats.rejected += 1,
            }
        }
        while let Ok(Some(s)) = self.progress.sub.receive() {
            self.recorded = Some(s.payload().tick);
        }
    }

    /// Lockstep: the command and the disturbance of tick k-1 are in (admitted or not), and
    /// the recorder is at most [`RECORDER_WINDOW`] ticks behind (or has finished: its last
    /// progress is `u64::MAX`).
    fn ready_for(&self, k: u64) -> bool {
        let inputs = self.cmd.seen >= Some(k - 1) && self.dist.seen >= Some(k - 1);
        let recorder = k <= RECORDER_WINDOW
            || self
                .recorded
                .is_some_and(|r| r.saturating_add(RECORDER_WINDOW) >= k);
        inputs && recorder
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
    let mut overran = false;
    while k <= start.ticks && !stop.is_set() {
        if k == WARMUP_TICKS {
            alloc_count::start_counting();
        }
        // 1. Wait for tick k: the wall clock, or the inputs of tick k-1.
        match start.mode {
            ClockMode::Realtime => {
                let Some(late) = stats.sleep_to_tick(start.epoch_ns + k * TICK_NS + phase_ns)
                else {
                    continue; // woken by a signal: look at the stop flag
                };
                overran = late > TICK_NS;
                inputs.drain(k, &limits, stats, &mut msg);
            }
            ClockMode::Lockstep => loop {
                inputs.drain(k, &limits, stats, &mut msg);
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
        // One miss per tick: woken past the next tick, or an input not there in time.
        if overran
            || msg.input_status & (input_status::STALE_COMMAND | input_status::STALE_DISTURBANCE)
                != 0
        {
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
    // `drain` keeps only ticks below k, so `k - 1 - t` cannot underflow.
    match latest.tick {
        Some(t) if t + 1 == k => latest.value,
        Some(t) if (k - 1).saturating_sub(t) <= timeout_ticks => {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn latest(tick: Option<u64>, seen: Option<u64>) -> Latest<f64> {
        Latest {
            value: 7.0,
            tick,
            seen,
        }
    }

    fn pick(l: &Latest<f64>, k: u64) -> (f64, u32) {
        let mut status = 0;
        let v = select(
            l,
            k,
            20,
            &mut status,
            input_status::STALE_COMMAND,
            input_status::FAILSAFE,
            0.0,
        );
        (v, status)
    }

    #[test]
    fn fresh_held_then_failsafe() {
        assert_eq!(pick(&latest(Some(9), Some(9)), 10), (7.0, 0));
        assert_eq!(
            pick(&latest(Some(9), Some(9)), 15),
            (7.0, input_status::STALE_COMMAND)
        );
        assert_eq!(
            pick(&latest(Some(9), Some(9)), 30),
            (7.0, input_status::STALE_COMMAND)
        );
        assert_eq!(
            pick(&latest(Some(9), Some(9)), 31),
            (0.0, input_status::STALE_COMMAND | input_status::FAILSAFE)
        );
        assert_eq!(
            pick(&latest(None, None), 5),
            (0.0, input_status::STALE_COMMAND)
        );
    }

    #[test]
    fn refused_commands_are_never_fresh_so_a_faulting_controller_ends_in_failsafe() {
        // Commands of ticks 10..40 all refused: seen advances, the admitted tick stays at 9.
        let l = latest(Some(9), Some(40));
        assert_eq!(pick(&l, 11).1, input_status::STALE_COMMAND);
        assert_eq!(
            pick(&l, 41),
            (0.0, input_status::STALE_COMMAND | input_status::FAILSAFE)
        );
    }

    #[test]
    fn inputs_from_the_future_or_the_past_are_not_news() {
        let l = latest(Some(9), Some(9));
        assert!(l.is_news(10, 11));
        assert!(!l.is_news(11, 11), "a tick the plant has not published yet");
        assert!(!l.is_news(u64::MAX, 11));
        assert!(!l.is_news(9, 11) && !l.is_news(3, 11));
    }
}
