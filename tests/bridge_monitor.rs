//! The Zenoh side, on loopback: the monitor sees what the recorder records, a killed bridge
//! leaves the 1 kHz loops alone, and garbage on the wire never stops the monitor.

use std::io::{BufRead, BufReader};
use std::process::Stdio;
use std::time::{Duration, Instant};

use auv_bridge::envelope::{encode, Envelope, Payload, FORMAT_VERSION};
use auv_bridge::zenoh::{self, Wait};

mod common;
use common::*;

#[test]
fn the_monitor_receives_the_recorded_states() {
    let _serial = serial();
    let (v, dir, port) = (vehicle("zmon"), tmp("zmon"), free_port());
    let run = auv()
        .args([
            "run",
            "--clock",
            "realtime",
            "--duration",
            "6",
            "--vehicle",
            &v,
            "--zenoh-listen",
            &endpoint(port),
            "--out",
        ])
        .arg(&dir)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mon = auv()
        .args([
            "monitor",
            "--connect",
            &endpoint(port),
            "--vehicle",
            &v,
            "--json",
            "60",
            "--topic",
            "state",
            "--timeout",
            "20",
        ])
        .output()
        .unwrap();
    assert_completed(&run.wait_with_output().unwrap());
    assert_ok(&mon);
    let rows = csv_lines(&dir.join("trajectory.csv"));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&mon.stdout)
        .lines()
        .map(json)
        .collect();
    assert_eq!(lines.len(), 60);
    let mut last = None;
    for l in &lines {
        assert_eq!(l["vehicle_id"], v.as_str());
        assert_eq!(l["topic"], "state");
        let tick = l["tick"].as_u64().unwrap();
        assert!(
            last.is_none_or(|t| tick > t),
            "ticks increase: {last:?} then {tick}"
        );
        last = Some(tick);
        // The default 50 Hz: every 20th tick.
        assert_eq!(tick % 20, 0, "tick {tick}");
        let eta: Vec<f64> = l["payload"]["state"]["eta"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let row: Vec<f64> = rows[tick as usize]
            .split(',')
            .skip(1)
            .take(6)
            .map(|f| f.parse().unwrap())
            .collect();
        assert_eq!(
            eta, row,
            "tick {tick}: the monitor's state is the recorded state"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_bridge_leaves_the_vehicle_running() {
    let _serial = serial();
    let (v, dir, port) = (vehicle("zkill"), tmp("zkill"), free_port());
    let run = auv()
        .args([
            "run",
            "--clock",
            "realtime",
            "--duration",
            "8",
            "--vehicle",
            &v,
            "--zenoh-listen",
            &endpoint(port),
            "--out",
        ])
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut mon = auv()
        .args([
            "monitor",
            "--connect",
            &endpoint(port),
            "--vehicle",
            &v,
            "--json",
            "1000000",
            "--alive",
            "--timeout",
            "12",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lines = BufReader::new(mon.stdout.take().unwrap()).lines();
    let bridge = wait_for_pid(&v, "bridge", Duration::from_secs(10));
    let (mut saw_put, mut saw_delete, mut killed_at, mut kill_tick) = (false, false, None, 0);
    let t0 = Instant::now();
    for line in lines {
        let l = json(&line.unwrap());
        if l["alive"] == "bridge" {
            saw_put |= l["event"] == "put";
            saw_delete |= l["event"] == "delete" && killed_at.is_some();
        }
        if saw_put && killed_at.is_none() && l["tick"].as_u64().is_some_and(|t| t > 2000) {
            // SAFETY: signalling a process of this test.
            assert_eq!(unsafe { libc::kill(bridge, libc::SIGKILL) }, 0);
            killed_at = Some(Instant::now());
            kill_tick = l["tick"].as_u64().unwrap();
        }
        if saw_delete || t0.elapsed() > Duration::from_secs(15) {
            break;
        }
    }
    let _ = mon.kill();
    let _ = mon.wait();
    assert!(
        killed_at.is_some(),
        "the bridge forwarded states before it was killed"
    );
    assert!(
        saw_delete,
        "the monitor saw the bridge's liveliness token go away"
    );

    let out = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_completed(&out);
    assert!(
        stderr.contains("bridge") && stderr.contains("SIGKILL"),
        "{stderr}"
    );
    let rows = csv_lines(&dir.join("trajectory.csv"));
    assert_eq!(rows.len(), 8000, "no gap in the recording");
    let s = summary(&dir);
    assert_eq!(s["recording"]["state"]["gaps"], 0);
    // The bridge's death never costs the plant its commands: no failsafe tick (no run of
    // command_timeout = 20 ticks without a fresh command) from 100 ms before the kill to
    // 2 s after it. The stale counts before and after, and the longest run of stale
    // ticks, are printed, not asserted: on a loaded machine they swing by tens either way,
    // and a host that steals the CPU for 15 ms makes a 15-tick run whatever the bridge
    // does (timings belong to the benchmark: `AUV_BENCH_ONLY=bridge cargo bench --bench stack`).
    let status: Vec<(bool, bool)> = csv_lines(&dir.join("status.csv"))
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[3] == "1", f[4] == "1")
        })
        .collect();
    let window = |a: usize, b: usize| &status[a.min(status.len())..b.min(status.len())];
    let k = kill_tick as usize;
    let stale = |w: &[(bool, bool)]| w.iter().filter(|(_, st)| *st).count();
    eprintln!(
        "stale commands: {} in the 2 s before the kill, {} in the 2 s after",
        stale(window(k.saturating_sub(2000), k)),
        stale(window(k, k + 2000))
    );
    let failsafe = window(k.saturating_sub(100), k + 2000)
        .iter()
        .filter(|(fs, _)| *fs)
        .count();
    assert_eq!(failsafe, 0, "failsafe ticks around the bridge's death");
    let longest = window(k.saturating_sub(100), k + 2000)
        .split(|(_, st)| !*st)
        .map(<[(bool, bool)]>::len)
        .max()
        .unwrap_or(0);
    eprintln!("longest run of stale commands around the kill: {longest} ticks");
    let misses = s["services"]["plant"]["deadline_misses"].as_u64().unwrap();
    assert!(misses < 400, "{misses} plant deadline misses in 8000 ticks");
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn garbage_on_the_wire_does_not_stop_the_monitor() {
    let _serial = serial();
    let (v, port) = (vehicle("zgarbage"), free_port());
    // A publisher of our own that listens where the monitor connects.
    let config = auv_bridge::zconfig::bridge(None, Some(&endpoint(port))).unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let key = format!("auv/{v}/state");
    let publisher = session.declare_publisher(key.clone()).wait().unwrap();
    let good = |tick: u64, vehicle: &str, version: u16| {
        encode(&Envelope {
            format_version: version,
            vehicle_id: vehicle.to_string(),
            run_id: 0,
            tick,
            timestamp_ns: 0,
            payload: Payload::State {
                eta: [tick as f64; 6],
                nu: [0.0; 6],
                status: 0,
                input_status: 0,
                source_ns: 0,
            },
        })
    };
    let mut mon = auv()
        .args([
            "monitor",
            "--connect",
            &endpoint(port),
            "--vehicle",
            &v,
            "--json",
            "5",
            "--timeout",
            "20",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let mut tick = 0;
    while mon.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(20) {
        for bad in [
            vec![0xff; 3],
            b"not bincode at all".to_vec(),
            vec![],
            good(tick, "someone-else", FORMAT_VERSION),
            good(tick, &v, FORMAT_VERSION + 1),
        ] {
            publisher.put(bad).wait().unwrap();
        }
        publisher
            .put(good(tick, &v, FORMAT_VERSION))
            .wait()
            .unwrap();
        tick += 1;
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = mon.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"));
    assert!(
        stderr.contains("skipped"),
        "bad input is counted and warned about: {stderr}"
    );
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(json)
        .collect();
    assert_eq!(lines.len(), 5);
    for l in &lines {
        assert_eq!(
            l["vehicle_id"],
            v.as_str(),
            "only our vehicle's good samples"
        );
        let t = l["tick"].as_f64().unwrap();
        assert_eq!(l["payload"]["state"]["eta"][0].as_f64().unwrap(), t);
    }
    drop(publisher);
    let _ = session.close().wait();
}
