//! `auv run`: start the four services as four processes, wait until all are ready, fix
//! the epoch, show progress, stop everything at the end (SIGTERM, then SIGKILL after a
//! grace period), and report. A service that dies is named with how and when; the rest
//! are stopped in order (plant, controller, disturbance, then the recorder, so the
//! recording holds everything) and the run exits non-zero.
//!
//! The crate: `auv run`'s supervision, from a plain [`RunPlan`] (no command-line type):
//! spawning, readiness, the epoch, restarts, the fault injection plan and the fault
//! report ([`faults`]), the ledger, salvage. It may use `shared`, the simulator (a fault
//! report's fault-free reference) and the libraries of the services it supervises for
//! their constants and file formats; it never runs a service's loop in its own process.

mod children;
mod end;
mod excuse;
pub mod faults;
mod inject;
mod ledger;
mod monitor;
mod plan;
mod restart;
mod running;
mod salvage;
mod spawn;

use std::io::IsTerminal;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use auv_shared::messages::{
    clock_mode, phase, Command, Heartbeat, PlantState, Progress, Resume, RunControl, ServiceKind,
    Telemetry,
};
use auv_shared::rundir::RunDir;
use auv_shared::runtime::bus::{self, publish, Bus};
use auv_shared::runtime::clock::{now_ns, ClockMode, TICK_NS};
use auv_shared::runtime::instance::InstanceLock;
use auv_shared::runtime::names;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::scenario::{Evaluation, Scenario};

pub use children::{Child, Exit};
use end::{report, RunEnd};
use monitor::Monitor;
use plan::ready_within;
pub use plan::{RunPlan, VehicleLink};
use spawn::spawn_all;

/// Exit status when a service died during the run.
pub const EXIT_SERVICE_DIED: u8 = 3;
/// Exit status when the state diverged.
pub const EXIT_DIVERGED: u8 = 2;
/// Exit status when the run completed but the plant went without an admitted command
/// (failsafe or refused) on more than `max_no_command` of its ticks.
pub const EXIT_DEGRADED: u8 = 4;
/// A vehicle run that flew more than this share of its ticks without a position estimate
/// (x and y not controlled) is degraded.
pub const MAX_NO_POSITION: f64 = 0.05;
/// Exit status when the vehicle's preflight failed: nothing was armed.
pub const EXIT_PREFLIGHT: u8 = auv_vehicle::preflight::EXIT_PREFLIGHT;
/// Exit status after Ctrl-C / SIGTERM.
pub const EXIT_INTERRUPTED: u8 = 130;

#[derive(Debug)]
pub(crate) enum Ending {
    Completed,
    Died {
        name: &'static str,
        pid: i32,
        exit: Exit,
        t_s: f64,
    },
    Hung {
        name: &'static str,
        pid: i32,
        t_s: f64,
    },
    Interrupted,
    Timeout,
    /// Realtime: the run's planned time is over (and 2 s more) with the plant behind.
    Overrun {
        plant_t_s: f64,
    },
    /// The bridge could not start and the scenario requires it.
    BridgeFailed(String),
}

pub fn run(mut plan: RunPlan) -> Result<ExitCode> {
    // The bridge's options, checked before anything starts (what needs the network, a
    // port another process holds, shows when the bridge opens its session).
    if let Some(z) = &plan.bridge {
        if let Err(e) = auv_bridge::options::resolve(&plan.scenario, z) {
            if plan.scenario.bridge.required {
                return Err(e.context(
                    "the Zenoh bridge cannot start (--no-bridge, or [bridge] required = false, runs without it)",
                ));
            }
            eprintln!("auv: warning: the Zenoh bridge cannot start ({e:#}); the run goes on without remote monitoring (bridge.required = false)");
            plan.bridge = None;
        }
    }
    let s = &plan.scenario;
    if s.evaluation == Evaluation::Stage {
        bail!(
            "scenario {}: the stage scheme re-evaluates the controller inside the integrator, which only the \
             in-process simulator can do (auv sim); run a tick-scheme scenario on the stack",
            s.name
        );
    }
    let vehicle = &s.runtime.vehicle_id;
    // Atomic: of two runs of one vehicle started at once, exactly one gets past here.
    let _run_lock = InstanceLock::run(vehicle)?;
    let cleaned = bus::cleanup_dead_nodes();
    if cleaned > 0 {
        tracing::info!("cleaned up the resources of {cleaned} dead iceoryx2 node(s)");
    }
    let node_prefix = names::Topics::node_name(vehicle, "");
    let running = bus::live_nodes(&node_prefix);
    if !running.is_empty() {
        let list: Vec<String> = running
            .iter()
            .map(|(n, p)| format!("{n} (pid {p})"))
            .collect();
        bail!(
            "vehicle {vehicle} is already running on this machine: {}",
            list.join(", ")
        );
    }
    // The recorder claims the directory; refuse here already what it would refuse.
    RunDir::check(&plan.out, plan.overwrite)?;
    // Lockstep is a chain of wake-ups, one process after another: on an idle VM each pays
    // the idle-exit latency of a vCPU. While the run lasts, idle CPUs poll instead (PM QoS
    // 0, or the scenario's value), where permitted: measured 2.4x faster, and less CPU in
    // all (README, Performance).
    let _pm_qos = (plan.clock == ClockMode::Lockstep && plan.pm_qos)
        .then(|| {
            auv_shared::runtime::pm_qos::PmQos::hold(s.runtime.cpu_dma_latency_us.unwrap_or(0)).ok()
        })
        .flatten();

    let ending;
    let mut kids;
    let mut restarts = restart::Restarts::new(&s.supervision, plan.restart);
    let faults =
        auv_shared::faults::resolve_all(&s.faults, s.duration_s).map_err(anyhow::Error::msg)?;
    let mut driver = inject::FaultDriver::new(faults);
    let beats;
    let wall_s;
    let started;
    let claimed;
    let ticks = auv_sim::ticks_of(s.duration_s);
    {
        let bus = Bus::new(vehicle, "supervisor")?;
        let control = bus.publisher::<RunControl>(names::CONTROL)?;
        let heartbeats = bus.subscriber::<Heartbeat>(names::HEARTBEAT, 256)?;
        let telemetry = bus.subscriber::<Telemetry>(names::TELEMETRY, 64)?;
        let states = bus.subscriber::<PlantState>(names::STATE, 64)?;
        let resume = bus.publisher::<Resume>(names::RESUME)?;
        let recorded = RecorderGone {
            progress: bus.publisher::<Progress>(names::PROGRESS)?,
            event: bus.notifier(names::PROGRESS)?,
        };
        let stop = StopFlag::install()?;
        kids = spawn_all(&plan)?;
        let commands = bus.subscriber::<Command>(names::COMMAND, 64)?;
        let mut mon = Monitor::new(
            heartbeats,
            telemetry,
            states,
            std::io::stderr().is_terminal(),
        )
        .with_commands(commands);
        for k in &kids {
            if let Some(kind) = ServiceKind::from_name(k.name) {
                mon.expect(kind, k.pid as u32);
            }
        }

        // 1. Everyone ready.
        let with_bridge = kids.iter().any(|k| k.name == "bridge");
        let ready_within = ready_within(&plan);
        let ready = wait_ready(&mut mon, &stop, ready_within, with_bridge, |mon| {
            bridge_started(&mut kids).or_else(|| check_children(&mut kids, mon, None))
        });
        // A bridge that the scenario does not require may fail: then the run goes on
        // without it.
        let ready = match ready {
            Err(Ending::BridgeFailed(why)) if !s.bridge.required => {
                eprintln!("auv: warning: {why}; the run goes on without remote monitoring (bridge.required = false)");
                if let Some(b) = kids.iter().find(|k| k.name == "bridge") {
                    b.signal(libc::SIGKILL);
                }
                wait_ready(&mut mon, &stop, ready_within, false, |mon| {
                    check_children(&mut kids, mon, None)
                })
            }
            other => other,
        };
        // 2. The epoch, 3. the run.
        let epoch_ns = epoch(plan.clock);
        started = ready.is_ok();
        ending = match ready {
            Err(e) => e,
            Ok(()) => {
                let mode = match plan.clock {
                    ClockMode::Realtime => clock_mode::REALTIME,
                    ClockMode::Lockstep => clock_mode::LOCKSTEP,
                };
                publish(
                    &control,
                    RunControl {
                        epoch_ns,
                        ticks,
                        clock: mode,
                        _reserved: 0,
                    },
                );
                running::Running {
                    kids: &mut kids,
                    mon: &mut mon,
                    stop: &stop,
                    epoch_ns,
                    ticks,
                    clock: plan.clock,
                    vehicle: plan.vehicle_link.is_some(),
                    restarts: &mut restarts,
                    driver: &mut driver,
                    resume: &resume,
                    control: &control,
                    exe: std::env::current_exe().context("cannot find the auv executable")?,
                }
                .supervise()
            }
        };
        // The run's wall time ends here: the shutdown is not part of it.
        wall_s = now_ns().saturating_sub(epoch_ns) as f64 * 1e-9;
        mon.finish_line();
        shutdown(&mut kids, &mut mon, &recorded, &ending, s, plan.grace);
        mon.drain();
        beats = mon.beats();
        // The recorder claims the run directory before it says READY: until then the
        // directory is not ours to write or clean (another process may have taken it). A
        // run that started had every service READY, the recorder too: its directory was
        // claimed, whatever a restarted recorder that failed before READY says last.
        claimed = started || mon.phase(ServiceKind::Recorder) >= phase::READY;
    }
    // Everything stopped: clean up what killed processes left, and check nothing is left.
    bus::cleanup_dead_nodes();
    let leftovers = bus::services_with_prefix(names::Topics::new(vehicle).prefix());
    if !leftovers.is_empty() {
        tracing::warn!("iceoryx2 services left behind: {}", leftovers.join(", "));
    }
    let run = RunEnd {
        started,
        claimed,
        beats,
        wall_s,
        driver,
        restarts: restarts.counts,
    };
    report(&plan, &kids, &ending, ticks, &run)
}

/// Tick 0: 20 ms from now in realtime (every service is asleep on it by then), now in
/// lockstep.
fn epoch(clock: ClockMode) -> u64 {
    now_ns()
        + if clock == ClockMode::Realtime {
            20 * TICK_NS
        } else {
            0
        }
}

fn run_control(epoch_ns: u64, ticks: u64, clock: ClockMode) -> RunControl {
    let mode = match clock {
        ClockMode::Realtime => clock_mode::REALTIME,
        ClockMode::Lockstep => clock_mode::LOCKSTEP,
    };
    RunControl {
        epoch_ns,
        ticks,
        clock: mode,
        _reserved: 0,
    }
}

/// Wait until every ticking service says READY (and the bridge, for at most 5 s, if one is
/// expected). `check` reports a failure seen meanwhile (a child that died).
fn wait_ready(
    mon: &mut Monitor,
    stop: &StopFlag,
    timeout: Duration,
    bridge: bool,
    mut check: impl FnMut(&Monitor) -> Option<Ending>,
) -> Result<(), Ending> {
    let t0 = Instant::now();
    loop {
        mon.drain();
        if let Some(e) = check(mon) {
            return Err(e);
        }
        let bridge_pending = bridge
            && mon.phase(ServiceKind::Bridge) < phase::READY
            && t0.elapsed() < Duration::from_secs(5);
        if bridge && !bridge_pending && mon.phase(ServiceKind::Bridge) < phase::READY {
            return Err(Ending::BridgeFailed(
                "the Zenoh bridge was not ready within 5 s".into(),
            ));
        }
        if ServiceKind::TICKING
            .iter()
            .all(|k| mon.phase(*k) >= phase::READY)
            && !bridge_pending
        {
            return Ok(());
        }
        if stop.is_set() {
            return Err(Ending::Interrupted);
        }
        if !timeout.is_zero() && t0.elapsed() > timeout {
            return Err(Ending::Timeout);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// `auv start`: for services started one by one (systemd), wait until all four are READY,
/// then fix the epoch and exit. `timeout` zero waits forever.
pub fn start(s: &Scenario, clock: ClockMode, timeout: Duration) -> Result<ExitCode> {
    let vehicle = &s.runtime.vehicle_id;
    let _run_lock = InstanceLock::run(vehicle)?;
    let bus = Bus::new(vehicle, "starter")?;
    let control = bus.publisher::<RunControl>(names::CONTROL)?;
    let heartbeats = bus.subscriber::<Heartbeat>(names::HEARTBEAT, 256)?;
    let telemetry = bus.subscriber::<Telemetry>(names::TELEMETRY, 8)?;
    let states = bus.subscriber::<PlantState>(names::STATE, 8)?;
    let stop = StopFlag::install()?;
    let mut mon = Monitor::new(heartbeats, telemetry, states, false);
    match wait_ready(&mut mon, &stop, timeout, false, |_| None) {
        Ok(()) => {}
        Err(Ending::Interrupted) => return Ok(ExitCode::from(EXIT_INTERRUPTED)),
        Err(_) => {
            bail!("vehicle {vehicle}: the four services were not all ready within {timeout:?}")
        }
    }
    let ticks = auv_sim::ticks_of(s.duration_s);
    let epoch_ns = epoch(clock);
    publish(&control, run_control(epoch_ns, ticks, clock));
    // Keep the publisher until every service has taken the sample.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(2)
        && !ServiceKind::TICKING
            .iter()
            .all(|k| mon.phase(*k) >= phase::RUNNING)
    {
        mon.drain();
        std::thread::sleep(Duration::from_millis(5));
    }
    println!(
        "vehicle {vehicle}: scenario {} started, {ticks} ticks",
        s.name
    );
    Ok(ExitCode::SUCCESS)
}

/// Before the epoch: a bridge that exited has failed to start.
fn bridge_started(kids: &mut [Child]) -> Option<Ending> {
    let b = kids.iter_mut().find(|k| k.name == "bridge")?;
    if b.exit.is_none() && b.poll() {
        return Some(Ending::BridgeFailed(format!(
            "the Zenoh bridge (pid {}) {} before it was ready",
            b.pid,
            b.exit.expect("polled")
        )));
    }
    None
}

/// After the epoch the bridge may die without stopping the vehicle: say so once.
fn check_bridge(kids: &mut [Child], epoch_ns: Option<u64>) {
    if let Some(b) = kids.iter_mut().find(|k| k.name == "bridge") {
        let was_running = b.exit.is_none();
        if b.poll() && was_running {
            let t = epoch_ns
                .map(|e| format!(" at t = {:.3} s", now_ns().saturating_sub(e) as f64 * 1e-9))
                .unwrap_or_default();
            eprintln!(
                "auv: the Zenoh bridge (pid {}) {}{t}; the 1 kHz services go on without remote monitoring",
                b.pid,
                b.exit.expect("polled")
            );
        }
    }
}

/// A child that exited before its final heartbeat, or with a non-zero status, has died.
fn check_children(kids: &mut [Child], mon: &Monitor, epoch_ns: Option<u64>) -> Option<Ending> {
    check_bridge(kids, epoch_ns);
    for k in kids.iter_mut().filter(|k| k.name != "bridge") {
        let was_running = k.exit.is_none();
        if k.poll() && was_running {
            let exit = k.exit.expect("polled");
            let kind = ServiceKind::from_name(k.name).expect("a service name");
            let clean = exit == Exit::Code(0) && mon.phase(kind) == phase::FINAL;
            if !clean {
                let t_s = epoch_ns
                    .map(|e| now_ns().saturating_sub(e) as f64 * 1e-9)
                    .unwrap_or(0.0);
                return Some(Ending::Died {
                    name: k.name,
                    pid: k.pid,
                    exit,
                    t_s,
                });
            }
        }
    }
    None
}

/// The services keep their publishers until the recorder says it has everything (or 2 s);
/// a recorder that died cannot say it, so the supervisor does, and they leave at once.
struct RecorderGone {
    progress: bus::Pub<Progress>,
    event: bus::Notify,
}

impl RecorderGone {
    fn release(&self) {
        publish(&self.progress, Progress { tick: u64::MAX });
        let _ = self.event.notify();
    }
}

/// Stop what still runs: after a failure, first let the plant's failsafe act (it holds,
/// then zeroes tau after `command_timeout`), then the plant and its inputs together, then
/// the recorder once they have left their loops (it drains their last samples, writes what
/// it has and tells them it has everything), then the bridge.
fn shutdown(
    kids: &mut [Child],
    mon: &mut Monitor,
    recorded: &RecorderGone,
    ending: &Ending,
    s: &Scenario,
    grace: Duration,
) {
    let vehicle_side = ["plant", "controller", "disturbance"];
    match ending {
        Ending::Completed => {
            let until = Instant::now() + grace;
            while Instant::now() < until
                && kids
                    .iter_mut()
                    .filter(|k| k.name != "bridge")
                    .any(|k| !k.poll())
            {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        Ending::Died { .. } | Ending::Hung { .. } => {
            std::thread::sleep(Duration::from_secs_f64(
                s.runtime.command_timeout_ms * 1e-3 + 0.05,
            ));
        }
        Ending::Interrupted
        | Ending::Timeout
        | Ending::Overrun { .. }
        | Ending::BridgeFailed(_) => {}
    }
    if let Ending::Hung { pid, .. } = ending {
        // A stopped process does not act on SIGTERM.
        if let Some(k) = kids.iter().find(|k| k.pid == *pid) {
            k.signal(libc::SIGKILL);
        }
    }
    // SIGINT: the run is over (a SIGTERM is a `term` fault to a supervised plant).
    for k in kids.iter().filter(|k| vehicle_side.contains(&k.name)) {
        k.signal(libc::SIGINT);
    }
    // Until each has exited or sent its final heartbeat (at most 200 ms).
    let until = Instant::now() + Duration::from_millis(200);
    while Instant::now() < until {
        mon.drain();
        let left = kids
            .iter_mut()
            .filter(|k| vehicle_side.contains(&k.name))
            .all(|k| {
                k.poll()
                    || ServiceKind::from_name(k.name)
                        .is_some_and(|kind| mon.phase(kind) == phase::FINAL)
            });
        if left {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    if let Some(r) = kids.iter().find(|k| k.name == "recorder") {
        r.signal(libc::SIGINT);
    }
    let until = Instant::now() + grace;
    let mut released = false;
    while Instant::now() < until
        && kids
            .iter_mut()
            .filter(|k| k.name != "bridge")
            .any(|k| !k.poll())
    {
        if !released
            && kids
                .iter()
                .any(|k| k.name == "recorder" && k.exit.is_some())
        {
            recorded.release();
            released = true;
        }
        mon.drain();
        std::thread::sleep(Duration::from_millis(2));
    }
    for k in kids.iter_mut() {
        k.stop(grace);
    }
}
