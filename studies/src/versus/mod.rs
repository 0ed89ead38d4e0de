//! `auv versus`: the head-to-head on ArduSub's own SITL. One scenario (`depth-hold` by
//! default: 5 m down where armed, then a 1 m step), flown three times at once, each on a
//! SITL of its own, from a cold boot:
//!
//! - by `auv` (the whole stack, `auv run --vehicle-link ... --arm`, our controller in
//!   MANUAL);
//! - by ArduSub's GUIDED, given the same reference as a position target;
//! - by ArduSub's ALT_HOLD, given the same depth ([`gcs`]).
//!
//! Each is judged by ArduSub's own estimate against the same reference ([`table`]), and
//! drawn in one figure (by `auv_plot::versus`, from the flights as plain samples).

pub mod gcs;
pub mod sitl;
pub mod table;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{bail, Context, Result};
use auv_shared::reference::AnyReference;
use auv_shared::scenario::Scenario;
use auv_shared::Vector6;
use auv_vehicle::ardusub::mode;

use sitl::ArduSubSitl;

/// One instant of a flight: ArduSub's estimate in the run's frame and the reference.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub t: f64,
    pub eta: [f64; 6],
    pub eta_ref: [f64; 6],
}

pub struct Flight {
    /// `auv`, `GUIDED`, `ALT_HOLD`.
    pub name: &'static str,
    /// Who flew it, for the table.
    pub who: String,
    pub samples: Vec<Sample>,
    /// Whether the mode holds x and y (ALT_HOLD does not).
    pub holds_xy: bool,
}

pub struct Plan {
    pub ardusub: PathBuf,
    pub out: PathBuf,
    /// As `auv run --scenario` takes it (a built-in name or a file), and loaded.
    pub scenario_arg: String,
    pub scenario: Scenario,
    /// The ramp into the reference (s), the same for all three.
    pub ramp_s: f64,
    /// SITL instances `instance`, `+1`, `+2` (ports 5760 + 10 I).
    pub instance: u16,
    /// The `auv` binary (this one).
    pub auv: PathBuf,
    /// Replace an earlier `auv versus`'s run of auv in `out/runs/auv` (else refused, as
    /// `auv run` refuses).
    pub overwrite: bool,
}

/// Fly the three and return them (`auv` first).
pub fn run(plan: &Plan) -> Result<Vec<Flight>> {
    let duration_s = plan.scenario.duration_s;
    let reference = AnyReference::from_scenario(&plan.scenario);
    let initial = Vector6::from(plan.scenario.initial.eta);
    // Refused before three SITLs boot: `auv run` would refuse it only after, and the
    // other two flights would fly on for nothing.
    let ours_dir = plan.out.join("runs").join("auv");
    let earlier = std::fs::read_dir(&ours_dir).is_ok_and(|mut d| d.next().is_some());
    if earlier && !plan.overwrite {
        bail!(
            "{}: an earlier auv versus's run is there (--overwrite replaces it)",
            ours_dir.display()
        );
    }
    let sitl_dir = |n: &str| plan.out.join("sitl").join(n);
    let mut ours = ArduSubSitl::start(&plan.ardusub, &sitl_dir("auv"), plan.instance)?;
    let guided = ArduSubSitl::start(&plan.ardusub, &sitl_dir("guided"), plan.instance + 1)?;
    let alt_hold = ArduSubSitl::start(&plan.ardusub, &sitl_dir("alt-hold"), plan.instance + 2)?;
    eprintln!(
        "auv versus: three ArduSub SITLs booting (-I{}..{}); each flight waits for its EKF's position (20-40 s)",
        plan.instance,
        plan.instance + 2
    );
    let (theirs, run_dir) = std::thread::scope(|s| -> Result<_> {
        let fly = |port: u16, m: u32| {
            let reference = &reference;
            let initial = &initial;
            s.spawn(move || gcs::fly(port, m, reference, initial, duration_s))
        };
        let g = fly(guided.port(), mode::GUIDED);
        let a = fly(alt_hold.port(), mode::ALT_HOLD);
        let dir = plan.out.join("runs").join("auv");
        let ours_result = fly_auv(plan, ours.port(), &dir);
        let g = g
            .join()
            .map_err(|_| anyhow::anyhow!("the GUIDED flight panicked"))?;
        let a = a
            .join()
            .map_err(|_| anyhow::anyhow!("the ALT_HOLD flight panicked"))?;
        ours_result?;
        Ok(((g.context("GUIDED")?, a.context("ALT_HOLD")?), dir))
    })?;
    anyhow::ensure!(ours.running(), "the auv flight's ArduSub SITL died");
    let samples = read_run(&run_dir)?;
    Ok(vec![
        Flight {
            name: "auv",
            who: format!(
                "auv, {} (MANUAL, RC overrides)",
                plan.scenario.controller.kind.as_str()
            ),
            samples,
            holds_xy: true,
        },
        Flight {
            name: "GUIDED",
            who: "ArduSub GUIDED (position targets)".into(),
            samples: theirs.0,
            holds_xy: true,
        },
        Flight {
            name: "ALT_HOLD",
            who: "ArduSub ALT_HOLD (depth targets)".into(),
            samples: theirs.1,
            holds_xy: false,
        },
    ])
}

/// `auv run` of the scenario against the SITL on `port`, into `dir`.
fn fly_auv(plan: &Plan, port: u16, dir: &Path) -> Result<()> {
    let log = plan.out.join("runs").join("auv.log");
    std::fs::create_dir_all(plan.out.join("runs"))?;
    let status = Command::new(&plan.auv)
        .args([
            "run",
            "--no-bridge",
            "--arm",
            "--scenario",
            &plan.scenario_arg,
        ])
        .args(["--vehicle", &format!("versus{}", plan.instance)])
        .args(["--vehicle-link", &format!("tcp:127.0.0.1:{port}")])
        .arg(format!("--ramp={}", plan.ramp_s))
        .arg(format!("--duration={}", plan.scenario.duration_s))
        .args(["--position-wait", "120", "--out"])
        .arg(dir)
        .args(plan.overwrite.then_some("--overwrite"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).with_context(|| log.display().to_string())?)
        .status()
        .context("cannot start auv run")?;
    if !status.success() {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(8).collect();
        bail!(
            "the auv flight: auv run exited {status} ({}):\n{}",
            log.display(),
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        );
    }
    Ok(())
}

/// A run's trajectory at 100 Hz: `t`, `eta` and `eta_ref` of every tenth row.
fn read_run(dir: &Path) -> Result<Vec<Sample>> {
    let path = dir.join("trajectory.csv");
    let text = std::fs::read_to_string(&path).with_context(|| path.display().to_string())?;
    let mut out = Vec::new();
    for (i, line) in text.lines().skip(1).enumerate() {
        if i % 10 != 0 {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .take(19)
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect();
        if v.len() < 19 {
            bail!("{}: row {} is short", path.display(), i + 2);
        }
        out.push(Sample {
            t: v[0],
            eta: std::array::from_fn(|k| v[1 + k]),
            eta_ref: std::array::from_fn(|k| v[13 + k]),
        });
    }
    Ok(out)
}
