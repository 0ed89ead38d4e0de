//! `auv bench`: the stack measured against this host's floor in one run, one markdown
//! table (the work is in `auv_bench`); and `auv bench-ring-node`, one process of its
//! iceoryx2 ring (hidden: `auv bench` spawns it).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use auv_bench::{self as bench, plan::Plan};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Shorter steps (realtime runs of 15 s instead of 60, lockstep of 20 s simulated):
    /// about 2 minutes instead of 6.
    #[arg(long)]
    pub quick: bool,
    /// Also write the markdown to FILE.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// The numbers as one JSON object on stdout instead of the markdown.
    #[arg(long)]
    pub json: bool,
    /// Every step scaled to about S seconds (the tests' knob; the numbers mean little).
    #[arg(long, value_name = "S", hide = true)]
    pub seconds: Option<f64>,
}

pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    let plan = match args.seconds {
        Some(s) => {
            anyhow::ensure!(
                s.is_finite() && s > 0.0 && s <= 600.0,
                "--seconds {s}: above 0 and at most 600"
            );
            Plan::scaled(s)
        }
        None if args.quick => Plan::quick(),
        None => Plan::full(),
    };
    let report = bench::run(&plan)?;
    let md = bench::markdown(&report);
    if let Some(p) = &args.out {
        bench::write_out(p, &md)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&bench::json(&report))?);
    } else {
        print!("{md}");
    }
    // A measurement, not a test: a missed target is in the table, not the exit status.
    Ok(ExitCode::SUCCESS)
}

#[derive(Args, Debug)]
pub struct RingNodeArgs {
    /// Which node of the ring (0 starts and times it).
    #[arg(long)]
    pub index: usize,
    /// The ring's vehicle id (its shared-memory names).
    #[arg(long)]
    pub vehicle: String,
    /// Round trips node 0 times.
    #[arg(long)]
    pub cycles: u64,
}

pub fn ring_node(args: RingNodeArgs) -> anyhow::Result<ExitCode> {
    bench::ring::node(args.index, &args.vehicle, args.cycles)?;
    Ok(ExitCode::SUCCESS)
}
