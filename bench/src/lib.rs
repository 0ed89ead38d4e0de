//! `auv bench`: every timing number of the stack against the floor of the host it runs on,
//! measured in one run. The steps, one after the other (a progress line each on stderr):
//! the host's checks; the in-process speed; the wake-up floor (`auv doctor`'s probe, and
//! cyclictest when installed); the raw iceoryx2 ring, lockstep's ceiling; lockstep with
//! and without PM QoS; then each realtime variant of [`plan::VARIANTS`], with a probe at
//! its scheduling measured right before it (the floor moves minute to minute).
//!
//! The crate: `auv bench` and `auv doctor`'s host checks and probe ([`host`]). It may use
//! the simulator, the supervisor's exit statuses and `shared`; it measures, and never changes the host (a setting it needs is said).

pub mod cyclictest;
pub mod floor;
pub mod host;
pub mod num;
pub mod plan;
pub mod ring;
pub mod rows;
pub mod runs;
pub mod table;
pub mod targets;
pub mod vehicle;

use std::path::PathBuf;

use serde::Serialize;

use crate::host::checks::{self, Check};
use crate::host::probe::{Variant, VariantResult};
use plan::Plan;

/// The in-process run (`auv sim`'s loop, no output).
#[derive(Clone, Debug, Serialize)]
pub struct SimResult {
    pub status: String,
    pub ticks: u64,
    /// The median run's time (s).
    pub wall_s: f64,
    pub ticks_per_s: Option<f64>,
}

/// One realtime variant: its floor beside it, then its run.
#[derive(Clone, Debug, Serialize)]
pub struct RealtimeResult {
    pub variant: String,
    pub fifo_pmqos: bool,
    pub bridge: bool,
    pub floor: VariantResult,
    /// `ok`, or why the run failed.
    pub status: String,
    pub run: Option<runs::RealtimeRun>,
}

/// Everything one bench run measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub plan: Plan,
    /// When it started (UTC, RFC 3339).
    pub started: String,
    pub checks: Vec<Check>,
    pub sim: SimResult,
    /// The probe's variants, one after the other.
    pub floor: Vec<VariantResult>,
    pub cyclictest: Vec<cyclictest::CyclicResult>,
    /// With PM QoS held at 0, then without.
    pub ring: Vec<ring::RingResult>,
    /// With PM QoS (`auv run`'s default), then `--no-pm-qos`.
    pub lockstep: Vec<runs::LockstepResult>,
    pub realtime: Vec<RealtimeResult>,
    /// The vehicle path against `auv sitl` (realtime).
    pub vehicle: Option<vehicle::VehicleResult>,
}

/// Counts the steps on stderr.
struct Progress {
    step: usize,
    steps: usize,
}

impl Progress {
    fn say(&mut self, what: &str) {
        self.step += 1;
        eprintln!("auv bench [{}/{}] {what}", self.step, self.steps);
    }
}

/// Run every step of `plan`.
pub fn run(plan: &Plan) -> anyhow::Result<Report> {
    let scratch = std::env::temp_dir().join(format!("auv-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let result = run_in(plan, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

fn run_in(plan: &Plan, scratch: &std::path::Path) -> anyhow::Result<Report> {
    let mut p = Progress {
        step: 0,
        steps: 1 + 1 + Variant::ALL.len() + 2 + 2 + 2 + 2 * plan::VARIANTS.len() + 3,
    };
    let started = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    p.say("host checks");
    let checks = checks::all();
    p.say(&format!("in-process paper, {} s simulated", plan.sim_s));
    let sim = sim(plan);
    let mut floor = Vec::new();
    for v in Variant::ALL {
        p.say(&format!("floor: probe {} for {} s", v.name(), plan.probe_s));
        floor.push(floor::probe(v, plan.probe_s));
    }
    let mut cyclic = Vec::new();
    for fifo in [false, true] {
        let name = Variant { fifo, pm_qos: fifo }.name();
        p.say(&format!("floor: cyclictest {name}"));
        cyclic.push(cyclictest::run(fifo, plan.cyclictest_loops));
    }
    // Each lockstep run right after the ring at the same PM QoS: its ratio to the ring
    // is of the same minute.
    let (mut ring, mut lockstep) = (Vec::new(), Vec::new());
    for pm_qos in [true, false] {
        p.say(&format!(
            "iceoryx2 ring, {} processes, {} cycles, PM QoS {}",
            ring::NODES,
            plan.ring_cycles,
            if pm_qos { "0" } else { "off" }
        ));
        ring.push(ring::measure(plan.ring_cycles, pm_qos));
        p.say(&format!(
            "lockstep, {} s simulated{}",
            plan.lockstep_s,
            if pm_qos { "" } else { ", --no-pm-qos" }
        ));
        let vehicle = format!("bench{}-ls{}", std::process::id(), u8::from(pm_qos));
        lockstep.push(runs::lockstep(
            plan.lockstep_s,
            pm_qos,
            &vehicle,
            &scratch.join("lockstep"),
        ));
    }
    let mut realtime = Vec::new();
    for (i, v) in plan::VARIANTS.iter().enumerate() {
        p.say(&format!(
            "realtime {}: floor probe {} for {} s",
            v.name,
            v.floor().name(),
            plan.probe_s
        ));
        let fl = floor::probe(v.floor(), plan.probe_s);
        p.say(&format!("realtime {}: {} s", v.name, plan.realtime_s));
        let vehicle = format!("bench{}-rt{i}", std::process::id());
        let (status, run) = match runs::realtime(v, plan.realtime_s, &vehicle, scratch) {
            Ok(r) => ("ok".to_string(), Some(r)),
            Err(e) => (format!("failed: {e:#}"), None),
        };
        realtime.push(RealtimeResult {
            variant: v.name.to_string(),
            fifo_pmqos: v.fifo_pmqos,
            bridge: v.bridge,
            floor: fl,
            status,
            run,
        });
    }
    let floor_v = Variant {
        fifo: false,
        pm_qos: false,
    };
    p.say(&format!(
        "vehicle link: floor probe {} for {} s",
        floor_v.name(),
        plan.probe_s
    ));
    let fl = floor::probe(floor_v, plan.probe_s);
    p.say(&format!(
        "vehicle link: auv run --vehicle-link against auv sitl, {} s",
        plan.realtime_s
    ));
    let id = format!("bench{}-veh", std::process::id());
    let unsigned = vehicle::measure(plan.realtime_s, &id, scratch, None);
    p.say(&format!(
        "vehicle link: the same on a signed link (MAVLink 2 signing), {} s",
        plan.realtime_s
    ));
    let signed = vehicle::key_file(scratch)
        .and_then(|k| vehicle::measure(plan.realtime_s, &id, scratch, Some(&k)));
    let vehicle = Some(match unsigned {
        Ok(link) => vehicle::VehicleResult {
            floor: fl,
            status: "ok".into(),
            link: Some(link),
            signed: signed.ok(),
        },
        Err(e) => vehicle::VehicleResult {
            floor: fl,
            status: format!("failed: {e:#}"),
            link: None,
            signed: None,
        },
    });
    Ok(Report {
        vehicle,
        plan: plan.clone(),
        started,
        checks,
        sim,
        floor,
        cyclictest: cyclic,
        ring,
        lockstep,
        realtime,
    })
}

/// The in-process `paper` run, the median of the plan's repeats.
fn sim(plan: &Plan) -> SimResult {
    let mut runs = Vec::new();
    for _ in 0..plan.sim_repeats.max(1) {
        let mut scenario = match auv_shared::scenario::load("paper") {
            Ok(s) => s,
            Err(e) => return sim_failed(format!("{e}")),
        };
        scenario.duration_s = plan.sim_s;
        let mut s = match auv_sim::Simulation::new(scenario) {
            Ok(s) => s,
            Err(e) => return sim_failed(format!("{e}")),
        };
        let out = s.run(|row| {
            std::hint::black_box(row);
        });
        runs.push((out.wall_s, out.ticks_run));
    }
    runs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (wall_s, ticks) = runs[runs.len() / 2];
    SimResult {
        status: "ok".into(),
        ticks,
        wall_s,
        ticks_per_s: (wall_s > 0.0).then(|| ticks as f64 / wall_s),
    }
}

fn sim_failed(why: String) -> SimResult {
    SimResult {
        status: format!("failed: {why}"),
        ticks: 0,
        wall_s: 0.0,
        ticks_per_s: None,
    }
}

/// The markdown of a report: a heading, the host's checks, the table.
pub fn markdown(report: &Report) -> String {
    let rows = rows::rows(report);
    format!(
        "## auv bench ({}, {})\n\nHost checks (`auv doctor`):\n\n{}\nMeasured:\n\n{}",
        report.plan.mode,
        report.started,
        table::checks_markdown(&report.checks),
        table::markdown(&rows)
    )
}

/// The JSON of a report: every number, the rows as shown and the targets.
pub fn json(report: &Report) -> serde_json::Value {
    let rows = rows::rows(report);
    let targets: Vec<_> = rows.iter().filter_map(|r| r.target.clone()).collect();
    serde_json::json!({
        "report": report,
        "rows": rows,
        "targets": targets,
    })
}

/// Where `--out` writes: the file, its directory made if needed.
pub fn write_out(path: &PathBuf, text: &str) -> anyhow::Result<()> {
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d)?;
    }
    std::fs::write(path, text).map_err(|e| anyhow::anyhow!("--out {}: {e}", path.display()))
}
