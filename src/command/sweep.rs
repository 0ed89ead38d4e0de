//! `auv sweep`: the scenario over a grid or a random sample of model and disturbance
//! parameters, the gains fixed (see `auv_studies::sweep`); `--shard I/N` runs one slice,
//! `auv sweep merge` puts the slices together.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use auv_shared::rundir::RunDir;
use clap::{Args, Subcommand};

use crate::output;
use auv_shared::fmt::num;
use auv_shared::fs_bounded::read_to_string_bounded;
use auv_studies::interrupt::{Interrupt, EXIT_INTERRUPTED};
use auv_studies::objective::Weights;
use auv_studies::shard::Shard;
use auv_studies::sweep::{merge, Part, Plan, Record, Spec, PART_FORMAT};
use auv_studies::vary::{check_design, Design, Vary};
use auv_studies::{estimate, outdir, pool, report};

/// Everything a sweep (or a merge) may write.
pub const FILES: [&str; 4] = ["part.json", "runs.csv", "report.md", "report.json"];

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    #[command(flatten)]
    pub run: SweepRunArgs,
}

#[derive(Subcommand, Debug)]
pub enum SweepCommand {
    /// Combine the parts that `auv sweep --shard I/N` wrote into the report of the whole.
    Merge(MergeArgs),
}

#[derive(Args, Debug)]
pub struct SweepRunArgs {
    /// A built-in scenario name (see `auv scenarios`) or a path to a TOML file.
    #[arg(long, short, default_value = "paper")]
    pub scenario: String,
    /// Override the scenario's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Sweep this controller instead of the scenario's `[controller] kind` (its gains
    /// section must be in the scenario).
    #[arg(long, value_enum)]
    pub controller: Option<crate::cli::ControllerArg>,
    /// `KEY=LOW..HIGH[:N]` (set) or `KEY*=LOW..HIGH[:N]` (scale the scenario's value);
    /// repeatable. Default: `[study.sweep] vary` of the scenario.
    #[arg(long)]
    pub vary: Vec<String>,
    /// A random sample of this many points instead of the grid.
    #[arg(long)]
    pub samples: Option<usize>,
    /// Seed of the random sample.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run only the I-th of N slices (1 <= I <= N) and write its part.
    #[arg(long)]
    pub shard: Option<String>,
    /// Worker threads (default: one per CPU). The result does not depend on it.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Weights of the objective that picks the worst case (as for `auv tune`).
    #[arg(long, default_value = "")]
    pub objective: String,
    /// Output directory (default: runs/sweep-<scenario>-<timestamp>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the files of an earlier sweep in `--out`.
    #[arg(long)]
    pub overwrite: bool,
    /// Start a sweep of more than 10 000 runs (its count and estimated time are printed
    /// first; without --yes such a sweep is refused).
    #[arg(long)]
    pub yes: bool,
}

/// The largest sweep that starts without `--yes`.
pub const ASK_ABOVE: usize = 10_000;

/// The largest `part.json` merged (a million runs is some 400 MB).
const MAX_PART: u64 = 1 << 30;

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The directories the shards wrote.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output directory (default: runs/sweep-merged-<timestamp>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(args: SweepArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        Some(SweepCommand::Merge(m)) => run_merge(m),
        None => run_sweep(args.run),
    }
}

fn run_sweep(a: SweepRunArgs) -> anyhow::Result<ExitCode> {
    let mut scenario = auv_shared::scenario::load(&a.scenario)?;
    if let Some(c) = a.controller {
        super::common::with_controller(&mut scenario, c)?;
    }
    if let Some(d) = a.duration {
        super::common::with_duration(&mut scenario, d)?;
    }
    let shard = match &a.shard {
        Some(s) => s.parse::<Shard>().map_err(anyhow::Error::msg)?,
        None => Shard::WHOLE,
    };
    let file = &scenario.study.sweep;
    let texts = if a.vary.is_empty() {
        file.vary.clone()
    } else {
        a.vary.clone()
    };
    let vary = texts
        .iter()
        .map(|t| Vary::parse(t))
        .collect::<Result<Vec<_>, _>>()
        .map_err(anyhow::Error::msg)?;
    let samples = a.samples.or(file.samples.map(|n| n as usize));
    anyhow::ensure!(
        a.seed.is_none() || samples.is_some(),
        "--seed is the seed of a random sample: give --samples N too (a grid has no seed)"
    );
    let design = match samples {
        Some(samples) => Design::Random {
            samples,
            seed: a.seed.or(file.seed).unwrap_or(1),
        },
        None => Design::Grid,
    };
    let weights = Weights::parse(&a.objective).map_err(anyhow::Error::msg)?;
    let threads = pool::pool(a.jobs)?;
    // Said before anything runs (or every sample is checked, which for millions of
    // samples takes a while itself): how many runs, and how long they should take.
    let total = check_design(&vary, &design).map_err(anyhow::Error::msg)?;
    let n = shard.samples(total).count();
    let est = estimate::of_runs(&scenario, &weights, n, threads.current_num_threads());
    let size = format!("{n} runs of {} s", num(scenario.duration_s));
    anyhow::ensure!(
        n <= ASK_ABOVE || a.yes,
        "sweep of {size}, {est}: more than {ASK_ABOVE} runs; pass --yes to start it"
    );
    let plan = Plan::new(scenario, vary, design, weights).map_err(anyhow::Error::msg)?;
    eprintln!("auv: sweep: {size}, {est}");
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir(&format!("sweep-{}", plan.spec.scenario)));
    let dir = outdir::claim(&dir, &FILES, a.overwrite)?;
    let stop = Interrupt::install()?;
    let bar = pool::progress(n as u64, "sweep");
    let t0 = Instant::now();
    let records = plan.run(shard, &threads, &stop, || bar.inc(1));
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let keys: Vec<String> = plan.vary.iter().map(Vary::key_and_op).collect();
    let partial = (records.len() < n).then_some((records.len(), n));
    write(&dir, &plan.spec, shard, partial, &keys, &records)?;
    if let Some((done, n)) = partial {
        eprintln!(
            "auv: sweep: interrupted: the {done} of {n} runs done are in {} (part.json \"partial\": true, runs.csv; no report)",
            dir.path().display()
        );
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    let diverged = records.iter().filter(|r| r.diverged_at_s.is_some()).count();
    println!(
        "sweep {}: {n} runs (shard {shard}), {diverged} diverged",
        plan.spec.scenario
    );
    println!("wrote {}", dir.path().display());
    eprintln!(
        "auv: sweep: {n} runs of {} s simulated in {wall:.2} s on {} threads",
        plan.spec.duration_s,
        threads.current_num_threads()
    );
    Ok(ExitCode::SUCCESS)
}

/// `part.json` and `runs.csv`; for the whole sweep also `report.md` and `report.json`,
/// unless it is `partial` (`(done, total)`: interrupted), which part.json says.
fn write(
    dir: &RunDir,
    spec: &Spec,
    shard: Shard,
    partial: Option<(usize, usize)>,
    keys: &[String],
    records: &[Record],
) -> anyhow::Result<()> {
    let part = Part {
        format: PART_FORMAT.into(),
        spec: spec.clone(),
        shard,
        partial: partial.is_some(),
        done: partial.map(|p| p.0),
        total: partial.map(|p| p.1),
        records: records.to_vec(),
    };
    let mut json = serde_json::to_string(&part)?;
    json.push('\n');
    dir.write_atomic("part.json", json.as_bytes())?;
    dir.write_atomic("runs.csv", report::runs_csv(keys, records).as_bytes())?;
    if shard == Shard::WHOLE && partial.is_none() {
        let r = report::report(spec, keys, records);
        dir.write_atomic("report.md", report::markdown(&r).as_bytes())?;
        dir.write_atomic("report.json", report::json(&r).as_bytes())?;
    }
    Ok(())
}

fn run_merge(m: MergeArgs) -> anyhow::Result<ExitCode> {
    let mut parts = Vec::new();
    for d in &m.dirs {
        let path = d.join("part.json");
        let text = read_to_string_bounded(&path, MAX_PART)?;
        let part: Part = serde_json::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: not a sweep part: {e}", path.display()))?;
        parts.push((d.display().to_string(), part));
    }
    let (spec, records) = merge(parts).map_err(anyhow::Error::msg)?;
    // The key columns, from the spec's `--vary` texts (parsed as the sweep parsed them).
    let keys = spec
        .vary
        .iter()
        .map(|t| Vary::parse(t).map(|v| v.key_and_op()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(anyhow::Error::msg)?;
    let dir = m
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir("sweep-merged"));
    let dir = outdir::claim(&dir, &FILES, m.overwrite)?;
    write(&dir, &spec, Shard::WHOLE, None, &keys, &records)?;
    println!(
        "merged {} parts: {} runs of {}",
        m.dirs.len(),
        records.len(),
        spec.scenario
    );
    println!("wrote {}", dir.path().display());
    Ok(ExitCode::SUCCESS)
}
