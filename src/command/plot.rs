//! `auv plot RUN... [--out DIR]`: the figures of one or more runs as PNGs (see
//! `auv_plot`), several runs overlaid and labelled by scenario.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;

use auv_plot::{self as plot, Limits, PlotRun};

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// Run directories (each with trajectory.csv and summary.json).
    #[arg(required = true, value_name = "RUN")]
    pub runs: Vec<PathBuf>,
    /// Where the PNGs go (default: the run's directory when one run is given, else
    /// `plots/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: PlotArgs) -> Result<ExitCode> {
    let mut runs = args
        .runs
        .iter()
        .map(|d| PlotRun::load(d))
        .collect::<Result<Vec<_>>>()?;
    plot::run::relabel(&mut runs);
    for r in &runs {
        if let Some(note) = &r.incomplete {
            eprintln!(
                "auv: warning: {}: {note}: trajectory.csv has {} rows, summary.json counts {} ticks; the figures show only what is there",
                r.dir.display(),
                r.rows.len(),
                r.summary.ticks
            );
        }
        if let Limits::Unknown(why) = &r.limits {
            eprintln!(
                "auv: {}: the actuator limits of scenario {:?} are unknown ({why}); thrust.png shows none for it",
                r.dir.display(),
                r.summary.scenario
            );
        }
    }
    let out = match (&args.out, args.runs.as_slice()) {
        (Some(o), _) => o.clone(),
        (None, [one]) => one.clone(),
        (None, _) => PathBuf::from("plots"),
    };
    if !plot::timing::applies(&runs) {
        eprintln!("auv: no multi-process run (status.csv) among them: no timing.png");
    }
    for path in plot::write_all(&runs, &out)? {
        println!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
