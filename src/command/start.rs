//! `auv start`: for services started one by one (systemd), wait until all four are ready,
//! then fix the epoch.

use std::process::ExitCode;

use auv_shared::runtime::clock::ClockMode;
use clap::Args;

use super::common::{load_scenario, with_vehicle};
use crate::cli::{ClockArg, ScenarioArgs};
use auv_supervisor as supervisor;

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

pub fn run(args: StartArgs) -> anyhow::Result<ExitCode> {
    let common = ScenarioArgs {
        scenario: args.scenario.clone(),
        duration: args.duration,
        controller: None,
        ramp: None,
        out: None,
        overwrite: false,
    };
    let scenario = with_vehicle(load_scenario(&common)?, &args.vehicle)?;
    anyhow::ensure!(
        args.wait.is_finite() && (0.0..=1e6).contains(&args.wait),
        "--wait: 0 to 1e6 seconds"
    );
    let clock = ClockMode::from(args.clock);
    supervisor::start(
        &scenario,
        clock,
        std::time::Duration::from_secs_f64(args.wait),
    )
}
