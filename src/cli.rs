//! The command line (clap): the subcommands, and the argument groups several of them share.
//! Each subcommand's own arguments live beside its code in `command/<name>.rs`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::command::{
    dashboard::DashboardArgs, monitor::MonitorArgs, run::RunArgs, service::ServiceArgs,
    sim::SimArgs, start::StartArgs, sweep::SweepArgs, tune::TuneArgs,
};

#[derive(Parser, Debug)]
#[command(
    name = "auv",
    version,
    about = "BlueROV2 PID-FTSMC trajectory-tracking stack"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scenario in one process, deterministically, as fast as possible.
    Sim(SimArgs),
    /// Run the scenario on the multi-process stack (plant, controller, disturbance,
    /// recorder as four processes over iceoryx2), supervise it and report.
    Run(RunArgs),
    /// Start one service on its own (what `auv run` starts, and what systemd runs).
    Service(ServiceArgs),
    /// An ArduSub-compatible simulated BlueROV2 Heavy behind a MAVLink endpoint, for
    /// `auv run --vehicle-link` without a vehicle.
    Sitl(crate::command::sitl::SitlArgs),
    /// Check a vehicle's ArduSub parameters and state against what a flight by auv
    /// needs, before arming it: a table, exit 0 or 5 (a failure).
    Preflight(crate::command::preflight::PreflightArgs),
    /// Start a run of services that were started one by one (systemd): wait until all four
    /// are ready, then fix the epoch.
    Start(StartArgs),
    /// Watch a running vehicle over Zenoh: a live dashboard, or JSON lines for scripts.
    Monitor(MonitorArgs),
    /// Serve a browser dashboard of the vehicles seen over Zenoh (read-only).
    Dashboard(DashboardArgs),
    /// The BlueOS extension's entry (the container's first process): checks auv.env,
    /// serves the dashboard to BlueOS, runs the stack on the vehicle once.
    Blueos(crate::command::blueos::BlueosArgs),
    /// List the built-in scenarios.
    Scenarios,
    /// Make a vehicle's signing key pair (secret for the bridge, public for monitors).
    Keygen(crate::command::keygen::KeygenArgs),
    /// Search a controller's gains for a scenario (CMA-ES over in-process runs, in parallel).
    Tune(TuneArgs),
    /// Run a scenario over a grid or a random sample of model and disturbance parameters.
    Sweep(SweepArgs),
    /// The comparison measures of several runs side by side (from each run's summary.json).
    Compare(crate::command::compare::CompareArgs),
    /// PNG figures of one or more runs (path, pose, error, velocity, thrust, disturbance,
    /// timing), several runs overlaid.
    Plot(crate::command::plot::PlotArgs),
    /// Run paper-exact, paper, paper-bad-gains, ctc and smc in process and write their
    /// figures, the comparison table and a README into one directory.
    Paper(crate::command::paper::PaperArgs),
    /// Rewrite a recording.mcap cut short (its writer killed) into a complete file.
    Recover(crate::command::recover::RecoverArgs),
    /// The standard fault campaign: each service killed and stopped, the controller's
    /// in-service faults, one short run each; a pass/fail table in faults.md and faults.json.
    Faults(crate::command::faults::FaultsArgs),
    /// The host's real-time readiness (preemption, idle states, SCHED_FIFO, mlockall,
    /// PM QoS, limits, isolated CPUs), each with what changes it, and a wake-up probe.
    Doctor(crate::command::doctor::DoctorArgs),
    /// Measure the stack against this host's floor in one run: in-process speed, the
    /// wake-up floor, a raw iceoryx2 ring, lockstep, realtime at each scheduling; one
    /// markdown table with the targets.
    Bench(crate::command::bench::BenchArgs),
    /// The head-to-head on ArduSub's own SITL: a scenario (depth-hold) flown at once by auv,
    /// by ArduSub's GUIDED and by its ALT_HOLD, each on a SITL of its own; the table and
    /// a figure.
    Versus(crate::command::versus::VersusArgs),
    /// One node of `auv bench`'s iceoryx2 ring (spawned by `auv bench`, not for users).
    #[command(name = "bench-ring-node", hide = true)]
    BenchRingNode(crate::command::bench::RingNodeArgs),
}

/// How the bridge reaches Zenoh.
#[derive(Args, Debug, Clone, Default)]
pub struct ZenohArgs {
    /// Zenoh configuration (json5, Zenoh's format; see deploy/zenoh/). Default: a peer
    /// listening on tcp/127.0.0.1:7447 only, scouting off.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Replace the configuration's listen endpoints with this one.
    #[arg(long)]
    pub zenoh_listen: Option<String>,
    /// Forward state, command, disturbance and telemetry at this rate (Hz, up to 1000).
    #[arg(long)]
    pub bridge_rate: Option<f64>,
    /// The bridge's secret key file (`auv keygen`); default: the scenario's
    /// [bridge] signing_key, else an ephemeral key no monitor can trust.
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// Publish the vehicle to ROS 2 as well, over rmw_zenoh ([bridge.ros2] enabled):
    /// /auv/<id>/odom, pose, reference, wrench and /diagnostics.
    #[arg(long)]
    pub ros2: bool,
    /// ROS_DOMAIN_ID of the ROS 2 side (default: [bridge.ros2] domain_id, 0).
    #[arg(long, value_name = "N")]
    pub ros2_domain: Option<u32>,
    /// The ROS 2 router (rmw_zenohd) to connect to (default: [bridge.ros2] connect,
    /// tcp/localhost:7447, rmw_zenohd's port, which is also the bridge's own listener by
    /// default: with rmw_zenohd on this machine, move the bridge with --zenoh-listen
    /// tcp/127.0.0.1:7448; reaching the bridge itself, the gateway warns and retries).
    #[arg(long, value_name = "ENDPOINT")]
    pub ros2_connect: Option<String>,
    /// Zenoh json5 for the ROS 2 session (default: deploy/zenoh/ros2.json5, built in).
    #[arg(long, value_name = "FILE")]
    pub ros2_config: Option<PathBuf>,
}

impl ZenohArgs {
    /// The bridge's options as `auv_bridge::options::resolve` takes them (the supervisor
    /// checks them before the stack starts, and passes them on to the bridge).
    pub fn overrides(&self) -> auv_bridge::options::Overrides {
        auv_bridge::options::Overrides {
            zenoh_config: self.zenoh_config.clone(),
            zenoh_listen: self.zenoh_listen.clone(),
            bridge_rate: self.bridge_rate,
            signing_key: self.signing_key.clone(),
            ros2: self.ros2,
            ros2_domain: self.ros2_domain,
            ros2_connect: self.ros2_connect.clone(),
            ros2_config: self.ros2_config.clone(),
        }
    }
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockArg {
    Realtime,
    Lockstep,
}

/// `--rt`: how much real time the 1 kHz services insist on.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtArg {
    /// SCHED_FIFO, mlockall and the scenario's CPU required: a service not granted them
    /// does not start, and nothing is armed.
    Strict,
    /// What the scenario asks; a refusal is a warning (RT_DEGRADED in the heartbeat).
    Warn,
    /// No real-time setup (normal scheduling, nothing locked or pinned).
    Off,
}

impl From<RtArg> for auv_shared::runtime::rt_setup::RtPolicy {
    fn from(r: RtArg) -> Self {
        match r {
            RtArg::Strict => Self::Strict,
            RtArg::Warn => Self::Warn,
            RtArg::Off => Self::Off,
        }
    }
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServiceName {
    Plant,
    Controller,
    Disturbance,
    Recorder,
    Bridge,
    /// The plant's place taken by a real vehicle: ArduSub over MAVLink (`--vehicle-link`).
    Vehicle,
}

impl ServiceName {
    pub const ALL: [ServiceName; 4] = [
        ServiceName::Plant,
        ServiceName::Controller,
        ServiceName::Disturbance,
        ServiceName::Recorder,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            ServiceName::Plant => "plant",
            ServiceName::Controller => "controller",
            ServiceName::Disturbance => "disturbance",
            ServiceName::Recorder => "recorder",
            ServiceName::Bridge => "bridge",
            ServiceName::Vehicle => "vehicle",
        }
    }
}

/// Faults to inject (added to the scenario's `[[fault]]` entries).
#[derive(Args, Debug, Clone, Default)]
pub struct FaultArgs {
    /// `SERVICE:ACTION@TIME[+DURATION][:ARG]`, repeatable: e.g. `controller:kill@3s`,
    /// `plant:stop@2s+300ms`, `controller:nan@5s+100ms`, `controller:late@4s+1s:1500us`.
    /// Actions: kill, term, stop (signals from the supervisor); hang, silent, late, nan,
    /// stuck, reset (inside the service, at the exact tick).
    #[arg(long = "fault", value_name = "SPEC")]
    pub faults: Vec<String>,
}

#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// A built-in scenario name (see `auv scenarios`) or a path to a TOML file.
    #[arg(long, short, default_value = "paper")]
    pub scenario: String,
    /// Override the scenario's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Run this controller instead of the scenario's `[controller] kind` (its gains
    /// section must be in the scenario: the `heavy*` scenarios have all three).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// Ramp into the reference from the initial pose over S seconds, over the scenario's
    /// `[reference] ramp_s` (0: none; a vehicle run's default is 10).
    #[arg(long, value_name = "S")]
    pub ramp: Option<f64>,
    /// Output directory (default: runs/<scenario>-<timestamp>). A directory that another
    /// run is writing, or that holds an earlier run's files, is refused.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the files of an earlier run in `--out` (never those of a run in progress).
    #[arg(long)]
    pub overwrite: bool,
}

/// `--controller`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerArg {
    PidFtsmc,
    PidFtsmcRobust,
    Ctc,
    Smc,
}

impl ControllerArg {
    pub fn kind(&self) -> auv_shared::scenario::ControllerKind {
        use auv_shared::scenario::ControllerKind;
        match self {
            ControllerArg::PidFtsmc => ControllerKind::PidFtsmc,
            ControllerArg::PidFtsmcRobust => ControllerKind::PidFtsmcRobust,
            ControllerArg::Ctc => ControllerKind::Ctc,
            ControllerArg::Smc => ControllerKind::Smc,
        }
    }
}
