//! The ROS 2 gateway against a third-party checker: Python `eclipse-zenoh` as the ROS 2
//! router, `rosbags` for the CDR and the type hashes, `xxhash` for the GIDs
//! (`tests/ros2/check.py`, in a venv that `tests/ros2/venv.sh` makes from PyPI).
//!
//! Where Python or PyPI is missing, the checker test says so and passes, unless
//! `AUV_REQUIRE_ROS2=1` (set by `.ci/run`): then it fails.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use common::*;

fn python() -> Option<PathBuf> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2/venv.sh");
    let out = Command::new("bash").arg(&script).output();
    match out {
        Ok(o) if o.status.success() => {
            let p = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
            p.is_file().then_some(p)
        }
        Ok(o) => {
            eprintln!(
                "tests/ros2/venv.sh failed: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            None
        }
        Err(e) => {
            eprintln!("cannot run tests/ros2/venv.sh: {e}");
            None
        }
    }
}

fn required() -> bool {
    std::env::var("AUV_REQUIRE_ROS2").is_ok_and(|v| v == "1")
}

#[test]
fn ros2_sees_the_vehicle_and_every_sample_checks_out() {
    let Some(py) = python() else {
        assert!(!required(), "AUV_REQUIRE_ROS2=1 and no Python checker");
        eprintln!("SKIPPED: no Python venv for the ROS 2 checker (python3 and PyPI needed)");
        return;
    };
    let _g = serial();
    let router = free_port();
    let v = vehicle("ros2");
    let dir = tmp("ros2");
    let report = dir.with_extension("report.json");
    let mut checker = Command::new(&py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2/check.py"))
        .args([
            "--listen",
            &endpoint(router),
            "--vehicle",
            &v,
            "--domain",
            "7",
        ])
        .arg("--report")
        .arg(&report)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let stdout = checker.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    assert_eq!(
        rx.recv_timeout(Duration::from_secs(30)).as_deref(),
        Ok("READY"),
        "the checker's router did not start"
    );
    let out = output_in(
        &dir,
        &[
            "run",
            "--vehicle",
            &v,
            "--duration",
            "3",
            "--zenoh-listen",
            &endpoint(free_port()),
            "--ros2",
            "--ros2-domain",
            "7",
            "--ros2-connect",
            &endpoint(router),
        ],
    );
    assert_completed(&out);
    let mut stdin = checker.stdin.take().unwrap();
    writeln!(stdin, "{}", dir.display()).unwrap();
    drop(stdin);
    let verdict = rx.recv_timeout(Duration::from_secs(60));
    let status = checker.wait().unwrap();
    let r: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&report).unwrap_or_else(|e| panic!("{}: {e}", report.display())),
    )
    .unwrap();
    assert!(
        status.success() && verdict.as_deref() == Ok("PASS"),
        "the checker failed: {:#}",
        r["failures"]
    );
    // What it checked, so a checker that saw nothing cannot pass: 3 s at 50 Hz.
    let ros_v = v.replace('-', "_");
    for t in ["odom", "pose", "reference", "wrench"] {
        let topic = format!("/auv/{ros_v}/{t}");
        let n = r["samples"][&topic]["n"].as_u64().unwrap_or(0);
        assert!(n >= 100, "{topic}: {n} samples");
        let c = &r["comparisons"][&topic];
        assert!(c["compared"].as_u64().unwrap() >= 100, "{topic}: {c}");
        assert!(c["max_error"].as_f64().unwrap() <= 1e-9, "{topic}: {c}");
    }
    assert!(r["samples"]["/diagnostics"]["n"].as_u64().unwrap() >= 2);
    // The plant's tick rate as /diagnostics gave it while running: about 1 kHz.
    let rate = r["plant_tick_rate_hz_max"].as_f64().unwrap_or(0.0);
    assert!((500.0..1500.0).contains(&rate), "plant tick rate {rate} Hz");
    assert_eq!(r["node_tokens"].as_array().unwrap().len(), 1);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&report);
}

#[test]
fn without_a_router_the_run_and_the_bridge_go_on() {
    let _g = serial();
    let v = vehicle("ros2-none");
    let dir = tmp("ros2-none");
    let out = output_in(
        &dir,
        &[
            "run",
            "--vehicle",
            &v,
            "--duration",
            "1.5",
            "--zenoh-listen",
            &endpoint(free_port()),
            "--ros2",
            "--ros2-connect",
            &endpoint(free_port()),
        ],
    );
    assert_completed(&out);
    let err = stderr_of(&out);
    assert!(err.contains("no ROS 2 router"), "{err}");
    assert_eq!(summary(&dir)["ticks"].as_u64(), Some(1500));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_ros2_options_are_refused_before_anything_starts() {
    let dir = tmp("ros2-bad");
    for (args, want) in [
        (vec!["--ros2", "--ros2-domain", "233"], "--ros2-domain 233"),
        (vec!["--ros2", "--ros2-connect", "nowhere"], "\"nowhere\""),
    ] {
        let mut a = vec!["run", "--duration", "1"];
        a.extend(args.iter().copied());
        let out = output_in(&dir, &a);
        assert!(!out.status.success(), "{a:?} ran");
        let err = stderr_of(&out);
        assert!(err.contains(want), "{a:?}: {err}");
        assert!(!dir.join("summary.json").exists());
    }
    // The scenario's [bridge.ros2] is checked with the rest of the file: key and line.
    let f = dir.with_extension("toml");
    let paper = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/scenarios/paper.toml"),
    )
    .unwrap();
    std::fs::write(
        &f,
        format!("{paper}\n[bridge.ros2]\nenabled = true\ndomain_id = 300\n"),
    )
    .unwrap();
    let out = output_in(&dir, &["run", "--scenario", f.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = stderr_of(&out);
    assert!(
        err.contains("bridge.ros2.domain_id") && err.contains("300"),
        "{err}"
    );
    let _ = std::fs::remove_file(&f);
}

/// The bridge's listener and the ROS 2 router's endpoint the same (as their defaults are,
/// both port 7447): the gateway does not take the bridge for a router; it says so once and
/// retries, and the run goes on.
#[test]
fn the_gateway_does_not_take_its_own_bridge_for_a_router() {
    let _g = serial();
    let v = vehicle("ros2-self");
    let dir = tmp("ros2-self");
    let ep = endpoint(free_port());
    let out = output_in(
        &dir,
        &[
            "run",
            "--vehicle",
            &v,
            "--duration",
            "3",
            "--zenoh-listen",
            &ep,
            "--ros2",
            "--ros2-connect",
            &ep,
        ],
    );
    assert_completed(&out);
    let err = stderr_of(&out);
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("no ROS 2 router"))
        .collect();
    assert_eq!(warnings.len(), 1, "one warning: {err}");
    assert!(
        warnings[0].contains("this bridge's own Zenoh listener") && warnings[0].contains(&ep),
        "{err}"
    );
    assert_eq!(summary(&dir)["ticks"].as_u64(), Some(3000));
    let _ = std::fs::remove_dir_all(&dir);
}
