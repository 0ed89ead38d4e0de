//! `auv dashboard`: the browser dashboard of one vehicle or a fleet (the work is in the
//! `auv-dashboard` crate).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use auv_bridge::monitor::Trust;
use auv_bridge::zconfig;
use clap::Args;

#[derive(Args, Debug)]
pub struct DashboardArgs {
    /// A Zenoh endpoint to connect to (a vehicle's bridge or a router). Default:
    /// tcp/127.0.0.1:7447.
    #[arg(long)]
    pub connect: Option<String>,
    /// Zenoh configuration (json5), e.g. deploy/zenoh/remote-client.json5.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where the page is served. Loopback by default; 0.0.0.0:8080 serves every network
    /// (put a reverse proxy with TLS and authentication in front: see the README).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// Show only these vehicles, every sample verified with the vehicle's public key
    /// (`auv keygen` wrote it to <vehicle>.pub); repeatable, one per vehicle. A vehicle is
    /// shown only while it answers a challenge (a nonce, every second): never a recording.
    #[arg(long, value_name = "KEYFILE")]
    pub trust: Vec<PathBuf>,
    /// Pages (WebSocket clients) served at once, 1 to 1024; one more is refused with HTTP
    /// 503 and a line that says why.
    #[arg(long, default_value_t = auv_dashboard::clients::DEFAULT_MAX)]
    pub max_clients: usize,
    /// The dashboard's threads at this nice value, 0 to 19, so that on a vehicle computer
    /// they never take a core from the 1 kHz services (0: as started).
    #[arg(long, default_value_t = auv_dashboard::priority::DEFAULT_NICE)]
    pub nice: i32,
    /// Offer the run directories in DIR for download, one tarball each, at /runs (a
    /// vehicle's runs folder: /var/lib/auv/runs, or the BlueOS extension's).
    #[arg(long, value_name = "DIR")]
    pub runs: Option<PathBuf>,
}

pub fn run(args: DashboardArgs) -> Result<ExitCode> {
    let trust = Trust::load(&args.trust)?;
    if trust.is_empty() {
        eprintln!(
            "auv dashboard: not verifying authenticity (no --trust KEYFILE): anyone who can reach the Zenoh network can forge what is shown"
        );
    }
    let zenoh = zconfig::monitor(args.config.as_deref(), args.connect.as_deref())?;
    auv_dashboard::run(auv_dashboard::Options {
        listen: args.listen,
        zenoh,
        trust: (!trust.is_empty()).then_some(trust),
        max_clients: args.max_clients,
        nice: args.nice,
        runs: args.runs,
    })?;
    Ok(ExitCode::SUCCESS)
}
