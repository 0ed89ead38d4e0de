//! The preflight against `auv sitl` through real processes: `auv preflight`'s table and
//! exit status on the sitl's defaults (ArduSub's) and on `deploy/ardusub/auv.parm`; each
//! failing check on its own keeps `auv run --arm` from arming, judged by the sitl's own
//! record (`--events`: never armed), not by what we say; a vehicle that answers no
//! parameters, and bad links, are refused with one line.

mod common;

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

/// The parameters of `deploy/ardusub/auv.parm` as `--param NAME=VALUE` arguments.
fn recommended() -> Vec<String> {
    shipped_parameters()
        .iter()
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
    assert_ardusub_defaults_named(&report);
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
        let out = auv()
            .args(strs(&vehicle_run(&v, &sitl.link(), "2", &dir, &["--arm"])))
            .output()
            .unwrap();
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
    // A free port may be taken by a test beside this one before we bind it: another.
    let (port, (mut rx, mut tx)) = (0..20)
        .find_map(|_| {
            let port = free_udp_port();
            let url = LinkUrl::parse(&format!("udpin:127.0.0.1:{port}")).unwrap();
            link::open(&url, 1, 1).ok().map(|l| (port, l))
        })
        .expect("no free UDP port");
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

/// The scheduling policy of `pid` (`/proc/<pid>/stat` field 41: 0 normal, 1 SCHED_FIFO).
fn policy_of(pid: i32) -> Option<u32> {
    let line = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest: Vec<&str> = line[line.rfind(')')? + 1..].split_whitespace().collect();
    rest.get(38)?.parse().ok()
}

/// `--rt strict`, the default of an armed realtime vehicle run: without CAP_SYS_NICE
/// (`setpriv` takes it away, as a container or a user without it has none) every 1 kHz
/// service refuses to start and says what it lacked, the run exits 5, and the sitl never
/// armed; granted (root here), the vehicle is armed and flown, and each service runs
/// SCHED_FIFO (the kernel's own word, `/proc/<pid>/stat`).
#[test]
fn rt_strict_refuses_to_arm_without_real_time_and_arms_when_granted() {
    let setpriv = std::path::Path::new("/usr/bin/setpriv");
    if !setpriv.exists() {
        eprintln!("SKIPPED: no /usr/bin/setpriv");
        return;
    }
    let v = vehicle("pfrt");
    let sitl = Sitl::start("pf-rt", &[]);
    let link = sitl.link();
    let dir = tmp("pfrt-refused");
    let mut args = vec![
        "run",
        "--no-bridge",
        "--duration",
        "3",
        "--vehicle",
        &v,
        "--scenario",
        "heavy",
        "--vehicle-link",
        &link,
        "--arm",
        "--out",
    ];
    let d = dir.display().to_string();
    args.push(&d);
    let out = std::process::Command::new(setpriv)
        .args(["--bounding-set=-sys_nice", "--inh-caps=-sys_nice"])
        .arg(env!("CARGO_BIN_EXE_auv"))
        .args(&args)
        .env("AUV_LOG", "warn")
        .env_remove("AUV_RT")
        .output()
        .unwrap();
    let refused_end = mono_ns();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(5), "{err}");
    for service in ["controller", "disturbance", "recorder"] {
        assert!(
            err.contains(&format!(
                "the {service} service was not granted its real time"
            )) && err.contains("SCHED_FIFO"),
            "{service}: {err}"
        );
    }
    assert!(err.contains("nothing was armed"), "{err}");
    // --rt warn flies on the same host, on what the scenario asks (here no SCHED_FIFO).
    let warned = std::process::Command::new(setpriv)
        .args(["--bounding-set=-sys_nice", "--inh-caps=-sys_nice"])
        .arg(env!("CARGO_BIN_EXE_auv"))
        .args(&args)
        .args(["--overwrite", "--rt", "warn"])
        .env("AUV_LOG", "warn")
        .output()
        .unwrap();
    let granted = fifo_granted().then(|| {
        let dir = tmp("pfrt-granted");
        let mut a = args.clone();
        a.pop();
        let d = dir.display().to_string();
        a.push(&d);
        let mut child = auv()
            .args(&a)
            .env_remove("AUV_RT")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let pid = wait_for_pid(&v, "controller", Duration::from_secs(20));
        // Its node is made before its real-time setup: look until it says FIFO.
        let t0 = Instant::now();
        let mut policy = policy_of(pid);
        while policy == Some(0) && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(20));
            policy = policy_of(pid);
        }
        let mut e = String::new();
        use std::io::Read;
        child.stderr.take().unwrap().read_to_string(&mut e).unwrap();
        let status = child.wait().unwrap();
        (status.code(), policy, e)
    });
    let (ev, _) = sitl.stop();
    assert!(
        ev.iter().filter(|e| e.t_ns < refused_end).all(|e| !e.armed),
        "armed in the refused run"
    );
    let err = stderr_of(&warned);
    assert!(
        matches!(warned.status.code(), Some(0) | Some(4)),
        "--rt warn: {err}"
    );
    assert!(!err.contains("not granted its real time"), "{err}");
    match granted {
        Some((code, policy, err)) => {
            assert_eq!(code, Some(0), "{err}");
            assert_eq!(policy, Some(1), "the controller did not run SCHED_FIFO");
            assert!(ev.iter().any(|e| e.armed));
        }
        None => eprintln!("SKIPPED the granted half: this host grants no SCHED_FIFO"),
    }
    assert_no_leftovers(&v);
}

/// Services started one by one (systemd): a vehicle service that arms is strict by
/// default, and beside a controller started with `--rt warn` on a scenario that asks no
/// SCHED_FIFO it arms nothing, says which service lacks it, and exits 6; the sitl never
/// armed.
#[test]
fn a_strict_vehicle_service_arms_nothing_beside_a_service_without_real_time() {
    if !fifo_granted() {
        eprintln!("SKIPPED: this host grants no SCHED_FIFO (the vehicle service's own)");
        return;
    }
    let v = vehicle("pfpeer");
    let sitl = Sitl::start("pf-peer", &[]);
    let dir = tmp("pfpeer");
    let common = |name: &str| {
        let mut c = auv();
        c.args([
            "service",
            name,
            "--scenario",
            "heavy",
            "--vehicle",
            &v,
            "--wait-start",
            "0",
        ])
        .env_remove("AUV_RT")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
        c
    };
    let mut peers: Vec<std::process::Child> = ["controller", "disturbance", "recorder"]
        .iter()
        .map(|n| {
            let mut c = common(n);
            c.args(["--rt", "warn"]);
            if *n == "recorder" {
                c.arg("--out").arg(&dir);
            }
            c.spawn().unwrap()
        })
        .collect();
    let out = common("vehicle")
        .args(["--vehicle-link", &sitl.link(), "--arm"])
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    for p in peers.iter_mut() {
        signal(p.id() as i32, libc::SIGTERM);
        let _ = p.wait();
    }
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(6), "{err}");
    assert!(
        err.contains("does not run SCHED_FIFO with its memory locked"),
        "{err}"
    );
    assert!(
        ev.iter().all(|e| !e.armed),
        "armed beside a service without real time"
    );
    assert_no_leftovers(&v);
}
