//! `auv tune`: search a controller's gains for a scenario (see `auv_studies::tune`).

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use crate::cli::ScenarioArgs;
use crate::output;
use auv_studies::gains::GainSpace;
use auv_studies::interrupt::{Interrupt, EXIT_INTERRUPTED};
use auv_studies::objective::Weights;
use auv_studies::tune::{start_gains, tune, with_gains, TuneConfig};
use auv_studies::{outdir, pool, tuned};

/// The files `auv tune` writes.
pub const FILES: [&str; 3] = ["tuned.toml", "history.csv", "comparison.md"];

#[derive(Args, Debug)]
pub struct TuneArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Weights of the objective, e.g. `settle=1,ise=0.1,overshoot=10,chatter=1` (the
    /// defaults; terms not named keep theirs).
    #[arg(long, default_value = "")]
    pub objective: String,
    /// Runs the optimiser may make (the start, then whole generations).
    #[arg(long, default_value_t = 200)]
    pub budget: usize,
    /// Worker threads (default: one per CPU). The result does not depend on it.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Seed of CMA-ES: the same seed gives the same files.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Candidates per generation (default: 4 + 3 ln d for d dimensions).
    #[arg(long)]
    pub population: Option<usize>,
    /// Initial step of CMA-ES in the unit box (1 spans the bounds).
    #[arg(long, default_value_t = 0.3)]
    pub sigma: f64,
    /// Tune each axis on its own (default: translation and rotation share a value).
    #[arg(long)]
    pub per_axis: bool,
    /// Fly every candidate on N seeded vehicles that differ from the model (mass, damping
    /// and added mass +-30 %, thruster time scale x0.5 to x2, the plant only) and minimise
    /// the worst J of the N (1 to 1000; seeded by `--seed`).
    #[arg(long, value_name = "N")]
    pub robust: Option<usize>,
    /// With `--robust`: the cost is the `ceil(q N)`-th smallest of the N instead of the
    /// worst (0 < q <= 1; 1: the worst).
    #[arg(long, value_name = "Q", default_value_t = 1.0, requires = "robust")]
    pub robust_quantile: f64,
}

pub fn run(args: TuneArgs) -> anyhow::Result<ExitCode> {
    let (mut scenario, src) = auv_shared::scenario::load_with_source(&args.common.scenario)?;
    if let Some(d) = args.common.duration {
        super::common::with_duration(&mut scenario, d)?;
    }
    // `--controller` (of the scenario arguments): the controller to tune (default: the
    // scenario's).
    let kind = args
        .common
        .controller
        .map_or(scenario.controller.kind, |c| c.kind());
    let weights = Weights::parse(&args.objective).map_err(anyhow::Error::msg)?;
    anyhow::ensure!(args.budget > 0, "--budget 0: expected at least one run");
    anyhow::ensure!(
        args.sigma.is_finite() && args.sigma > 0.0 && args.sigma <= 1.0,
        "--sigma {}: expected 0 < sigma <= 1",
        auv_shared::fmt::num(args.sigma)
    );
    if let Some(n) = args.robust {
        auv_studies::robust::check_samples(n).map_err(anyhow::Error::msg)?;
    }
    auv_studies::robust::check_quantile(args.robust_quantile).map_err(anyhow::Error::msg)?;
    let space = GainSpace::new(kind, args.per_axis, &scenario.study.tune.bounds)
        .map_err(|e| anyhow::anyhow!("scenario {}: key {e}", src.file))?;
    let start = start_gains(&scenario, kind)?;
    let threads = pool::pool(args.jobs)?;
    let dir = args
        .common
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir(&format!("tune-{}", scenario.name)));
    let cfg = TuneConfig {
        scenario,
        kind,
        space,
        weights,
        budget: args.budget,
        seed: args.seed,
        population: args.population,
        sigma: args.sigma,
        robust: auv_studies::robust::Robust {
            samples: args
                .robust
                .map_or_else(Vec::new, |n| auv_studies::robust::factors(n, args.seed)),
            quantile: args.robust_quantile,
        },
    };
    let dir = outdir::claim(&dir, &FILES, args.common.overwrite)?;
    let bar = pool::progress(args.budget as u64, "tune");
    let t0 = Instant::now();
    let stop = Interrupt::install()?;
    let result = tune(&cfg, start, &threads, &stop, |row| {
        bar.set_position(row.evaluations as u64);
        bar.set_message(format!("best J = {:.4}", row.best_cost));
    })?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let expected = with_gains(&cfg.scenario, kind, &result.tuned_gains);
    let toml = tuned::tuned_toml(&src, &cfg, &result, &expected)?;
    dir.write_atomic("tuned.toml", toml.as_bytes())?;
    dir.write_atomic(
        "history.csv",
        tuned::history_csv(&result.history).as_bytes(),
    )?;
    let md = tuned::comparison_md(&cfg, &result);
    dir.write_atomic("comparison.md", md.as_bytes())
        .context("cannot write comparison.md")?;
    println!(
        "J: start {} -> tuned {} ({} runs)",
        result.start.total, result.tuned.total, result.evaluations
    );
    println!("wrote {}", dir.path().display());
    if result.interrupted {
        eprintln!(
            "auv: tune: interrupted: the best of the {} of {} runs done is in {} (tuned.toml, marked PARTIAL in its description; history.csv, comparison.md)",
            result.evaluations,
            cfg.budget,
            dir.path().display()
        );
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    eprintln!(
        "auv: tune: {} runs of {} s simulated in {wall:.2} s on {} threads",
        result.evaluations,
        cfg.scenario.duration_s,
        threads.current_num_threads()
    );
    Ok(ExitCode::SUCCESS)
}
