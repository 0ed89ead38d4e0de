//! The multi-process stack, measured: lockstep throughput against the in-process simulator,
//! and a realtime run's lateness, deadline misses, CPU and control-loop latency, at normal
//! priority and with SCHED_FIFO.
//!
//! `cargo bench --bench stack` (AUV_BENCH_SECONDS sets the realtime duration, default 60).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn auv() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_auv"));
    c.env(
        "AUV_LOG",
        "warn,zenoh=error,zenoh_transport=error,zenoh_link_tcp=error",
    );
    c
}

fn out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auv-bench-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn run(args: &[&str], dir: &Path) -> f64 {
    let t0 = Instant::now();
    let o = auv().args(args).arg("--out").arg(dir).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    t0.elapsed().as_secs_f64()
}

fn realtime(label: &str, scenario: &str, seconds: &str) {
    let dir = out(label);
    run(
        &[
            "run",
            "--no-bridge",
            "--clock",
            "realtime",
            "--scenario",
            scenario,
            "--duration",
            seconds,
            "--vehicle",
            &format!("bench-{label}"),
        ],
        &dir,
    );
    let s = summary(&dir);
    let ticks = s["ticks"].as_f64().unwrap();
    let wall = s["wall_s"].as_f64().unwrap();
    let status = std::fs::read_to_string(dir.join("status.csv")).unwrap();
    let stale = status
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(4) == Some("1"))
        .count();
    println!(
        "realtime {label}, {seconds} s: {ticks} ticks; stale commands {stale} ({:.3}% of ticks)",
        100.0 * stale as f64 / ticks
    );
    let mut cpu = 0.0;
    for name in ["plant", "controller", "disturbance", "recorder"] {
        let st = &s["services"][name];
        cpu += st["cpu_s"].as_f64().unwrap();
        println!(
            "  {name:<12} lateness p50 {:>7.1} us  p99 {:>7.1} us  max {:>8.1} us  deadline misses {:>4}  cpu {:.2}% of a core",
            st["lateness_p50_us"].as_f64().unwrap(),
            st["lateness_p99_us"].as_f64().unwrap(),
            st["lateness_max_us"].as_f64().unwrap(),
            st["deadline_misses"],
            100.0 * st["cpu_s"].as_f64().unwrap() / wall
        );
    }
    let p = &s["services"]["plant"];
    println!(
        "  stack CPU {:.2}% of one core; plant publish -> command back at the plant: p50 {:.1} us, p99 {:.1} us",
        100.0 * cpu / wall,
        p["loop_latency_p50_us"].as_f64().unwrap_or(f64::NAN),
        p["loop_latency_p99_us"].as_f64().unwrap_or(f64::NAN)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The bridge at 1000 Hz: plant publish -> monitor receipt, samples lost, bridge CPU, and
/// the stack's lateness with the bridge beside it.
fn bridge(seconds: &str) {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let dir = out("bridge");
    let secs: f64 = seconds.parse().unwrap();
    let run = auv()
        .args([
            "run",
            "--clock",
            "realtime",
            "--duration",
            seconds,
            "--vehicle",
            "bench-bridge",
            "--bridge-rate",
            "1000",
            "--zenoh-listen",
            &ep,
            "--out",
        ])
        .arg(&dir)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let n = ((secs - 2.0) * 1000.0) as u64;
    let mon = auv()
        .args([
            "monitor",
            "--connect",
            &ep,
            "--vehicle",
            "bench-bridge",
            "--json",
            &n.to_string(),
            "--topic",
            "state",
            "--timeout",
            &(secs + 15.0).to_string(),
        ])
        .output()
        .unwrap();
    assert!(run.wait_with_output().unwrap().status.success());
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&mon.stdout)
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let ticks: Vec<u64> = lines.iter().filter_map(|l| l["tick"].as_u64()).collect();
    let mut lat: Vec<f64> = lines
        .iter()
        .filter_map(|l| l["same_host_latency_us"].as_f64())
        .collect();
    lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let (first, last) = (
        ticks.first().copied().unwrap_or(0),
        ticks.last().copied().unwrap_or(0),
    );
    let expected = last - first + 1;
    let received: std::collections::BTreeSet<u64> = ticks.iter().copied().collect();
    println!(
        "bridge 1000 Hz, {seconds} s: monitor received {} states, ticks {first}..{last}: {} lost; plant publish -> monitor receipt p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        ticks.len(),
        expected - received.len() as u64,
        lat[lat.len() / 2],
        lat[(lat.len() as f64 * 0.99) as usize],
        lat[lat.len() - 1]
    );
    let s = summary(&dir);
    let wall = s["wall_s"].as_f64().unwrap();
    for name in ["bridge", "plant", "controller", "disturbance", "recorder"] {
        let st = &s["services"][name];
        println!(
            "  {name:<12} lateness p50 {:>7.1} us  p99 {:>7.1} us  max {:>8.1} us  deadline misses {:>4}  cpu {:.2}% of a core",
            st["lateness_p50_us"].as_f64().unwrap_or(0.0),
            st["lateness_p99_us"].as_f64().unwrap_or(0.0),
            st["lateness_max_us"].as_f64().unwrap_or(0.0),
            st["deadline_misses"],
            100.0 * st["cpu_s"].as_f64().unwrap_or(0.0) / wall
        );
    }
    let status = std::fs::read_to_string(dir.join("status.csv")).unwrap();
    let stale = status
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(4) == Some("1"))
        .count();
    println!(
        "  stale commands {stale} ({:.3}% of ticks)",
        100.0 * stale as f64 / s["ticks"].as_f64().unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn main() {
    if std::env::var("AUV_BENCH_ONLY").as_deref() == Ok("bridge") {
        bridge(&std::env::var("AUV_BENCH_SECONDS").unwrap_or_else(|_| "60".into()));
        return;
    }
    // Lockstep throughput, 60 s of simulated time, against auv sim on the same machine.
    let (mut ls, mut sim) = (Vec::new(), Vec::new());
    for i in 0..3 {
        let d = out(&format!("ls{i}"));
        let wall = run(
            &[
                "run",
                "--no-bridge",
                "--clock",
                "lockstep",
                "--duration",
                "60",
                "--vehicle",
                "bench-ls",
            ],
            &d,
        );
        ls.push(wall);
        let d2 = out(&format!("sim{i}"));
        sim.push(run(&["sim", "--duration", "60"], &d2));
        let _ = std::fs::remove_dir_all(&d);
        let _ = std::fs::remove_dir_all(&d2);
    }
    let (ls, sim) = (median(ls), median(sim));
    println!(
        "lockstep paper 60 s: median {:.3} s wall = {:.0} ticks/s (auv sim: {:.3} s = {:.0} ticks/s; lockstep / sim = {:.1}x the time), whole commands",
        ls,
        60_000.0 / ls,
        sim,
        60_000.0 / sim,
        ls / sim
    );
    let seconds = std::env::var("AUV_BENCH_SECONDS").unwrap_or_else(|_| "60".into());
    realtime("normal", "paper", &seconds);
    let fifo = std::env::temp_dir().join(format!("auv-bench-{}-fifo.toml", std::process::id()));
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/scenarios/paper.toml"
    ))
    .unwrap();
    std::fs::write(
        &fifo,
        format!("{base}\n[runtime]\nsched_fifo = true\nfifo_priority = 80\nlock_memory = true\n"),
    )
    .unwrap();
    realtime("sched_fifo", fifo.to_str().unwrap(), &seconds);
    bridge(&seconds);
}
