//! The vehicle service against `auv sitl` through real processes and UDP: the stack flies
//! the simulated ArduSub vehicle, its watchdog and ArduSub's failsafe act on the motor
//! pulses the sitl records (`--events`, CLOCK_MONOTONIC ns), and bad links are refused.

mod common;

use std::process::{Child, Stdio};
use std::time::Duration;

use common::sitl::{Event, Sitl};
use common::*;

/// `auv args` (stdout and stderr piped), and the pid of its `name` service once the
/// sitl has been flown (armed, a pulse off neutral) for `secs` seconds: the vehicle
/// service's checks before it arms take their time.
fn spawn_then(args: &[String], sitl: &Sitl, v: &str, name: &str, secs: u64) -> (Child, i32) {
    let run = auv()
        .args(strs(args))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = wait_for_pid(v, name, Duration::from_secs(20));
    let until = std::time::Instant::now() + Duration::from_secs(30);
    while !sitl.flown() {
        assert!(
            std::time::Instant::now() < until,
            "the sitl was never flown"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_secs(secs));
    (run, pid)
}

/// A test that fails before `stop` leaves no simulated vehicle running.
impl Drop for Sitl {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The first event at or after `t_ns` that `pred` holds for.
fn first_after(ev: &[Event], t_ns: u64, pred: impl Fn(&Event) -> bool) -> Option<Event> {
    ev.iter().copied().find(|e| e.t_ns >= t_ns && pred(e))
}

#[test]
fn over_mavlink_the_stack_flies_the_heavy_in_a_current_as_the_simulator_does() {
    let _g = serial();
    let sitl = Sitl::start("track", &[]);
    let v = vehicle("vtrack");
    let dir = tmp("vtrack");
    let out = auv()
        .args(strs(&vehicle_run(&v, &sitl.link(), "8", &dir, &["--arm"])))
        .output()
        .unwrap();
    let (ev, log) = sitl.stop();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let s = summary(&dir);
    assert_eq!(s["complete"], true);
    // The sitl was armed by the service, flown, and left neutral and disarmed.
    assert!(ev.iter().any(|e| e.armed && !e.neutral), "never flown");
    let last = ev.last().unwrap();
    assert!(last.neutral && !last.armed, "{last:?}");
    assert!(log.contains("bad CRC 0"), "{log}");
    // The vehicle service's tick allocates nothing beyond iceoryx2's one Rc per loaned
    // sample (one state per tick, one vehicle status per 100) and its heartbeats.
    let plant = &s["services"]["plant"];
    let ticks = plant["ticks"].as_f64().unwrap();
    let allocs = plant["tick_allocations"].as_f64().unwrap();
    assert!(
        allocs <= ticks * 1.02 + 10.0,
        "{allocs} allocations in {ticks} ticks"
    );
    // The link's own report.
    let link = json(&std::fs::read_to_string(dir.join("vehicle-link.json")).unwrap());
    assert_eq!(link["bad_crc"], 0);
    assert!(link["command_age"]["n"].as_u64().unwrap() > 1000, "{link}");
    assert!(
        link["state_age"]["p99_us"].as_f64().unwrap() > 0.0,
        "{link}"
    );
    // Nobody else flew it: ArduSub's motor outputs read back were ours throughout (the
    // other side of the second ground station's test).
    assert!(
        link["readback"]["compared"].as_u64().unwrap() > 300,
        "{link}"
    );
    assert_eq!(link["readback"]["events"], 0, "{link}");
    assert!(s["inputs"].get("vehicle_overridden").is_none(), "{s}");
    // Against the simulator's own run of the scenario with the same controller.
    let sim = tmp("vtrack-sim");
    let o = auv()
        .args([
            "sim",
            "--scenario",
            "heavy-current",
            "--controller",
            "pid-ftsmc-robust",
        ])
        .args(["--duration", "8", "--record", "csv", "--out"])
        .arg(&sim)
        .output()
        .unwrap();
    assert_ok(&o);
    let (got, want) = (rms(&dir, 3.0, 8.0), rms(&sim, 3.0, 8.0));
    eprintln!("RMS over [3, 8] s: over MAVLink {got:?}, in process {want:?}");
    assert!(
        got.0 < 2.0 * want.0 + 0.02 && got.1 < 2.0 * want.1 + 0.005,
        "over MAVLink {got:?}, in process {want:?}"
    );
    assert_no_leftovers(&v);
}

/// A controller stopped (SIGSTOP) during an armed run: the vehicle service's watchdog sends
/// neutral within 60 ms and disarms within 300 ms; when the controller goes on (SIGCONT),
/// the service arms again (`--arm`) and flies on.
#[test]
fn a_stopped_controller_gets_neutral_then_a_disarm_then_the_vehicle_back() {
    let _g = serial();
    let sitl = Sitl::start("ctlstop", &[]);
    let v = vehicle("vctlstop");
    let dir = tmp("vctlstop");
    let (run, pid) = spawn_then(
        &vehicle_run(
            &v,
            &sitl.link(),
            "7",
            &dir,
            &["--arm", "--max-no-command", "0.5"],
        ),
        &sitl,
        &v,
        "controller",
        3,
    );
    let stopped = mono_ns();
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(800));
    signal(pid, libc::SIGCONT);
    let out = run.wait_with_output().unwrap();
    let (ev, _) = sitl.stop();
    assert_eq!(out.status.code(), Some(0), "{}", stderr_of(&out));
    let neutral = first_after(&ev, stopped, |e| e.neutral).expect("never neutral");
    let disarmed = first_after(&ev, stopped, |e| !e.armed).expect("never disarmed");
    let ms = |e: &Event| (e.t_ns - stopped) as f64 / 1e6;
    eprintln!(
        "neutral after {} ms, disarmed after {} ms",
        ms(&neutral),
        ms(&disarmed)
    );
    // The targets (60 ms, 300 ms) are measured, and written in the README with this test's
    // command; asserted here are the rules (hold, then neutral from 50 ms, disarm from
    // 250 ms), with room for a loaded CI machine.
    assert!(
        (45.0..=200.0).contains(&ms(&neutral)),
        "neutral after {} ms",
        ms(&neutral)
    );
    assert!(
        (245.0..=600.0).contains(&ms(&disarmed)),
        "disarmed after {} ms",
        ms(&disarmed)
    );
    assert!(
        !disarmed.failsafe,
        "the service disarmed it, not ArduSub's failsafe"
    );
    let back = first_after(&ev, disarmed.t_ns, |e| e.armed && !e.neutral)
        .expect("not flown again after the controller came back");
    assert!(
        back.t_ns - stopped < 3_000_000_000,
        "flown again {} ms after the stop",
        (back.t_ns - stopped) / 1_000_000
    );
    assert_no_leftovers(&v);
}

/// The vehicle service SIGKILLed and not restarted: nothing of ours is left to send
/// neutral, and ArduSub's pilot-input failsafe (`FS_PILOT_TIMEOUT`, 0.3 s here) stops and
/// disarms the motors.
#[test]
fn a_killed_vehicle_service_is_caught_by_the_pilot_input_failsafe() {
    let _g = serial();
    let sitl = Sitl::start("vkill", &["--pilot-timeout", "0.3"]);
    let v = vehicle("vkill");
    let dir = tmp("vkill");
    let (run, pid) = spawn_then(
        &vehicle_run(
            &v,
            &sitl.link(),
            "6",
            &dir,
            &["--arm", "--restart", "never"],
        ),
        &sitl,
        &v,
        "vehicle",
        3,
    );
    let killed = mono_ns();
    signal(pid, libc::SIGKILL);
    let out = run.wait_with_output().unwrap();
    std::thread::sleep(Duration::from_millis(600));
    let (ev, _) = sitl.stop();
    assert_eq!(out.status.code(), Some(3), "{}", stderr_of(&out));
    let caught = first_after(&ev, killed, |e| e.neutral && !e.armed).expect("never neutral");
    let ms = (caught.t_ns - killed) as f64 / 1e6;
    eprintln!("ArduSub's failsafe after {ms} ms");
    assert!(caught.failsafe, "{caught:?}");
    assert!((250.0..=800.0).contains(&ms), "the failsafe after {ms} ms");
    assert_no_leftovers(&v);
}

/// A vehicle a pilot armed (`auv sitl --armed`), flown without `--arm`: the vehicle
/// service killed, ArduSub's failsafe disarms, and the restarted service does not arm
/// it again (nobody asked it to).
#[test]
fn a_restarted_vehicle_service_never_arms_what_it_was_not_asked_to() {
    let _g = serial();
    let sitl = Sitl::start("vrejoin", &["--pilot-timeout", "0.1", "--armed"]);
    let v = vehicle("vrejoin");
    let dir = tmp("vrejoin");
    // A restart slower than ArduSub's failsafe (a real companion computer's is).
    let scenario = tmp("vrejoin.toml");
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/scenarios/heavy-current.toml"
    ))
    .unwrap();
    std::fs::write(
        &scenario,
        format!("{base}\n[supervision.plant]\nrestart = \"on-failure\"\nbackoff_ms = 500\n"),
    )
    .unwrap();
    let mut args = vehicle_run(&v, &sitl.link(), "6", &dir, &["--max-no-command", "1"]);
    let at = args.iter().position(|a| a == "heavy-current").unwrap();
    args[at] = scenario.display().to_string();
    let (run, pid) = spawn_then(&args, &sitl, &v, "vehicle", 2);
    let killed = mono_ns();
    signal(pid, libc::SIGKILL);
    let restarted = wait_for_pid_other_than(&v, "vehicle", pid, Duration::from_secs(10));
    let out = run.wait_with_output().unwrap();
    let (ev, _) = sitl.stop();
    let all = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        stderr_of(&out)
    );
    assert!(restarted > 0);
    assert!(all.contains("restarts: plant 1"), "{all}");
    // Flown before the kill (a pilot armed it), disarmed by the failsafe after it, and
    // never armed again.
    assert!(ev.iter().any(|e| e.t_ns < killed && e.armed && !e.neutral));
    let caught = first_after(&ev, killed, |e| !e.armed).expect("never disarmed");
    assert!(caught.failsafe);
    assert!(
        ev.iter().all(|e| e.t_ns < caught.t_ns || !e.armed),
        "armed again after the restart"
    );
    // The recording says our commands were not flying it (VEHICLE_NOT_COMMANDED, 1 << 8)
    // from the failsafe on.
    let after = csv_lines(&dir.join("status.csv"))
        .iter()
        .filter_map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let t: f64 = c[1].parse().ok()?;
            let status: u32 = c[2].parse().ok()?;
            (t > 4.5).then_some(status)
        })
        .collect::<Vec<_>>();
    assert!(
        !after.is_empty() && after.iter().all(|s| s & (1 << 8) != 0),
        "{after:?}\n{all}"
    );
    assert_no_leftovers(&v);
}

fn wait_for_pid_other_than(v: &str, name: &str, old: i32, timeout: Duration) -> i32 {
    let t0 = std::time::Instant::now();
    while t0.elapsed() < timeout {
        if let Some(p) = service_pid(v, name) {
            if p != old {
                return p;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("no new {name} service");
}

#[test]
fn bad_links_and_absent_vehicles_are_refused_with_one_line_and_nothing_armed() {
    let v = vehicle("vbad");
    let dir = tmp("vbad");
    // Refused before anything starts.
    for (args, says) in [
        (vec!["--vehicle-link", "udpot:1.2.3.4:5"], "unknown scheme"),
        (
            vec!["--vehicle-link", "udpin:localhost:14550"],
            "not IP:PORT",
        ),
        (
            vec!["--vehicle-link", "serial:/dev/ttyACM0:12345"],
            "not a serial speed",
        ),
        (
            vec![
                "--vehicle-link",
                "udpout:127.0.0.1:9",
                "--scenario",
                "paper",
            ],
            "not a BlueROV2 Heavy",
        ),
        (vec!["--arm"], "--vehicle-link"),
    ] {
        let mut a = vec!["run", "--no-bridge", "--duration", "2", "--vehicle", &v];
        if !args.contains(&"--scenario") {
            a.extend(["--scenario", "heavy"]);
        }
        a.extend(args.iter().copied());
        let out = output_in(&dir, &a);
        let err = stderr_of(&out);
        // 1: refused; 64: a usage error (clap's `requires`).
        assert!(
            matches!(out.status.code(), Some(1) | Some(64)),
            "{args:?}: {err}"
        );
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!dir.join("trajectory.csv").exists());
    }
    // A vehicle whose ArduSub runs another frame (FRAME_CONFIG 1, the six-thruster
    // BlueROV2): the preflight fails it (exit 5), and with --skip-preflight the service's
    // own check still refuses it (exit 1); nothing is armed either way.
    let sitl = Sitl::start("frame1", &["--frame-config", "1"]);
    let link = sitl.link();
    let run = |extra: &[&str]| {
        let mut a = vec![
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
        ];
        a.extend(extra);
        output_in(&dir, &a)
    };
    let checked = run(&[]);
    let skipped = run(&["--skip-preflight"]);
    let (ev, _) = sitl.stop();
    let err = stderr_of(&checked);
    assert_eq!(checked.status.code(), Some(5), "{err}");
    assert!(
        err.contains("FRAME_CONFIG") && err.contains("FAIL") && err.contains("nothing was armed"),
        "{err}"
    );
    let err = stderr_of(&skipped);
    assert_eq!(skipped.status.code(), Some(1), "{err}");
    assert!(
        err.contains("FRAME_CONFIG is 1, not 2") && err.contains("nothing was armed"),
        "{err}"
    );
    assert!(
        ev.iter().all(|e| !e.armed),
        "armed a vehicle of another frame"
    );
    // Nobody at the link: five seconds of asking, one line, exit 1, no run.
    let port = free_udp_port();
    let link = format!("udpout:127.0.0.1:{port}");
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
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no heartbeat from an ArduSub vehicle") && err.contains("nothing was armed"),
        "{err}"
    );
    assert!(err.contains("the run was not started"), "{err}");
    assert_no_leftovers(&v);
}

/// A vehicle without a position source (no DVL, `auv sitl --no-position`): the service
/// waits for a position (`--position-wait`), then flies what is measured: depth from the
/// depth sensor (`GLOBAL_POSITION_INT`; `VFR_HUD.alt` stays 0 there, as on ArduSub), the
/// attitude. x and y are held and flagged on every tick, nothing pushes on them, and the
/// run is degraded (exit 4), never a success.
#[test]
fn without_a_position_source_x_and_y_are_held_flagged_and_not_pushed_on() {
    let _g = serial();
    let sitl = Sitl::start("nopos", &["--no-position"]);
    let v = vehicle("vnopos");
    let dir = tmp("vnopos");
    let out = auv()
        .args(strs(&vehicle_run(
            &v,
            &sitl.link(),
            "3",
            &dir,
            &["--arm", "--position-wait", "1"],
        )))
        .output()
        .unwrap();
    let _ = sitl.stop();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(4), "{err}");
    assert!(err.contains("without a position estimate"), "{err}");
    assert!(err.contains("no position estimate from ArduSub"), "{err}");
    // Depth measured: the vehicle dives toward its reference and never passes it by
    // 0.5 m (the old service took VFR_HUD.alt, 0 on ArduSub without an origin, and dived
    // away).
    let zs: Vec<(f64, f64)> = csv_lines(&dir.join("trajectory.csv"))
        .iter()
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[3], v[15])
        })
        .collect();
    let past = zs.iter().map(|(z, r)| z - r).fold(f64::MIN, f64::max);
    let deepest = zs.iter().map(|(z, _)| *z).fold(f64::MIN, f64::max);
    assert!(past < 0.5, "depth past its reference by {past} m");
    assert!(deepest > 0.3, "it never dived ({deepest} m)");
    let rows = csv_lines(&dir.join("status.csv"));
    assert!(rows.len() > 2900);
    assert!(
        rows.iter()
            .all(|l| l.split(',').nth(2).unwrap().parse::<u32>().unwrap() & (1 << 7) != 0),
        "a tick without vehicle_no_position"
    );
    let s = summary(&dir);
    assert_eq!(
        s["inputs"]["vehicle_no_position"]["ticks"],
        rows.len() as u64,
        "{}",
        s["inputs"]
    );
    // x and y held at the start: the recorded x, y never move.
    let traj = csv_lines(&dir.join("trajectory.csv"));
    let xy = |l: &String| {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        (v[1], v[2])
    };
    let first = xy(&traj[0]);
    assert!(
        traj.iter().all(|l| xy(l) == first),
        "x, y moved without a position source"
    );
}

/// Lockstep over MAVLink: `auv sitl --lockstep` steps one tick per request of the vehicle
/// service; two runs give the same bytes.
#[test]
fn lockstep_over_mavlink_gives_the_same_bytes_twice() {
    let mut files = Vec::new();
    for i in 0..2 {
        let sitl = Sitl::start(&format!("ls{i}"), &["--lockstep"]);
        let v = vehicle(&format!("vls{i}"));
        let dir = tmp(&format!("vls{i}"));
        let mut args = vehicle_run(&v, &sitl.link(), "3", &dir, &["--arm"]);
        let at = args.iter().position(|a| a == "realtime").unwrap();
        args[at] = "lockstep".into();
        let out = auv().args(strs(&args)).output().unwrap();
        let (ev, _) = sitl.stop();
        assert_eq!(out.status.code(), Some(0), "{}", stderr_of(&out));
        assert_eq!(summary(&dir)["complete"], true);
        assert!(ev.iter().any(|e| e.armed && !e.neutral), "never flown");
        files.push(dir);
        assert_no_leftovers(&v);
    }
    for f in ["trajectory.csv", "status.csv"] {
        assert!(
            same_file(&files[0].join(f), &files[1].join(f)),
            "{f} differs between two lockstep runs"
        );
    }
    assert_eq!(csv_lines(&files[0].join("trajectory.csv")).len(), 3000);
}

/// A lockstep stack against a vehicle that runs on its own clock (a realtime sitl, or a
/// real ArduSub), with `--arm`: asked first, before anything is armed (a real vehicle's
/// motors would spool up for nothing); the run says so and stops. The sitl's record:
/// never armed.
#[test]
fn a_lockstep_stack_refuses_a_vehicle_that_does_not_step() {
    let sitl = Sitl::start("lsrefused", &[]);
    let v = vehicle("vlsrefused");
    let dir = tmp("vlsrefused");
    let mut args = vehicle_run(&v, &sitl.link(), "3", &dir, &["--arm"]);
    let at = args.iter().position(|a| a == "realtime").unwrap();
    args[at] = "lockstep".into();
    let out = auv().args(strs(&args)).output().unwrap();
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("the vehicle does not step"), "{err}");
    assert!(err.contains("nothing was armed"), "{err}");
    assert!(
        !ev.iter().any(|e| e.armed),
        "armed before the step was asked"
    );
    assert_no_leftovers(&v);
}

/// The other way round: a realtime stack against `auv sitl --lockstep` (a vehicle that
/// waits for a step each tick) is refused before anything is armed, with why, instead of
/// flying on the vehicle's failsafe.
#[test]
fn a_realtime_stack_refuses_a_vehicle_that_steps() {
    let sitl = Sitl::start("rtsteps", &["--lockstep"]);
    let v = vehicle("vrtsteps");
    let dir = tmp("vrtsteps");
    let t0 = std::time::Instant::now();
    let out = auv()
        .args(strs(&vehicle_run(&v, &sitl.link(), "5", &dir, &["--arm"])))
        .output()
        .unwrap();
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("the vehicle steps"), "{err}");
    assert!(err.contains("--clock lockstep"), "{err}");
    assert!(!ev.iter().any(|e| e.armed), "armed a vehicle that steps");
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    assert_no_leftovers(&v);
}

/// A vehicle service killed (SIGKILL) in a lockstep run: it cannot rejoin (the vehicle's
/// steps are the run's clock), so it is not restarted at all: said once, and the run
/// ends, where restarting it would fail five times.
#[test]
fn a_vehicle_service_killed_in_a_lockstep_run_is_said_once_and_not_restarted() {
    let sitl = Sitl::start("lskill", &["--lockstep"]);
    let v = vehicle("vlskill");
    let dir = tmp("vlskill");
    let mut args = vehicle_run(&v, &sitl.link(), "120", &dir, &["--arm"]);
    let at = args.iter().position(|a| a == "realtime").unwrap();
    args[at] = "lockstep".into();
    let (run, pid) = spawn_then(&args, &sitl, &v, "vehicle", 0);
    signal(pid, libc::SIGKILL);
    let out = run.wait_with_output().unwrap();
    let _ = sitl.stop();
    let err = stderr_of(&out);
    assert_ne!(out.status.code(), Some(0), "{err}");
    let said = "a vehicle service cannot rejoin a lockstep run";
    assert_eq!(err.matches(said).count(), 1, "{err}");
    assert!(!err.contains("restarted (pid"), "{err}");
    let s = summary(&dir);
    assert!(
        s["exit_reason"]
            .as_str()
            .is_some_and(|r| r.contains("plant")),
        "{s}"
    );
    assert_no_leftovers(&v);
}

/// `--arm`, and the vehicle service stopped (SIGSTOP) long enough for ArduSub's
/// pilot-input failsafe to disarm: when it goes on, it does not arm again (a disarm it did
/// not send is never undone), and says so.
#[test]
fn a_disarm_by_ardusubs_failsafe_is_never_undone_even_with_arm() {
    let _g = serial();
    let sitl = Sitl::start("fsarm", &["--pilot-timeout", "0.2"]);
    let v = vehicle("vfsarm");
    let dir = tmp("vfsarm");
    let (run, pid) = spawn_then(
        &vehicle_run(
            &v,
            &sitl.link(),
            "5",
            &dir,
            &["--arm", "--max-no-command", "1"],
        ),
        &sitl,
        &v,
        "vehicle",
        2,
    );
    let stopped = mono_ns();
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(600));
    signal(pid, libc::SIGCONT);
    let out = run.wait_with_output().unwrap();
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    let caught = first_after(&ev, stopped, |e| !e.armed).expect("never disarmed");
    assert!(caught.failsafe, "{caught:?}");
    assert!(
        ev.iter().all(|e| e.t_ns <= caught.t_ns || !e.armed),
        "armed again after ArduSub's failsafe disarmed: {err}"
    );
    assert!(err.contains("will not arm it again"), "{err}");
    assert_no_leftovers(&v);
}

/// ArduSub's estimate takes longer than the services' usual 30 s to the start (its SITL's
/// EKF took up to 40 s from a cold boot): the whole stack waits for it (the other services
/// got `--wait-start` as long as the vehicle service may wait), then flies with a position.
#[test]
fn an_estimate_later_than_thirty_seconds_is_waited_for_by_the_whole_stack() {
    let _g = serial();
    let sitl = Sitl::start("late-ekf", &["--ekf-delay", "32"]);
    let v = vehicle("vlate");
    let dir = tmp("vlate");
    let out = auv()
        .env("AUV_LOG", "info,zenoh=error")
        .args(strs(&vehicle_run(&v, &sitl.link(), "2", &dir, &["--arm"])))
        .output()
        .unwrap();
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("waiting up to 60 s for ArduSub's position estimate"),
        "{err}"
    );
    let s = summary(&dir);
    assert!(
        s["inputs"]["vehicle_no_position"].is_null(),
        "{}",
        s["inputs"]
    );
    assert!(ev.iter().any(|e| e.armed && !e.neutral), "never flown");
    assert_no_leftovers(&v);
}

/// On a vehicle run the operator sees the vehicle: `auv monitor` (through the bridge and
/// Zenoh) gets what the sitl's ArduSub says of itself: armed, MANUAL, flown by auv, the
/// state streams at the rates asked, the battery, and where the depth comes from; and
/// a plain run (no vehicle) publishes no such topic.
#[test]
fn the_monitor_shows_armed_mode_link_rates_battery_and_depth_source() {
    let _g = serial();
    let sitl = Sitl::start("status", &[]);
    let v = vehicle("vstatus");
    let dir = tmp("vstatus");
    let port = free_port();
    let mut args = vehicle_run(&v, &sitl.link(), "12", &dir, &["--arm"]);
    args.retain(|a| a != "--no-bridge");
    args.extend(["--zenoh-listen".to_string(), endpoint(port)]);
    let run = auv()
        .args(strs(&args))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mon = auv()
        .args(["monitor", "--connect", &endpoint(port), "--vehicle", &v])
        .args(["--json", "80", "--topic", "vehicle", "--timeout", "40"])
        .output()
        .unwrap();
    let out = run.wait_with_output().unwrap();
    drop(sitl);
    assert_eq!(out.status.code(), Some(0), "{}", stderr_of(&out));
    assert_ok(&mon);
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&mon.stdout)
        .lines()
        .map(json)
        .collect();
    assert_eq!(lines.len(), 80);
    let flying: Vec<&serde_json::Value> = lines
        .iter()
        .map(|l| &l["payload"]["vehicle"])
        .filter(|x| x["armed"] == true && x["commanded"] == true)
        .collect();
    assert!(flying.len() > 20, "{:?}", lines.last());
    let x = flying.last().unwrap();
    assert_eq!(x["heard"], true);
    assert_eq!(x["mode"], "MANUAL");
    assert_eq!(x["depth_sensor"], true);
    assert_eq!(x["depth_source"], "position estimate (LOCAL_POSITION_NED)");
    assert!(x["battery_v"].as_f64().is_some_and(|b| b > 10.0), "{x}");
    assert!(
        x["heartbeat_age_ms"].as_f64().is_some_and(|a| a < 1000.0),
        "{x}"
    );
    let rate = |name: &str| {
        x["rates_hz"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r[0] == name)
            .and_then(|r| r[1].as_f64())
            .unwrap()
    };
    // Asked at 200 Hz: measured over a second, within what a loaded host gives.
    assert!(rate("ATTITUDE") > 100.0, "{x}");
    assert!(rate("LOCAL_POSITION_NED") > 100.0, "{x}");
    assert!(rate("HEARTBEAT") > 20.0, "{x}");
    // The ticks the status is of: 10 Hz of the run's.
    assert!(lines.iter().all(|l| l["tick"].as_u64().unwrap() % 100 == 0));
    assert_no_leftovers(&v);
}

/// Anyone who can reach a `udpin` port is not the vehicle: while the sitl sends to the
/// service's `udpin` port (as ArduSub's `udpout` does), a forger on another address sends
/// system 1's heartbeats saying ALT_HOLD (once enough to make the service let go of the
/// vehicle for good) and attitudes of roll 1 rad at 250 Hz. The sitl's own record (its
/// `--events`) is the witness: flown, armed, to the end, never released; the service counts
/// the forged datagrams and never rolled the vehicle.
#[test]
fn a_forger_on_another_address_is_never_taken_for_the_vehicle() {
    use auv_vehicle::link::{self, LinkUrl};
    use auv_vehicle::mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, ATTITUDE_DATA, HEARTBEAT_DATA,
    };
    let _g = serial();
    let sitl = Sitl::start_with("forged", &[], true);
    let v = vehicle("vforged");
    let dir = tmp("vforged");
    let args = vehicle_run(&v, &sitl.link(), "10", &dir, &["--arm"]);
    let (run, _) = spawn_then(&args, &sitl, &v, "vehicle", 0);
    let url = LinkUrl::parse(&format!("udpout:127.0.0.1:{}", sitl.port)).unwrap();
    let (_rx, mut forger) = link::open(&url, 1, 1).unwrap();
    let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 2,
        mavtype: MavType::MAV_TYPE_SUBMARINE,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    });
    let roll = MavMessage::ATTITUDE(ATTITUDE_DATA {
        roll: 1.0,
        ..Default::default()
    });
    let forged_from = mono_ns();
    let mut sent = 0;
    for k in 0..1000 {
        if k % 5 == 0 {
            forger.send(&heartbeat).unwrap();
        }
        forger.send(&roll).unwrap();
        sent += 1;
        std::thread::sleep(Duration::from_millis(4));
    }
    let forged_until = mono_ns();
    let out = run.wait_with_output().unwrap();
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("another address than the vehicle's"), "{err}");
    // The sitl flown armed through the forgery and after it, to the end of the run.
    assert!(
        ev.iter()
            .any(|e| e.t_ns > forged_until && e.armed && !e.neutral),
        "not flown after the forgery"
    );
    assert!(
        !ev.iter()
            .any(|e| e.t_ns > forged_from && e.t_ns < forged_until && !e.armed),
        "disarmed during the forgery"
    );
    // Never flown on the forged roll of 1 rad: past the ramp the roll the service saw
    // (the sitl's) stays on its reference (the scenario's), as it does without a forger.
    let worst = csv_lines(&dir.join("trajectory.csv"))
        .iter()
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap())
                .collect::<Vec<f64>>()
        })
        .filter(|r| r[0] > 3.0)
        .map(|r| (r[4] - r[16]).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.1, "roll off its reference by {worst} rad");
    let link = json(&std::fs::read_to_string(dir.join("vehicle-link.json")).unwrap());
    let forged = link["forged_datagrams"].as_u64().unwrap();
    assert!(forged >= sent * 9 / 10, "{forged} of {sent} counted forged");
    assert_no_leftovers(&v);
}

/// The vehicle stops answering mid-run (the sitl SIGSTOPped for 1.5 s), then comes back:
/// the service disarms it, again until the sitl says disarmed, and never arms or flies it
/// again in that run (its controller's integrators are from before the silence); the run
/// is degraded (exit 4) and says why. The sitl's own record is the witness.
#[test]
fn a_vehicle_that_falls_silent_is_disarmed_and_never_flown_again_in_that_run() {
    let _g = serial();
    let sitl = Sitl::start("silent", &[]);
    let v = vehicle("vsilent");
    let dir = tmp("vsilent");
    let (run, _) = spawn_then(
        &vehicle_run(&v, &sitl.link(), "10", &dir, &["--arm"]),
        &sitl,
        &v,
        "vehicle",
        2,
    );
    let pid = sitl.child.id() as i32;
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1500));
    let resumed = mono_ns();
    signal(pid, libc::SIGCONT);
    let out = run.wait_with_output().unwrap();
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(4), "{err}");
    assert!(err.contains("no state from ArduSub for 1 s"), "{err}");
    assert!(err.contains("state was stale for"), "{err}");
    // Disarmed within 0.5 s of coming back, then never armed, never a pulse off neutral.
    let s = 1_000_000_000u64;
    assert!(
        first_after(&ev, resumed, |e| !e.armed).is_some_and(|e| e.t_ns < resumed + s / 2),
        "not disarmed within 0.5 s of the resume"
    );
    let after: Vec<(f64, bool, bool)> = ev
        .iter()
        .filter(|e| e.t_ns > resumed)
        .take(12)
        .map(|e| ((e.t_ns - resumed) as f64 / 1e6, e.armed, e.neutral))
        .collect();
    eprintln!("events after the resume (ms, armed, neutral): {after:?}");
    // What the sitl read first when it went on is what waited in its socket: the
    // commands of the first 100 ms of the silence (sent before the state was stale), then
    // neutral, then the disarm, all within milliseconds. Nothing flown after those.
    assert!(
        !ev.iter()
            .any(|e| e.t_ns > resumed + s / 5 && e.armed && !e.neutral),
        "flown after the silence"
    );
    assert!(
        !ev.iter().any(|e| e.t_ns > resumed + s / 2 && e.armed),
        "armed again after the silence"
    );
    assert_no_leftovers(&v);
}

/// A second ground station on system 255 (QGroundControl or a joystick beside us) sends
/// full reverse on the forward channel for 2 s, at 1 kHz, mid-run. The sitl's own record
/// says it flew those pulses; the service, reading back ArduSub's motor outputs
/// (`SERVO_OUTPUT_RAW`) against the overrides it sent, says someone else is flying the
/// vehicle, counts one event of about those 2 s in `vehicle-link.json` and in the
/// summary's `vehicle_overridden`, and the run is degraded (exit 4).
#[test]
fn a_second_ground_station_flying_the_vehicle_is_seen_counted_and_degrades_the_run() {
    use auv_vehicle::link::{self, LinkUrl};
    let _g = serial();
    let sitl = Sitl::start("gcs2", &[]);
    let v = vehicle("vgcs2");
    let dir = tmp("vgcs2");
    let args = vehicle_run(&v, &sitl.link(), "9", &dir, &["--arm"]);
    let (run, _) = spawn_then(&args, &sitl, &v, "vehicle", 2);
    let url = LinkUrl::parse(&format!("udpout:127.0.0.1:{}", sitl.port)).unwrap();
    let (_rx, mut gcs) = link::open(&url, 255, 190).unwrap();
    let reverse = full_reverse();
    let from = mono_ns();
    while mono_ns() < from + 2_000_000_000 {
        gcs.send(&reverse).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let until = mono_ns();
    let out = run.wait_with_output().unwrap();
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    // The witness: the sitl applied the second station's pulses (forward -1 alone:
    // motors 1-2 at 1900 us, 3-4 at 1100) during the 2 s, and not outside them.
    let theirs = [1900, 1900, 1100, 1100, 1500, 1500, 1500, 1500];
    // (Events are changes: each lasts until the next.)
    let spans: Vec<(u64, u64)> = ev
        .windows(2)
        .filter(|w| w[0].pwm == theirs && w[0].armed)
        .map(|w| (w[0].t_ns, w[1].t_ns))
        .collect();
    let flown_s = spans.iter().map(|s| (s.1 - s.0) as f64 * 1e-9).sum::<f64>();
    eprintln!("the sitl flew the second station's pulses for {flown_s:.2} s");
    // The sitl flies whichever override came last: theirs at 1 kHz from this test's
    // thread at normal priority, ours at 400 Hz, so their share of the 2 s is what the
    // test thread's sleeps allow on a loaded host (seen: 0.88 to 1.4 s). Half a second
    // is far more than any one override of ours could hold.
    assert!(
        flown_s > 0.5,
        "the sitl flew the second station's pulses {flown_s} s"
    );
    assert!(
        spans
            .iter()
            .all(|s| s.0 >= from && s.1 <= until + 20_000_000),
        "the second station's pulses outside its 2 s"
    );
    assert_eq!(out.status.code(), Some(4), "{err}");
    assert!(err.contains("not what we command"), "{err}");
    assert!(err.contains("someone else flew the vehicle"), "{err}");
    let link = json(&std::fs::read_to_string(dir.join("vehicle-link.json")).unwrap());
    let rb = &link["readback"];
    assert_eq!(rb["events"], 1, "{link}");
    let secs = rb["seconds"].as_f64().unwrap();
    assert!(
        (1.2..=2.3).contains(&secs),
        "an event of {secs} s for 2 s of it: {rb}"
    );
    let s = summary(&dir);
    let e = &s["inputs"]["vehicle_overridden"];
    assert_eq!(e["episodes"], 1, "{s}");
    let flagged = e["ticks"].as_f64().unwrap() * 1e-3;
    assert!((1.0..=2.3).contains(&flagged), "{flagged} s flagged: {e}");
    assert_no_leftovers(&v);
}

/// A signing key file of 32 random-looking bytes (`seed` tells keys apart).
fn seeded_key(name: &str, seed: u8) -> std::path::PathBuf {
    let key: Vec<u8> = (0u8..32)
        .map(|i| i.wrapping_mul(29).wrapping_add(seed))
        .collect();
    key_file(name, &key)
}

/// The count after `what` on the sitl's last line.
fn sitl_count(log: &str, what: &str) -> u64 {
    count_after(log.lines().last().unwrap_or(""), what)
}

/// A signed link (MAVLink 2 signing, the sitl as ArduSub once signing is set up): the run
/// flies on it; a second sender on system 255 sending full reverse unsigned, at 1 kHz for
/// 2 s, moves nothing (the sitl's own record: not one of its pulses), and the sitl counts
/// every one of its frames refused as unsigned.
#[test]
fn on_a_signed_link_the_run_flies_and_a_forged_unsigned_override_moves_nothing() {
    use auv_vehicle::link::{self, LinkUrl};
    let _g = serial();
    let key = seeded_key("vsigned", 3);
    let k = key.display().to_string();
    let sitl = Sitl::start("signed", &["--signing-key", &k]);
    let v = vehicle("vsigned");
    let dir = tmp("vsigned");
    let args = vehicle_run(
        &v,
        &sitl.link(),
        "9",
        &dir,
        &["--arm", "--vehicle-link-key", &k],
    );
    let (run, _) = spawn_then(&args, &sitl, &v, "vehicle", 2);
    let url = LinkUrl::parse(&format!("udpout:127.0.0.1:{}", sitl.port)).unwrap();
    let (_rx, mut forger) = link::open(&url, 255, 190).unwrap();
    let reverse = full_reverse();
    let (from, mut sent) = (mono_ns(), 0u64);
    while mono_ns() < from + 2_000_000_000 {
        forger.send(&reverse).unwrap();
        sent += 1;
        std::thread::sleep(Duration::from_millis(1));
    }
    let out = run.wait_with_output().unwrap();
    let (ev, log) = sitl.stop();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let theirs = [1900, 1900, 1100, 1100, 1500, 1500, 1500, 1500];
    assert!(
        !ev.iter().any(|e| e.pwm == theirs),
        "the forged override moved the thrusters"
    );
    assert!(ev.iter().any(|e| e.armed && !e.neutral), "not flown");
    let unsigned = sitl_count(&log, "unsigned");
    assert!(
        unsigned >= sent * 9 / 10,
        "{unsigned} refused unsigned of {sent} forged"
    );
    assert_eq!(sitl_count(&log, "bad signature"), 0, "{log}");
    let link = json(&std::fs::read_to_string(dir.join("vehicle-link.json")).unwrap());
    assert_eq!(link["signed"], true);
    assert_eq!(link["readback"]["events"], 0, "{link}");
    assert_no_leftovers(&v);
}

/// A signed frame sent again (a capture replayed): the sitl takes the first and counts
/// every copy after it as a replay; a frame signed with another key is a bad signature.
#[test]
fn a_replayed_signed_frame_and_another_keys_frame_are_refused() {
    use auv_vehicle::link::frame::{encode, MAX_FRAME};
    use auv_vehicle::link::signing::{load_key, Signer};
    use auv_vehicle::mavlink::dialects::ardupilotmega::{MavMessage, HEARTBEAT_DATA};
    use auv_vehicle::mavlink::{MavHeader, Message};
    let key = seeded_key("vreplay", 5);
    let k = key.display().to_string();
    let sitl = Sitl::start("replay", &["--signing-key", &k]);
    let frame = |key: &std::path::Path, seq: u8| {
        let mut signer = Signer::new(load_key(key).unwrap(), 9, None);
        let mut buf = [0u8; MAX_FRAME];
        let m = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let h = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: seq,
        };
        let n = encode(h, &m, &mut buf);
        let n = signer.sign(&mut buf, n, MavMessage::extra_crc(m.message_id()));
        buf[..n].to_vec()
    };
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = ("127.0.0.1", sitl.port);
    let good = frame(&key, 1);
    for _ in 0..6 {
        socket.send_to(&good, to).unwrap();
        std::thread::sleep(Duration::from_millis(30));
    }
    let other = frame(&seeded_key("vreplay-other", 77), 2);
    for _ in 0..3 {
        socket.send_to(&other, to).unwrap();
        std::thread::sleep(Duration::from_millis(30));
    }
    std::thread::sleep(Duration::from_millis(200));
    let (_, log) = sitl.stop();
    assert_eq!(sitl_count(&log, "replayed"), 5, "{log}");
    assert_eq!(sitl_count(&log, "bad signature"), 3, "{log}");
    assert_eq!(sitl_count(&log, "unsigned"), 0, "{log}");
}

/// A vehicle that signs with another key: nothing of ours is taken, nothing of its is
/// taken: one line, exit 1, never armed. Bad key files are refused before anything
/// starts, with one line: not 32 bytes, readable by others, a symbolic link.
#[test]
fn a_vehicle_with_another_key_is_never_armed_and_bad_key_files_are_refused() {
    use std::os::unix::fs::PermissionsExt;
    let theirs = seeded_key("vkey-theirs", 11);
    let ours = seeded_key("vkey-ours", 12);
    let sitl = Sitl::start(
        "otherkey",
        &["--signing-key", &theirs.display().to_string()],
    );
    let v = vehicle("vkey");
    let dir = tmp("vkey");
    let o = ours.display().to_string();
    let out = auv()
        .args(strs(&vehicle_run(
            &v,
            &sitl.link(),
            "3",
            &dir,
            &["--arm", "--vehicle-link-key", &o],
        )))
        .output()
        .unwrap();
    let (ev, _) = sitl.stop();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("another key"), "{err}");
    assert!(ev.iter().all(|e| !e.armed), "armed with another key");
    // Bad key files.
    let short = tmp("vkey-short.key");
    std::fs::write(&short, [1u8; 31]).unwrap();
    std::fs::set_permissions(&short, std::fs::Permissions::from_mode(0o600)).unwrap();
    let open = seeded_key("vkey-open", 13);
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o644)).unwrap();
    let link = tmp("vkey-link.key");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&ours, &link).unwrap();
    for (file, says) in [
        (&short, "not 32 bytes"),
        (&open, "lets group or others read it"),
        (&link, "a symbolic link"),
    ] {
        let f = file.display().to_string();
        let out = auv()
            .args(strs(&vehicle_run(
                &v,
                "udpout:127.0.0.1:9",
                "2",
                &dir,
                &["--arm", "--vehicle-link-key", &f],
            )))
            .output()
            .unwrap();
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(1), "{f}: {err}");
        assert!(err.contains(says), "{f}: {err}");
        assert_eq!(
            err.lines().filter(|l| l.contains("signing key")).count(),
            1,
            "{err}"
        );
    }
    assert_no_leftovers(&v);
}

/// What a second ground station sends: full reverse on the forward channel, the others
/// centred (ArduSub's Heavy: motors 1-2 at 1900 us, 3-4 at 1100).
fn full_reverse() -> auv_vehicle::mavlink::dialects::ardupilotmega::MavMessage {
    use auv_vehicle::mavlink::dialects::ardupilotmega::{MavMessage, RC_CHANNELS_OVERRIDE_DATA};
    MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
        target_system: 1,
        target_component: 1,
        chan1_raw: 1500,
        chan2_raw: 1500,
        chan3_raw: 1500,
        chan4_raw: 1500,
        chan5_raw: 1100,
        chan6_raw: 1500,
        ..Default::default()
    })
}
