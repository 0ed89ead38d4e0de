//! The scenario file, section by section. Every section but `[controller]` has defaults;
//! unknown keys are errors.

use serde::Deserialize;

use crate::actuator::model::{Actuator, Heavy, ThrusterDynamics};
use crate::limits::ActuatorLimits;
use crate::model::VehicleParams;

/// A whole scenario, as loaded and checked.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Set from the file name when absent.
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Simulated duration (s).
    pub duration_s: f64,
    #[serde(default)]
    pub evaluation: Evaluation,
    #[serde(default)]
    pub vehicle: VehicleParams,
    #[serde(default)]
    pub actuator: ActuatorSection,
    /// `[current]`: the water's own motion (none by default).
    #[serde(default)]
    pub current: super::environment::CurrentSection,
    /// `[sensors]`: what the controller measures of the state (exact by default).
    #[serde(default)]
    pub sensors: super::environment::SensorsSection,
    pub controller: ControllerSection,
    #[serde(default)]
    pub disturbance: DisturbanceSection,
    #[serde(default)]
    pub reference: ReferenceSection,
    #[serde(default)]
    pub initial: InitialSection,
    #[serde(default)]
    pub metrics: MetricsSection,
    #[serde(default)]
    pub runtime: RuntimeSection,
    #[serde(default)]
    pub bridge: BridgeSection,
    #[serde(default)]
    pub supervision: SupervisionSection,
    #[serde(default)]
    pub recording: RecordingSection,
    /// `[study]`: bounds for `auv tune`, ranges for `auv sweep`.
    #[serde(default)]
    pub study: super::study::StudySection,
    /// `[[fault]]`: faults injected on purpose (`--fault` adds to them).
    #[serde(default, rename = "fault")]
    pub faults: Vec<crate::faults::FaultSpec>,
}

/// `[recording]`: what a run writes besides `summary.json` (`--record` overrides it).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingSection {
    /// `"csv"` (`trajectory.csv`) and/or `"mcap"` (`recording.mcap`, a ROS 2 bag) or
    /// `"mcap-json"` (`recording.mcap` with the JSON channels of before); csv and mcap by
    /// default.
    /// `auv run` always writes its CSV files (its report and the salvage of a cut-short
    /// run read them): there `formats` only decides whether `recording.mcap` is written.
    pub formats: Vec<String>,
}

impl RecordingSection {
    /// The format names accepted in `formats`.
    pub const FORMATS: [&'static str; 3] = ["csv", "mcap", "mcap-json"];
    /// The formats recorded when none is given.
    pub const DEFAULT: [&'static str; 2] = ["csv", "mcap"];

    pub fn wants(&self, format: &str) -> bool {
        self.formats.iter().any(|f| f == format)
    }
}

impl Default for RecordingSection {
    fn default() -> Self {
        Self {
            formats: Self::DEFAULT.iter().map(|f| f.to_string()).collect(),
        }
    }
}

/// `[supervision]`: what `auv run` holds a run to, and how it restarts a service that
/// dies. `restart`, `max_restarts`, `window_s` and `backoff_ms` are the policy of every
/// service; `[supervision.<service>]` overrides them for one.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisionSection {
    /// A run with more than this fraction of its ticks without an admitted command
    /// (failsafe or refused) exits with status 4 (`--max-no-command` overrides it).
    pub max_no_command: f64,
    /// The common policy (see [`RestartPolicy`]).
    pub restart: Restart,
    pub max_restarts: u32,
    pub window_s: f64,
    pub backoff_ms: f64,
    /// A restarted controller: `warm` resumes `I`, `u_r` and `s` from its last telemetry
    /// (bumpless); `cold` starts them at zero.
    pub restart_mode: RestartMode,
    pub plant: Option<PolicyOverride>,
    pub controller: Option<PolicyOverride>,
    pub disturbance: Option<PolicyOverride>,
    pub recorder: Option<PolicyOverride>,
    pub bridge: Option<PolicyOverride>,
}

impl Default for SupervisionSection {
    fn default() -> Self {
        Self {
            max_no_command: 0.01,
            restart: RestartPolicy::default().restart,
            max_restarts: RestartPolicy::default().max_restarts,
            window_s: RestartPolicy::default().window_s,
            backoff_ms: RestartPolicy::default().backoff_ms,
            restart_mode: RestartMode::Warm,
            plant: None,
            controller: None,
            disturbance: None,
            recorder: None,
            bridge: None,
        }
    }
}

impl SupervisionSection {
    /// The policy of one service (`plant`, ..., `bridge`).
    pub fn policy_of(&self, service: &str) -> RestartPolicy {
        let o = match service {
            "plant" => &self.plant,
            "controller" => &self.controller,
            "disturbance" => &self.disturbance,
            "recorder" => &self.recorder,
            "bridge" => &self.bridge,
            _ => &None,
        };
        let p = RestartPolicy {
            restart: self.restart,
            max_restarts: self.max_restarts,
            window_s: self.window_s,
            backoff_ms: self.backoff_ms,
        };
        match o {
            None => p,
            Some(o) => RestartPolicy {
                restart: o.restart.unwrap_or(p.restart),
                max_restarts: o.max_restarts.unwrap_or(p.max_restarts),
                window_s: o.window_s.unwrap_or(p.window_s),
                backoff_ms: o.backoff_ms.unwrap_or(p.backoff_ms),
            },
        }
    }
}

/// When `auv run` restarts a service.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// A death ends the run (exit 3): the behaviour before restarts.
    Never,
    /// A service that ends before the run does (a signal, a non-zero status, or an exit
    /// mid-run) is restarted.
    OnFailure,
    /// As `on-failure`, and the bridge also when it exits with status 0 (it is not bound
    /// to the run's end as the 1 kHz services are).
    Always,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestartPolicy {
    pub restart: Restart,
    /// At most this many restarts of one service within `window_s`; one more is an
    /// exhausted budget (exit 3).
    pub max_restarts: u32,
    pub window_s: f64,
    /// Wait this long after a death before the restart.
    pub backoff_ms: f64,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self {
            restart: Restart::OnFailure,
            max_restarts: 5,
            window_s: 10.0,
            backoff_ms: 20.0,
        }
    }
}

/// `[supervision.<service>]`: what differs from the common policy.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyOverride {
    pub restart: Option<Restart>,
    pub max_restarts: Option<u32>,
    pub window_s: Option<f64>,
    pub backoff_ms: Option<f64>,
}

/// How a restarted controller starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RestartMode {
    Warm,
    Cold,
}

/// `[bridge]`: the Zenoh bridge that `auv run` starts with the services.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeSection {
    pub enabled: bool,
    /// A bridge that cannot start fails the run (`false`: a warning, and the run goes on
    /// without remote monitoring).
    pub required: bool,
    /// Forwarding rate per topic (Hz, at most 1000).
    pub rates: BridgeRates,
    /// The vehicle's secret key file (`auv keygen`); `--signing-key` overrides it. None:
    /// an ephemeral key, which no monitor can trust.
    pub signing_key: Option<String>,
    /// `[bridge.ros2]`: the ROS 2 gateway (rmw_zenoh's wire format).
    pub ros2: Ros2Section,
}

impl Default for BridgeSection {
    fn default() -> Self {
        Self {
            enabled: true,
            required: true,
            rates: BridgeRates::default(),
            signing_key: None,
            ros2: Ros2Section::default(),
        }
    }
}

/// `[bridge.ros2]`: the bridge also publishes the vehicle to ROS 2 over rmw_zenoh
/// (`/auv/<id>/odom`, `pose`, `reference`, `wrench`, `/diagnostics`); `auv run --ros2`
/// turns it on from the command line.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Section {
    pub enabled: bool,
    /// `ROS_DOMAIN_ID` of the ROS 2 side (0 to 232).
    pub domain_id: u32,
    /// Odometry, pose, reference and wrench rate (Hz, above 0, at most 1000).
    pub rate: f64,
    /// `/diagnostics` rate (Hz, 0.1 to 100).
    pub diagnostics_rate: f64,
    /// The ROS 2 router (rmw_zenohd) to connect to.
    pub connect: String,
    /// A Zenoh json5 file for the gateway's session instead of the built-in
    /// `deploy/zenoh/ros2.json5` (`connect` still replaces its connect endpoints).
    pub zenoh_config: Option<String>,
}

impl Default for Ros2Section {
    fn default() -> Self {
        Self {
            enabled: false,
            domain_id: 0,
            rate: 50.0,
            diagnostics_rate: 1.0,
            connect: "tcp/localhost:7447".into(),
            zenoh_config: None,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeRates {
    pub state: f64,
    pub command: f64,
    pub disturbance: f64,
    pub telemetry: f64,
    pub health: f64,
}

impl Default for BridgeRates {
    fn default() -> Self {
        Self {
            state: 50.0,
            command: 50.0,
            disturbance: 50.0,
            telemetry: 50.0,
            health: 1.0,
        }
    }
}

/// How the controller meets the integrator (sheet sec. 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Evaluation {
    /// Once per tick on the state at `t_k`, `tau_k` and `d_k` held over the RK4 step:
    /// what a 1 kHz process does.
    #[default]
    Tick,
    /// The smooth part of the controller and the disturbance re-evaluated at RK4 stages
    /// 2-4 (the paper's Simulink ode4): for reproduction only, in process only.
    Stage,
}

impl Evaluation {
    pub fn as_str(&self) -> &'static str {
        match self {
            Evaluation::Tick => "tick",
            Evaluation::Stage => "stage",
        }
    }
}

/// `[actuator] model`: the box on `tau`, or the Heavy's eight T200 thrusters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActuatorModel {
    /// `|tau_i| <= tau_max_i` per axis (`limit = false`: none, the paper's ideal actuator).
    #[default]
    Box,
    /// Eight T200 thrusters in the vectored 6-DOF frame: allocation, limits, lag.
    HeavyT200,
}

impl ActuatorModel {
    pub fn as_str(&self) -> &'static str {
        match self {
            ActuatorModel::Box => "box",
            ActuatorModel::HeavyT200 => "heavy-t200",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorSection {
    pub model: ActuatorModel,
    /// Box only: `false` is the unlimited model of the paper.
    pub limit: bool,
    /// Box only: per-axis box on `tau` (N, N m).
    pub tau_max: [f64; 6],
    /// Heavy only: the most a T200 pushes forward (N; 51.48 at 16 V).
    pub forward_max_n: f64,
    /// Heavy only: the most a T200 pushes in reverse (N, positive; 40.21 at 16 V).
    pub reverse_max_n: f64,
    /// Heavy only: how each thrust follows its command, `"first-order"` (the default) or
    /// `"t200"` (the identified third-order model).
    pub dynamics: ThrusterDynamics,
    /// Heavy only, `first-order`: the thrust's time constant (s; 0: instant).
    pub time_constant_s: f64,
    /// Heavy only, `t200`: the identified model's time axis stretched by this factor (2:
    /// half as fast).
    pub time_scale: f64,
    /// Heavy only: commands within +-deadband_n make no thrust (N).
    pub deadband_n: f64,
    /// Heavy only: the fastest a thrust changes (N/s); absent: no limit but the lag.
    pub rate_max_n_per_s: Option<f64>,
}

impl Default for ActuatorSection {
    fn default() -> Self {
        Self {
            model: ActuatorModel::Box,
            limit: true,
            tau_max: ActuatorLimits::DEFAULT_TAU_MAX,
            forward_max_n: crate::actuator::t200::F_FORWARD_MAX,
            reverse_max_n: crate::actuator::t200::F_REVERSE_MAX,
            dynamics: ThrusterDynamics::FirstOrder,
            time_constant_s: crate::actuator::t200::TIME_CONSTANT_S,
            time_scale: 1.0,
            deadband_n: 0.0,
            rate_max_n_per_s: None,
        }
    }
}

impl ActuatorSection {
    /// The box of `model = "box"` (for the Heavy: the box its thrusters fit in).
    pub fn limits(&self) -> ActuatorLimits {
        self.actuator().admission()
    }

    /// The actuator of the section (validated: the Heavy's limits are `lo < 0 < hi`).
    pub fn actuator(&self) -> Actuator {
        match self.model {
            ActuatorModel::Box => Actuator::Box(ActuatorLimits {
                tau_max: self.limit.then_some(self.tau_max),
            }),
            ActuatorModel::HeavyT200 => Actuator::Heavy(Box::new(
                Heavy::new(
                    self.forward_max_n,
                    self.reverse_max_n,
                    self.dynamics,
                    self.time_constant_s,
                    self.time_scale,
                    self.deadband_n,
                    self.rate_max_n_per_s.unwrap_or(f64::INFINITY),
                )
                .expect("validated: the T200 limits are finite and positive"),
            )),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    PidFtsmc,
    /// The lag-robust PID-FTSMC (docs/src/pid-ftsmc-robust.md).
    PidFtsmcRobust,
    Ctc,
    Smc,
}

impl ControllerKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            ControllerKind::PidFtsmc => "pid-ftsmc",
            ControllerKind::PidFtsmcRobust => "pid-ftsmc-robust",
            ControllerKind::Ctc => "ctc",
            ControllerKind::Smc => "smc",
        }
    }
}

/// `[controller]`: `kind` picks the gains section that must be present.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    pub kind: ControllerKind,
    pub pid_ftsmc: Option<PidFtsmcGains>,
    pub pid_ftsmc_robust: Option<PidFtsmcRobustGains>,
    pub ctc: Option<CtcGains>,
    pub smc: Option<SmcGains>,
}

/// PID-FTSMC gains (sheet sec. 5), 6-vectors in the order x y z phi theta psi.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidFtsmcGains {
    pub kp: [f64; 6],
    pub ki: [f64; 6],
    pub k1: [f64; 6],
    pub k2: [f64; 6],
    pub k3: [f64; 6],
    pub a: [f64; 6],
    /// `alpha > 1` (Lemma 1).
    #[serde(default = "default_alpha")]
    pub alpha: f64,
    /// `0 < gamma < 1`.
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Floor of `|e|` in the `|e|^(gamma-1)` factor of eq. 23.
    #[serde(default = "default_eps")]
    pub eps: f64,
}

/// The lag-robust PID-FTSMC's gains (docs/src/pid-ftsmc-robust.md), 6-vectors in the order
/// x y z phi theta psi; the names of the paper's law where the term is the paper's.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidFtsmcRobustGains {
    /// `s_PID = kp s + ki I + s_dot` (eq. 15) and `s_dot = -kp s - ...` in the loop.
    pub kp: [f64; 6],
    pub ki: [f64; 6],
    /// The surface `s = e_dot + k1 phi_alpha(e) + k2 phi_gamma(e)` (eq. R1).
    pub k1: [f64; 6],
    pub k2: [f64; 6],
    /// The reaching term `u_r_dot = (k3 + a) sat(s_PID / phi)` (eq. R4).
    pub k3: [f64; 6],
    pub a: [f64; 6],
    #[serde(default = "default_alpha")]
    pub alpha: f64,
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Half-width of the surface's linear-quadratic branch around `e = 0` (m, rad).
    pub e0: [f64; 6],
    /// Cap of the surface term `k1 phi_alpha + k2 phi_gamma` (m/s, rad/s): the fastest
    /// closing speed the surface asks for far from the reference.
    pub v_max: [f64; 6],
    /// Boundary layer of the reaching law (`sat(s_PID / phi)`; m/s^2, rad/s^2 of `s_PID`).
    pub phi: [f64; 6],
    /// Bandwidth of the disturbance observer (rad/s; 0: none).
    pub observer: [f64; 6],
    /// Time constant of the filter on the measured `s_dot` (s; 0: the raw difference).
    pub s_dot_filter_s: f64,
    /// Lead through the thrusters' lag: `tau_c = tau_d + lead_s D[tau_d]` (s; 0: none).
    /// Absent: the actuator's equivalent time constant (the first-order lag's, or 20 ms
    /// times `time_scale` for the T200; 0 for the box).
    #[serde(default)]
    pub lead_s: Option<f64>,
    /// Time constant of the filter of the lead's derivative `D` (s; > 0).
    pub lead_filter_s: f64,
}

fn default_alpha() -> f64 {
    1.5
}
fn default_gamma() -> f64 {
    0.8
}
fn default_eps() -> f64 {
    1e-3
}

/// Computed-torque gains (sheet sec. 7): `Kp = omega_n^2`, `Kd = 2 zeta omega_n` per axis.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CtcGains {
    pub kp: [f64; 6],
    pub kd: [f64; 6],
}

/// Conventional SMC gains (sheet sec. 7): `s = e_dot + lambda e`, switching gain `K`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SmcGains {
    pub lambda: [f64; 6],
    #[serde(rename = "K")]
    pub k: [f64; 6],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    #[default]
    None,
    /// The paper's state-dependent profile (sec. 4 of the paper, sheet sec. 3).
    Paper,
    /// A constant body-frame wrench `wrench` (N, N m).
    Constant,
}

#[derive(Clone, Debug, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSection {
    #[serde(default)]
    pub kind: DisturbanceKind,
    /// For `kind = "constant"`.
    pub wrench: Option<[f64; 6]>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceKind {
    /// Eq. 34.
    #[default]
    Paper,
    /// Hold the pose `eta`.
    Hold,
    /// Hold `eta`, then move to each of `steps` at its time, over `ramp_s`.
    Steps,
}

#[derive(Clone, Debug, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSection {
    #[serde(default)]
    pub kind: ReferenceKind,
    /// For `kind = "hold"` and `"steps"`.
    pub eta: Option<[f64; 6]>,
    /// Ramp into the reference from `[initial] eta` over this long (s; 0: none), and,
    /// for `kind = "steps"`, the time of each step.
    #[serde(default)]
    pub ramp_s: f64,
    /// For `kind = "steps"`: `[at_s, x, y, z, phi, theta, psi]`, in time order.
    pub steps: Option<Vec<[f64; 7]>>,
}

/// Initial state; all zeros in the paper.
#[derive(Clone, Debug, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSection {
    pub eta: [f64; 6],
    pub nu: [f64; 6],
}

/// The comparison window and band of the measures (docs/src/model-and-controller.md).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSection {
    /// RMS, max error and chattering are taken over `[window_s[0], window_s[1]]`.
    pub window_s: [f64; 2],
    /// Settled means `|e| <` this for the rest of the run (m or rad).
    pub settle_band: f64,
}

impl Default for MetricsSection {
    fn default() -> Self {
        Self {
            window_s: [10.0, 60.0],
            settle_band: 0.01,
        }
    }
}

/// How the services run as processes (ignored by `auv sim`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeSection {
    /// Part of every shared-memory service name, so two vehicles can share a machine.
    pub vehicle_id: String,
    /// Without a fresh command for this long the plant enters failsafe (tau = 0).
    pub command_timeout_ms: f64,
    /// A service that sees no state for this long reports it in its heartbeat.
    pub state_timeout_ms: f64,
    /// Ask for SCHED_FIFO at `fifo_priority` (warns and goes on where not permitted).
    pub sched_fifo: bool,
    pub fifo_priority: i32,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` after start-up.
    pub lock_memory: bool,
    /// Pin every service to this CPU (none: let the OS place them).
    pub cpu: Option<usize>,
    /// Phase of each service within the 1 ms tick (us), realtime clock only.
    pub phase_us: PhaseOffsets,
    /// How long a service waits for the run to be started (s); 0: forever (systemd).
    pub start_timeout_s: f64,
    /// PM QoS: hold `/dev/cpu_dma_latency` at this many us for the life of each service
    /// (0: idle CPUs poll instead of halting; none: leave the host as it is). A warning and
    /// `RT_DEGRADED` in the heartbeat where not permitted.
    pub cpu_dma_latency_us: Option<u32>,
    /// `--rt strict` (not a scenario key): SCHED_FIFO and mlockall are required, with the
    /// affinity asked; a service not granted them refuses to start
    /// ([`crate::runtime::rt_setup::RtPolicy`]).
    #[serde(skip)]
    pub rt_strict: bool,
}

impl Default for RuntimeSection {
    fn default() -> Self {
        Self {
            vehicle_id: "rov1".into(),
            command_timeout_ms: 20.0,
            state_timeout_ms: 20.0,
            sched_fifo: false,
            fifo_priority: 80,
            lock_memory: false,
            cpu: None,
            phase_us: PhaseOffsets::default(),
            start_timeout_s: 30.0,
            cpu_dma_latency_us: None,
            rt_strict: false,
        }
    }
}

/// Where in the 1 ms tick each service wakes. The plant publishes `x_k` at phase 0, the
/// controller and the disturbance wake on its arrival in lockstep, or at their phase in
/// realtime, and the plant integrates with what it has at its next tick.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhaseOffsets {
    pub plant: u32,
    pub controller: u32,
    pub disturbance: u32,
    pub recorder: u32,
}

impl Default for PhaseOffsets {
    fn default() -> Self {
        Self {
            plant: 0,
            controller: 0,
            disturbance: 0,
            recorder: 500,
        }
    }
}
