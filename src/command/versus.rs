//! `auv versus --ardusub PATH`: the head-to-head on ArduSub's own SITL. The scenario
//! (`depth-hold` by default) flown three times at once, each on a cold-booted SITL of its
//! own: by `auv`, by ArduSub's GUIDED and by its ALT_HOLD (see `auv_studies::versus`); the
//! table (`head-to-head.md`, `.csv`), the figure (`depth.png`) and each flight's samples
//! (`flights/*.csv`) into `--out`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;

use auv_studies::versus::{self, table, Plan};

#[derive(Args, Debug)]
pub struct VersusArgs {
    /// ArduSub's SITL binary (`sub-6dof.parm` beside it); default `$AUV_ARDUSUB`.
    #[arg(long, value_name = "PATH")]
    pub ardusub: Option<PathBuf>,
    /// A built-in scenario name or a TOML file: its reference is what all three fly.
    #[arg(long, short, default_value = "depth-hold")]
    pub scenario: String,
    /// Override the scenario's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Where the table, the figure, the flights and the runs go.
    #[arg(long, default_value = "versus")]
    pub out: PathBuf,
    /// The first of the three SITL instances (`-I`; ports 5760 + 10 I and up).
    #[arg(long, default_value = "40")]
    pub instance: u16,
    /// Replace the files of an earlier `auv versus` in `--out`.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(args: VersusArgs) -> Result<ExitCode> {
    let ardusub = args
        .ardusub
        .clone()
        .or_else(|| std::env::var_os("AUV_ARDUSUB").map(PathBuf::from))
        .context("--ardusub PATH (or AUV_ARDUSUB): ArduSub's SITL binary")?;
    anyhow::ensure!(
        ardusub.is_file(),
        "--ardusub {}: no such file",
        ardusub.display()
    );
    anyhow::ensure!(
        (0..=90).contains(&args.instance),
        "--instance {}: 0 to 90 (three instances, ports up to 6680)",
        args.instance
    );
    let mut scenario = auv_shared::scenario::load(&args.scenario)?;
    if let Some(d) = args.duration {
        super::common::with_duration(&mut scenario, d)?;
    }
    let ramp_s = if scenario.reference.ramp_s > 0.0 {
        scenario.reference.ramp_s
    } else {
        super::run::VEHICLE_RAMP_S
    };
    super::common::with_ramp(&mut scenario, ramp_s)?;
    std::fs::create_dir_all(&args.out).with_context(|| args.out.display().to_string())?;
    let plan = Plan {
        ardusub,
        out: args.out.clone(),
        scenario_arg: args.scenario.clone(),
        scenario,
        ramp_s,
        instance: args.instance,
        auv: std::env::current_exe().context("this auv binary")?,
        overwrite: args.overwrite,
    };
    let flights = versus::run(&plan)?;
    let (hold, step) = table::windows(&plan.scenario);
    let measures: Vec<_> = flights
        .iter()
        .map(|f| table::measure(f, hold, step))
        .collect();
    let flights_dir = args.out.join("flights");
    std::fs::create_dir_all(&flights_dir)?;
    for f in &flights {
        write(
            &flights_dir.join(format!("{}.csv", f.name.to_lowercase())),
            &samples_csv(f),
        )?;
    }
    let md = table::markdown(&measures, hold, step);
    let text = format!(
        "{md}\n{}",
        conditions(&plan, flights.iter().map(|f| f.samples.len()).collect())
    );
    write(&args.out.join("head-to-head.md"), &text)?;
    write(&args.out.join("head-to-head.csv"), &table::csv(&measures))?;
    let png = args.out.join("depth.png");
    let flown: Vec<auv_plot::versus::Flown> = flights
        .iter()
        .map(|f| auv_plot::versus::Flown {
            who: f.who.clone(),
            holds_xy: f.holds_xy,
            samples: f
                .samples
                .iter()
                .map(|s| auv_plot::versus::Sample {
                    t: s.t,
                    eta: s.eta,
                    eta_ref: s.eta_ref,
                })
                .collect(),
        })
        .collect();
    auv_plot::versus::draw(&flown, plan.scenario.duration_s, &png)?;
    print!("{md}");
    for p in ["head-to-head.md", "head-to-head.csv", "depth.png"] {
        println!("wrote {}", args.out.join(p).display());
    }
    // A flight without a sample in the hold window judged nothing: said, and not a pass.
    if let Some(m) = measures.iter().find(|m| m.hold_samples == 0) {
        eprintln!(
            "auv versus: the {} flight has no sample in the hold window",
            m.name
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn samples_csv(f: &versus::Flight) -> String {
    let mut t = String::from("t,x,y,z,phi,theta,psi,x_ref,y_ref,z_ref,phi_ref,theta_ref,psi_ref\n");
    for s in &f.samples {
        let _ = write!(t, "{:.4}", s.t);
        for v in s.eta.iter().chain(s.eta_ref.iter()) {
            let _ = write!(t, ",{v:.6}");
        }
        t.push('\n');
    }
    t
}

fn conditions(plan: &Plan, samples: Vec<usize>) -> String {
    format!(
        "Flown with `auv versus --scenario {} --duration {}`: three ArduSub SITLs \
         (`--model vectored_6dof`, `sub-6dof.parm`, default parameters) booted at once, each \
         flight waiting for its EKF's position; the reference ramped into over {} s from \
         the start (x, y and heading where each vehicle was when it started, depth from \
         0 m). Judged by ArduSub's estimate \
         (`LOCAL_POSITION_NED`, `ATTITUDE`; auv's from its run's `trajectory.csv` at \
         100 Hz, ArduSub's modes at 50 Hz: {} samples) against the same \
         reference. ALT_HOLD holds depth and attitude only.\n",
        plan.scenario_arg,
        plan.scenario.duration_s,
        plan.ramp_s,
        samples
            .iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(" / "),
    )
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| path.display().to_string())
}
