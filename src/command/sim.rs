//! `auv sim`: a scenario in one process, deterministically, as fast as the machine goes.

use std::process::ExitCode;

use anyhow::Context;
use auv_shared::rundir::RunDir;
use auv_shared::scenario::Evaluation;
use auv_shared::spool::Spool;
use auv_shared::trajectory::{TrajectoryRow, TrajectoryWriter};
use clap::{Args, ValueEnum};

use super::common::load_scenario;
use crate::cli::ScenarioArgs;
use crate::{output, sim};

/// Exit status of a run whose state diverged.
pub const EXIT_DIVERGED: u8 = 2;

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

pub fn run(args: SimArgs) -> anyhow::Result<ExitCode> {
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
    let mut sim = sim::Simulation::new(scenario)?;
    let dir = RunDir::claim(&dir, args.common.overwrite)?;
    // Rows go to a writer thread in batches: formatting overlaps the simulation.
    let mut writer = TrajectoryWriter::new(output::trajectory_file(&dir)?)?;
    let mut spool = Spool::start("csv-writer", 4096, 8, move |rows: &[TrajectoryRow]| {
        rows.iter().try_for_each(|r| writer.write(r))?;
        writer.flush()
    })?;
    let outcome = sim.run(|row| spool.push(*row));
    spool.finish().context("cannot write trajectory.csv")?;
    let summary = sim::summary(&sim, &outcome);
    dir.write_atomic("summary.json", summary.to_json().as_bytes())?;
    print!("{}", summary.table());
    println!("wrote {}", dir.path().display());
    if let Some((_, why)) = &outcome.diverged {
        eprintln!("auv: scenario {} {why}", sim.scenario.name);
        return Ok(ExitCode::from(EXIT_DIVERGED));
    }
    Ok(ExitCode::SUCCESS)
}
