use std::process::ExitCode;

use anyhow::Context;
use auv::cli::{
    Cli, ClockArg, Command, EvaluationArg, RunArgs, ScenarioArgs, ServiceArgs, SimArgs, StartArgs,
};
use auv::{output, sim, supervisor};
use auv_shared::runtime::clock::ClockMode;
use auv_shared::scenario::{self, Evaluation, Scenario};
use auv_shared::spool::Spool;
use auv_shared::trajectory::{TrajectoryRow, TrajectoryWriter};
use clap::Parser;

/// Counts heap allocations on the services' tick threads after start-up (reported in
/// their heartbeats and in summary.json); off everywhere else, at the cost of one
/// thread-local read per allocation.
#[global_allocator]
static ALLOC: auv_shared::alloc_count::CountingAllocator =
    auv_shared::alloc_count::CountingAllocator;

/// Exit status of a run whose state diverged.
const EXIT_DIVERGED: u8 = 2;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("AUV_LOG").unwrap_or_else(|_| {
                "info,zenoh=error,zenoh_transport=error,zenoh_link_tcp=error".into()
            }),
        )
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(args) => run_sim(args),
        Command::Run(args) => run_stack(args),
        Command::Service(args) => run_service(args),
        Command::Monitor(args) => auv::monitor::run(args),
        Command::Start(args) => run_start(args),
        Command::Scenarios => {
            for name in scenario::builtin_names() {
                let s = scenario::load(name).expect("built-in scenarios are valid");
                println!("{name:<22} {}", s.description);
            }
            Ok(ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("auv: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn load_scenario(args: &ScenarioArgs) -> anyhow::Result<Scenario> {
    let mut s = scenario::load(&args.scenario)?;
    if let Some(d) = args.duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0 && d <= 1e6,
            "--duration {d}: expected 0 < seconds <= 1e6"
        );
        s.duration_s = d;
    }
    Ok(s)
}

fn run_sim(args: SimArgs) -> anyhow::Result<ExitCode> {
    let mut scenario = load_scenario(&args.common)?;
    if let Some(e) = args.evaluation {
        scenario.evaluation = match e {
            EvaluationArg::Tick => Evaluation::Tick,
            EvaluationArg::Stage => Evaluation::Stage,
        };
    }
    let dir = args
        .common
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir(&scenario.name));
    output::create_dir(&dir)?;
    let mut sim = sim::Simulation::new(scenario)?;
    // Rows go to a writer thread in batches: formatting overlaps the simulation.
    let mut writer = TrajectoryWriter::new(output::trajectory_file(&dir)?)?;
    let mut spool = Spool::start("csv-writer", 4096, 8, move |rows: &[TrajectoryRow]| {
        rows.iter().try_for_each(|r| writer.write(r))?;
        writer.flush()
    })?;
    let outcome = sim.run(|row| spool.push(*row));
    spool.finish().context("cannot write trajectory.csv")?;
    let summary = sim::summary(&sim, &outcome);
    output::write_summary(&dir, &summary.to_json())?;
    print!("{}", summary.table());
    println!("wrote {}", dir.display());
    if let Some((_, why)) = &outcome.diverged {
        eprintln!("auv: scenario {} {why}", sim.scenario.name);
        return Ok(ExitCode::from(EXIT_DIVERGED));
    }
    Ok(ExitCode::SUCCESS)
}

fn with_vehicle(mut s: Scenario, vehicle: &Option<String>) -> anyhow::Result<Scenario> {
    if let Some(v) = vehicle {
        anyhow::ensure!(
            !v.is_empty()
                && v.len() <= 32
                && v.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_'),
            "--vehicle {v:?}: expected 1-32 characters of [A-Za-z0-9_-]"
        );
        s.runtime.vehicle_id = v.clone();
    }
    Ok(s)
}

fn run_stack(args: RunArgs) -> anyhow::Result<ExitCode> {
    let scenario = with_vehicle(load_scenario(&args.common)?, &args.vehicle)?;
    anyhow::ensure!(
        args.grace.is_finite() && args.grace >= 0.0 && args.grace <= 600.0,
        "--grace: 0 to 600 s"
    );
    let out = args
        .common
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir(&scenario.name));
    let plan = supervisor::RunPlan {
        scenario_arg: args.common.scenario.clone(),
        duration_override: args.common.duration,
        clock: match args.clock {
            ClockArg::Realtime => ClockMode::Realtime,
            ClockArg::Lockstep => ClockMode::Lockstep,
        },
        out,
        grace: std::time::Duration::from_secs_f64(args.grace),
        bridge: (scenario.bridge.enabled && !args.no_bridge).then_some(args.zenoh.clone()),
        scenario,
    };
    supervisor::run(plan)
}

fn run_start(args: StartArgs) -> anyhow::Result<ExitCode> {
    let common = ScenarioArgs {
        scenario: args.scenario.clone(),
        duration: args.duration,
        out: None,
    };
    let scenario = with_vehicle(load_scenario(&common)?, &args.vehicle)?;
    anyhow::ensure!(
        args.wait.is_finite() && (0.0..=1e6).contains(&args.wait),
        "--wait: 0 to 1e6 seconds"
    );
    let clock = match args.clock {
        ClockArg::Realtime => ClockMode::Realtime,
        ClockArg::Lockstep => ClockMode::Lockstep,
    };
    supervisor::start(
        &scenario,
        clock,
        std::time::Duration::from_secs_f64(args.wait),
    )
}

fn run_service(args: ServiceArgs) -> anyhow::Result<ExitCode> {
    let mut scenario = with_vehicle(load_scenario(&args.common)?, &args.vehicle)?;
    if let Some(w) = args.wait_start {
        anyhow::ensure!(
            w.is_finite() && (0.0..=1e6).contains(&w),
            "--wait-start: 0 to 1e6 seconds"
        );
        scenario.runtime.start_timeout_s = w;
    }
    auv::service::run(args.name, &scenario, args.common.out.clone(), &args.zenoh)
        .with_context(|| format!("{} service", args.name.as_str()))?;
    Ok(ExitCode::SUCCESS)
}
