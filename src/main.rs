use std::process::ExitCode;

use auv::cli::{Cli, Command};
use auv::command;
use clap::Parser;

/// Counts heap allocations on the services' tick threads after start-up (reported in
/// their heartbeats and in summary.json); off everywhere else, at the cost of one
/// thread-local read per allocation.
#[global_allocator]
static ALLOC: auv_shared::alloc_count::CountingAllocator =
    auv_shared::alloc_count::CountingAllocator;

/// Exit status of a command-line usage error (sysexits.h EX_USAGE).
const EXIT_USAGE: u8 = 64;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(auv::output::colour_on_stderr())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("AUV_LOG").unwrap_or_else(|_| {
                "info,zenoh=error,zenoh_transport=error,zenoh_link_tcp=error".into()
            }),
        )
        .init();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            // --help and --version are not errors.
            return if e.use_stderr() {
                ExitCode::from(EXIT_USAGE)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let result = match cli.command {
        Command::Sim(args) => command::sim::run(args),
        Command::Run(args) => command::run::run(args),
        Command::Service(args) => command::service::run(args),
        Command::Sitl(args) => command::sitl::run(args),
        Command::Preflight(args) => command::preflight::run(args),
        Command::Monitor(args) => command::monitor::run(args),
        Command::Dashboard(args) => command::dashboard::run(args),
        Command::Blueos(args) => command::blueos::run(args),
        Command::Start(args) => command::start::run(args),
        Command::Scenarios => command::scenarios::run(),
        Command::Keygen(args) => command::keygen::run(args),
        Command::Tune(args) => command::tune::run(args),
        Command::Sweep(args) => command::sweep::run(args),
        Command::Compare(args) => command::compare::run(args),
        Command::Plot(args) => command::plot::run(args),
        Command::Paper(args) => command::paper::run(args),
        Command::Recover(args) => command::recover::run(args),
        Command::Faults(args) => command::faults::run(args),
        Command::Doctor(args) => command::doctor::run(args),
        Command::Bench(args) => command::bench::run(args),
        Command::Versus(args) => command::versus::run(args),
        Command::BenchRingNode(args) => command::bench::ring_node(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("auv: {e:#}");
            ExitCode::FAILURE
        }
    }
}
