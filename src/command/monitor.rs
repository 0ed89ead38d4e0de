//! `auv monitor`: the remote user's view (the work is in `auv_bridge::monitor`).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Result;
use auv_bridge::monitor::{self, Feed, Trust};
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
    /// Verify every sample with this vehicle's public key (`auv keygen` wrote it to
    /// <vehicle>.pub); repeatable, one per vehicle. Unsigned, badly signed and replayed
    /// samples are skipped and counted; aliveness comes from the signed roster. Nothing is
    /// shown until the vehicle answers a challenge (a nonce, every second), and nothing
    /// while it does not (stale; with --json --alive: a {"fresh": false} line).
    #[arg(long, value_name = "KEYFILE")]
    pub trust: Vec<PathBuf>,
}

pub fn run(args: MonitorArgs) -> Result<ExitCode> {
    anyhow::ensure!(
        args.timeout.is_finite() && args.timeout > 0.0 && args.timeout <= 1e6,
        "--timeout: more than 0, at most 1e6 seconds"
    );
    if args.vehicle.is_some() && args.json.is_none() && !std::io::stdout().is_terminal() {
        eprintln!(
            "auv monitor: the dashboard needs a terminal (stdout is not one); use --json N for N samples as JSON lines"
        );
        return Ok(ExitCode::FAILURE);
    }
    let trust = Trust::load(&args.trust)?;
    if trust.is_empty() {
        eprintln!(
            "auv monitor: not verifying authenticity (no --trust KEYFILE): anyone who can reach the Zenoh network can forge what is shown"
        );
    }
    let trust = (!trust.is_empty()).then_some(trust);
    let verifier = match (&args.vehicle, &trust) {
        (Some(v), Some(t)) => Some(t.verifier(v)?),
        _ => None,
    };
    let config = zconfig::monitor(args.config.as_deref(), args.connect.as_deref())?;
    let session = monitor::open_session(config)?;
    let Some(vehicle) = args.vehicle.clone() else {
        let mut ignored = 0;
        let vehicles = monitor::list_vehicles(
            &session,
            Duration::from_secs(2),
            trust.as_ref(),
            &mut ignored,
        )?;
        if ignored > 0 {
            eprintln!("auv monitor: {ignored} unverified roster or info samples ignored");
        }
        if vehicles.is_empty() {
            println!("no vehicle seen (is a bridge running and reachable?)");
        }
        for (v, seen) in &vehicles {
            let services: Vec<&str> = seen.alive.iter().map(String::as_str).collect();
            match &seen.info {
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
            let mut feed = Feed::open(session, &vehicle, &args.topic, args.alive, verifier)?;
            let printed = monitor::json_lines(
                &mut feed,
                n,
                Duration::from_secs_f64(args.timeout),
                &mut std::io::stdout().lock(),
            )?;
            if printed < n {
                eprintln!(
                    "auv monitor: {printed} of {n} samples within {} s ({})",
                    args.timeout,
                    feed.rejection_summary()
                );
                return Ok(ExitCode::FAILURE);
            }
            if feed.bad > 0 {
                eprintln!("auv monitor: {}", feed.rejection_summary());
            }
            Ok(ExitCode::SUCCESS)
        }
        None => {
            let feed = Feed::open(session, &vehicle, "**", true, verifier)?;
            auv_bridge::tui::run(feed, &vehicle)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
