//! What the services exchange over iceoryx2: `#[repr(C)]` plain data, no heap, each with the
//! tick it belongs to and a status word.
//!
//! The layout version [`LAYOUT_VERSION`] is part of every type name and every service name,
//! so a process built with another layout cannot connect to these services silently: it
//! opens different ones (and iceoryx2 refuses a type-name or size mismatch on the same one).

use iceoryx2::prelude::ZeroCopySend;

/// Bump on any change of a message below.
pub const LAYOUT_VERSION: u32 = 7;

/// Status bits of [`PlantState::status`].
pub mod plant_status {
    /// The last state of the run (duration reached, divergence, or stop).
    pub const FINAL: u32 = 1 << 0;
    /// The state became non-finite or absurd; the run ends here.
    pub const DIVERGED: u32 = 1 << 1;
    /// Attitude singularity (theta = +-pi/2).
    pub const SINGULAR: u32 = 1 << 2;
}

/// Status bits of [`PlantState::input_status`]: how the inputs of the step that ended at
/// this state were obtained.
pub mod input_status {
    /// No fresh command by the plant's tick: the last one was held (zero-order hold).
    pub const STALE_COMMAND: u32 = 1 << 0;
    /// No fresh command for `command_timeout`: tau = 0 was applied.
    pub const FAILSAFE: u32 = 1 << 1;
    /// No fresh disturbance: the last one was held.
    pub const STALE_DISTURBANCE: u32 = 1 << 2;
    /// No fresh disturbance for `command_timeout`: zero was applied.
    pub const DISTURBANCE_TIMEOUT: u32 = 1 << 3;
    /// A command arrived that was refused (non-finite or flagged faulty).
    pub const COMMAND_REJECTED: u32 = 1 << 4;
    /// Integrated by a restarted plant for a tick it was down (tau = 0, the thrusters'
    /// failsafe, and the scenario's disturbance), published when it rejoined the clock.
    pub const PLANT_DOWN: u32 = 1 << 5;
    /// The vehicle service: ArduSub's estimate is older than 100 ms, or there is none
    /// (neutral is sent, and `FAILSAFE` is set with it).
    pub const VEHICLE_STALE: u32 = 1 << 6;
    /// The vehicle service: ArduSub has no position source (no `LOCAL_POSITION_NED`):
    /// `x, y, u, v` are held, not measured.
    pub const VEHICLE_NO_POSITION: u32 = 1 << 7;
    /// The vehicle service: our commands are not flying the vehicle (disarmed, or
    /// ArduSub in a mode we did not set).
    pub const VEHICLE_NOT_COMMANDED: u32 = 1 << 8;
    /// The vehicle service: ArduSub's motor outputs, read back, are not what we command,
    /// sustained (someone else is flying the vehicle).
    pub const VEHICLE_OVERRIDDEN: u32 = 1 << 9;
}

/// Status bits of [`Command::status`] and [`Telemetry::status`].
pub mod command_status {
    /// At least one axis was clipped to the actuator limits (no integration this tick).
    pub const SATURATED: u32 = 1 << 0;
    /// The controller could not compute a command (singularity, non-finite): do not apply.
    pub const FAULT: u32 = 1 << 1;
    /// Lockstep, a `silent` fault: "nothing this tick". The plant treats it as no sample
    /// (held, then failsafe) but knows the tick has passed.
    pub const WITHHELD: u32 = 1 << 2;
}

/// The plant state `x_k = (eta, nu)` at tick `k`, published by the plant, and the inputs it
/// applied over the step `[t_k-1, t_k)` that led here.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::PlantState::v7")]
pub struct PlantState {
    pub tick: u64,
    pub status: u32,
    pub input_status: u32,
    pub eta: [f64; 6],
    pub nu: [f64; 6],
    /// `tau` applied over `[t_k-1, t_k)` (zero at k = 0).
    pub tau_applied: [f64; 6],
    /// `d` applied over `[t_k-1, t_k)` (zero at k = 0).
    pub d_applied: [f64; 6],
    /// Tick of the command applied over `[t_k-1, t_k)` (`u64::MAX`: none yet).
    pub command_tick: u64,
    /// CLOCK_MONOTONIC time of the publish (ns), echoed by the controller.
    pub publish_ns: u64,
    /// What the sensors measure of `eta` and `nu` at tick `k` (`[sensors]`): what the
    /// controller acts on. Equal to `eta`, `nu` with exact sensors.
    pub eta_meas: [f64; 6],
    pub nu_meas: [f64; 6],
    /// The Heavy's eight thrusts over `[t_k-1, t_k)` (N); zero for the box actuator.
    pub thrust: [f64; 8],
    /// The thrusters' hidden states (the T200 model's second and third per thruster, zero
    /// for the first-order lag): with `thrust`, what a restarted plant resumes exactly.
    pub thrust_hidden: [f64; 16],
    /// The age of the estimate behind `eta`, `nu` at the publish (ns): from its receipt
    /// to `publish_ns` when a vehicle's autopilot made it (the vehicle service), 0 for the
    /// simulated plant (made at the publish).
    pub state_age_ns: u64,
}

/// `tau_k`, computed by the controller from `x_k`, and the controller's states behind it
/// (`I_k`, `u_r,k`, `s_k`, `s_PID,k`, whether it saturated): the command is what the plant
/// acted on, so a warm restart resumes from the last command published, exactly, however
/// the process died (eq. 26; see the controller's `resume`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::Command::v7")]
pub struct Command {
    pub tick: u64,
    pub status: u32,
    /// 1 if any axis was clipped (the integrators held this tick).
    pub saturated: u32,
    pub tau: [f64; 6],
    /// `publish_ns` of the state this command was computed from.
    pub state_publish_ns: u64,
    /// CLOCK_MONOTONIC time of this command's publish (ns).
    pub publish_ns: u64,
    pub i: [f64; 6],
    pub u_r: [f64; 6],
    pub s: [f64; 6],
    pub s_pid: [f64; 6],
    /// The law's own states after this tick where `i`, `u_r`, `s` do not say them all (the
    /// lag-robust PID-FTSMC's observer, filters and thrust estimate; zero for the others).
    pub law: [f64; LAW_STATE_LEN],
}

impl Default for Command {
    fn default() -> Self {
        Self {
            tick: 0,
            status: 0,
            saturated: 0,
            tau: [0.0; 6],
            state_publish_ns: 0,
            publish_ns: 0,
            i: [0.0; 6],
            u_r: [0.0; 6],
            s: [0.0; 6],
            s_pid: [0.0; 6],
            law: [0.0; LAW_STATE_LEN],
        }
    }
}

/// Length of [`Command::law`].
pub const LAW_STATE_LEN: usize = 100;

/// `d_k`, computed by the disturbance injector from `x_k`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::Disturbance::v7")]
pub struct DisturbanceWrench {
    pub tick: u64,
    pub status: u32,
    pub _reserved: u32,
    pub wrench: [f64; 6],
}

/// What the controller saw and computed at tick `k` (names of the paper).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::Telemetry::v7")]
pub struct Telemetry {
    pub tick: u64,
    pub status: u32,
    /// 1 if any axis was clipped.
    pub saturated: u32,
    pub eta_ref: [f64; 6],
    pub e: [f64; 6],
    pub s: [f64; 6],
    pub s_pid: [f64; 6],
    pub u_r: [f64; 6],
    pub tau: [f64; 6],
    /// `I_k`, the integral of `s` used at this tick (eq. 26): with `u_r`, `s`, `s_pid` and
    /// `saturated`, what a warm restart needs to go on exactly where this tick left off.
    pub i: [f64; 6],
}

/// Which service a heartbeat is from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u32)]
pub enum ServiceKind {
    Plant = 0,
    Controller = 1,
    Disturbance = 2,
    Recorder = 3,
    Bridge = 4,
}

impl ServiceKind {
    pub const TICKING: [ServiceKind; 4] = [
        ServiceKind::Plant,
        ServiceKind::Controller,
        ServiceKind::Disturbance,
        ServiceKind::Recorder,
    ];

    pub fn name(&self) -> &'static str {
        match self {
            ServiceKind::Plant => "plant",
            ServiceKind::Controller => "controller",
            ServiceKind::Disturbance => "disturbance",
            ServiceKind::Recorder => "recorder",
            ServiceKind::Bridge => "bridge",
        }
    }

    pub fn from_u32(v: u32) -> Option<Self> {
        [
            Self::Plant,
            Self::Controller,
            Self::Disturbance,
            Self::Recorder,
            Self::Bridge,
        ]
        .into_iter()
        .find(|s| *s as u32 == v)
    }

    pub fn from_name(n: &str) -> Option<Self> {
        [
            Self::Plant,
            Self::Controller,
            Self::Disturbance,
            Self::Recorder,
            Self::Bridge,
        ]
        .into_iter()
        .find(|s| s.name() == n)
    }
}

/// Phases of a service's life, in [`Heartbeat::phase`].
pub mod phase {
    /// Ports open, waiting for the epoch.
    pub const READY: u32 = 1;
    pub const RUNNING: u32 = 2;
    /// The last heartbeat: the loop has ended.
    pub const FINAL: u32 = 3;
}

/// Status bits of [`Heartbeat::status`].
pub mod heartbeat_status {
    /// No state for `state_timeout` (controller, disturbance, recorder).
    pub const STATE_MISSING: u32 = 1 << 0;
    /// The real-time setup asked for (SCHED_FIFO, mlockall, affinity) was refused.
    pub const RT_DEGRADED: u32 = 1 << 1;
    /// The recorder cannot write its files (a full disk, an I/O error): rows from then on
    /// are lost. Set from the first failure to the end.
    pub const WRITE_FAILED: u32 = 1 << 2;
    /// SCHED_FIFO and mlockall in force (and the affinity, if one was asked): what `--rt
    /// strict` holds every 1 kHz service to before anything is armed.
    pub const RT_GRANTED: u32 = 1 << 3;
}

/// Health from the loop itself, published from the tick (PX4's lesson).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::Heartbeat::v7")]
pub struct Heartbeat {
    /// [`ServiceKind`] as u32.
    pub service: u32,
    pub phase: u32,
    pub status: u32,
    pub pid: u32,
    /// The tick the service is at.
    pub tick: u64,
    /// Ticks executed.
    pub ticks: u64,
    /// Ticks whose input was not there in time, or whose wake-up came after the next tick.
    pub deadline_misses: u64,
    /// Inputs refused (non-finite, faulty).
    pub rejected: u64,
    /// Samples missing from a sequence (recorder).
    pub gaps: u64,
    /// Publishes that failed (no sample to loan, or the send failed): the data of those
    /// ticks never left the process.
    pub publish_failures: u64,
    /// Heap allocations counted on the tick path after start-up.
    pub tick_allocations: u64,
    pub lateness_p50_ns: u64,
    pub lateness_p99_ns: u64,
    /// p99.9: what a 60 s run's p99 hides (60 ticks), and what `auv bench` compares with
    /// the host's wake-up probe.
    pub lateness_p999_ns: u64,
    pub lateness_max_ns: u64,
    /// CPU time of the process (ns).
    pub cpu_ns: u64,
    /// Plant only: state publish to command available back at the plant, p50 / p99 (ns).
    pub loop_latency_p50_ns: u64,
    pub loop_latency_p99_ns: u64,
}

/// Clock mode in [`RunControl::clock`].
pub mod clock_mode {
    pub const REALTIME: u32 = 1;
    pub const LOCKSTEP: u32 = 2;
}

/// From the supervisor: when tick 0 is (CLOCK_MONOTONIC, ns), how many ticks, which clock.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::RunControl::v7")]
pub struct RunControl {
    pub epoch_ns: u64,
    pub ticks: u64,
    pub clock: u32,
    pub _reserved: u32,
}

/// From the recorder, in lockstep: every tick up to `tick` is recorded (flow control).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::Progress::v7")]
pub struct Progress {
    pub tick: u64,
}

/// From the supervisor to a restarted service: where the run was when it died (the last
/// state of the plant and the last command of the controller that the supervisor saw).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::Resume::v7")]
pub struct Resume {
    /// [`ServiceKind`] as u32: who this is for.
    pub service: u32,
    /// Which of `state` and `command` are valid ([`resume_valid`] bits).
    pub valid: u32,
    /// The pid of the process this is for (a resume for a dead one is ignored).
    pub pid: u32,
    pub _reserved: u32,
    pub state: PlantState,
    pub command: Command,
}

/// Bits of [`Resume::valid`].
pub mod resume_valid {
    pub const STATE: u32 = 1 << 0;
    pub const COMMAND: u32 = 1 << 1;
}

/// The streams a vehicle run asks of ArduSub, in the order of [`VehicleStatus::rate_hz`].
pub const VEHICLE_STREAMS: [&str; 7] = [
    "HEARTBEAT",
    "ATTITUDE",
    "LOCAL_POSITION_NED",
    "GLOBAL_POSITION_INT",
    "SERVO_OUTPUT_RAW",
    "SCALED_PRESSURE2",
    "SYS_STATUS",
];

/// Bits of [`VehicleStatus::flags`].
pub mod vehicle_flags {
    /// ArduSub's heartbeat says armed.
    pub const ARMED: u32 = 1 << 0;
    /// ArduSub's heartbeat says a failsafe is on (`MAV_STATE_CRITICAL`).
    pub const FAILSAFE: u32 = 1 << 1;
    /// Our commands are not flying the vehicle (disarmed, or a mode we did not set).
    pub const NOT_COMMANDED: u32 = 1 << 2;
    /// We stopped commanding for good (a pilot took the vehicle).
    pub const GIVEN_UP: u32 = 1 << 3;
    /// The vehicle reports a depth sensor (`SCALED_PRESSURE2`).
    pub const DEPTH_SENSOR: u32 = 1 << 4;
    /// A vehicle has been heard (before: every other field is "unknown").
    pub const HEARD: u32 = 1 << 5;
    /// ArduSub's motor outputs, read back, are not what we command (someone else is
    /// flying the vehicle).
    pub const OVERRIDDEN: u32 = 1 << 6;
}

/// Values of [`VehicleStatus::depth_source`].
pub mod depth_source {
    pub const NONE: u32 = 0;
    /// ArduSub's position estimate (`LOCAL_POSITION_NED.z`).
    pub const ESTIMATE: u32 = 1;
    /// The depth sensor alone (`GLOBAL_POSITION_INT.relative_alt`): no position source.
    pub const SENSOR: u32 = 2;

    pub fn name(s: u32) -> &'static str {
        match s {
            ESTIMATE => "position estimate (LOCAL_POSITION_NED)",
            SENSOR => "depth sensor only (GLOBAL_POSITION_INT)",
            _ => "none",
        }
    }
}

/// What a vehicle says of itself, as a ground station shows it first (armed, mode, link
/// health and the state rates, battery, depth source): from the vehicle service on a
/// vehicle run, every [`VEHICLE_STATUS_EVERY`] ticks. Atomics read in the tick, no lock.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("auv::VehicleStatus::v7")]
pub struct VehicleStatus {
    pub tick: u64,
    /// The age of ArduSub's last heartbeat (us; `u64::MAX`: never heard).
    pub heartbeat_age_us: u64,
    /// The age of the state published at this tick (us; `u64::MAX`: none yet).
    pub state_age_us: u64,
    /// `ATTITUDE`s refused as absurd (never flown on).
    pub state_refused: u64,
    /// [`vehicle_flags`] bits.
    pub flags: u32,
    /// ArduSub's custom mode (`u32::MAX`: unknown).
    pub mode: u32,
    /// [`depth_source`].
    pub depth_source: u32,
    /// `SYS_STATUS` battery voltage (mV; 0: unknown) and remaining (%; -1: unknown).
    pub battery_mv: u32,
    pub battery_pct: i32,
    /// Events of ArduSub's motor outputs not being what we command (someone else flew
    /// the vehicle) so far; [`vehicle_flags::OVERRIDDEN`] while one is on.
    pub overridden_events: u32,
    /// Each stream's rate over the last second (Hz), in [`VEHICLE_STREAMS`] order.
    pub rate_hz: [f32; 7],
    /// The mode's name, NUL-padded ASCII.
    pub mode_name: [u8; 20],
}

/// Ticks between two [`VehicleStatus`] (10 Hz at 1 kHz).
pub const VEHICLE_STATUS_EVERY: u64 = 100;

impl VehicleStatus {
    pub fn mode_name(&self) -> &str {
        let n = self.mode_name.iter().position(|b| *b == 0).unwrap_or(20);
        std::str::from_utf8(&self.mode_name[..n]).unwrap_or("?")
    }
}
