//! `auv sim`: a scenario in one process, deterministically, as fast as the machine goes.

use std::process::ExitCode;

use anyhow::Context;
use auv_shared::rundir::RunDir;
use auv_shared::scenario::Evaluation;
use auv_shared::spool::Spool;
use auv_shared::trajectory::{Extras, TrajectoryRow, TrajectoryWriter};
use clap::{Args, ValueEnum};
use std::sync::{Arc, Mutex};

use auv_recorder::mcap_out::McapRecording;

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
    /// The formats of the recording: `csv` (trajectory.csv), `mcap` (recording.mcap).
    /// Default: the scenario's `[recording] formats` (both).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub record: Option<Vec<RecordFormat>>,
    /// In process, the in-service faults act as in the services (nan, silent, stuck,
    /// reset; hang and late change no number); kill, term and stop leave no trace, as in
    /// a lockstep run with warm restarts.
    #[command(flatten)]
    pub faults: crate::cli::FaultArgs,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecordFormat {
    Csv,
    Mcap,
}

impl RecordFormat {
    pub fn as_str(self) -> &'static str {
        match self {
            RecordFormat::Csv => "csv",
            RecordFormat::Mcap => "mcap",
        }
    }
}

/// `--record` over the scenario's `[recording] formats`: the option wins.
pub fn apply_record(
    scenario: &mut auv_shared::scenario::Scenario,
    record: &Option<Vec<RecordFormat>>,
) -> anyhow::Result<()> {
    if let Some(r) = record {
        scenario.recording.formats = r.iter().map(|f| f.as_str().to_string()).collect();
        let names: Vec<&str> = r.iter().map(|f| f.as_str()).collect();
        super::common::revalidated(scenario, &format!("--record {}", names.join(",")))?;
    }
    Ok(())
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvaluationArg {
    Tick,
    Stage,
}

pub fn run(args: SimArgs) -> anyhow::Result<ExitCode> {
    let mut scenario =
        super::common::with_faults(load_scenario(&args.common)?, &args.faults.faults)?;
    if scenario.faults.iter().any(|f| f.action.by_supervisor()) {
        eprintln!("auv: note: in process, kill, term and stop leave no trace (a lockstep run with warm restarts gives the same numbers)");
    }
    if let Some(e) = args.evaluation {
        let (evaluation, name) = match e {
            EvaluationArg::Tick => (Evaluation::Tick, "tick"),
            EvaluationArg::Stage => (Evaluation::Stage, "stage"),
        };
        scenario.evaluation = evaluation;
        super::common::revalidated(&scenario, &format!("--evaluation {name}"))?;
    }
    apply_record(&mut scenario, &args.record)?;
    let out = output::OutDir::resolve(args.common.out.clone(), &scenario.name);
    let extras = Extras::of(&scenario);
    let mut sim = sim::Simulation::new(scenario)?;
    let dir = RunDir::claim(&out.path, args.common.overwrite)?;
    // Rows go to a writer thread in batches: formatting overlaps the simulation.
    let mut csv = match scenario_wants(&sim, "csv") {
        true => Some(TrajectoryWriter::with_extras(
            output::trajectory_file(&dir)?,
            extras,
        )?),
        false => None,
    };
    // The MCAP writer is shared with this thread only to be finished after the spool: the
    // simulation's loop never touches it.
    let mcap = match scenario_wants(&sim, "mcap") {
        true => Some(McapRecording::create(dir.create("recording.mcap")?)?.with_extras(extras)?),
        false => None,
    };
    let mcap = Arc::new(Mutex::new(mcap));
    let mcap_w = Arc::clone(&mcap);
    let mut spool = Spool::start("csv-writer", 4096, 8, move |rows: &[TrajectoryRow]| {
        if let Some(w) = &mut csv {
            rows.iter().try_for_each(|r| w.write(r))?;
            w.flush()?;
        }
        let mut m = mcap_w.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(m) = m.as_mut() {
            rows.iter()
                .try_for_each(|r| m.write(r))
                .map_err(std::io::Error::other)?;
        }
        Ok(())
    })?;
    let outcome = sim.run(|row| spool.push(*row));
    spool.finish().context("cannot write the recording")?;
    let finished = mcap.lock().unwrap_or_else(|p| p.into_inner()).take();
    if let Some(m) = finished {
        m.finish().context("cannot write recording.mcap")?;
    }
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

fn scenario_wants(sim: &sim::Simulation, format: &str) -> bool {
    sim.scenario.recording.wants(format)
}
