//! Command-line definitions (clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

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
    /// Start a run of services that were started one by one (systemd): wait until all four
    /// are ready, then fix the epoch.
    Start(StartArgs),
    /// Watch a running vehicle over Zenoh: a live dashboard, or JSON lines for scripts.
    Monitor(MonitorArgs),
    /// List the built-in scenarios.
    Scenarios,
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
}

#[derive(Args, Debug)]
pub struct MonitorArgs {
    /// A Zenoh endpoint to connect to (repeatable). Default: tcp/127.0.0.1:7447.
    #[arg(long)]
    pub connect: Option<String>,
    /// The vehicle to watch. Without it: list the vehicles that can be seen.
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Zenoh configuration (json5), e.g. deploy/zenoh/remote-client.json5.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print N decoded samples as JSON lines and exit.
    #[arg(long, value_name = "N")]
    pub json: Option<u64>,
    /// With --json: the topic (state, command, disturbance, telemetry, health/*, or ** for all).
    #[arg(long, default_value = "state")]
    pub topic: String,
    /// With --json: also print liveliness changes of the services.
    #[arg(long)]
    pub alive: bool,
    /// With --json: give up after this many seconds.
    #[arg(long, default_value = "30")]
    pub timeout: f64,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// `realtime`: a hard 1 kHz tick on CLOCK_MONOTONIC; `lockstep`: each service waits for
    /// its inputs, deterministic and as fast as the machine goes.
    #[arg(long, value_enum, default_value = "realtime")]
    pub clock: ClockArg,
    /// Override the scenario's vehicle id (part of every shared-memory name).
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Seconds a service gets to stop after SIGTERM before SIGKILL.
    #[arg(long, default_value = "3")]
    pub grace: f64,
    /// Do not start the Zenoh bridge.
    #[arg(long)]
    pub no_bridge: bool,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

#[derive(Args, Debug)]
pub struct StartArgs {
    /// A built-in scenario name or a path to a TOML file.
    #[arg(long, short, default_value = "paper")]
    pub scenario: String,
    /// Override the scenario's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    #[arg(long, value_enum, default_value = "realtime")]
    pub clock: ClockArg,
    /// Override the scenario's vehicle id.
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Seconds to wait for the services (0: forever).
    #[arg(long, default_value = "0")]
    pub wait: f64,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockArg {
    Realtime,
    Lockstep,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServiceName {
    Plant,
    Controller,
    Disturbance,
    Recorder,
    Bridge,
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
        }
    }
}

#[derive(Args, Debug)]
pub struct ServiceArgs {
    pub name: ServiceName,
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Override the scenario's vehicle id.
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Seconds to wait for `auv run` or `auv start` to start the run (0: forever, as under
    /// systemd). Default: the scenario's runtime.start_timeout_s (30).
    #[arg(long)]
    pub wait_start: Option<f64>,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// A built-in scenario name (see `auv scenarios`) or a path to a TOML file.
    #[arg(long, short, default_value = "paper")]
    pub scenario: String,
    /// Override the scenario's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output directory (default: runs/<scenario>-<timestamp>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Override the scenario's evaluation scheme.
    #[arg(long, value_enum)]
    pub evaluation: Option<EvaluationArg>,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvaluationArg {
    Tick,
    Stage,
}
