//! The services started one by one, as systemd starts them, and `auv start` fixing the
//! epoch: the same run as `auv run`.

use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::*;

#[test]
fn services_started_one_by_one_run_when_auv_start_says_so() {
    let v = vehicle("onebyone");
    let (dir, sim_dir) = (tmp("onebyone"), tmp("onebyone-sim"));
    let mut kids: Vec<Child> = ["plant", "controller", "disturbance", "recorder"]
        .iter()
        .map(|name| {
            let mut c = auv();
            c.args([
                "service",
                name,
                "--scenario",
                "paper",
                "--duration",
                "2",
                "--vehicle",
                &v,
                "--wait-start",
                "0",
            ]);
            if *name == "recorder" {
                c.arg("--out").arg(&dir);
            }
            c.stdout(Stdio::null()).spawn().unwrap()
        })
        .collect();
    // Nothing ticks before the start: no recording yet after a while.
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        kids.iter_mut().all(|k| k.try_wait().unwrap().is_none()),
        "the services wait for the start"
    );
    let start = auv()
        .args([
            "start",
            "--scenario",
            "paper",
            "--duration",
            "2",
            "--clock",
            "lockstep",
            "--vehicle",
            &v,
            "--wait",
            "20",
        ])
        .output()
        .unwrap();
    assert_ok(&start);
    let t0 = Instant::now();
    for k in kids.iter_mut() {
        loop {
            if let Some(status) = k.try_wait().unwrap() {
                assert!(status.success());
                break;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the services end with the run"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    let sim = output_in(&sim_dir, &["sim", "--duration", "2"]);
    assert!(sim.status.success());
    assert_eq!(
        std::fs::read(dir.join("trajectory.csv")).unwrap(),
        std::fs::read(sim_dir.join("trajectory.csv")).unwrap(),
        "the same numbers as auv sim"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&sim_dir);
}

#[test]
fn a_service_without_a_start_gives_up_with_a_clear_error() {
    let v = vehicle("nostart");
    let out = auv()
        .args([
            "service",
            "controller",
            "--vehicle",
            &v,
            "--wait-start",
            "0.3",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("auv start") && stderr.contains("controller service"),
        "{stderr}"
    );
}
