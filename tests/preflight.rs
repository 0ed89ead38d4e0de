//! The preflight against `auv sitl` through real processes: `auv preflight`'s table and
//! exit status on the sitl's defaults (ArduSub's) and on `deploy/ardusub/auv.parm`; each
//! failing check on its own keeps `auv run --arm` from arming, judged by the sitl's own
//! record (`--events`: never armed), not by what we say; a vehicle that answers no
//! parameters, and bad links, are refused with one line.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use auv_vehicle::link::{self, LinkUrl};
use auv_vehicle::mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
};
use common::sitl::Sitl;
use common::*;

/// `auv preflight --json` against `sitl`: exit status and the report.
fn preflight(sitl: &Sitl) -> (Option<i32>, serde_json::Value, String) {
    let out = auv()
        .args(["preflight", "--vehicle-link", &sitl.link(), "--json"])
        .output()
        .unwrap();
    let report = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (out.status.code(), report, stderr_of(&out))
}

fn verdict<'a>(report: &'a serde_json::Value, name: &str) -> &'a str {
    report["checks"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["name"] == name))
        .and_then(|c| c["verdict"].as_str())
        .unwrap_or_else(|| panic!("no check {name}: {report}"))
}

/// The parameters of `deploy/ardusub/auv.parm` as `--param NAME=VALUE` arguments.
fn recommended() -> Vec<String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/ardusub/auv.parm");
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .flat_map(|l| {
            let (n, v) = l.split_once(' ').unwrap();
            ["--param".to_string(), format!("{n}={}", v.trim())]
        })
        .collect()
}

#[test]
fn on_ardusubs_defaults_the_override_time_and_stream_rates_are_named_and_the_shipped_file_passes() {
    let sitl = Sitl::start("pf-defaults", &[]);
    let (code, report, err) = preflight(&sitl);
    sitl.stop();
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(report["outcome"], "warnings", "{report}");
    for name in [
        "RC_OVERRIDE_TIME",
        "FS_PILOT_TIMEOUT",
        "MAV1_EXTRA1",
        "MAV1_POSITION",
    ] {
        assert_eq!(verdict(&report, name), "warn", "{name}");
    }
    for c in report["checks"].as_array().unwrap() {
        if c["verdict"] != "pass" {
            assert!(c["fix"].as_str().unwrap().contains("param set"), "{c}");
        }
    }
    assert_eq!(report["answers"]["params_missing"], 0, "{report}");
    assert!(err.contains("preflight passed with warnings"), "{err}");

    let file = recommended();
    let sitl = Sitl::start("pf-good", &strs(&file));
    let (code, report, err) = preflight(&sitl);
    sitl.stop();
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(report["outcome"], "passed", "{report}");
}

/// One sitl per failing value: `auv run --arm` exits 5, says which check, writes
/// `preflight.json` with it failing, and the sitl never armed.
#[test]
fn each_failing_check_on_its_own_keeps_the_run_from_arming() {
    let v = vehicle("pffail");
    for (sitl_args, check) in [
        (vec!["--param", "MAV_GCS_SYSID=254"], "MAV_GCS_SYSID"),
        (vec!["--frame-config", "3"], "FRAME_CONFIG"),
        (vec!["--param", "RC_OVERRIDE_TIME=0"], "RC_OVERRIDE_TIME"),
        (vec!["--param", "RC_OVERRIDE_TIME=-1"], "RC_OVERRIDE_TIME"),
        (
            vec!["--param", "FS_PILOT_INPUT=0", "--param", "FS_GCS_ENABLE=0"],
            "FS_PILOT_INPUT",
        ),
        // Another firmware without it: unknown, and for this one that flies nothing.
        (vec!["--no-param", "RC_OVERRIDE_TIME"], "RC_OVERRIDE_TIME"),
    ] {
        let sitl = Sitl::start(&format!("pf-{check}"), &sitl_args);
        let dir = tmp(&format!("pffail-{check}-{}", sitl.port));
        let link = sitl.link();
        let out = output_in(
            &dir,
            &[
                "run",
                "--no-bridge",
                "--duration",
                "2",
                "--vehicle",
                &v,
                "--scenario",
                "heavy",
                "--vehicle-link",
                &link,
                "--arm",
            ],
        );
        let (ev, _) = sitl.stop();
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(5), "{sitl_args:?}: {err}");
        assert!(err.contains("preflight FAILED"), "{sitl_args:?}: {err}");
        assert!(ev.iter().all(|e| !e.armed), "{sitl_args:?}: armed");
        let report = json(&std::fs::read_to_string(dir.join("preflight.json")).unwrap());
        let blocking: Vec<&str> = report["checks"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| {
                c["verdict"] == "fail" || (c["verdict"] == "unknown" && c["critical"] == true)
            })
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        assert_eq!(blocking, [check], "{sitl_args:?}");
        assert!(!dir.join("trajectory.csv").exists());
    }
    assert_no_leftovers(&v);
}

/// A vehicle that heartbeats as an ArduSub submarine and answers nothing else: one line
/// within the 5 s of waiting for parameters, exit 1, and no ARM ever sent to it.
#[test]
fn a_vehicle_that_answers_no_parameters_is_refused_and_never_armed() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let port = free_udp_port();
    let (mut rx, mut tx) = link::open(
        &LinkUrl::parse(&format!("udpin:127.0.0.1:{port}")).unwrap(),
        1,
        1,
    )
    .unwrap();
    let done = Arc::new(AtomicBool::new(false));
    let d = done.clone();
    // The fake vehicle: heartbeats twice a second, ARMs counted, nothing answered.
    let fake = std::thread::spawn(move || {
        let (mut arms, mut beat) = (0, Instant::now() - Duration::from_secs(1));
        while !d.load(Ordering::Acquire) {
            if beat.elapsed() >= Duration::from_millis(500) {
                beat = Instant::now();
                let _ = tx.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                    custom_mode: 19,
                    mavtype: MavType::MAV_TYPE_SUBMARINE,
                    autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                    base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    system_status: MavState::MAV_STATE_STANDBY,
                    mavlink_version: 3,
                }));
            }
            let _ = rx.poll(|f| {
                if let MavMessage::COMMAND_LONG(c) = &f.message {
                    arms += u32::from(c.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
                }
                true
            });
        }
        arms
    });
    let t0 = Instant::now();
    let out = auv()
        .args([
            "preflight",
            "--vehicle-link",
            &format!("udpout:127.0.0.1:{port}"),
        ])
        .output()
        .unwrap();
    let took = t0.elapsed();
    done.store(true, Ordering::Release);
    let arms = fake.join().unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("answered no parameter within 5 s"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(took < Duration::from_secs(10), "{took:?}");
    assert_eq!(arms, 0);
}

#[test]
fn bad_links_and_nobody_there_are_one_line_and_exit_1() {
    for (link, says) in [
        ("udpot:1.2.3.4:5", "unknown scheme"),
        ("serial:/dev/ttyACM0:12345", "not a serial speed"),
    ] {
        let out = auv()
            .args(["preflight", "--vehicle-link", link])
            .output()
            .unwrap();
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(1), "{link}: {err}");
        assert!(err.contains(says), "{link}: {err}");
    }
    let port = free_udp_port();
    let out = auv()
        .args([
            "preflight",
            "--vehicle-link",
            &format!("udpout:127.0.0.1:{port}"),
        ])
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no heartbeat from an ArduSub vehicle"),
        "{err}"
    );
    // A scenario that is not a Heavy's is a failing row, never a pass.
    let sitl = Sitl::start("pf-paper", &[]);
    let out = auv()
        .args([
            "preflight",
            "--vehicle-link",
            &sitl.link(),
            "--scenario",
            "paper",
        ])
        .output()
        .unwrap();
    sitl.stop();
    assert_eq!(out.status.code(), Some(5), "{}", stderr_of(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("scenario"));
}
