//! `auv paper [--out DIR]`: the paper's results from one command. Runs `paper-exact`,
//! `paper`, `paper-bad-gains`, `ctc` and `smc` in process (as `auv sim` does, each into its
//! own run directory under `DIR/runs/`), then writes the figures, the comparison table and a
//! `README.md` that says what each figure shows into DIR.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use auv_shared::rundir::RunDir;
use auv_shared::scenario;
use auv_shared::spool::Spool;
use auv_shared::summary::RunSummary;
use auv_shared::trajectory::{Extras, TrajectoryRow, TrajectoryWriter};
use clap::Args;

use super::compare::{render, Format};
use crate::output;
use auv_plot::{self as plot, PlotRun};
use auv_sim as sim;

/// The reproduction (the paper's unlimited model, stage evaluation).
pub const EXACT: &str = "paper-exact";
/// Under the actuator box: the paper's gains, its badly tuned gains, and the baselines.
pub const LIMITED: [&str; 4] = ["paper", "paper-bad-gains", "ctc", "smc"];

#[derive(Args, Debug)]
pub struct PaperArgs {
    /// Where the figures, the table and README.md go (the runs in DIR/runs/).
    #[arg(long, default_value = "paper")]
    pub out: PathBuf,
    /// Replace the runs of an earlier `auv paper` in DIR/runs/.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(args: PaperArgs) -> Result<ExitCode> {
    let mut runs: Vec<(PathBuf, RunSummary)> = Vec::new();
    for name in std::iter::once(EXACT).chain(LIMITED) {
        let dir = args.out.join("runs").join(name);
        let summary = simulate(name, &dir, args.overwrite)?;
        eprintln!(
            "auv: {name}: {} ticks{}",
            summary.ticks,
            summary
                .diverged_at_s
                .map(|t| format!(", diverged at {t:.3} s"))
                .unwrap_or_default()
        );
        runs.push((dir, summary));
    }
    let load = |names: &[&str]| -> Result<Vec<PlotRun>> {
        names
            .iter()
            .map(|n| PlotRun::load(&args.out.join("runs").join(n)))
            .collect()
    };
    let mut written = plot::write_all(&load(&[EXACT])?, &args.out.join("reproduced"))?;
    written.extend(plot::write_all(
        &load(&LIMITED)?,
        &args.out.join("limited"),
    )?);
    let table = render(&runs, Format::Markdown);
    write(&args.out.join("comparison.md"), &table)?;
    write(
        &args.out.join("comparison.csv"),
        &render(&runs, Format::Csv),
    )?;
    write(&args.out.join("README.md"), &readme(&runs, &table))?;
    for p in &written {
        println!("wrote {}", p.display());
    }
    println!("wrote {}", args.out.join("README.md").display());
    Ok(ExitCode::SUCCESS)
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}", path.display()))
}

/// One scenario in process into `dir`, as `auv sim` writes it.
fn simulate(name: &str, dir: &Path, overwrite: bool) -> Result<RunSummary> {
    let scenario = scenario::load(name)?;
    let extras = Extras::of(&scenario);
    let mut sim = sim::Simulation::new(scenario)?;
    let dir = RunDir::claim(dir, overwrite)?;
    let mut writer = TrajectoryWriter::with_extras(output::trajectory_file(&dir)?, extras)?;
    let mut spool = Spool::start("csv-writer", 4096, 8, move |rows: &[TrajectoryRow]| {
        rows.iter().try_for_each(|r| writer.write(r))?;
        writer.flush()
    })?;
    let outcome = sim.run(|row| spool.push(*row));
    spool.finish().context("cannot write trajectory.csv")?;
    let summary = sim::summary(&sim, &outcome);
    dir.write_atomic("summary.json", summary.to_json().as_bytes())?;
    Ok(summary)
}

fn get<'a>(runs: &'a [(PathBuf, RunSummary)], name: &str) -> Option<&'a RunSummary> {
    runs.iter().map(|(_, s)| s).find(|s| s.scenario == name)
}

fn settle(s: &RunSummary, axis: usize) -> String {
    match s.metrics.settling_time_s[axis] {
        Some(t) => format!("{t:.3} s"),
        None => "never".into(),
    }
}

fn sci(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.1e}")).unwrap_or_else(|| "-".into())
}

/// A ratio to two significant digits.
fn ratio(x: f64) -> String {
    if !x.is_finite() {
        "-".into()
    } else if x >= 10.0 {
        format!("{x:.0}")
    } else if x >= 0.1 {
        format!("{x:.2}")
    } else {
        format!("{x:.1e}")
    }
}

fn max_of(v: &[f64; 6]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

/// The README of the output: what each figure shows, with this run's numbers.
fn readme(runs: &[(PathBuf, RunSummary)], table: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# The paper's results, from `auv paper`\n");
    let _ = writeln!(
        s,
        "Written by `auv paper`: five scenarios run in process (deterministic; the runs \
         themselves are in `runs/`), their figures and the comparison measures. Re-make \
         with `auv paper --out DIR`; `auv plot RUN...` and `auv compare RUN...` draw and \
         compare any runs.\n"
    );
    if let Some(e) = get(runs, EXACT) {
        let _ = writeln!(
            s,
            "## `reproduced/`: the paper's results (`{EXACT}`)\n\n\
             PID-FTSMC with the paper's gains on the paper's model: no actuator limits, the \
             controller re-evaluated at the RK4 stages as the paper's Simulink ode4 does.\n"
        );
        let _ = writeln!(
            s,
            "- `path3d.png` (the paper's Fig. 2): the path in space against the reference \
             helix; the vehicle joins it within {:.2} s (the slowest axis's settling).\n\
             - `pose.png` (Fig. 3): the six degrees of freedom against the reference. \
             Settling (|e| below the band for good): x {}, y {}, z {}, phi {}, theta {}, psi {}.\n\
             - `error.png` (Fig. 4): |eta - eta_ref| on a log scale, so the tracking after \
             convergence shows: RMS error over the window x {}, y {}, z {} m; phi {}, theta {}, psi {} rad.\n\
             - `velocity.png`, `disturbance.png`: the body velocities and the paper's \
             disturbance wrench.\n\
             - `thrust.png`: the control input. Without limits the fixed-time convergence \
             asks for a peak of {:.2e} N or N m, far beyond the BlueROV2's thrusters.\n",
            e.metrics
                .settling_time_s
                .iter()
                .map(|t| t.unwrap_or(f64::INFINITY))
                .fold(0.0, f64::max),
            settle(e, 0),
            settle(e, 1),
            settle(e, 2),
            settle(e, 3),
            settle(e, 4),
            settle(e, 5),
            sci(e.metrics.rms_error[0]),
            sci(e.metrics.rms_error[1]),
            sci(e.metrics.rms_error[2]),
            sci(e.metrics.rms_error[3]),
            sci(e.metrics.rms_error[4]),
            sci(e.metrics.rms_error[5]),
            max_of(&e.metrics.peak_tau),
        );
    }
    let _ = writeln!(
        s,
        "## `limited/`: under actuator limits (`{}`)\n\n\
         The same reference and disturbance with the actuator box (|tau| within [113, 113, \
         160, 30, 30, 30] N, N m, dashed in `thrust.png`), the controller once per 1 kHz tick \
         as the real-time stack runs it:\n",
        LIMITED.join("`, `")
    );
    let line = |s: &mut String, name: &str, what: &str| {
        if let Some(r) = get(runs, name) {
            let _ = writeln!(
                s,
                "- `{name}` ({}): {what} Settling x {}, phi {}; RMS error x {} m, phi {} rad; \
                 RMS of dtau X {} N.",
                r.controller,
                settle(r, 0),
                settle(r, 3),
                sci(r.metrics.rms_error[0]),
                sci(r.metrics.rms_error[3]),
                sci(r.metrics.rms_dtau[0]),
            );
        }
    };
    let paper = get(runs, "paper");
    let worst = |r: &RunSummary| {
        r.metrics
            .max_error
            .iter()
            .flatten()
            .copied()
            .fold(0.0, f64::max)
    };
    let what = paper.map(|p| {
        format!(
            "the thrust saturates at the start, so convergence takes seconds instead of a \
             fraction of one; after it, |e| stays below {:.0e} on every axis.",
            worst(p)
        )
    });
    line(&mut s, "paper", what.as_deref().unwrap_or(""));
    let versus = |name: &str| -> String {
        match (get(runs, name), paper) {
            (Some(r), Some(p)) => format!(
                "Against `paper`: RMS of dtau X {}x, largest max error {}x.",
                ratio(
                    r.metrics.rms_dtau[0].unwrap_or(f64::NAN)
                        / p.metrics.rms_dtau[0].unwrap_or(f64::NAN)
                ),
                ratio(worst(r) / worst(p))
            ),
            _ => String::new(),
        }
    };
    let bad = format!(
        "the paper's \"badly tuned\" gains. {}",
        versus("paper-bad-gains")
    );
    line(&mut s, "paper-bad-gains", &bad);
    let ctc = format!(
        "computed torque has no integral action, so the disturbance leaves a steady error. {}",
        versus("ctc")
    );
    line(&mut s, "ctc", &ctc);
    let smc = format!(
        "conventional SMC: a discontinuous switching term, visible as chattering in \
         thrust.png. {}",
        versus("smc")
    );
    line(&mut s, "smc", &smc);
    let _ = writeln!(
        s,
        "\nThe figures: `path3d.png`, `pose.png`, `error.png` (log scale), `velocity.png`, \
         `thrust.png` (with the limits), `disturbance.png`.\n"
    );
    let _ = writeln!(
        s,
        "## The measures (`comparison.md`, `comparison.csv`)\n\n\
         Settling time (|e| below the band for the rest of the run), RMS and max error and \
         RMS of dtau and total variation of tau over the window, overshoot, peak |nu| and \
         |tau| over the run (`auv compare` prints the same).\n\n{table}"
    );
    s
}
