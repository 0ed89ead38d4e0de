//! `auv run`: start the four services as four processes, wait until all are ready, fix
//! the epoch, show progress, stop everything at the end (SIGTERM, then SIGKILL after a
//! grace period), and report. A service that dies is named with how and when; the rest
//! are stopped in order (plant, controller, disturbance, then the recorder, so the
//! recording holds everything) and the run exits non-zero.

mod children;
mod excuse;
mod inject;
mod ledger;
mod monitor;
mod restart;
mod running;
mod salvage;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use auv_shared::input_faults;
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
use auv_shared::scenario::{Evaluation, Restart, Scenario};
use auv_shared::summary::RunSummary;

pub use children::{Child, Exit};
use monitor::Monitor;

/// How long the services may take to be ready: 30 s, and on a vehicle run as long again
/// as the vehicle service may wait for ArduSub's estimate, and its checks.
fn ready_within(plan: &RunPlan) -> Duration {
    Duration::from_secs(30)
        + plan.vehicle_link.as_ref().map_or(Duration::ZERO, |v| {
            Duration::from_secs_f64(v.position_wait_s) + Duration::from_secs(15)
        })
}

/// `--vehicle-link`: the vehicle service in the plant's place.
#[derive(Clone, Debug)]
pub struct VehicleLink {
    pub url: String,
    /// `--arm`.
    pub arm: bool,
    /// `--position-wait` (s).
    pub position_wait_s: f64,
}

pub struct RunPlan {
    /// What to pass as `--scenario` to the services (a built-in name or a path).
    pub scenario_arg: String,
    pub scenario: Scenario,
    pub duration_override: Option<f64>,
    /// `--ramp` (or a vehicle run's default), passed on to the services.
    pub ramp_override: Option<f64>,
    /// `--controller`, passed on to the services.
    pub controller_override: Option<String>,
    pub clock: ClockMode,
    pub out: PathBuf,
    pub grace: Duration,
    /// Start the Zenoh bridge with these options (None: no bridge).
    pub bridge: Option<crate::cli::ZenohArgs>,
    /// Replace an earlier run's files in `out`.
    pub overwrite: bool,
    /// A run with more ticks than this fraction without an admitted command (failsafe or
    /// refused) exits with [`EXIT_DEGRADED`].
    pub max_no_command: f64,
    /// `--restart`: one policy for every service, over `[supervision]`.
    pub restart: Option<Restart>,
    /// `--fault` specs, passed on to every service (each takes its own).
    pub cli_faults: Vec<String>,
    /// Lockstep: hold PM QoS while the run lasts (`--no-pm-qos` clears it).
    pub pm_qos: bool,
    /// `--vehicle-link URL` (and `--arm`): the plant's place is the vehicle service's.
    pub vehicle_link: Option<VehicleLink>,
}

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
/// Exit status after Ctrl-C / SIGTERM.
pub const EXIT_INTERRUPTED: u8 = 130;

#[derive(Debug)]
enum Ending {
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
        let overrides = crate::command::service::bridge_overrides(z);
        if let Err(e) = auv_bridge::options::resolve(&plan.scenario, &overrides) {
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
    let ticks = crate::sim::ticks_of(s.duration_s);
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

/// What the report needs to know of how far the run got.
struct RunEnd {
    /// The epoch was published.
    started: bool,
    /// The recorder claimed the run directory.
    claimed: bool,
    /// The last heartbeat of each service.
    beats: Vec<Heartbeat>,
    /// From the epoch to the end of supervision (the shutdown excluded).
    wall_s: f64,
    /// What was seen of the faults.
    driver: inject::FaultDriver,
    /// Restarts per service.
    restarts: std::collections::BTreeMap<String, u32>,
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
    let ticks = crate::sim::ticks_of(s.duration_s);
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

fn spawn_all(plan: &RunPlan) -> Result<Vec<Child>> {
    let exe = std::env::current_exe().context("cannot find the auv executable")?;
    let mut kids = Vec::new();
    for name in ["plant", "controller", "disturbance", "recorder"] {
        let mut args = vec![
            "service".to_string(),
            name.to_string(),
            "--scenario".to_string(),
            plan.scenario_arg.clone(),
            "--vehicle".to_string(),
            plan.scenario.runtime.vehicle_id.clone(),
        ];
        if let Some(d) = plan.duration_override {
            args.extend(["--duration".to_string(), d.to_string()]);
        }
        if let Some(r) = plan.ramp_override {
            args.extend(["--ramp".to_string(), r.to_string()]);
        }
        if plan.vehicle_link.is_some() {
            // The vehicle service may wait for ArduSub's estimate before it is ready:
            // the others wait for the run as long as the supervisor does.
            args.extend([
                "--wait-start".to_string(),
                ready_within(plan).as_secs_f64().to_string(),
            ]);
        }
        if let Some(c) = &plan.controller_override {
            args.extend(["--controller".to_string(), c.clone()]);
        }
        for f in &plan.cli_faults {
            args.extend(["--fault".to_string(), f.clone()]);
        }
        if let (Some(v), "plant") = (&plan.vehicle_link, name) {
            // The plant's role, the vehicle service's process.
            args[1] = "vehicle".to_string();
            args.extend(["--vehicle-link".to_string(), v.url.clone()]);
            if v.arm {
                args.push("--arm".to_string());
            }
            args.extend(["--position-wait".to_string(), v.position_wait_s.to_string()]);
            // Whether the vehicle steps is checked against the clock before it is armed.
            let clock = match plan.clock {
                ClockMode::Realtime => "realtime",
                ClockMode::Lockstep => "lockstep",
            };
            args.extend(["--clock".to_string(), clock.to_string()]);
            // Where its `vehicle-link.json` goes.
            args.extend(["--out".to_string(), plan.out.display().to_string()]);
        }
        if name == "recorder" {
            args.extend(["--out".to_string(), plan.out.display().to_string()]);
            // The formats as `auv run` resolved them (its `--record` over the scenario's).
            args.extend([
                "--record".to_string(),
                plan.scenario.recording.formats.join(","),
            ]);
            if plan.overwrite {
                args.push("--overwrite".to_string());
            }
        }
        match Child::spawn(name, &exe, &args) {
            Ok(c) => kids.push(c),
            Err(e) => {
                for k in kids.iter_mut() {
                    k.stop(Duration::from_secs(1));
                }
                return Err(e);
            }
        }
    }
    if let Some(z) = &plan.bridge {
        let mut args = vec![
            "service".to_string(),
            "bridge".to_string(),
            "--scenario".to_string(),
            plan.scenario_arg.clone(),
            "--vehicle".to_string(),
            plan.scenario.runtime.vehicle_id.clone(),
        ];
        // What `auv/<id>/info` tells of the run: its length as run.
        if let Some(d) = plan.duration_override {
            args.extend(["--duration".to_string(), d.to_string()]);
        }
        if let Some(f) = &z.zenoh_config {
            args.extend(["--zenoh-config".to_string(), f.display().to_string()]);
        }
        if let Some(l) = &z.zenoh_listen {
            args.extend(["--zenoh-listen".to_string(), l.clone()]);
        }
        if let Some(r) = z.bridge_rate {
            args.extend(["--bridge-rate".to_string(), r.to_string()]);
        }
        if let Some(k) = &z.signing_key {
            args.extend(["--signing-key".to_string(), k.display().to_string()]);
        }
        if z.ros2 {
            args.push("--ros2".to_string());
        }
        if let Some(d) = z.ros2_domain {
            args.extend(["--ros2-domain".to_string(), d.to_string()]);
        }
        if let Some(c) = &z.ros2_connect {
            args.extend(["--ros2-connect".to_string(), c.clone()]);
        }
        if let Some(f) = &z.ros2_config {
            args.extend(["--ros2-config".to_string(), f.display().to_string()]);
        }
        match Child::spawn("bridge", &exe, &args) {
            Ok(c) => kids.push(c),
            Err(e) => {
                tracing::warn!("the Zenoh bridge did not start ({e:#}); the stack runs without it")
            }
        }
    }
    Ok(kids)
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

fn report(
    plan: &RunPlan,
    kids: &[Child],
    ending: &Ending,
    planned_ticks: u64,
    run: &RunEnd,
) -> Result<ExitCode> {
    let out = &plan.out;
    if !run.started {
        // Nothing ran: leave the directory as it was (without the recorder's empty files,
        // if it claimed it), so the same --out works next time.
        if run.claimed {
            if let Ok(dir) = RunDir::reopen(out) {
                dir.discard();
            }
        }
        return ending_status(ending, false);
    }
    if !run.claimed {
        eprintln!(
            "auv: no recording: the recorder never claimed {}",
            out.display()
        );
        return ending_status(ending, true);
    }
    let recorder = kids.iter().find(|k| k.name == "recorder");
    let recorder_clean = recorder.is_some_and(|k| k.exit == Some(Exit::Code(0)));
    let written: Option<RunSummary> = auv_shared::fs_bounded::read_to_string_bounded(
        &out.join("summary.json"),
        auv_shared::fs_bounded::SMALL,
    )
    .ok()
    .and_then(|t| serde_json::from_str(&t).ok());
    let mut salvaged = false;
    let mut sum = match written {
        // Written whole by the recorder (which may still have been killed in teardown).
        Some(sum) if recorder_clean || sum.complete => sum,
        _ => {
            salvaged = true;
            let why = match recorder.and_then(|k| k.exit) {
                Some(Exit::Code(0)) | None => "the recorder wrote no summary".to_string(),
                Some(e) => format!("the recorder {e}"),
            };
            salvage::summary_from_disk(out, &plan.scenario, &run.beats, run.wall_s, why)
        }
    };
    // The kernel's account of each process's CPU time (and its peak memory) is better
    // than its own.
    if let Some(services) = sum.services.as_mut() {
        for k in kids {
            if let Some(st) = services.get_mut(k.name) {
                st.cpu_s = k.total_cpu_s();
                st.max_rss_kib = (k.max_rss_kib > 0).then_some(k.max_rss_kib);
            }
        }
    }
    // Each recorder restart left a part of the MCAP cut short: make each readable.
    let parts: Vec<PathBuf> = (1..)
        .map(|n| out.join(auv_recorder::resume::before_name(n)))
        .take_while(|p| p.exists())
        .collect();
    let mut readable = true;
    for before in &parts {
        if let Err(e) = crate::command::recover::recover(before, before) {
            eprintln!("auv: {}: {e:#}", before.display());
            readable = false;
        }
    }
    // Then one file of them all (the parts are kept if that fails).
    let recording = out.join("recording.mcap");
    if !parts.is_empty() && readable && recording.exists() {
        let mut all = parts.clone();
        all.push(recording.clone());
        match auv_recorder::mcap_out::merge::merge(
            &all,
            &recording,
            crate::command::recover::MAX_MCAP,
        )
        .and_then(|m| crate::command::recover::bag_metadata(&recording).map(|_| m))
        {
            Ok(m) => {
                for p in &parts {
                    let _ = std::fs::remove_file(p);
                }
                println!(
                    "the recorder restarted: {} holds the {} messages of the {} recorders, merged ({} written twice taken once)",
                    recording.display(),
                    m.messages,
                    parts.len() + 1,
                    m.duplicates
                );
            }
            Err(e) => eprintln!(
                "auv: the recorder restarted and its {} parts could not be merged ({e:#}): they are {} and recording.mcap",
                parts.len() + 1,
                parts
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }
    // What the run holds, from the file itself: every tick once, or the loss named.
    let expected = sum.diverged_at_s.map_or(planned_ticks, |t| {
        ((t / auv_shared::DT).round() as u64 + 1).min(planned_ticks)
    });
    let ledger = ledger::scan(&out.join("trajectory.csv"), expected);
    account(&mut sum, &ledger, expected, ending);
    let faults = fault_report(plan, run, &ledger);
    if let Some(r) = &faults {
        sum.faults = serde_json::to_value(&r.faults).ok();
    }
    // How the run ended, decided before anything is written: summary.json carries it
    // (`exit_status`, `exit_reason`), so what reads the run later (`auv compare`) says
    // what the run's exit said. Its lines go out after the tables.
    let no_command = sum
        .inputs
        .as_ref()
        .and_then(|i| i.get("no_command"))
        .map_or(0, |e| e.ticks);
    let (code, said) = match ending {
        Ending::Completed => {
            completed_status(plan, run, kids, &sum, &ledger, expected, no_command, out)
        }
        other => (
            ending_code(other, true),
            ending_reason(other).into_iter().collect(),
        ),
    };
    if let Ok(c) = &code {
        sum.exit_status = Some(*c);
        sum.exit_reason = said.first().cloned();
    }
    // Written where possible; a full disk still gets the report on the terminal, and
    // the run exits 3 (what is on disk is not the run's whole account).
    let mut unwritten = false;
    match RunDir::reopen(out) {
        Ok(dir) => {
            // faults.json first: a run whose fault report could not be written exits 3,
            // and the summary written after it says so.
            if let Some(r) = &faults {
                let json = serde_json::to_string_pretty(r).expect("a report serialises");
                if let Err(e) = dir.write_atomic("faults.json", json.as_bytes()) {
                    eprintln!("auv: {e}");
                    unwritten = true;
                    if matches!(ending, Ending::Completed) {
                        sum.exit_status = Some(EXIT_SERVICE_DIED);
                        sum.exit_reason = Some(format!("faults.json not written: {e}"));
                    }
                }
            }
            if let Err(e) = dir.write_atomic("summary.json", sum.to_json().as_bytes()) {
                eprintln!("auv: {e}; the summary below is the only account of the run");
                unwritten = true;
            }
        }
        Err(e) => {
            eprintln!("auv: summary.json not updated: {e}");
            unwritten = true;
        }
    }
    print!("{}", sum.table());
    if let Some(r) = &faults {
        print!("{}", crate::faults::report::table(r));
    }
    let cpu: f64 = kids.iter().map(|k| k.total_cpu_s()).sum();
    if sum.wall_s > 0.0 {
        println!(
            "stack CPU: {:.3} s over {:.3} s wall = {:.1}% of one core",
            cpu,
            sum.wall_s,
            100.0 * cpu / sum.wall_s
        );
    }
    match &sum.incomplete_reason {
        None => println!("wrote {}", out.display()),
        Some(why) => println!(
            "wrote {} INCOMPLETE ({why}){}",
            out.display(),
            if salvaged {
                "; summary.json rebuilt from the rows on disk"
            } else {
                ""
            }
        ),
    }
    input_warnings(&sum);
    if let Some(note) = crate::output::attitude_note(&sum, &plan.scenario) {
        eprintln!("{note}");
    }
    for line in &said {
        eprintln!("auv: {line}");
    }
    if unwritten && matches!(ending, Ending::Completed) {
        return Ok(ExitCode::from(EXIT_SERVICE_DIED));
    }
    code.map(ExitCode::from)
}

/// The exit status of a run that ran to its end, and why it is not 0 (the lines to say,
/// first the one that decided it).
#[allow(clippy::too_many_arguments)]
fn completed_status(
    plan: &RunPlan,
    run: &RunEnd,
    kids: &[Child],
    sum: &RunSummary,
    ledger: &ledger::Ledger,
    expected: u64,
    no_command: u64,
    out: &Path,
) -> (Result<u8>, Vec<String>) {
    let unclean: Vec<&Child> = kids
        .iter()
        .filter(|k| k.name != "bridge" && k.exit != Some(Exit::Code(0)))
        .collect();
    if !unclean.is_empty() {
        let said = unclean
            .iter()
            .map(|k| {
                let how = k
                    .exit
                    .map(|e| e.to_string())
                    .unwrap_or_else(|| "did not exit".into());
                format!(
                    "the {} service (pid {}) {how} at the end of the run",
                    k.name, k.pid
                )
            })
            .collect();
        return (Ok(EXIT_SERVICE_DIED), said);
    }
    if let Some(t) = sum.diverged_at_s {
        let said = vec![format!(
            "scenario {} diverged at t = {t:.3} s",
            sum.scenario
        )];
        return (Ok(EXIT_DIVERGED), said);
    }
    if !ledger.whole() {
        let said = vec![format!(
            "the recording is not whole: {} of {expected} ticks missing from trajectory.csv ({}){}",
            ledger.lost_ticks(),
            ledger.describe(expected),
            if ledger.repeated > 0 {
                format!(", {} rows repeated", ledger.repeated)
            } else {
                String::new()
            }
        )];
        return (Ok(EXIT_SERVICE_DIED), said);
    }
    let unplanned = run.driver.unplanned();
    if !unplanned.is_empty() {
        let said = unplanned
            .iter()
            .map(|o| {
                format!(
                    "the {} service (pid {}) {} at t = {:.3} s, which no fault injected",
                    o.service,
                    o.pid.unwrap_or(0),
                    o.exit.as_deref().unwrap_or("died"),
                    o.at_s
                )
            })
            .collect();
        return (Ok(EXIT_SERVICE_DIED), said);
    }
    let spans = run.driver.planned_spans();
    let excused = if spans.is_empty() {
        0
    } else {
        excuse::excused(&excuse::status_column(out), &spans)
    };
    if plan.vehicle_link.is_some() {
        if let Some(said) = vehicle_degraded(sum) {
            return (Ok(EXIT_DEGRADED), vec![said]);
        }
    }
    let fraction = no_command.saturating_sub(excused) as f64 / sum.ticks.max(1) as f64;
    if fraction > plan.max_no_command {
        let said = vec![format!(
            "the plant had no admitted command on {:.2}% of the ticks (limit {:.2}%, --max-no-command): the run does not count as a success",
            100.0 * fraction,
            100.0 * plan.max_no_command
        )];
        return (Ok(EXIT_DEGRADED), said);
    }
    (Ok(0), Vec::new())
}

/// A vehicle run that did not fly what it was asked to: a significant share of its ticks
/// without a position estimate, or its attitude lost. Never a success.
fn vehicle_degraded(sum: &RunSummary) -> Option<String> {
    let no_position = sum
        .inputs
        .as_ref()
        .and_then(|i| i.get("vehicle_no_position"))
        .map_or(0, |e| e.ticks);
    let share = no_position as f64 / sum.ticks.max(1) as f64;
    if share > MAX_NO_POSITION {
        return Some(format!(
            "the vehicle flew {:.1}% of the ticks without a position estimate (x and y not controlled; limit {:.0}%): the run does not count as a success",
            100.0 * share,
            100.0 * MAX_NO_POSITION
        ));
    }
    let stale = sum
        .inputs
        .as_ref()
        .and_then(|i| i.get("vehicle_stale"))
        .map_or(0.0, |e| e.longest_s);
    // Stale from STALE_NS after the last state on; lost (blind) from STATE_LOST_NS.
    let lost_s = (auv_vehicle::service::authority::STATE_LOST_NS - auv_vehicle::estimate::STALE_NS)
        as f64
        / 1e9;
    if stale >= lost_s {
        return Some(format!(
            "the vehicle's state was stale for {stale:.1} s at once (lost: disarmed, and not armed or commanded again in this run): the run does not count as a success"
        ));
    }
    if let Some(e) = sum
        .inputs
        .as_ref()
        .and_then(|i| i.get("vehicle_overridden"))
        .filter(|e| e.ticks > 0)
    {
        return Some(format!(
            "someone else flew the vehicle: ArduSub's motor outputs were not what we commanded on {:.1} s of the run in {} episode(s), from t = {:.1} s (a second ground station or joystick on system 255?): the run does not count as a success",
            e.ticks as f64 * 1e-3,
            e.episodes,
            e.first_s.unwrap_or(0.0)
        ));
    }
    crate::output::lost_attitude(sum).map(|(axis, worst)| {
        format!(
            "the vehicle lost its attitude (error {worst:.2} rad in {axis}): the run does not count as a success"
        )
    })
}

/// The summary says exactly what the run did: `complete` only when the run ran to its
/// end and every tick is in `trajectory.csv` once; else why not, the loss by tick range.
fn account(sum: &mut RunSummary, ledger: &ledger::Ledger, expected: u64, ending: &Ending) {
    sum.planned_ticks = Some(expected);
    sum.lost = ledger.lost.clone();
    sum.repeated = ledger.repeated;
    let mut why: Vec<String> = Vec::new();
    if let Some(cut) = cut_short(ending, expected) {
        why.push(cut);
    }
    if !sum.complete {
        if let Some(w) = sum.incomplete_reason.take() {
            // The files' own account (below) replaces the recorder's count.
            if !w.starts_with(auv_shared::summary::OWN_ACCOUNT) {
                why.push(w);
            }
        }
    }
    if !ledger.lost.is_empty() {
        why.push(format!(
            "{} of {expected} ticks missing from trajectory.csv: {}",
            ledger.lost_ticks(),
            ledger.describe(expected)
        ));
    }
    if ledger.repeated > 0 {
        why.push(format!(
            "{} rows of trajectory.csv repeated",
            ledger.repeated
        ));
    }
    sum.complete = why.is_empty();
    sum.incomplete_reason = (!why.is_empty()).then(|| why.join("; "));
}

/// How the run was cut short, if it was.
fn cut_short(ending: &Ending, expected: u64) -> Option<String> {
    match ending {
        Ending::Completed => None,
        Ending::Died {
            name, exit, t_s, ..
        } if *t_s * 1e3 >= expected as f64 => Some(format!(
            "the {name} service {exit} at the end of the run (t = {t_s:.3} s)"
        )),
        Ending::Died {
            name, exit, t_s, ..
        } => Some(format!(
            "the run was stopped at t = {t_s:.3} s: the {name} service {exit} and was not restarted"
        )),
        Ending::Hung { name, t_s, .. } => Some(format!(
            "the run was stopped at t = {t_s:.3} s: the {name} service stopped ticking"
        )),
        Ending::Interrupted => Some("the run was interrupted (SIGINT or SIGTERM)".into()),
        Ending::Timeout => Some("the run did not finish in time".into()),
        Ending::Overrun { plant_t_s } => Some(format!(
            "the run's planned time was over with the plant at t = {plant_t_s:.3} s"
        )),
        Ending::BridgeFailed(why) => Some(why.clone()),
    }
}

/// `faults.json` of a run with faults (scheduled, or deaths nobody injected).
fn fault_report(
    plan: &RunPlan,
    run: &RunEnd,
    ledger: &ledger::Ledger,
) -> Option<crate::faults::FaultReport> {
    let observed = run.driver.observed();
    if observed.is_empty() && plan.scenario.faults.is_empty() {
        return None;
    }
    if run.driver.unfired() > 0 {
        eprintln!(
            "auv: note: {} fault(s) of the schedule never fired (the run ended first)",
            run.driver.unfired()
        );
    }
    let mut clean = plan.scenario.clone();
    clean.faults.clear();
    let faults = match crate::faults::report::analyse(&clean, &plan.out, &observed) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("auv: the fault report could not read the recording: {e:#}");
            Vec::new()
        }
    };
    Some(crate::faults::FaultReport {
        scenario: plan.scenario.name.clone(),
        clock: match plan.clock {
            ClockMode::Realtime => "realtime".into(),
            ClockMode::Lockstep => "lockstep".into(),
        },
        faults,
        restarts: run.restarts.clone(),
        lost: ledger.lost.clone(),
        lost_ticks: ledger.lost_ticks(),
    })
}

/// Why a run that did not complete ended, for `summary.json`'s `exit_reason` (what
/// [`ending_code`] says on the terminal).
fn ending_reason(ending: &Ending) -> Option<String> {
    match ending {
        Ending::Completed | Ending::Timeout | Ending::BridgeFailed(_) => None,
        Ending::Died {
            name,
            pid,
            exit,
            t_s,
        } => Some(format!(
            "the {name} service (pid {pid}) {exit} at t = {t_s:.3} s; the rest of the stack was stopped"
        )),
        Ending::Hung { name, pid, t_s } => Some(format!(
            "the {name} service (pid {pid}) stopped ticking (no heartbeat for 2 s) at t = {t_s:.3} s; it was killed and the rest of the stack stopped"
        )),
        Ending::Interrupted => Some("interrupted; the stack was stopped".into()),
        Ending::Overrun { plant_t_s } => Some(format!(
            "the run's planned time is over, but the plant got only to t = {plant_t_s:.3} s; the stack was stopped"
        )),
    }
}

/// [`ending_code`] as the process's exit status.
fn ending_status(ending: &Ending, started: bool) -> Result<ExitCode> {
    ending_code(ending, started).map(ExitCode::from)
}

/// The exit status of a run that did not complete (`started`: after the epoch).
fn ending_code(ending: &Ending, started: bool) -> Result<u8> {
    let what = if started {
        ""
    } else {
        "; the run was not started"
    };
    match ending {
        Ending::Completed => Ok(0),
        Ending::Died {
            name,
            pid,
            exit,
            t_s,
        } => {
            eprintln!("auv: the {name} service (pid {pid}) {exit} at t = {t_s:.3} s; the rest of the stack was stopped{what}");
            // Status 1 before the start: the service refused to start (its line above
            // says why: a bad option, no vehicle at the link), not a crash.
            if !started && matches!(exit, Exit::Code(1)) {
                return Ok(1);
            }
            Ok(EXIT_SERVICE_DIED)
        }
        Ending::Hung { name, pid, t_s } => {
            eprintln!("auv: the {name} service (pid {pid}) stopped ticking (no heartbeat for 2 s) at t = {t_s:.3} s; it was killed and the rest of the stack stopped{what}");
            Ok(EXIT_SERVICE_DIED)
        }
        Ending::Interrupted => {
            eprintln!("auv: interrupted; the stack was stopped{what}");
            Ok(EXIT_INTERRUPTED)
        }
        Ending::Overrun { plant_t_s } => {
            eprintln!("auv: the run's planned time is over, but the plant got only to t = {plant_t_s:.3} s; the stack was stopped");
            Ok(EXIT_SERVICE_DIED)
        }
        Ending::Timeout if started => {
            bail!("the run did not finish in time; the stack was stopped")
        }
        Ending::Timeout => bail!("the services were not all ready in time{what}"),
        Ending::BridgeFailed(why) => {
            bail!("{why}{what} (--no-bridge, or [bridge] required = false, runs without it)")
        }
    }
}

/// One warning line per kind of input fault the plant saw; returns the ticks without an
/// admitted command.
fn input_warnings(sum: &RunSummary) {
    let Some(inputs) = &sum.inputs else { return };
    for (name, e) in inputs.iter().filter(|(n, _)| n.as_str() != "no_command") {
        // A held input for a tick or two is the jitter of a realtime run; the rest is not.
        let level = if name.starts_with("stale") {
            "note"
        } else {
            "warning"
        };
        eprintln!(
            "auv: {level}: {} on {} of {} ticks ({:.2}%), in {} episode{} from t = {:.3} s to {:.3} s (longest {:.3} s)",
            input_faults::describe(name),
            e.ticks,
            sum.ticks,
            100.0 * e.ticks as f64 / sum.ticks.max(1) as f64,
            e.episodes,
            if e.episodes == 1 { "" } else { "s" },
            e.first_s.unwrap_or(0.0),
            e.last_s.unwrap_or(0.0),
            e.longest_s
        );
    }
}
