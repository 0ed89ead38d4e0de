//! The vehicle service as a process: the plant's place on the bus, ArduSub behind a
//! MAVLink link.
//!
//! Three threads: the 1 kHz tick ([`ticker`]), the link's receiver ([`rx`]) and its
//! 400 Hz sender ([`tx`]). They share only lock-free slots ([`slot`], [`shared`]): the
//! tick thread never waits on the network.
//!
//! Start: open the link, run the preflight on it (the vehicle's parameters; a failure
//! flies nothing, exit 5), hear a heartbeat from an ArduSub submarine (5 s, else exit 1
//! with nothing armed), request the state streams, with `--arm` enter MANUAL and arm,
//! wait for the first attitude, then join the run. Every way out, a panic of the tick
//! thread included, ends with neutral sent and the vehicle disarmed if we armed it; a
//! SIGKILL leaves it to ArduSub's pilot-input failsafe.

pub mod authority;
pub mod readback;
pub mod report;
pub mod rx;
pub mod shared;
pub mod slot;
pub mod streams;
pub mod ticker;
pub mod tx;

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use auv_plant::gate::{timeout_ticks, InputGate};
use auv_shared::faults::{resolve_all, Injector};
use auv_shared::messages::ServiceKind;
use auv_shared::runtime::clock::ClockMode;
use auv_shared::runtime::core::ServiceCore;
use auv_shared::runtime::input::Input;
use auv_shared::runtime::names;
use auv_shared::runtime::output::Output;
use auv_shared::runtime::rejoin::Join;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::tick_loop::{TickLoop, Trigger};
use auv_shared::scenario::Scenario;
use auv_shared::{State, Vector6};

use crate::ardusub::mixer::DIRECTION_DEFAULT;
use crate::ardusub::wrench::WrenchToAxes;
use crate::ardusub::{mode, GCS_SYSID, OUR_COMPID};
use crate::estimate::Estimate;
use crate::link::{self, LinkUrl};
use shared::Shared;

/// How long to wait for the vehicle's first heartbeat.
pub const HEARTBEAT_TIMEOUT: Duration = Duration::from_secs(5);
/// How long arming and entering MANUAL may take.
pub const ARM_TIMEOUT: Duration = Duration::from_secs(5);
/// How long ArduSub may take to answer for its streams.
pub const STREAMS_TIMEOUT: Duration = Duration::from_secs(3);
/// The slowest attitude, and position or depth, the controller is flown on (Hz): the
/// 1 kHz tick holds the newest estimate between two, and one older than 100 ms is stale.
pub const MIN_ATTITUDE_HZ: f64 = 40.0;
pub const MIN_POSITION_HZ: f64 = 20.0;
/// How long to wait for ArduSub's position estimate by default (s): its EKF takes a GPS
/// or a DVL 10-20 s after boot (up to 40 s measured on ArduSub's SITL from a cold boot).
pub const POSITION_WAIT_S: f64 = 60.0;

#[derive(Clone, Debug)]
pub struct Options {
    pub link: LinkUrl,
    /// Enter MANUAL and arm at the start (and again after our own watchdog disarmed).
    pub arm: bool,
    /// The run directory: `vehicle-link.json` goes there at the end.
    pub out: Option<std::path::PathBuf>,
    /// How long to wait for a position estimate before flying without one (s).
    pub position_wait_s: f64,
    /// The run's clock, when it is known before the start (`auv run` says it): whether
    /// the vehicle steps is checked against it before anything is armed. `None` (services
    /// started one by one): checked when the run starts.
    pub clock: Option<ClockMode>,
    /// Check the vehicle's parameters before flying ([`crate::preflight`]); a failure
    /// flies nothing. `false` (`--skip-preflight`): flown without, and `preflight.json`
    /// says so.
    pub preflight: bool,
    /// MAVLink 2 signing (`--vehicle-link-key`): every frame signed, only frames signed
    /// with the key taken.
    pub signing: Option<Signing>,
}

#[derive(Clone, Debug)]
pub struct Signing {
    pub key: crate::link::signing::Key,
    /// Where the last signing timestamp is reserved (beside the key file).
    pub store: Option<std::path::PathBuf>,
    /// Send the key to the vehicle first (`SETUP_SIGNING`, `--setup-signing`): it
    /// changes the vehicle, so only when asked.
    pub setup: bool,
}

/// Sign the link; with `setup`, give the vehicle the key first (three times: a lost
/// datagram is no setup). Sent signed: a vehicle without a key takes signed frames too.
fn sign_link(receiver: &mut link::Receiver, sender: &mut link::Sender, s: &Signing, url: &LinkUrl) {
    use mavlink::dialects::ardupilotmega::SETUP_SIGNING_DATA;
    link::sign(receiver, sender, &s.key, 0, s.store.clone());
    if s.setup {
        let initial = link::signing::timestamp_now();
        for _ in 0..3 {
            let _ = sender.send(
                &mavlink::dialects::ardupilotmega::MavMessage::SETUP_SIGNING(SETUP_SIGNING_DATA {
                    initial_timestamp: initial,
                    target_system: 0,
                    target_component: 0,
                    secret_key: s.key.0,
                }),
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        tracing::info!("{url}: SETUP_SIGNING sent: the vehicle signs with our key from now on");
    }
}

/// The preflight failed: nothing was armed or flown (exit [`crate::preflight::EXIT_PREFLIGHT`]).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PreflightFailed(pub String);

/// Before the threads: the preflight on the link, its table said, its report in the run
/// directory. A restarted service does not run it again (the run's first did).
fn preflight_first(
    receiver: &mut link::Receiver,
    sender: &mut link::Sender,
    opts: &Options,
    join: Join,
) -> Result<()> {
    use crate::preflight::{self, Outcome, Report};
    if matches!(join, Join::Rejoin) {
        return Ok(());
    }
    let report = if opts.preflight {
        let r = preflight::run_on(receiver, sender, &opts.link)?;
        eprint!("{}", r.table());
        r
    } else {
        Report::skipped(&opts.link)
    };
    if let Some(dir) = &opts.out {
        if let Err(e) = report.write(dir) {
            tracing::warn!("{e:#}");
        }
    }
    match report.outcome {
        Outcome::Failed => Err(PreflightFailed(format!("{}: {}", opts.link, report.line())).into()),
        Outcome::Skipped => {
            tracing::warn!("{}: {}", opts.link, report.line());
            Ok(())
        }
        _ => {
            tracing::info!("{}: {}", opts.link, report.line());
            Ok(())
        }
    }
}

/// Stops the link threads on every way out of [`run`]: the sender sends neutral and
/// disarms what it armed before it ends.
struct LinkThreads {
    shared: Arc<Shared>,
    tx: Option<std::thread::JoinHandle<tx::Tx>>,
    rx: Option<std::thread::JoinHandle<(link::Counts, Option<String>)>>,
}

impl LinkThreads {
    fn finish(&mut self) -> Option<(tx::Tx, link::Counts, Option<String>)> {
        self.shared.quit.store(true, Ordering::Release);
        let tx = self.tx.take().and_then(|h| h.join().ok());
        // A sender that died (it cannot, but) must not leave the receiver running.
        self.shared.done.store(true, Ordering::Release);
        let rx = self.rx.take().and_then(|h| h.join().ok());
        match (tx, rx) {
            (Some(t), Some((c, e))) => Some((t, c, e)),
            _ => None,
        }
    }
}

impl Drop for LinkThreads {
    fn drop(&mut self) {
        self.finish();
    }
}

fn wait_for(what: impl Fn() -> bool, timeout: Duration, stop: &StopFlag) -> bool {
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        if what() {
            return true;
        }
        if stop.is_set() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    what()
}

/// The rates of streams `ids` measured together over `over` (Hz).
fn measure<const N: usize>(
    shared: &Shared,
    ids: [usize; N],
    over: Duration,
    stop: &StopFlag,
) -> [f64; N] {
    let n0 = ids.map(|i| shared.received[i].load(Ordering::Acquire));
    let t0 = Instant::now();
    wait_for(|| false, over, stop);
    let dt = t0.elapsed().as_secs_f64();
    std::array::from_fn(|k| {
        shared.received[ids[k]]
            .load(Ordering::Acquire)
            .saturating_sub(n0[k]) as f64
            / dt
    })
}

/// Why stream `i` at `hz` is too slow to fly on, if it is.
fn too_slow(shared: &Shared, i: usize, hz: f64, min: f64) -> Option<String> {
    let s = shared.streams.lock().map(|s| s.clone()).unwrap_or_default();
    streams::too_slow(i, hz, min, &s)
}

/// Before anything is armed: the streams as ArduSub grants them, fast enough to fly on;
/// its position estimate (awaited: its EKF takes a position source 10-20 s after boot);
/// without one, depth measured by its depth sensor, or no flight at all.
/// How long the start waits for the ack of a lockstep step after the state came.
const STEP_ACK_WAIT: Duration = Duration::from_millis(300);

/// `--rt strict`: before anything is armed or commanded, every other 1 kHz service (the
/// controller, the disturbance, the recorder) has said READY with SCHED_FIFO and mlockall
/// in force (`RT_GRANTED`; a service started with `--rt strict` and refused never says
/// READY; one started without it may run at normal priority, and is refused here). Waits up to the start timeout (0: until stopped).
fn peers_granted(
    bus: &auv_shared::runtime::bus::Bus,
    opts: &Options,
    rt: &auv_shared::scenario::RuntimeSection,
    stop: &StopFlag,
) -> Result<()> {
    use auv_shared::messages::{heartbeat_status, phase, Heartbeat};
    let peers = [
        ServiceKind::Controller,
        ServiceKind::Disturbance,
        ServiceKind::Recorder,
    ];
    let sub = bus.subscriber::<Heartbeat>(names::HEARTBEAT, 256)?;
    let mut ready = [false; 3];
    let t0 = Instant::now();
    let timeout = Duration::from_secs_f64(rt.start_timeout_s.max(0.0));
    while !ready.iter().all(|r| *r) {
        while let Ok(Some(s)) = sub.receive() {
            let hb = *s.payload();
            let Some(k) = peers.iter().position(|p| *p as u32 == hb.service) else {
                continue;
            };
            if hb.phase < phase::READY {
                continue;
            }
            if hb.status & heartbeat_status::RT_GRANTED == 0 {
                return Err(auv_shared::runtime::core::RtRefused(format!(
                    "{}: the {} service does not run SCHED_FIFO with its memory locked (started without --rt strict{}); --rt strict arms nothing",
                    opts.link,
                    peers[k].name(),
                    if hb.status & heartbeat_status::RT_DEGRADED != 0 {
                        ", and refused what it asked"
                    } else {
                        ", on a scenario that does not ask for it"
                    }
                ))
                .into());
            }
            ready[k] = true;
        }
        if stop.is_set() {
            return Ok(());
        }
        if !timeout.is_zero() && t0.elapsed() > timeout {
            let missing: Vec<&str> = peers
                .iter()
                .zip(ready)
                .filter(|(_, r)| !r)
                .map(|(p, _)| p.name())
                .collect();
            bail!(
                "{}: --rt strict: no READY from the {} service(s) within {:.0} s (refused their real time?); nothing was armed",
                opts.link,
                missing.join(", "),
                timeout.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    tracing::info!(
        "{}: every 1 kHz service has its real time (--rt strict)",
        opts.link
    );
    Ok(())
}

/// Whether a vehicle that steps (`steps`) can fly a run on `clock`: why not, if it cannot.
pub fn clock_mismatch(clock: ClockMode, steps: bool) -> Option<&'static str> {
    match (clock, steps) {
        (ClockMode::Lockstep, false) => Some(
            "the vehicle does not step (no answer to a step request: ArduSub itself, or `auv sitl` without --lockstep): a lockstep run needs `auv sitl --lockstep`; a real vehicle runs realtime",
        ),
        (ClockMode::Realtime, true) => Some(
            "the vehicle steps (`auv sitl --lockstep`): it waits for a step request each tick and would sit on its pilot-input failsafe in a realtime run; run with --clock lockstep, or start `auv sitl` without --lockstep",
        ),
        _ => None,
    }
}

/// Returns whether the vehicle steps (`auv sitl --lockstep`).
fn streams_ready(shared: &Shared, opts: &Options, stop: &StopFlag) -> Result<bool> {
    use shared::StateWords as W;
    use streams::{ATTITUDE, GLOBAL_POSITION_INT, LOCAL_POSITION_NED};
    // A read the receiver kept busy is tried again: a failed read is not "nothing yet".
    let state = |i: usize| {
        for _ in 0..1000 {
            if let Some((_, w)) = shared.state.read() {
                return w[i];
            }
            std::thread::yield_now();
        }
        0
    };
    let has_attitude = || state(W::ATT_NS) != 0;
    if !wait_for(has_attitude, STREAMS_TIMEOUT, stop) {
        if stop.is_set() {
            return Ok(false);
        }
        bail!(
            "{}: ArduSub sends heartbeats but no ATTITUDE (it refused the message intervals?); nothing was armed",
            opts.link
        );
    }
    // A vehicle that steps (`auv sitl --lockstep`) sends its state when stepped, not at
    // a rate. It sends the state of a step before the step's ack: the ack may not have
    // been read yet when the state has (a race a loaded machine lost); a vehicle on its
    // own clock never acks a step, and costs this wait once.
    let steps = wait_for(
        || shared.step_done.load(Ordering::Acquire) > 0,
        STEP_ACK_WAIT,
        stop,
    );
    let has_position = || state(W::POS_NS) != 0;
    if !has_position() && !steps {
        tracing::info!(
            "{}: waiting up to {:.0} s for ArduSub's position estimate (LOCAL_POSITION_NED: its EKF takes a GPS or a DVL 10-20 s after boot); nothing is armed until then",
            opts.link,
            opts.position_wait_s
        );
        wait_for(
            has_position,
            Duration::from_secs_f64(opts.position_wait_s.max(0.0)),
            stop,
        );
    }
    let position = has_position();
    let depth_sensor = || shared.depth_sensor.load(Ordering::Acquire);
    if !position {
        wait_for(
            || depth_sensor() && state(W::DEPTH_NS) != 0,
            STREAMS_TIMEOUT,
            stop,
        );
        if !depth_sensor() || state(W::DEPTH_NS) == 0 {
            bail!(
                "{}: ArduSub has no position estimate after {:.0} s and reports no depth (no SCALED_PRESSURE2 from a depth sensor, or no GLOBAL_POSITION_INT): depth cannot be measured, so nothing was armed",
                opts.link,
                opts.position_wait_s
            );
        }
    }
    if stop.is_set() {
        return Ok(steps);
    }
    if let Some(why) = opts.clock.and_then(|c| clock_mismatch(c, steps)) {
        bail!("{}: {why}; nothing was armed", opts.link);
    }
    if !steps {
        let settled = || shared.streams.lock().is_ok_and(|s| s.settled());
        wait_for(settled, STREAMS_TIMEOUT, stop);
        let depth = if position {
            LOCAL_POSITION_NED
        } else {
            GLOBAL_POSITION_INT
        };
        let [att_hz, depth_hz] =
            measure(shared, [ATTITUDE, depth], Duration::from_millis(500), stop);
        for (i, hz, min) in [
            (ATTITUDE, att_hz, MIN_ATTITUDE_HZ),
            (depth, depth_hz, MIN_POSITION_HZ),
        ] {
            if let Some(why) = too_slow(shared, i, hz, min) {
                bail!("{}: {why}; nothing was armed", opts.link);
            }
        }
    }
    if !position {
        tracing::warn!(
            "{}: no position estimate from ArduSub within {:.0} s (no GPS or DVL): depth (its depth sensor) and attitude are controlled, x and y are not (held, and the run is degraded)",
            opts.link,
            opts.position_wait_s
        );
    }
    Ok(steps)
}

pub fn run(scenario: &Scenario, stop: &StopFlag, join: Join, opts: &Options) -> Result<()> {
    let actuator = scenario.actuator.actuator();
    let Some(heavy) = actuator.heavy() else {
        bail!(
            "scenario {}: the vehicle service flies a BlueROV2 Heavy through ArduSub's 8-thruster mixer; \
             use a scenario with [actuator] model = \"heavy\" (heavy, heavy-current, heavy-noisy)",
            scenario.name
        );
    };
    let convert = WrenchToAxes::new(heavy.allocator.clone(), DIRECTION_DEFAULT);
    let b = *heavy.allocator.b();
    let rt = &scenario.runtime;
    let mut core = ServiceCore::new(rt, ServiceKind::Plant)?;
    let (mut receiver, mut sender) = link::open(&opts.link, GCS_SYSID, OUR_COMPID)
        .with_context(|| format!("cannot open the MAVLink link {}", opts.link))?;
    // The vehicle is whoever sent its first heartbeat: nobody else after (forged frames).
    receiver.pin_to_the_vehicle();
    if let Some(s) = &opts.signing {
        sign_link(&mut receiver, &mut sender, s, &opts.link);
    }
    preflight_first(&mut receiver, &mut sender, opts, join)?;
    let shared = Arc::new(Shared::default());
    let mut threads = LinkThreads {
        shared: shared.clone(),
        rx: None,
        tx: None,
    };
    let s = shared.clone();
    threads.rx = Some(
        std::thread::Builder::new()
            .name("mavlink-rx".into())
            .spawn(move || rx::run(receiver, s))?,
    );
    let t = tx::Tx {
        sender,
        shared: shared.clone(),
        convert,
        arm: opts.arm,
        ages: report::AgeHistogram::default(),
        started_ns: auv_shared::runtime::clock::now_ns(),
        state: slot::Latest::default(),
        command: slot::Latest::default(),
        streams: streams::Streams::default(),
        overrides: report::Overrides::default(),
        readback: readback::Readback::default(),
    };
    threads.tx = Some(
        std::thread::Builder::new()
            .name("mavlink-tx".into())
            .spawn(move || t.run())?,
    );

    if !wait_for(|| shared.heard(), HEARTBEAT_TIMEOUT, stop) {
        if stop.is_set() {
            return Ok(());
        }
        let foreign = shared.foreign_type.load(Ordering::Acquire);
        if foreign > 0 {
            bail!(
                "{}: the system there is not an ArduSub submarine (its heartbeat says MAV_TYPE {}); nothing was armed",
                opts.link,
                foreign - 1
            );
        }
        bail!(
            "{}: no heartbeat from an ArduSub vehicle within {} s (is ArduSub or `auv sitl` there?); nothing was armed",
            opts.link,
            HEARTBEAT_TIMEOUT.as_secs()
        );
    }
    let sysid = shared.vehicle_sysid.load(Ordering::Acquire);
    tracing::info!(
        "{}: ArduSub system {sysid}, {} mode, {}",
        opts.link,
        mode::name(shared.mode.load(Ordering::Acquire)),
        if shared.armed.load(Ordering::Acquire) {
            "armed"
        } else {
            "disarmed"
        }
    );
    // The mixer's inverse is the Heavy's: ArduSub must run FRAME_CONFIG 2.
    let frame = || shared.frame_config.load(Ordering::Acquire);
    wait_for(|| frame() != 0, Duration::from_secs(2), stop);
    match frame() {
        0 => tracing::warn!(
            "{}: ArduSub did not answer for FRAME_CONFIG; flying it as the Heavy (2)",
            opts.link
        ),
        3 => {}
        f => bail!(
            "{}: ArduSub's FRAME_CONFIG is {}, not 2 (the BlueROV2 Heavy, the only frame this service's mixer inverse knows); nothing was armed",
            opts.link,
            f - 1
        ),
    }
    let steps = streams_ready(&shared, opts, stop)?;
    if rt.rt_strict {
        peers_granted(&core.bus, opts, rt, stop)?;
    }
    if stop.is_set() {
        return Ok(());
    }
    shared.cleared.store(true, Ordering::Release);
    let was_armed = shared.armed.load(Ordering::Acquire);
    if opts.arm
        && !wait_for(
            || {
                shared.armed.load(Ordering::Acquire)
                    && shared.mode.load(Ordering::Acquire) == mode::MANUAL
            },
            ARM_TIMEOUT,
            stop,
        )
    {
        if stop.is_set() {
            return Ok(());
        }
        bail!(
            "{}: ArduSub did not arm in MANUAL within {} s (mode {}, {}; arming refused: {})",
            opts.link,
            ARM_TIMEOUT.as_secs(),
            mode::name(shared.mode.load(Ordering::Acquire)),
            if shared.armed.load(Ordering::Acquire) {
                "armed"
            } else {
                "disarmed"
            },
            match shared.arm_ack.load(Ordering::Acquire) {
                0 => "no answer".to_string(),
                r => format!("MAV_RESULT {}", r - 1),
            }
        );
    }
    if opts.arm && !was_armed {
        // ArduSub holds the motors at 1500 us while they spool up (`MOT_SPOOL_TIME`):
        // the run starts when they answer.
        std::thread::sleep(Duration::from_secs_f64(crate::ardusub::SPOOL_TIME_S + 0.1));
    }
    let bus = &core.bus;
    let mut ticker = ticker::VehicleTicker {
        shared: shared.clone(),
        gate: InputGate::new(actuator.admission(), timeout_ticks(rt.command_timeout_ms)),
        cmd: Input::open(bus, names::COMMAND, 64)?,
        dist: Input::open(bus, names::DISTURBANCE, 64)?,
        state: Output::notifying(bus, names::STATE)?,
        status: Output::silent(bus, names::VEHICLE)?,
        depth_source: auv_shared::messages::depth_source::NONE,
        msg: auv_shared::messages::PlantState {
            command_tick: u64::MAX,
            ..Default::default()
        },
        estimate: Estimate::default(),
        last: State::new(Vector6::from(scenario.initial.eta), Vector6::zeros()),
        b,
        ticks: 0,
        limits: actuator.admission(),
        state_ages: report::AgeHistogram::default(),
        sender: threads.tx.as_ref().map(|h| h.thread().clone()),
        progress: auv_shared::runtime::input::ProgressInput::open_progress(bus)?,
        recorded: None,
        requested: 0,
        frame: None,
        frame_has_position: false,
        last_published: State::default(),
        initial: Vector6::from(scenario.initial.eta),
    };
    let start = core.await_start(stop)?;
    if let Some(why) = clock_mismatch(start.mode, steps) {
        // Known only now (services started one by one): said before the first tick.
        bail!("{}: {why}", opts.link);
    }
    if start.mode == ClockMode::Lockstep {
        if matches!(join, Join::Rejoin) {
            bail!("a restarted vehicle service cannot rejoin a lockstep run");
        }
        shared.lockstep.store(true, Ordering::Release);
    }
    ticker.ticks = start.ticks;
    let faults = resolve_all(&scenario.faults, scenario.duration_s).map_err(anyhow::Error::msg)?;
    let stats = &mut core.stats;
    let frame_file = opts.out.as_ref().map(|d| d.join("vehicle-frame.json"));
    let first_tick = match join {
        Join::Start => {
            ticker.publish_first(stats);
            // The run's frame, for a restarted vehicle service to go on in.
            if let (Some(path), Some(f)) = (&frame_file, &ticker.frame) {
                let text = serde_json::to_string_pretty(f).unwrap_or_default();
                if let Err(e) = std::fs::write(path, text + "\n") {
                    tracing::warn!("{}: {e}", path.display());
                }
            }
            1
        }
        // A restarted vehicle service: the vehicle went on without us; the clock says
        // where the run is.
        Join::Rejoin => {
            match frame_file.as_ref().map(std::fs::read_to_string) {
                Some(Ok(text)) => match serde_json::from_str::<crate::frame::RunFrame>(&text) {
                    Ok(f) => {
                        ticker.frame = Some(f);
                        ticker.frame_has_position = true;
                    }
                    Err(e) => {
                        tracing::warn!("vehicle-frame.json: {e}; the run's frame starts again here")
                    }
                },
                _ => {
                    tracing::warn!("no vehicle-frame.json of the run: its frame starts again here")
                }
            }
            let now = auv_shared::runtime::clock::now_ns();
            let k = now.saturating_sub(start.epoch_ns) / auv_shared::runtime::clock::TICK_NS;
            k.clamp(1, start.ticks.max(1))
        }
    };
    ticker.state.nudge();
    let trigger = Trigger::Clock {
        phase_ns: rt.phase_us.plant as u64 * 1000,
        first_tick,
        last_tick: Some(start.ticks),
    };
    TickLoop::new(trigger, start, stop, stats, &core.heart)
        .with_faults(Injector::for_service(&faults, ServiceKind::Plant))
        .run(&mut ticker);
    let refused = shared.step_refused.load(Ordering::Acquire);
    let term_fault =
        stop.is_term_fault() && ticker.msg.status & auv_shared::messages::plant_status::FINAL == 0;
    if !term_fault && ticker.msg.status & auv_shared::messages::plant_status::FINAL == 0 {
        ticker.msg.status |= auv_shared::messages::plant_status::FINAL;
        ticker.state.publish(ticker.msg, stats);
    }
    if let Some((tx, counts, error)) = threads.finish() {
        let r = report::LinkReport {
            link: opts.link.to_string(),
            frames: counts.frames,
            ignored: counts.ignored(),
            bad_crc: counts.bad_crc,
            unknown: counts.unknown,
            unsupported: counts.unsupported,
            other_systems: counts.foreign,
            before_heartbeat: shared.before_heartbeat.load(Ordering::Acquire),
            state_refused: shared.state_refused.load(Ordering::Acquire),
            flood: counts.flood,
            forged_datagrams: counts.forged_datagrams,
            garbage_bytes: counts.garbage_bytes,
            signed: opts.signing.is_some(),
            unsigned: counts.unsigned,
            bad_signature: counts.bad_signature,
            replayed: counts.replayed,
            sent: tx.sender.sent,
            overrides: tx.overrides,
            readback: tx.readback.report,
            command_age: tx.ages.ages(),
            state_age: ticker.state_ages.ages(),
            error,
            streams: report::stream_reports(&tx.streams, |i| shared.rate_hz(i)),
            intervals_denied: tx.streams.denied,
            arm_refused: shared.arm_refused.load(Ordering::Acquire),
            // A "PreArm: ..." line of ArduSub's is no refusal of ours: a reason only for
            // an arm that was refused.
            arm_refusal: (shared.arm_refused.load(Ordering::Acquire) > 0)
                .then(|| shared.refusal())
                .flatten(),
            frame: ticker.frame,
        };
        let us = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.0} us"));
        tracing::info!(
            "{}: {} frames received, {} ignored (bad CRC {}, unknown {}, other systems {}, flood {}, garbage bytes {}), {} datagrams from another address than the vehicle's; {} sent; command age at the send p50 {}, p99 {}; state age at the publish p50 {}, p99 {}",
            r.link, r.frames, r.ignored, r.bad_crc, r.unknown, r.other_systems, r.flood,
            r.garbage_bytes, r.forged_datagrams, r.sent, us(r.command_age.p50_us), us(r.command_age.p99_us),
            us(r.state_age.p50_us), us(r.state_age.p99_us)
        );
        if let Some(e) = &r.error {
            tracing::warn!("{}: the link broke during the run: {e}", opts.link);
        }
        if r.signed && r.unsigned + r.bad_signature + r.replayed > 0 {
            tracing::warn!(
                "{}: refused by the signing: {} unsigned, {} with a bad signature, {} replayed frames (counted in vehicle-link.json, never acted on)",
                opts.link, r.unsigned, r.bad_signature, r.replayed
            );
        }
        if let Some(dir) = &opts.out {
            let path = dir.join("vehicle-link.json");
            let text = serde_json::to_string_pretty(&r).unwrap_or_default();
            if let Err(e) = std::fs::write(&path, text + "\n") {
                tracing::warn!("{}: {e}", path.display());
            }
        }
    }
    core.heart.send(stats, auv_shared::messages::phase::FINAL);
    if refused != 0 {
        bail!(
            "{}: the vehicle does not step (MAV_RESULT {} to a step request): lockstep needs `auv sitl --lockstep`; a real vehicle runs realtime",
            opts.link,
            refused - 1
        );
    }
    Ok(())
}
