//! `auv run --clock realtime`: four processes on a 1 kHz tick, and what happens when one
//! of them is killed.

use std::time::{Duration, Instant};

mod common;
use common::*;

#[test]
fn realtime_run_of_10_s_records_every_tick() {
    let v = vehicle("rt10");
    let dir = tmp("rt10");
    let t0 = Instant::now();
    let out = output_in(
        &dir,
        &[
            "run",
            "--no-bridge",
            "--clock",
            "realtime",
            "--duration",
            "10",
            "--vehicle",
            &v,
        ],
    );
    let wall = t0.elapsed();
    assert_completed(&out);
    // Paced by the 1 kHz clock: not faster than 10 s; start-up and shutdown add little.
    assert!(
        wall >= Duration::from_secs(10) && wall < Duration::from_secs(20),
        "wall {wall:?}"
    );
    let s = summary(&dir);
    let run_wall = s["wall_s"].as_f64().unwrap();
    assert!(
        (10.0..12.0).contains(&run_wall),
        "epoch to end: {run_wall} s"
    );

    let pids: std::collections::BTreeSet<u64> = ["plant", "controller", "disturbance", "recorder"]
        .iter()
        .map(|n| s["services"][*n]["pid"].as_u64().unwrap())
        .collect();
    assert_eq!(pids.len(), 4, "four distinct processes: {pids:?}");
    assert!(!pids.contains(&(std::process::id() as u64)));

    let rows = csv_lines(&dir.join("trajectory.csv"));
    assert_eq!(rows.len(), 10_000, "every tick from 0 to the end");
    for (k, row) in rows.iter().enumerate() {
        let t: f64 = row.split(',').next().unwrap().parse().unwrap();
        assert_eq!(t, k as f64 * 1e-3, "row {k}");
    }
    assert_eq!(s["recording"]["state"]["gaps"], 0);
    assert_eq!(s["ticks"], 10_000);
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_controller_puts_the_plant_in_failsafe_and_is_reported() {
    let v = vehicle("kill");
    let dir = tmp("kill");
    let child = auv()
        .args([
            "run",
            "--no-bridge",
            "--clock",
            "realtime",
            "--duration",
            "20",
            "--vehicle",
            &v,
            // The behaviour without restarts (tests/faults.rs has the restarts).
            "--restart",
            "never",
            "--out",
        ])
        .arg(&dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = wait_for_pid(&v, "controller", Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(2500));
    // SAFETY: signalling a process of this test.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("controller")
            && stderr.contains("SIGKILL")
            && stderr.contains(&format!("pid {pid}")),
        "{stderr}"
    );

    // From the recording: the last tick with a fresh command, then failsafe within
    // command_timeout (20 ms) + 2 ticks, and it stays in failsafe.
    let status = csv_lines(&dir.join("status.csv"));
    let parsed: Vec<(u64, bool, i64)> = status
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[3] == "1", f[5].parse().unwrap())
        })
        .collect();
    let last_fresh = parsed
        .iter()
        .rev()
        .find(|(tick, _, cmd)| *cmd == *tick as i64)
        .expect("fresh commands before the kill")
        .0;
    let first_failsafe = parsed
        .iter()
        .find(|(tick, fs, _)| *fs && *tick > last_fresh)
        .expect("failsafe after the kill")
        .0;
    assert!(
        first_failsafe - last_fresh <= 20 + 2,
        "failsafe {} ticks after the last command",
        first_failsafe - last_fresh
    );
    assert!(
        parsed
            .iter()
            .filter(|(t, _, _)| *t >= first_failsafe)
            .all(|(_, fs, _)| *fs),
        "stays in failsafe"
    );
    assert!(
        last_fresh > 1500,
        "the controller ran for a while first (last fresh tick {last_fresh})"
    );
    let s = summary(&dir);
    assert!(
        s["ticks"].as_u64().unwrap() > first_failsafe,
        "the recording goes past the failsafe"
    );

    // A run right after works: no stale shared memory.
    let dir2 = tmp("kill-after");
    let again = output_in(
        &dir2,
        &[
            "run",
            "--no-bridge",
            "--clock",
            "lockstep",
            "--duration",
            "1",
            "--vehicle",
            &v,
        ],
    );
    assert_ok(&again);
    assert_eq!(summary(&dir2)["ticks"], 1000);
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}

#[test]
fn sigint_stops_the_stack_cleanly() {
    let v = vehicle("sigint");
    let dir = tmp("sigint");
    let child = auv()
        .args([
            "run",
            "--no-bridge",
            "--clock",
            "realtime",
            "--duration",
            "30",
            "--vehicle",
            &v,
            "--out",
        ])
        .arg(&dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_pid(&v, "recorder", Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&dir);
    let ticks = s["ticks"].as_u64().unwrap();
    assert!(ticks > 500 && ticks < 30_000, "{ticks}");
    assert_eq!(csv_lines(&dir.join("trajectory.csv")).len() as u64, ticks);
    for name in ["plant", "controller", "disturbance", "recorder"] {
        assert!(service_pid(&v, name).is_none(), "{name} still runs");
    }
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}
