//! `summary.json` and the summary table printed at the end of a run.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::input_faults::Episodes;
use crate::messages::Heartbeat;
use crate::metrics::AxisMetrics;
use crate::types::AXES;

/// Tick statistics of one service process (multi-process runs only).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ServiceStats {
    pub pid: u32,
    pub ticks: u64,
    pub deadline_misses: u64,
    pub lateness_p50_us: f64,
    pub lateness_p99_us: f64,
    /// 0 in summaries written before it was kept.
    #[serde(default)]
    pub lateness_p999_us: f64,
    pub lateness_max_us: f64,
    pub cpu_s: f64,
    /// Inputs refused (non-finite or flagged faulty).
    pub rejected: u64,
    /// Samples missing from a sequence (recorder).
    pub gaps: u64,
    /// Heap allocations counted on the tick path after start-up.
    pub tick_allocations: u64,
    /// Publishes that failed (the data of those ticks never left the process).
    #[serde(default)]
    pub publish_failures: u64,
    /// Plant only: state publish to command available back at the plant (us).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loop_latency_p50_us: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loop_latency_p99_us: Option<f64>,
    /// Peak resident memory of the process (KiB; the kernel's `ru_maxrss` when the
    /// supervisor reaped it, the largest over its restarts). Not in a heartbeat.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_rss_kib: Option<u64>,
    /// The real time the service ran with ([`real_time`]): `granted` (SCHED_FIFO and
    /// mlockall, and its CPU if one was asked), `degraded` (something of what it asked
    /// was refused: its warning says what), `not asked`. Absent in summaries written
    /// before it was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub real_time: Option<String>,
}

/// What a heartbeat's status says of the real time its service runs with.
pub fn real_time(status: u32) -> &'static str {
    use crate::messages::heartbeat_status::{RT_DEGRADED, RT_GRANTED};
    if status & RT_GRANTED != 0 {
        "granted"
    } else if status & RT_DEGRADED != 0 {
        "degraded"
    } else {
        "not asked"
    }
}

impl ServiceStats {
    /// What a service's (last) heartbeat says.
    pub fn from_heartbeat(hb: &Heartbeat) -> Self {
        Self {
            pid: hb.pid,
            ticks: hb.ticks,
            deadline_misses: hb.deadline_misses,
            lateness_p50_us: hb.lateness_p50_ns as f64 / 1e3,
            lateness_p99_us: hb.lateness_p99_ns as f64 / 1e3,
            lateness_p999_us: hb.lateness_p999_ns as f64 / 1e3,
            lateness_max_us: hb.lateness_max_ns as f64 / 1e3,
            cpu_s: hb.cpu_ns as f64 * 1e-9,
            rejected: hb.rejected,
            gaps: hb.gaps,
            tick_allocations: hb.tick_allocations,
            publish_failures: hb.publish_failures,
            loop_latency_p50_us: (hb.loop_latency_p50_ns > 0)
                .then(|| hb.loop_latency_p50_ns as f64 / 1e3),
            loop_latency_p99_us: (hb.loop_latency_p99_ns > 0)
                .then(|| hb.loop_latency_p99_ns as f64 / 1e3),
            max_rss_kib: None,
            real_time: Some(real_time(hb.status).to_string()),
        }
    }
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunSummary {
    pub scenario: String,
    pub controller: String,
    pub evaluation: String,
    pub ticks: u64,
    pub duration_s: f64,
    /// When the state became non-finite or absurd; `None` if it never did.
    pub diverged_at_s: Option<f64>,
    #[serde(skip_deserializing, default = "axes")]
    pub axes: [&'static str; 6],
    #[serde(flatten)]
    pub metrics: AxisMetrics,
    pub wall_s: f64,
    pub ticks_per_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub services: Option<BTreeMap<String, ServiceStats>>,
    /// Per topic: samples the recorder received, and ticks missing from the sequence
    /// (never published, or lost).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<BTreeMap<String, TopicStats>>,
    /// Multi-process runs: the ticks on which the plant could not apply a fresh admitted
    /// command or disturbance, per kind (see [`crate::input_faults`]); kinds that never
    /// happened are left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs: Option<BTreeMap<String, Episodes>>,
    /// False when the recorder did not finish the run (it died): then the supervisor wrote
    /// this summary from what was on disk and what the heartbeats said.
    #[serde(default = "yes")]
    pub complete: bool,
    /// Why the summary is incomplete.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incomplete_reason: Option<String>,
    /// The fault report of a run with faults (the entries of `faults.json`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<serde_json::Value>,
    /// The ticks the run was to have (multi-process runs; the ticks to the divergence when
    /// it diverged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planned_ticks: Option<u64>,
    /// Ticks of the run with no row in `trajectory.csv`, as half-open ranges
    /// `[from, to)`: what was lost, wherever it is (the middle of the run or its end).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lost: Vec<[u64; 2]>,
    /// Rows of `trajectory.csv` whose tick was already there.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub repeated: u64,
    /// `auv run`: the exit status the run ended with (0, 2 diverged, 3 a service died or
    /// rows were lost, 4 over `--max-no-command`, ...); none from `auv sim` and older runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exit_status: Option<u8>,
    /// Why the exit status is not 0, as the run said it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exit_reason: Option<String>,
    /// A vehicle run: what its preflight found (`preflight.json` has every check).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preflight: Option<Preflight>,
}

/// A vehicle run's preflight in the summary: `outcome` is `passed`, `warnings`, `failed`
/// or `skipped` (`--skip-preflight`: flown without it).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Preflight {
    pub outcome: String,
    #[serde(default)]
    pub failures: u64,
    #[serde(default)]
    pub warnings: u64,
    #[serde(default)]
    pub unknown: u64,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

fn yes() -> bool {
    true
}

#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TopicStats {
    pub received: u64,
    pub gaps: u64,
}

fn axes() -> [&'static str; 6] {
    AXES
}

fn opt(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) => format!("{x:.prec$}"),
        None => "never".into(),
    }
}

fn sci(v: Option<f64>) -> String {
    match v {
        Some(x) => format!("{x:.2e}"),
        None => "-".into(),
    }
}

/// How a recorder's own account of a loss starts (a supervisor that reads the files
/// replaces it with the tick ranges).
pub const OWN_ACCOUNT: &str = "the recorder's own count: ";

impl RunSummary {
    /// Marked incomplete when the rows fall short of `planned` or `gaps` states were
    /// missing (the recorder's own view, when no supervisor reads the files after it).
    pub fn with_own_account(mut self, planned: u64, gaps: u64) -> Self {
        if self.ticks < planned {
            self.lost.push([self.ticks, planned]);
        }
        if self.ticks < planned || gaps > 0 {
            self.complete = false;
            self.incomplete_reason = Some(format!(
                "{OWN_ACCOUNT}{} of {planned} ticks recorded, {gaps} states missing from the sequence",
                self.ticks
            ));
        }
        self
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a summary always serialises")
    }

    /// The per-axis table of comparison measures (docs/src/model-and-controller.md), and the service table if any.
    pub fn table(&self) -> String {
        let m = &self.metrics;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "scenario {} ({}, {} scheme): {} ticks, {:.3} s simulated, {:.3} s wall, {:.0} ticks/s",
            self.scenario,
            self.controller,
            self.evaluation,
            self.ticks,
            self.duration_s,
            self.wall_s,
            self.ticks_per_s
        );
        if !self.complete {
            let why = self
                .incomplete_reason
                .as_deref()
                .unwrap_or("see summary.json");
            let _ = writeln!(s, "INCOMPLETE: {why}");
        }
        if let Some(t) = self.diverged_at_s {
            let _ = writeln!(s, "DIVERGED at t = {t:.3} s");
        }
        let _ = writeln!(
            s,
            "{:<11} {:>9} {:>10} {:>10} {:>10} {:>9} {:>9} {:>10} {:>10}",
            "axis",
            "settle_s",
            "rms_err",
            "max_err",
            "overshoot",
            "peak_nu",
            "peak_tau",
            "rms_dtau",
            "tv_tau/s"
        );
        for i in 0..6 {
            let _ = writeln!(
                s,
                "{:<11} {:>9} {:>10} {:>10} {:>10.2e} {:>9.3} {:>9.2} {:>10} {:>10}",
                format!("{} [{}]", AXES[i], if i < 3 { "m" } else { "rad" }),
                opt(m.settling_time_s[i], 3),
                sci(m.rms_error[i]),
                sci(m.max_error[i]),
                m.overshoot[i],
                m.peak_nu[i],
                m.peak_tau[i],
                sci(m.rms_dtau[i]),
                sci(m.tv_tau_per_s[i]),
            );
        }
        let _ = writeln!(
            s,
            "  [m]: errors m, peak_nu m/s, tau N; [rad]: errors rad, peak_nu rad/s, tau N m; settle_s s; tv_tau per s"
        );
        if let Some(services) = &self.services {
            let _ = writeln!(
                s,
                "{:<12} {:>8} {:>8} {:>10} {:>10} {:>10} {:>8}",
                "service", "ticks", "misses", "late_p50", "late_p99", "late_max", "cpu_s"
            );
            for (name, st) in services {
                if name == "bridge" {
                    // No tick deadline: what it has is its samples and its CPU.
                    let _ = writeln!(
                        s,
                        "{:<12} {:>8} {:>8} {:>10} {:>10} {:>10} {:>8.3}",
                        name, st.ticks, "-", "-", "-", "-", st.cpu_s
                    );
                    continue;
                }
                let _ = writeln!(
                    s,
                    "{:<12} {:>8} {:>8} {:>8.1}us {:>8.1}us {:>8.1}us {:>8.3}",
                    name,
                    st.ticks,
                    st.deadline_misses,
                    st.lateness_p50_us,
                    st.lateness_p99_us,
                    st.lateness_max_us,
                    st.cpu_s
                );
            }
        }
        s
    }
}

/// The attitude error (over the comparison window) past which a run's end says the vehicle
/// lost its attitude.
pub const LOST_ATTITUDE_RAD: f64 = 0.5;

/// The worst attitude error and its axis, when it passed [`LOST_ATTITUDE_RAD`] (a NaN
/// error counts as lost).
pub fn lost_attitude(s: &RunSummary) -> Option<(&str, f64)> {
    let (axis, worst) = (3..6)
        .filter_map(|i| s.metrics.max_error[i].map(|e| (s.axes[i], e)))
        .fold(None, |w: Option<(&str, f64)>, (a, e)| match w {
            Some((_, we)) if we >= e => w,
            _ => Some((a, e)),
        })?;
    (!(worst <= LOST_ATTITUDE_RAD)).then_some((axis, worst))
}

/// A one-line note when the attitude error of `s` passed [`LOST_ATTITUDE_RAD`], with what
/// flies the scenario where we know it.
pub fn attitude_note(s: &RunSummary, scenario: &crate::scenario::Scenario) -> Option<String> {
    use crate::scenario::{ActuatorModel, ControllerKind};
    let (axis, worst) = lost_attitude(s)?;
    let why = if scenario.actuator.model == ActuatorModel::HeavyT200
        && scenario.controller.kind == ControllerKind::PidFtsmc
    {
        ": the paper's law loses attitude on the Heavy's lagging thrusters; `--controller pid-ftsmc-robust` flies them (docs/src/heavy.md)"
    } else {
        ""
    };
    Some(format!(
        "auv: note: the attitude error reached {worst:.2} rad ({axis}) after t = {} s: the vehicle lost its attitude{why}",
        scenario.metrics.window_s[0]
    ))
}

/// The summary of a run directory (at most 1 MiB: a run's summary is a few KiB): the one
/// reader of `summary.json` (`auv compare`, `auv plot`, `auv bench`, the supervisor's
/// report of a run the recorder wrote).
pub fn read_summary(dir: &std::path::Path) -> anyhow::Result<RunSummary> {
    use crate::fs_bounded::{read_to_string_bounded, SMALL};
    use anyhow::Context;
    let path = dir.join("summary.json");
    let text = read_to_string_bounded(&path, SMALL).map_err(|e| match e.io_kind() {
        Some(_) => anyhow::anyhow!("{e}: not a run directory"),
        None => anyhow::anyhow!("{e}"),
    })?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a run summary", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_real_time_word_is_the_heartbeats_bits() {
        use crate::messages::heartbeat_status::{RT_DEGRADED, RT_GRANTED, STATE_MISSING};
        assert_eq!(real_time(RT_GRANTED), "granted");
        assert_eq!(real_time(RT_GRANTED | STATE_MISSING), "granted");
        assert_eq!(real_time(RT_DEGRADED), "degraded");
        assert_eq!(real_time(0), "not asked");
        assert_eq!(real_time(STATE_MISSING), "not asked");
    }

    #[test]
    fn publish_failures_come_from_the_heartbeat_and_default_to_zero_in_old_summaries() {
        let hb = Heartbeat {
            publish_failures: 7,
            ticks: 9,
            ..Default::default()
        };
        let st = ServiceStats::from_heartbeat(&hb);
        assert_eq!((st.publish_failures, st.ticks), (7, 9));
        let json = serde_json::to_value(&st).unwrap();
        assert_eq!(json["publish_failures"], 7);
        let mut old = json.clone();
        old.as_object_mut().unwrap().remove("publish_failures");
        let back: ServiceStats = serde_json::from_value(old).unwrap();
        assert_eq!(back.publish_failures, 0);
    }

    #[test]
    fn p99_9_comes_from_the_heartbeat_and_peak_memory_from_the_supervisor_only() {
        let hb = Heartbeat {
            lateness_p99_ns: 40_000,
            lateness_p999_ns: 950_000,
            ..Default::default()
        };
        let st = ServiceStats::from_heartbeat(&hb);
        assert_eq!((st.lateness_p99_us, st.lateness_p999_us), (40.0, 950.0));
        assert_eq!(st.max_rss_kib, None);
        let mut json = serde_json::to_value(&st).unwrap();
        assert!(json.get("max_rss_kib").is_none());
        // A summary from before p99.9 was kept still reads.
        json.as_object_mut().unwrap().remove("lateness_p999_us");
        let back: ServiceStats = serde_json::from_value(json).unwrap();
        assert_eq!(back.lateness_p999_us, 0.0);
    }
}
