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
    /// List the built-in scenarios.
    Scenarios,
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
