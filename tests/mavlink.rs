//! Third-party MAVLink against ours: pymavlink (`tests/mavlink/check.py`, in a venv that
//! `tests/mavlink/venv.sh` makes from PyPI) as a ground station talking to `auv sitl`, and
//! as a fake ArduSub talking to the vehicle service.
//!
//! Where Python or PyPI is missing, the tests say so and pass, unless
//! `AUV_REQUIRE_PYMAVLINK=1` (set by `.ci/run`): then they fail.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::*;

fn python() -> Option<PathBuf> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mavlink/venv.sh");
    match Command::new("bash").arg(&script).output() {
        Ok(o) if o.status.success() => {
            let p = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
            p.is_file().then_some(p)
        }
        Ok(o) => {
            eprintln!(
                "tests/mavlink/venv.sh failed: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            None
        }
        Err(e) => {
            eprintln!("cannot run tests/mavlink/venv.sh: {e}");
            None
        }
    }
}

fn pymavlink() -> Option<PathBuf> {
    let p = python();
    if p.is_none() {
        assert!(
            !std::env::var("AUV_REQUIRE_PYMAVLINK").is_ok_and(|v| v == "1"),
            "AUV_REQUIRE_PYMAVLINK=1 and no pymavlink venv"
        );
        eprintln!("SKIPPED: no Python venv with pymavlink (python3 and PyPI needed)");
    }
    p
}

fn check(py: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(py);
    c.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mavlink/check.py"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

fn report(out: std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "check.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    json(text.lines().last().unwrap_or(""))
}

#[test]
fn pymavlink_finds_an_ardusub_in_the_sitl_and_cannot_move_it_with_garbage() {
    let Some(py) = pymavlink() else { return };
    let _g = serial();
    let port = free_udp_port();
    let log = tmp("pymav-sitl.log");
    let mut sitl = auv()
        .args([
            "sitl",
            "--scenario",
            "heavy",
            "--link",
            &format!("udpin:127.0.0.1:{port}"),
        ])
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let out = check(&py, &["sitl", &port.to_string()]).output().unwrap();
    signal(sitl.id() as i32, libc::SIGINT);
    let _ = sitl.wait();
    let r = report(out);
    let sitl_log = std::fs::read_to_string(&log).unwrap();
    eprintln!("{r:#}\n{sitl_log}");
    // What ArduSub says: a submarine, ArduPilot, MANUAL, 81 disarmed and 209 armed.
    assert_eq!(r["heartbeat"]["type"], 12);
    assert_eq!(r["heartbeat"]["autopilot"], 3);
    assert_eq!(r["heartbeat"]["base_mode"], 81);
    assert_eq!(r["heartbeat"]["custom_mode"], 19);
    assert_eq!(r["armed_heartbeat"]["base_mode"], 209);
    // MAV_RESULT: 0 accepted, 2 denied. 400 Hz is denied, as ArduSub denies it (under
    // 80 % of its loop period); 250 Hz is granted.
    assert_eq!(r["too_fast_interval_ack"], 2);
    assert_eq!(r["interval_ack"], 0);
    assert_eq!(r["unknown_interval_ack"], 2);
    let hz = r["attitude_per_s"].as_u64().unwrap();
    assert!((190..=300).contains(&hz), "ATTITUDE at {hz} Hz, 250 asked");
    assert_eq!(r["arm_ack"], 0);
    // Forward 0.5 (1700 us on channel 5, or MANUAL_CONTROL x = 1000 at the joystick gain
    // 0.5): ArduSub's Heavy mixer puts motors 1-4 at -+0.5.
    let forward = serde_json::json!([1300, 1300, 1700, 1700, 1500, 1500, 1500, 1500]);
    assert_eq!(r["override_forward_pwm"], forward);
    assert_eq!(r["manual_control_pwm"], forward);
    // Another system's full reverse, full reverse with a broken checksum, garbage and a
    // flood: not one motor moved.
    assert_eq!(r["under_attack_pwm"], forward);
    assert_eq!(r["after_flood_pwm"], forward);
    assert!(
        r["after_flood_heartbeat"].is_object(),
        "the sitl stopped answering"
    );
    assert_eq!(r["alt_hold_heartbeat"]["custom_mode"], 2);
    assert_eq!(r["manual_ack"], 0);
    assert_eq!(r["disarm_ack"], 0);
    assert_eq!(
        r["disarmed_pwm"],
        serde_json::json!([1500, 1500, 1500, 1500, 1500, 1500, 1500, 1500])
    );
    assert_eq!(r["timesync"]["tc1_nonzero"], true);
    assert_eq!(r["timesync"]["ts1"], 12345);
    // ... and each counted.
    let last = sitl_log.lines().last().unwrap();
    let sent = r["bad_crc_sent"].as_u64().unwrap();
    assert!(count_after(last, "bad CRC") >= sent, "{last}");
    assert!(count_after(last, "not for us") >= sent / 2, "{last}");
    assert!(
        count_after(last, "ignored") > 0 && last.contains("garbage bytes"),
        "{last}"
    );
}

fn vehicle_against_fake(
    py: &Path,
    kind: &str,
    name: &str,
) -> (serde_json::Value, std::process::Output) {
    let port = free_udp_port();
    let fake = check(py, &["vehicle", &port.to_string(), kind])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let v = vehicle(name);
    let dir = tmp(name);
    let mut args = run_args(&v, "realtime", "4", &[]);
    args.extend(["--scenario", "heavy", "--arm", "--vehicle-link"].map(String::from));
    args.push(format!("udpout:127.0.0.1:{port}"));
    args.extend(["--out".to_string(), dir.display().to_string()]);
    let run = auv().args(strs(&args)).output().unwrap();
    let r = report(fake.wait_with_output().unwrap());
    assert_no_leftovers(&v);
    (r, run)
}

#[test]
fn a_pymavlink_ardusub_sees_the_vehicle_service_arm_command_and_yield_to_a_mode_it_did_not_set() {
    let Some(py) = pymavlink() else { return };
    let _g = serial();
    let (r, run) = vehicle_against_fake(&py, "submarine-then-alt-hold", "pymav-yield");
    let err = stderr_of(&run);
    eprintln!("{r:#}\n{err}");
    // Our heartbeat: an onboard controller (18) as the ground station's system, 255.
    assert!(r["heartbeats"]
        .as_array()
        .unwrap()
        .iter()
        .any(|h| h["type"] == 18 && h["sysid"] == 255));
    let cmds = r["commands"].as_array().unwrap();
    assert!(cmds.contains(&serde_json::json!(400)), "no arm: {cmds:?}");
    assert!(
        cmds.contains(&serde_json::json!(511)),
        "no message intervals: {cmds:?}"
    );
    // The preflight read its parameters (the whole list, once) before anything was armed.
    assert_eq!(r["param_lists"], 1, "{r}");
    assert!(r["overrides_before"].as_u64().unwrap() > 400);
    assert_eq!(r["switched"], true);
    // In ALT_HOLD (a pilot's choice): not one more override, and the run says so.
    assert_eq!(r["overrides_after"], 0);
    assert!(err.contains("a mode this service did not set"), "{err}");
    assert!(err.contains("vehicle not flown by our commands"), "{err}");
    // The commands stopped flying the vehicle for most of the run: not a success.
    assert_eq!(run.status.code(), Some(4), "{err}");
    // Not disarmed by us: the pilot has it.
    assert_eq!(r["armed_at_end"], true);
}

#[test]
fn a_heartbeat_from_something_else_than_a_submarine_is_refused_and_nothing_armed() {
    let Some(py) = pymavlink() else { return };
    let _g = serial();
    let (r, run) = vehicle_against_fake(&py, "quadrotor", "pymav-quad");
    let err = stderr_of(&run);
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(
        err.contains("not an ArduSub submarine") && err.contains("MAV_TYPE 2"),
        "{err}"
    );
    let cmds = r["commands"].as_array().unwrap();
    assert!(
        !cmds.contains(&serde_json::json!(400)),
        "arming sent to a quadrotor: {cmds:?}"
    );
    assert_eq!(r["armed_at_end"], false);
}

/// MAVLink 2 signing against a third party's: pymavlink with the key verifies every
/// heartbeat `auv sitl --signing-key` signs (none bad), and its signed request is answered,
/// its unsigned one not.
#[test]
fn pymavlink_verifies_our_signatures_and_we_verify_its() {
    let Some(py) = pymavlink() else { return };
    let key: Vec<u8> = (0u8..32).map(|i| i.wrapping_mul(37) ^ 0x5a).collect();
    let key_path = key_file("pymav-signing", &key);
    let port = free_udp_port();
    let log = tmp("pymav-signed-sitl.log");
    let mut sitl = auv()
        .args(["sitl", "--scenario", "heavy", "--signing-key"])
        .arg(&key_path)
        .args(["--link", &format!("udpin:127.0.0.1:{port}")])
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let hex: String = key.iter().map(|b| format!("{b:02x}")).collect();
    let out = check(&py, &["signed", &port.to_string(), &hex])
        .output()
        .unwrap();
    signal(sitl.id() as i32, libc::SIGINT);
    let _ = sitl.wait();
    let r = report(out);
    let sitl_log = std::fs::read_to_string(&log).unwrap();
    eprintln!("{r:#}\n{sitl_log}");
    assert_eq!(r["heartbeat"]["type"], 12);
    assert!(r["good_signatures"].as_u64() > Some(0), "{r}");
    assert_eq!(r["bad_signatures"], 0);
    assert_eq!(r["version_signed"], 0x0407_0000);
    assert!(
        r["version_unsigned"].is_null(),
        "an unsigned request was answered"
    );
    assert!(
        count_after(sitl_log.lines().last().unwrap(), "unsigned") >= 1,
        "{sitl_log}"
    );
}
