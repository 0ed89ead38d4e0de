//! `auv blueos`: the BlueOS extension's entry (the work is in the `auv-blueos` crate).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

#[derive(Args, Debug)]
pub struct BlueosArgs {
    /// The extension's folder: auv.env, keys and runs/ (BlueOS binds it from the host).
    #[arg(long, default_value = auv_blueos::DIR)]
    pub dir: PathBuf,
    /// The dashboard's port, on every address (BlueOS's scan finds it there).
    #[arg(long, default_value_t = auv_blueos::PORT)]
    pub port: u16,
    /// The bridge's Zenoh listener, which the dashboard connects to (not 7447, BlueOS's
    /// own Zenoh router's).
    #[arg(long, value_name = "ENDPOINT", default_value = auv_blueos::ZENOH_LISTEN)]
    pub zenoh_listen: String,
    /// Exit with the run's status when it ends (default: the dashboard stays up with the
    /// runs until the container is stopped).
    #[arg(long)]
    pub exit_after_run: bool,
}

pub fn run(args: BlueosArgs) -> anyhow::Result<ExitCode> {
    auv_blueos::run(auv_blueos::Options {
        dir: args.dir,
        port: args.port,
        zenoh_listen: args.zenoh_listen,
        exit_after_run: args.exit_after_run,
        exe: std::env::current_exe()?,
    })
}
