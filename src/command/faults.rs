//! `auv faults`: the standard fault campaign, one short run of the real stack per case
//! (the cases and the expectations are in `auv_studies::campaign`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use auv_shared::runtime::clock::ClockMode;
use clap::Args;

use crate::cli::ClockArg;
use crate::output;
use auv_studies::campaign::{self, Campaign, Plan};
use auv_studies::{outdir, pool};

/// What a campaign writes into `--out` (besides a directory and a log per case).
pub const FILES: [&str; 2] = ["faults.md", "faults.json"];

#[derive(Args, Debug)]
pub struct FaultsArgs {
    /// A built-in scenario name (see `auv scenarios`) or a path to a TOML file (without
    /// `[[fault]]` entries: the campaign injects its own).
    #[arg(long, short, default_value = "paper")]
    pub scenario: String,
    /// The clock of every run (`realtime`: a 1 kHz tick; `lockstep`: deterministic, where
    /// a warm restart must leave no trace).
    #[arg(long, value_enum, default_value = "realtime")]
    pub clock: ClockArg,
    /// Length of each run (s); at least the fault time + 4 s (the 3 s stop and 1 s to show
    /// recovery). The default leaves a 2 s outage (a 3 s stop, killed at the heartbeat
    /// timeout and restarted) about 5 s to converge back and 1 s to show it.
    #[arg(long, default_value = "18")]
    pub duration: f64,
    /// When each fault is injected (s from the start). The default is after `paper`'s
    /// thrust-limited transient (settled at about 8 s): before it, a realtime run departs
    /// from the fault-free one even without a fault, and recovery means nothing.
    #[arg(long, default_value = "10")]
    pub at: f64,
    /// Output directory (default: runs/faults-<scenario>-<timestamp>): `faults.md`,
    /// `faults.json`, and per case its run directory and `<case>.log`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the files of an earlier campaign in `--out`.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(a: FaultsArgs) -> anyhow::Result<ExitCode> {
    let scenario = auv_shared::scenario::load(&a.scenario)?;
    anyhow::ensure!(
        scenario.faults.is_empty(),
        "scenario {}: has [[fault]] entries; the campaign injects its own faults, one per run",
        scenario.name
    );
    anyhow::ensure!(
        a.at.is_finite() && a.at >= 0.0,
        "--at {}: a time from the start (s)",
        a.at
    );
    anyhow::ensure!(
        a.duration.is_finite() && a.duration >= a.at + 4.0 && a.duration <= 1e6,
        "--duration {}: the 3 s stop at {} s and 1 s to show recovery need at least {} s",
        a.duration,
        a.at,
        a.at + 4.0
    );
    let clock = ClockMode::from(a.clock);
    let cases = campaign::standard(a.at, scenario.bridge.enabled);
    if !scenario.bridge.enabled {
        eprintln!(
            "auv: faults: scenario {} has no bridge ([bridge] enabled = false): no bridge cases",
            scenario.name
        );
    }
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir(&format!("faults-{}", scenario.name)));
    let dir = outdir::claim(&dir, &FILES, a.overwrite)?;
    let plan = Plan {
        exe: std::env::current_exe()
            .map_err(|e| anyhow::anyhow!("cannot find the auv binary to run: {e}"))?,
        scenario_arg: a.scenario.clone(),
        clock,
        duration_s: a.duration,
        command_timeout_ms: scenario.runtime.command_timeout_ms,
        out: dir.path().to_path_buf(),
    };
    let t0 = Instant::now();
    let bar = pool::progress(cases.len() as u64, "faults");
    let mut results = Vec::with_capacity(cases.len());
    for (i, case) in cases.iter().enumerate() {
        bar.set_message(case.spec.clone());
        let log = dir.create(&format!("{}.log", case.name))?;
        let r = plan.run_case(i, case, log);
        bar.suspend(|| {
            eprintln!(
                "auv: faults: {:>2}/{} {:<32} {} ({:.1} s){}",
                i + 1,
                cases.len(),
                case.spec,
                if r.pass { "pass" } else { "FAIL" },
                r.wall_s,
                if r.pass {
                    String::new()
                } else {
                    format!(": {}", r.reasons.join("; "))
                }
            )
        });
        bar.inc(1);
        results.push(r);
    }
    bar.finish_and_clear();
    let passed = results.iter().filter(|r| r.pass).count();
    let c = Campaign {
        scenario: scenario.name.clone(),
        clock: format!("{:?}", a.clock).to_lowercase(),
        duration_s: a.duration,
        at_s: a.at,
        command_timeout_ms: scenario.runtime.command_timeout_ms,
        passed,
        failed: results.len() - passed,
        wall_s: t0.elapsed().as_secs_f64(),
        cases: results,
    };
    let md = campaign::markdown(&c);
    dir.write_atomic("faults.md", md.as_bytes())?;
    let mut json = serde_json::to_string_pretty(&c)?;
    json.push('\n');
    dir.write_atomic("faults.json", json.as_bytes())?;
    print!("{md}");
    println!("wrote {}", dir.path().display());
    eprintln!(
        "auv: faults: {passed} of {} cases passed in {:.1} s",
        c.cases.len(),
        c.wall_s
    );
    Ok(if c.failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
