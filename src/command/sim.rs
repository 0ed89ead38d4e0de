//! `auv sim`: a scenario in one process, deterministically, as fast as the machine goes.

use std::process::ExitCode;

use anyhow::Context;
use auv_shared::rundir::RunDir;
use auv_shared::scenario::Evaluation;
use auv_shared::spool::Spool;
use auv_shared::trajectory::{Extras, TrajectoryRow, TrajectoryWriter};
use clap::{Args, ValueEnum};
use std::sync::{Arc, Mutex};

use auv_recorder::mcap_out::{bag, BagOptions, Encoding, McapRecording, METADATA};

use super::common::load_scenario;
use crate::cli::ScenarioArgs;
use crate::output;
use auv_sim as sim;

/// Exit status of a run whose state diverged.
pub const EXIT_DIVERGED: u8 = 2;

#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Override the scenario's evaluation scheme.
    #[arg(long, value_enum)]
    pub evaluation: Option<EvaluationArg>,
    /// The formats of the recording: `csv` (trajectory.csv), `mcap` (recording.mcap, a
    /// ROS 2 bag with metadata.yaml), `mcap-json` (recording.mcap with the JSON channels of
    /// before). Default: the scenario's `[recording] formats` (csv and mcap).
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
    McapJson,
}

impl RecordFormat {
    pub fn as_str(self) -> &'static str {
        match self {
            RecordFormat::Csv => "csv",
            RecordFormat::Mcap => "mcap",
            RecordFormat::McapJson => "mcap-json",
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
    // Rows go to writer threads in batches, one per file: formatting and encoding overlap
    // the simulation and each other.
    let mut csv = match scenario_wants(&sim, "csv") {
        true => Some(TrajectoryWriter::with_extras(
            output::trajectory_file(&dir)?,
            extras,
        )?),
        false => None,
    };
    let mut csv_spool = match csv.take() {
        Some(mut w) => Some(Spool::start(
            "csv-writer",
            4096,
            8,
            move |rows: &[TrajectoryRow]| {
                rows.iter().try_for_each(|r| w.write(r))?;
                w.flush()
            },
        )?),
        None => None,
    };
    // The MCAP writer is shared with this thread only to be finished after its spool: the
    // simulation's loop never touches it.
    let mcap = match Encoding::of(&sim.scenario.recording) {
        Some(e) => {
            let now = bag::unix_of_monotonic(auv_shared::runtime::clock::now_ns());
            let o = BagOptions::of(&sim.scenario, false, now);
            Some(McapRecording::create(dir.create("recording.mcap")?, e, o)?)
        }
        None => None,
    };
    let mcap = Arc::new(Mutex::new(mcap));
    let mcap_w = Arc::clone(&mcap);
    let mut mcap_spool = match mcap.lock().unwrap_or_else(|p| p.into_inner()).is_some() {
        true => Some(Spool::start(
            "mcap-writer",
            4096,
            8,
            move |rows: &[TrajectoryRow]| {
                let mut m = mcap_w.lock().unwrap_or_else(|p| p.into_inner());
                match m.as_mut() {
                    Some(m) => rows
                        .iter()
                        .try_for_each(|r| m.write(r))
                        .map_err(std::io::Error::other),
                    None => Ok(()),
                }
            },
        )?),
        false => None,
    };
    let outcome = sim.run(|row| {
        if let Some(s) = &mut csv_spool {
            s.push(*row);
        }
        if let Some(s) = &mut mcap_spool {
            s.push(*row);
        }
    });
    if let Some(s) = csv_spool {
        s.finish().context("cannot write trajectory.csv")?;
    }
    if let Some(s) = mcap_spool {
        s.finish().context("cannot write recording.mcap")?;
    }
    let finished = mcap.lock().unwrap_or_else(|p| p.into_inner()).take();
    if let Some(m) = finished {
        let yaml = m
            .finish("recording.mcap")
            .context("cannot write recording.mcap")?;
        if let Some(y) = yaml {
            dir.write_atomic(METADATA, y.as_bytes())?;
        }
    }
    let summary = sim::summary(&sim, &outcome);
    dir.write_atomic("summary.json", summary.to_json().as_bytes())?;
    print!("{}", summary.table());
    println!("wrote {}", dir.path().display());
    if let Some(note) = auv_shared::summary::attitude_note(&summary, &sim.scenario) {
        eprintln!("{note}");
    }
    if let Some((_, why)) = &outcome.diverged {
        eprintln!("auv: scenario {} {why}", sim.scenario.name);
        return Ok(ExitCode::from(EXIT_DIVERGED));
    }
    Ok(ExitCode::SUCCESS)
}

fn scenario_wants(sim: &sim::Simulation, format: &str) -> bool {
    sim.scenario.recording.wants(format)
}
