//! `auv run`: start the four services as four processes, wait until all are ready, fix
//! the epoch, show progress, stop everything at the end (SIGTERM, then SIGKILL after a
//! grace period), and report. A service that dies is named with how and when; the rest
//! are stopped in order (plant, controller, disturbance, then the recorder, so the
//! recording holds everything) and the run exits non-zero.

mod children;
mod monitor;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use auv_shared::messages::{clock_mode, phase, Heartbeat, RunControl, ServiceKind, Telemetry};
use auv_shared::runtime::bus::{self, publish, Bus};
use auv_shared::runtime::clock::{now_ns, ClockMode, TICK_NS};
use auv_shared::runtime::names;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::scenario::{Evaluation, Scenario};
use auv_shared::summary::RunSummary;

pub use children::{Child, Exit};
use monitor::Monitor;

pub struct RunPlan {
    /// What to pass as `--scenario` to the services (a built-in name or a path).
    pub scenario_arg: String,
    pub scenario: Scenario,
    pub duration_override: Option<f64>,
    pub clock: ClockMode,
    pub out: PathBuf,
    pub grace: Duration,
    /// Start the Zenoh bridge with these options (None: no bridge).
    pub bridge: Option<crate::cli::ZenohArgs>,
}

/// Exit status when a service died during the run.
pub const EXIT_SERVICE_DIED: u8 = 3;
/// Exit status when the state diverged.
pub const EXIT_DIVERGED: u8 = 2;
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
}

pub fn run(plan: RunPlan) -> Result<ExitCode> {
    let s = &plan.scenario;
    if s.evaluation == Evaluation::Stage {
        bail!(
            "scenario {}: the stage scheme re-evaluates the controller inside the integrator, which only the \
             in-process simulator can do (auv sim); run a tick-scheme scenario on the stack",
            s.name
        );
    }
    let vehicle = &s.runtime.vehicle_id;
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
    std::fs::create_dir_all(&plan.out)
        .with_context(|| format!("cannot create {}", plan.out.display()))?;

    let ending;
    let mut kids;
    let ticks = crate::sim::ticks_of(s.duration_s);
    {
        let bus = Bus::new(vehicle, "supervisor")?;
        let control = bus.publisher::<RunControl>(names::CONTROL)?;
        let heartbeats = bus.subscriber::<Heartbeat>(names::HEARTBEAT, 256)?;
        let telemetry = bus.subscriber::<Telemetry>(names::TELEMETRY, 64)?;
        let stop = StopFlag::install()?;
        kids = spawn_all(&plan)?;
        let mut mon = Monitor::new(heartbeats, telemetry, std::io::stderr().is_terminal());

        // 1. Everyone ready.
        let with_bridge = kids.iter().any(|k| k.name == "bridge");
        let ready = wait_ready(
            &mut mon,
            &stop,
            Duration::from_secs(30),
            with_bridge,
            |mon| check_children(&mut kids, mon, None),
        );
        // 2. The epoch, 3. the run.
        let epoch_ns = epoch(plan.clock);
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
                supervise(&mut kids, &mut mon, &stop, epoch_ns, ticks, plan.clock)
            }
        };
        mon.finish_line();
        shutdown(&mut kids, &ending, s, plan.grace);
    }
    // Everything stopped: clean up what killed processes left, and check nothing is left.
    bus::cleanup_dead_nodes();
    let leftovers = bus::services_with_prefix(names::Topics::new(vehicle).prefix());
    if !leftovers.is_empty() {
        tracing::warn!("iceoryx2 services left behind: {}", leftovers.join(", "));
    }
    report(&plan.out, &kids, &ending, ticks)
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
    let bus = Bus::new(vehicle, "starter")?;
    let control = bus.publisher::<RunControl>(names::CONTROL)?;
    let heartbeats = bus.subscriber::<Heartbeat>(names::HEARTBEAT, 256)?;
    let telemetry = bus.subscriber::<Telemetry>(names::TELEMETRY, 8)?;
    let stop = StopFlag::install()?;
    let mut mon = Monitor::new(heartbeats, telemetry, false);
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
        if name == "recorder" {
            args.extend(["--out".to_string(), plan.out.display().to_string()]);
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
        match Child::spawn("bridge", &exe, &args) {
            Ok(c) => kids.push(c),
            Err(e) => {
                tracing::warn!("the Zenoh bridge did not start ({e:#}); the stack runs without it")
            }
        }
    }
    Ok(kids)
}

/// The bridge may die without stopping the vehicle: say so once.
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

fn supervise(
    kids: &mut [Child],
    mon: &mut Monitor,
    stop: &StopFlag,
    epoch_ns: u64,
    ticks: u64,
    clock: ClockMode,
) -> Ending {
    let hard_end = epoch_ns + ticks * TICK_NS + 60_000_000_000;
    loop {
        mon.drain();
        mon.progress(epoch_ns);
        if let Some(e) = check_children(kids, mon, Some(epoch_ns)) {
            return e;
        }
        if kids
            .iter()
            .filter(|k| k.name != "bridge")
            .all(|k| k.exit.is_some())
        {
            return Ending::Completed;
        }
        // The recorder has written the run: the others are on their way out.
        if kids
            .iter()
            .any(|k| k.name == "recorder" && k.exit == Some(Exit::Code(0)))
        {
            return Ending::Completed;
        }
        if stop.is_set() {
            return Ending::Interrupted;
        }
        if clock == ClockMode::Realtime {
            if let Some((name, pid)) = mon.silent_service(kids, Duration::from_secs(2)) {
                return Ending::Hung {
                    name,
                    pid,
                    t_s: now_ns().saturating_sub(epoch_ns) as f64 * 1e-9,
                };
            }
        }
        if now_ns() > hard_end {
            return Ending::Timeout;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Stop what still runs: after a failure, first let the plant's failsafe act (it holds,
/// then zeroes tau after `command_timeout`), then the plant and its inputs, then the
/// recorder, which writes what it has.
fn shutdown(kids: &mut [Child], ending: &Ending, s: &Scenario, grace: Duration) {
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
        Ending::Interrupted | Ending::Timeout => {}
    }
    if let Ending::Hung { pid, .. } = ending {
        // A stopped process does not act on SIGTERM.
        if let Some(k) = kids.iter().find(|k| k.pid == *pid) {
            k.signal(libc::SIGKILL);
        }
    }
    for name in ["plant", "controller", "disturbance", "recorder", "bridge"] {
        if let Some(k) = kids.iter_mut().find(|k| k.name == name) {
            k.stop(grace);
        }
    }
}

fn report(out: &Path, kids: &[Child], ending: &Ending, planned_ticks: u64) -> Result<ExitCode> {
    let summary_path = out.join("summary.json");
    let summary: Option<RunSummary> = std::fs::read_to_string(&summary_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    if let Some(mut sum) = summary.clone() {
        // The kernel's account of each process's CPU time is better than its own.
        if let Some(services) = sum.services.as_mut() {
            for k in kids {
                if let Some(st) = services.get_mut(k.name) {
                    st.cpu_s = k.cpu_s;
                }
            }
        }
        let _ = std::fs::write(&summary_path, sum.to_json());
        print!("{}", sum.table());
        let cpu: f64 = kids.iter().map(|k| k.cpu_s).sum();
        if sum.wall_s > 0.0 {
            println!(
                "stack CPU: {:.3} s over {:.3} s wall = {:.1}% of one core",
                cpu,
                sum.wall_s,
                100.0 * cpu / sum.wall_s
            );
        }
    }
    println!("wrote {}", out.display());
    match ending {
        Ending::Completed => match summary {
            _ if kids
                .iter()
                .any(|k| k.name != "bridge" && k.exit != Some(Exit::Code(0))) =>
            {
                for k in kids
                    .iter()
                    .filter(|k| k.name != "bridge" && k.exit != Some(Exit::Code(0)))
                {
                    let how = k
                        .exit
                        .map(|e| e.to_string())
                        .unwrap_or_else(|| "did not exit".into());
                    eprintln!(
                        "auv: the {} service (pid {}) {how} at the end of the run",
                        k.name, k.pid
                    );
                }
                Ok(ExitCode::from(EXIT_SERVICE_DIED))
            }
            Some(s) if s.diverged_at_s.is_some() => {
                eprintln!(
                    "auv: scenario {} diverged at t = {:.3} s",
                    s.scenario,
                    s.diverged_at_s.unwrap_or(0.0)
                );
                Ok(ExitCode::from(EXIT_DIVERGED))
            }
            Some(s) if s.ticks < planned_ticks => {
                eprintln!(
                    "auv: the run ended early: {} of {planned_ticks} ticks recorded",
                    s.ticks
                );
                Ok(ExitCode::from(EXIT_SERVICE_DIED))
            }
            Some(_) => Ok(ExitCode::SUCCESS),
            None => bail!(
                "the recorder wrote no summary to {}",
                summary_path.display()
            ),
        },
        Ending::Died {
            name,
            pid,
            exit,
            t_s,
        } => {
            eprintln!("auv: the {name} service (pid {pid}) {exit} at t = {t_s:.3} s; the rest of the stack was stopped");
            Ok(ExitCode::from(EXIT_SERVICE_DIED))
        }
        Ending::Hung { name, pid, t_s } => {
            eprintln!("auv: the {name} service (pid {pid}) stopped ticking (no heartbeat for 2 s) at t = {t_s:.3} s; it was killed and the rest of the stack stopped");
            Ok(ExitCode::from(EXIT_SERVICE_DIED))
        }
        Ending::Interrupted => {
            eprintln!("auv: interrupted; the stack was stopped");
            Ok(ExitCode::from(EXIT_INTERRUPTED))
        }
        Ending::Timeout => bail!("the run did not finish in time; the stack was stopped"),
    }
}
