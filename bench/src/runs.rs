//! The stack's runs: `auv run` spawned as a user would run it (this very binary), timed,
//! and read back from its `summary.json` (lateness per service, stale commands, the
//! kernel's CPU time and peak memory of each process).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result};
use auv_shared::summary::RunSummary;
use serde::Serialize;

use super::plan::StackVariant;
use auv_shared::summary::read_summary;

/// The built-in `paper` scenario, the base of the FIFO variant's scenario file.
const PAPER: &str = include_str!("../../deploy/scenarios/paper.toml");

/// What one lockstep run took.
#[derive(Clone, Debug, Serialize)]
pub struct LockstepResult {
    /// Whether `auv run` held PM QoS (its default; `--no-pm-qos` not).
    pub pm_qos: bool,
    pub status: String,
    pub ticks: u64,
    /// The whole command, start to exit (s).
    pub wall_s: f64,
    pub ticks_per_s: Option<f64>,
    /// `summary.json`'s rate: the ticks over the run's own time (start-up and report
    /// left out).
    pub run_ticks_per_s: Option<f64>,
    /// CPU of every service process (s).
    pub cpu_s: f64,
}

/// One service's numbers in a realtime run.
#[derive(Clone, Debug, Serialize)]
pub struct ServiceRow {
    pub lateness_p50_us: f64,
    pub lateness_p99_us: f64,
    pub lateness_p999_us: f64,
    pub lateness_max_us: f64,
    pub cpu_s: f64,
    /// CPU as % of one core over the run's wall time.
    pub cpu_pct: f64,
    pub max_rss_kib: Option<u64>,
}

/// One realtime run of a variant.
#[derive(Clone, Debug, Serialize)]
pub struct RealtimeRun {
    pub ticks: u64,
    pub wall_s: f64,
    /// Plant ticks whose command was not fresh (held).
    pub stale_commands: u64,
    pub stale_fraction: f64,
    pub services: BTreeMap<String, ServiceRow>,
    /// Every service process's CPU together, % of one core.
    pub stack_cpu_pct: f64,
    /// With the ROS 2 gateway: the samples its stand-in router's subscriber received.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ros2_samples: Option<u64>,
}

/// `auv` (this binary), its logging at warnings.
pub fn auv() -> Result<Command> {
    let mut c = Command::new(std::env::current_exe().context("the auv binary")?);
    c.env(
        "AUV_LOG",
        "warn,zenoh=error,zenoh_transport=error,zenoh_link_tcp=error",
    )
    .stdin(Stdio::null())
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    Ok(c)
}

/// Run `auv args... --out dir`; the wall time of the whole command (a degraded run, exit
/// 4, counts: see below).
pub fn run_auv(args: &[String], dir: &Path) -> Result<f64> {
    let _ = std::fs::remove_dir_all(dir);
    let t0 = Instant::now();
    let o = auv()?
        .args(args)
        .arg("--out")
        .arg(dir)
        .output()
        .context("cannot start auv run")?;
    let wall = t0.elapsed().as_secs_f64();
    // Exit 4: the run completed, but the host held the plant without a command on more
    // than 1% of its ticks. That is a measure (the stale-command row shows it), not a
    // failure of the run.
    if !o.status.success() && o.status.code() != Some(auv_supervisor::EXIT_DEGRADED as i32) {
        let err = String::from_utf8_lossy(&o.stderr);
        let tail: Vec<&str> = err.lines().rev().take(3).collect();
        anyhow::bail!(
            "auv {} exited {}: {}",
            args.join(" "),
            o.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" / ")
        );
    }
    Ok(wall)
}

fn strings(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// `auv run --clock lockstep --no-bridge --duration S`, with or without PM QoS.
pub fn lockstep(seconds: f64, pm_qos: bool, vehicle: &str, dir: &Path) -> LockstepResult {
    let mut args = strings(&["run", "--clock", "lockstep", "--no-bridge"]);
    args.extend(["--duration".into(), seconds.to_string()]);
    args.extend(["--vehicle".into(), vehicle.to_string()]);
    if !pm_qos {
        args.push("--no-pm-qos".into());
    }
    let mut r = LockstepResult {
        pm_qos,
        status: "ok".into(),
        ticks: 0,
        wall_s: 0.0,
        ticks_per_s: None,
        run_ticks_per_s: None,
        cpu_s: 0.0,
    };
    match run_auv(&args, dir).and_then(|wall| Ok((wall, read_summary(dir)?))) {
        Ok((wall, s)) => {
            r.wall_s = wall;
            r.ticks = s.ticks;
            r.ticks_per_s = (wall > 0.0).then(|| s.ticks as f64 / wall);
            r.run_ticks_per_s = s.ticks_per_s.is_finite().then_some(s.ticks_per_s);
            r.cpu_s = s.services.iter().flatten().map(|(_, st)| st.cpu_s).sum();
        }
        Err(e) => r.status = format!("failed: {e:#}"),
    }
    let _ = std::fs::remove_dir_all(dir);
    r
}

/// The scenario file of the FIFO variant: `paper` with SCHED_FIFO 80, mlockall and PM
/// QoS 0 asked for in `[runtime]` (the keys a vehicle's scenario would set), merged into
/// whatever `[runtime]` it has.
pub fn fifo_scenario(dir: &Path) -> Result<PathBuf> {
    runtime_scenario(dir, true)
}

/// `paper` with `[runtime] cpu_dma_latency_us = 0` and, if `fifo`, SCHED_FIFO 80 and
/// mlockall too.
fn runtime_scenario(dir: &Path, fifo: bool) -> Result<PathBuf> {
    use toml_edit::{value, DocumentMut, Item, Table};
    let mut doc: DocumentMut = PAPER.parse().context("the built-in paper scenario")?;
    let rt = doc
        .entry("runtime")
        .or_insert(Item::Table(Table::new()))
        .as_table_mut()
        .context("[runtime] is not a table")?;
    if fifo {
        rt["sched_fifo"] = value(true);
        rt["fifo_priority"] = value(i64::from(crate::host::probe::FIFO_PRIORITY));
        rt["lock_memory"] = value(true);
    }
    rt["cpu_dma_latency_us"] = value(0);
    std::fs::create_dir_all(dir)?;
    let p = dir.join(if fifo {
        "paper-fifo.toml"
    } else {
        "paper-pmqos.toml"
    });
    std::fs::write(&p, doc.to_string())?;
    Ok(p)
}

/// A free TCP port on loopback for the bridge (never the default 7447 another run uses).
fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// `auv run --clock realtime --duration S` of one variant.
pub fn realtime(
    v: &StackVariant,
    seconds: f64,
    vehicle: &str,
    scratch: &Path,
) -> Result<RealtimeRun> {
    let scenario = if v.fifo_pmqos {
        fifo_scenario(scratch)?.display().to_string()
    } else if v.pm_qos {
        runtime_scenario(scratch, false)?.display().to_string()
    } else {
        "paper".to_string()
    };
    let mut args = strings(&["run", "--clock", "realtime", "--scenario"]);
    args.push(scenario);
    args.extend(["--duration".into(), seconds.to_string()]);
    args.extend(["--vehicle".into(), vehicle.to_string()]);
    if v.bridge {
        args.extend([
            "--zenoh-listen".into(),
            format!("tcp/127.0.0.1:{}", free_port()?),
        ]);
    } else {
        args.push("--no-bridge".into());
    }
    let ros2 = if v.ros2 {
        let r = Ros2Sink::open()?;
        args.extend(["--ros2".into(), "--ros2-connect".into(), r.endpoint.clone()]);
        Some(r)
    } else {
        None
    };
    args.extend(strings(v.extra_args));
    let dir = scratch.join(v.name);
    run_auv(&args, &dir)?;
    let s = read_summary(&dir)?;
    let _ = std::fs::remove_dir_all(&dir);
    let mut run = realtime_from(&s);
    run.ros2_samples = ros2.map(|r| r.received());
    Ok(run)
}

/// The ROS 2 side of the `+ros2` variant: a Zenoh router on loopback in this process
/// (standing in for rmw_zenohd) with one subscriber on every ROS 2 data key of domain 0.
struct Ros2Sink {
    endpoint: String,
    count: std::sync::Arc<std::sync::atomic::AtomicU64>,
    _sub: auv_bridge::zenoh::pubsub::Subscriber<()>,
    _session: auv_bridge::zenoh::Session,
}

impl Ros2Sink {
    fn open() -> Result<Self> {
        use auv_bridge::zenoh::{self, Wait};
        let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
        let mut c = zenoh::Config::default();
        for (k, v) in [
            ("mode", "\"router\"".to_string()),
            ("listen/endpoints", format!("[\"{endpoint}\"]")),
            ("scouting/multicast/enabled", "false".into()),
            ("scouting/gossip/enabled", "false".into()),
        ] {
            c.insert_json5(k, &v)
                .map_err(|e| anyhow::anyhow!("zenoh config {k}: {e}"))?;
        }
        let session = zenoh::open(c)
            .wait()
            .map_err(|e| anyhow::anyhow!("the ROS 2 stand-in router: {e}"))?;
        let count = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let n = count.clone();
        let sub = session
            .declare_subscriber("0/**")
            .callback(move |_| {
                n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("the ROS 2 stand-in subscriber: {e}"))?;
        Ok(Self {
            endpoint,
            count,
            _sub: sub,
            _session: session,
        })
    }

    fn received(&self) -> u64 {
        self.count.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// The realtime numbers of a run's summary.
pub fn realtime_from(s: &RunSummary) -> RealtimeRun {
    let stale = s
        .inputs
        .as_ref()
        .and_then(|m| m.get("stale_command"))
        .map_or(0, |e| e.ticks);
    let wall = s.wall_s.max(1e-9);
    let services: BTreeMap<String, ServiceRow> = s
        .services
        .iter()
        .flatten()
        .map(|(name, st)| {
            (
                name.clone(),
                ServiceRow {
                    lateness_p50_us: st.lateness_p50_us,
                    lateness_p99_us: st.lateness_p99_us,
                    lateness_p999_us: st.lateness_p999_us,
                    lateness_max_us: st.lateness_max_us,
                    cpu_s: st.cpu_s,
                    cpu_pct: 100.0 * st.cpu_s / wall,
                    max_rss_kib: st.max_rss_kib,
                },
            )
        })
        .collect();
    let stack_cpu_pct = services.values().map(|r| r.cpu_pct).sum();
    RealtimeRun {
        ticks: s.ticks,
        wall_s: s.wall_s,
        stale_commands: stale,
        stale_fraction: if s.ticks > 0 {
            stale as f64 / s.ticks as f64
        } else {
            0.0
        },
        services,
        stack_cpu_pct,
        ros2_samples: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fifo_scenario_is_paper_with_the_runtime_keys() {
        let dir = std::env::temp_dir().join(format!("auv-bench-unit-{}", std::process::id()));
        let p = fifo_scenario(&dir).unwrap();
        let s = auv_shared::scenario::load(p.to_str().unwrap()).unwrap();
        let paper = auv_shared::scenario::load("paper").unwrap();
        assert!(s.runtime.sched_fifo && s.runtime.lock_memory);
        assert_eq!(s.runtime.fifo_priority, 80);
        assert_eq!(s.runtime.cpu_dma_latency_us, Some(0));
        assert_eq!((s.name.as_str(), s.duration_s), ("paper", paper.duration_s));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
