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
    /// List the built-in scenarios.
    Scenarios,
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
