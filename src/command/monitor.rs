//! `auv monitor`: the remote user's view (the work is in `auv_bridge::monitor`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Result;
use auv_bridge::monitor::{self, Feed};
use auv_bridge::zconfig;

use clap::Args;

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

pub fn run(args: MonitorArgs) -> Result<ExitCode> {
    anyhow::ensure!(
        args.timeout.is_finite() && args.timeout > 0.0 && args.timeout <= 1e6,
        "--timeout: more than 0, at most 1e6 seconds"
    );
    let config = zconfig::monitor(args.config.as_deref(), args.connect.as_deref())?;
    let session = monitor::open_session(config)?;
    let Some(vehicle) = args.vehicle.clone() else {
        let vehicles = monitor::list_vehicles(&session, Duration::from_secs(2))?;
        if vehicles.is_empty() {
            println!("no vehicle seen (is a bridge running and reachable?)");
        }
        for (v, (services, info)) in &vehicles {
            let services: Vec<&str> = services.iter().map(String::as_str).collect();
            match info {
                Some(i) => println!(
                    "{v}: scenario {}, version {}, alive: {}",
                    i.scenario,
                    i.software_version,
                    services.join(", ")
                ),
                None => println!("{v}: alive: {}", services.join(", ")),
            }
        }
        return Ok(ExitCode::SUCCESS);
    };
    match args.json {
        Some(n) => {
            let mut feed = Feed::open(session, &vehicle, &args.topic, args.alive)?;
            let printed = monitor::json_lines(
                &mut feed,
                n,
                Duration::from_secs_f64(args.timeout),
                &mut std::io::stdout().lock(),
            )?;
            if printed < n {
                eprintln!(
                    "auv monitor: {printed} of {n} samples within {} s ({} bad samples skipped)",
                    args.timeout, feed.bad
                );
                return Ok(ExitCode::FAILURE);
            }
            Ok(ExitCode::SUCCESS)
        }
        None => {
            let feed = Feed::open(session, &vehicle, "**", true)?;
            auv_bridge::dashboard::run(feed, &vehicle)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
