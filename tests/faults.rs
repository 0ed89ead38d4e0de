//! Faults injected on purpose (issue 8), through real processes: the stack survives them,
//! restarts what died, loses no row, and reports what happened. Lockstep runs with faults
//! are byte-identical to the in-process simulator with the same faults. The tests run one
//! at a time (`serial`): a realtime run must not share the two cores with another stack.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::*;

fn sim(dir: &Path, seconds: &str, faults: &[&str]) {
    let mut a = vec!["sim", "--duration", seconds, "--record", "csv"];
    for f in faults {
        a.extend(["--fault", f]);
    }
    assert_ok(&output_in(dir, &a));
}

fn faults_json(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("faults.json"))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    serde_json::from_str(&text).unwrap()
}

/// The ticks of trajectory.csv, in file order.
fn ticks(dir: &Path) -> Vec<u64> {
    csv_lines(&dir.join("trajectory.csv"))
        .iter()
        .map(|l| (l.split(',').next().unwrap().parse::<f64>().unwrap() * 1e3).round() as u64)
        .collect()
}

/// (tick, input_status, command_tick) of status.csv.
fn status(dir: &Path) -> Vec<(u64, u32, i64)> {
    csv_lines(&dir.join("status.csv"))
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[2].parse().unwrap(),
                f[5].parse().unwrap(),
            )
        })
        .collect()
}

/// In lockstep no wall time passes for the vehicle while a service is down: a SIGKILL of
/// any service, with a warm restart, leaves no trace in the trajectory.
#[test]
fn in_lockstep_a_killed_service_leaves_no_trace() {
    let _serial = serial();
    let base = tmp("lockstep-kill-base");
    sim(&base, "3", &[]);
    for service in ["plant", "controller", "disturbance", "recorder"] {
        let v = vehicle(&format!("lk-{service}"));
        let dir = tmp(&format!("lockstep-kill-{service}"));
        let spec = format!("{service}:kill@1.5s");
        let out = output_in(&dir, &strs(&run_args(&v, "lockstep", "3", &[&spec])));
        assert_ok(&out);
        assert!(
            same_file(&base.join("trajectory.csv"), &dir.join("trajectory.csv")),
            "{spec}: trajectory.csv differs from the fault-free auv sim"
        );
        let r = faults_json(&dir);
        let f = &r["faults"][0];
        assert_eq!(
            (f["service"].as_str(), f["action"].as_str()),
            (Some(service), Some("kill"))
        );
        assert_eq!(f["planned"], true);
        assert_eq!(f["detected_by"], "supervisor");
        assert!(
            f["new_pid"].as_u64().is_some() && f["new_pid"] != f["pid"],
            "{f}"
        );
        assert!(f["restarted_after_ms"].as_f64().is_some(), "{f}");
        assert_eq!(r["restarts"][service], 1, "{r}");
        assert_no_leftovers(&v);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// Two or three services killed (or terminated) at one tick: each restarted one waits for
/// the others' answer to the state it resumes from, and the plant gives that state again
/// (its predecessor's history, the only copy, died with it) while the followers that had
/// it skip it. Before, the restarted pair stalled until the 60 s timeout.
#[test]
fn in_lockstep_services_killed_together_leave_no_trace() {
    let _serial = serial();
    let base = tmp("lockstep-pair-base");
    sim(&base, "3", &[]);
    let sets: [&[&str]; 5] = [
        &["plant:kill@1.5s", "controller:kill@1.5s"],
        &["plant:kill@1.5s", "disturbance:kill@1.5s"],
        &[
            "plant:term@1.2s",
            "controller:term@1.2s",
            "disturbance:term@1.2s",
        ],
        &["controller:kill@1.5s", "disturbance:kill@1.5s"],
        &["plant:kill@0s", "controller:kill@0s"],
    ];
    for (n, specs) in sets.iter().enumerate() {
        let v = vehicle(&format!("lkp{n}"));
        let dir = tmp(&format!("lockstep-pair-{n}"));
        let out = output_in(&dir, &strs(&run_args(&v, "lockstep", "3", specs)));
        assert_ok(&out);
        assert!(
            same_file(&base.join("trajectory.csv"), &dir.join("trajectory.csv")),
            "{specs:?}: trajectory.csv differs from the fault-free auv sim"
        );
        let r = faults_json(&dir);
        for spec in specs.iter() {
            let service = spec.split(':').next().unwrap();
            assert!(r["restarts"][service].as_u64() >= Some(1), "{specs:?}: {r}");
        }
        assert_no_leftovers(&v);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// The worst moment for a restart: before the first tick (the supervisor has seen no state
/// and no command yet; the recorder's files may have no header). Still no trace.
#[test]
fn a_kill_before_the_first_tick_leaves_no_trace() {
    let _serial = serial();
    let base = tmp("kill0-base");
    sim(&base, "2", &[]);
    for service in ["plant", "controller", "disturbance", "recorder"] {
        let v = vehicle(&format!("k0-{service}"));
        let dir = tmp(&format!("kill0-{service}"));
        let spec = format!("{service}:kill@0s");
        let out = output_in(&dir, &strs(&run_args(&v, "lockstep", "2", &[&spec])));
        assert_ok(&out);
        assert!(
            same_file(&base.join("trajectory.csv"), &dir.join("trajectory.csv")),
            "{spec}: trajectory.csv differs from the fault-free auv sim"
        );
        assert_no_leftovers(&v);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// The in-service faults act at their exact tick, in process as in the services: a
/// lockstep run with the fault is byte-identical to `auv sim` with it, and differs from
/// the fault-free run (so the fault did act).
#[test]
fn in_lockstep_in_service_faults_match_the_simulator() {
    let _serial = serial();
    let base = tmp("lockstep-fault-base");
    sim(&base, "9", &[]);
    for (i, spec) in [
        "controller:nan@3s+100ms",
        "controller:reset@8s",
        "controller:stuck@2s+300ms",
        "controller:silent@2s+300ms",
        "disturbance:nan@2s+200ms",
    ]
    .iter()
    .enumerate()
    {
        let s = tmp(&format!("lockstep-fault-sim-{i}"));
        sim(&s, "9", &[spec]);
        let v = vehicle(&format!("lf{i}"));
        let dir = tmp(&format!("lockstep-fault-{i}"));
        let out = output_in(&dir, &strs(&run_args(&v, "lockstep", "9", &[spec])));
        assert_ok(&out);
        assert!(
            same_file(&s.join("trajectory.csv"), &dir.join("trajectory.csv")),
            "{spec}: lockstep differs from auv sim with the same fault"
        );
        assert!(
            !same_file(&base.join("trajectory.csv"), &s.join("trajectory.csv")),
            "{spec}: the fault changed nothing"
        );
        let r = faults_json(&dir);
        assert_eq!(r["faults"][0]["planned"], true, "{r}");
        // At its exact tick, not when the supervisor noticed the run had passed it (in
        // lockstep that was up to 150 ticks later, and the refused ticks before it were
        // then held against the run: exit 4 now and then).
        let at: f64 = spec
            .split('@')
            .nth(1)
            .unwrap()
            .split('s')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(r["faults"][0]["at_s"].as_f64(), Some(at), "{spec}: {r}");
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&s);
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// Realtime, SIGKILL of each service mid-run: the run exits 0, a new process took over,
/// the recording has every tick exactly once in order, and the report agrees with
/// status.csv.
#[test]
fn in_realtime_each_service_survives_a_sigkill() {
    let _serial = serial();
    // The controller at 9 s of 12 s: after the paper's transient, so that its
    // re-convergence to the fault-free run can be shown (see studies/src/campaign/mod.rs).
    for (service, at, seconds) in [
        ("plant", "1.5s", "3"),
        ("controller", "9s", "12"),
        ("disturbance", "1.5s", "3"),
        ("recorder", "1.5s", "3"),
    ] {
        let v = vehicle(&format!("rk-{service}"));
        let dir = tmp(&format!("realtime-kill-{service}"));
        let spec = format!("{service}:kill@{at}");
        let n: u64 = seconds.parse::<u64>().unwrap() * 1000;
        let out = output_in(&dir, &strs(&run_args(&v, "realtime", seconds, &[&spec])));
        assert_completed(&out);
        let err = stderr_of(&out);
        assert!(
            err.contains(&format!("the {service} service restarted")),
            "{err}"
        );
        assert_eq!(
            ticks(&dir),
            (0..n).collect::<Vec<u64>>(),
            "{spec}: every tick once, in order"
        );
        let st = status(&dir);
        assert_eq!(
            st.iter().map(|s| s.0).collect::<Vec<_>>(),
            (0..n).collect::<Vec<u64>>()
        );
        let r = faults_json(&dir);
        let f = &r["faults"][0];
        assert_eq!(f["rows_lost"], 0, "{f}");
        let (pid, new_pid) = (f["pid"].as_u64().unwrap(), f["new_pid"].as_u64().unwrap());
        assert_ne!(pid, new_pid);
        let at = (f["at_s"].as_f64().unwrap() * 1e3).round() as u64;
        let restarted = f["restarted_after_ms"].as_f64().unwrap();
        assert!(restarted > 0.0 && restarted < 3000.0, "{f}");
        match service {
            "plant" => {
                // The ticks it was down are marked, and they are the ticks after the kill.
                let down: Vec<u64> = st.iter().filter(|s| s.1 & 32 != 0).map(|s| s.0).collect();
                assert!(!down.is_empty(), "no PLANT_DOWN tick");
                assert!(
                    // The kill lands during a step: its tick is already down.
                    down[0] + 2 >= at && *down.last().unwrap() <= at + restarted as u64 + 5,
                    "{down:?} {f}"
                );
            }
            "controller" => {
                // Failsafe at most command_timeout + 2 ticks after the last fresh command
                // (row k's command is fresh when it is tau_k).
                let last_fresh = st
                    .iter()
                    .filter(|s| s.0 <= at + 5 && s.2 == s.0 as i64)
                    .map(|s| s.0)
                    .max()
                    .unwrap();
                let failsafe = st
                    .iter()
                    .find(|s| s.0 > last_fresh && s.1 & 2 != 0)
                    .expect("a failsafe after the kill")
                    .0;
                assert!(
                    failsafe - last_fresh <= 20 + 2,
                    "last fresh {last_fresh}, failsafe {failsafe}"
                );
                // The report says the same, from the same file.
                let zeroed = f["zeroed_after_ms"].as_f64().expect("zeroed_after_ms");
                assert_eq!(zeroed.round() as u64, failsafe - at, "{f}");
                // Then the warm restart, and the vehicle back on the fault-free run.
                let back = f["recovered_after_s"].as_f64().expect("recovered_after_s");
                assert!(back < 2.0, "{f}");
            }
            _ => {}
        }
        assert_no_leftovers(&v);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A death nobody injected is still reported as such: the service is restarted and the
/// recording stays complete, but the run exits 3.
#[test]
fn an_unplanned_death_is_restarted_and_fails_the_run() {
    let _serial = serial();
    let v = vehicle("unplanned");
    let dir = tmp("unplanned");
    let run = spawn_in(&dir, &strs(&run_args(&v, "realtime", "3", &[])));
    let pid = wait_for_pid(&v, "controller", Duration::from_secs(10));
    wait_for_lines(&dir.join("trajectory.csv"), 1000, Duration::from_secs(20));
    signal(pid, libc::SIGKILL);
    let out = run.wait_with_output().unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("which no fault injected"), "{err}");
    assert!(err.contains("the controller service restarted"), "{err}");
    assert_eq!(ticks(&dir).len(), 3000);
    let r = faults_json(&dir);
    assert_eq!(r["faults"][0]["action"], "died");
    assert_eq!(r["faults"][0]["planned"], false);
    // The restarted controller counts its own misses, not the second of run before it
    // existed (before: every tick from 0 to its first, at least the 1000 waited for above);
    // the outage is the fault report's `restarted_after_ms`.
    let s = summary(&dir);
    let misses = s["services"]["controller"]["deadline_misses"]
        .as_u64()
        .unwrap();
    assert!(misses < 1000, "{misses} misses: {}", s["services"]);
    assert!(
        r["faults"][0]["restarted_after_ms"].as_f64().is_some(),
        "{r}"
    );
    assert_eq!(s["exit_status"], 3, "{s}");
    assert!(
        s["exit_reason"]
            .as_str()
            .is_some_and(|w| w.contains("which no fault injected")),
        "{s}"
    );
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--restart never` is the behaviour before restarts: the first death ends the run.
#[test]
fn restart_never_ends_the_run_at_the_first_death() {
    let _serial = serial();
    let v = vehicle("never");
    let dir = tmp("never");
    let mut args = run_args(&v, "lockstep", "3", &["controller:kill@1s"]);
    args.extend(["--restart".into(), "never".into()]);
    let out = output_in(&dir, &strs(&args));
    assert_eq!(out.status.code(), Some(3), "{}", stderr_of(&out));
    assert!(
        !stderr_of(&out).contains("restarted"),
        "{}",
        stderr_of(&out)
    );
    // summary.json says the exit and why, as the terminal did.
    let s = summary(&dir);
    assert_eq!(s["exit_status"], 3, "{s}");
    assert!(
        s["exit_reason"]
            .as_str()
            .is_some_and(|w| w.contains("the controller service")),
        "{s}"
    );
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Six deaths within the window of a budget of five: the sixth is not restarted, and the
/// run exits 3 saying why.
#[test]
fn an_exhausted_restart_budget_ends_the_run() {
    let _serial = serial();
    let v = vehicle("budget");
    let dir = tmp("budget");
    let kills: Vec<String> = ["1", "1.2", "1.4", "1.6", "1.8", "2"]
        .iter()
        .map(|t| format!("controller:kill@{t}s"))
        .collect();
    let kills: Vec<&str> = kills.iter().map(String::as_str).collect();
    let out = output_in(&dir, &strs(&run_args(&v, "lockstep", "3", &kills)));
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert_eq!(
        err.matches("the controller service restarted").count(),
        5,
        "{err}"
    );
    assert!(
        err.contains("its restart budget is used up (5 restarts within 10 s)"),
        "{err}"
    );
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A stop longer than the heartbeat timeout is detected, the process killed and
/// restarted; a short one is ridden out.
#[test]
fn a_long_stop_is_detected_by_the_heartbeat_and_restarted() {
    let _serial = serial();
    let v = vehicle("stop");
    let dir = tmp("stop");
    let out = output_in(
        &dir,
        &strs(&run_args(
            &v,
            "realtime",
            "5",
            &["disturbance:stop@1s+3s", "controller:stop@1s+100ms"],
        )),
    );
    assert_completed(&out);
    let r = faults_json(&dir);
    let faults = r["faults"].as_array().unwrap();
    let long = faults
        .iter()
        .find(|f| f["service"] == "disturbance")
        .unwrap();
    assert_eq!(long["detected_by"], "heartbeat timeout", "{long}");
    let detected = long["detected_after_ms"].as_f64().unwrap();
    assert!((1500.0..3000.0).contains(&detected), "{long}");
    assert!(long["new_pid"].as_u64().is_some(), "{long}");
    let short = faults
        .iter()
        .find(|f| f["service"] == "controller")
        .unwrap();
    assert!(
        short["new_pid"].is_null(),
        "a 100 ms stop is ridden out: {short}"
    );
    assert_eq!(ticks(&dir).len(), 5000);
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGKILL of `auv run` itself: the services notice (their parent-death signal), stop and
/// leave nothing behind; the next run on the vehicle works.
#[test]
fn a_killed_supervisor_leaves_nothing_behind() {
    let _serial = serial();
    let v = vehicle("supkill");
    let dir = tmp("supkill");
    let mut run = spawn_in(&dir, &strs(&run_args(&v, "realtime", "20", &[])));
    let pids: Vec<i32> = ["plant", "controller", "disturbance", "recorder"]
        .iter()
        .map(|s| wait_for_pid(&v, s, Duration::from_secs(10)))
        .collect();
    wait_for_lines(&dir.join("trajectory.csv"), 500, Duration::from_secs(20));
    signal(run.id() as i32, libc::SIGKILL);
    let killed = Instant::now();
    let _ = run.wait();
    // Measured: about 30 ms (README); the bound is loose because CI is noisy.
    while ["plant", "controller", "disturbance", "recorder"]
        .iter()
        .any(|s| service_pid(&v, s).is_some())
    {
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "services left: {pids:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_no_leftovers(&v);
    let again = tmp("supkill-again");
    assert_ok(&output_in(
        &again,
        &strs(&run_args(&v, "lockstep", "1", &[])),
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&again);
}

/// A bad spec is a one-line error naming it, before anything starts.
#[test]
fn a_bad_fault_spec_is_refused_before_anything_starts() {
    let _serial = serial();
    let v = vehicle("badfault");
    for (spec, says) in [
        ("pump:kill@1s", "unknown service"),
        ("controller:explode@1s", "unknown action"),
        ("controller:kill@5s", "past the end"),
        ("controller:kill@1s+1s", "takes no duration"),
        ("plant:stop@1s", "needs a duration"),
    ] {
        for args in [
            vec!["run", "--vehicle", &v, "--duration", "2", "--fault", spec],
            vec!["sim", "--duration", "2", "--fault", spec],
        ] {
            let cmd = args[0];
            let dir = tmp("badfault");
            let out = output_in(&dir, &args);
            let err = stderr_of(&out);
            assert_ne!(out.status.code(), Some(0), "{cmd} {spec}");
            assert!(
                err.contains(spec) && err.contains(says),
                "{cmd} {spec}: {err}"
            );
            assert_eq!(err.trim().lines().count(), 1, "{err}");
            assert!(
                !dir.exists(),
                "{cmd} {spec}: nothing was started or written"
            );
        }
    }
}

/// The Heavy with noisy sensors, in a current: a killed plant resumes its thrusters' thrusts
/// and its sensors' held samples from the last state it published, a killed controller and
/// recorder go on as before: the trajectory, thrusts and measurements are the fault-free
/// `auv sim`'s to the byte.
#[test]
fn in_lockstep_the_heavy_s_thrusters_and_sensors_survive_a_kill() {
    heavy_kills(None, &["plant", "controller", "recorder"]);
}

/// The lag-robust law's observer, filters and thrust estimate (the command's `law`
/// states) and the T200's hidden states (the plant's) survive a kill to the bit.
#[test]
fn in_lockstep_the_robust_law_survives_a_kill_of_plant_or_controller() {
    heavy_kills(Some("pid-ftsmc-robust"), &["plant", "controller"]);
}

fn heavy_kills(controller: Option<&str>, services: &[&str]) {
    let _serial = serial();
    let tag = controller.unwrap_or("paper");
    let base = tmp(&format!("heavy-kill-base-{tag}"));
    let mut extra: Vec<String> = ["--scenario", "heavy-noisy"].map(String::from).to_vec();
    if let Some(c) = controller {
        extra.extend(["--controller".to_string(), c.to_string()]);
    }
    let mut sim: Vec<String> = ["sim", "--duration", "2", "--record", "csv"]
        .map(String::from)
        .to_vec();
    sim.extend(extra.iter().cloned());
    assert_ok(&output_in(&base, &strs(&sim)));
    for service in services {
        let v = vehicle(&format!("hk-{service}-{}", &tag[..3]));
        let dir = tmp(&format!("heavy-kill-{service}-{tag}"));
        // 1.05 s: between two 10 Hz samples of x, y and the DVL, the lag mid-response.
        let spec = format!("{service}:kill@1.05s");
        let mut args = run_args(&v, "lockstep", "2", &[&spec]);
        args.extend(extra.iter().cloned());
        assert_ok(&output_in(&dir, &strs(&args)));
        assert!(
            same_file(&base.join("trajectory.csv"), &dir.join("trajectory.csv")),
            "{spec} ({tag}): trajectory.csv differs from the fault-free auv sim"
        );
        assert_eq!(faults_json(&dir)["restarts"][*service], 1);
        assert_no_leftovers(&v);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// In lockstep the plant runs up to 1024 ticks ahead of the recorder, so a recorder killed
/// late in a short run is restarted after the plant's last tick: the services, lingering,
/// still hand it their history (they refresh their publishers), and no row is lost. Before
/// the fix the run hung here until the supervisor gave up.
#[test]
fn a_recorder_restarted_after_the_last_tick_gets_every_row() {
    let _serial = serial();
    let base = tmp("late-rec-base");
    sim(&base, "2", &[]);
    let v = vehicle("late-rec");
    let dir = tmp("late-rec");
    let out = output_in(
        &dir,
        &strs(&run_args(&v, "lockstep", "2", &["recorder:kill@1.9s"])),
    );
    assert_ok(&out);
    assert!(
        same_file(&base.join("trajectory.csv"), &dir.join("trajectory.csv")),
        "trajectory.csv differs from the fault-free auv sim"
    );
    assert_eq!(faults_json(&dir)["restarts"]["recorder"], 1);
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&base);
}

/// A fault report that cannot be written (its path taken by a directory, as a hostile
/// neighbour or a full disk would have it) fails the run, and the summary written after it
/// says so: before, summary.json said exit 0 for a run that exited 3.
#[test]
fn an_unwritable_fault_report_is_the_summary_s_exit_status() {
    let _serial = serial();
    let v = vehicle("unwritable");
    let dir = tmp("unwritable");
    let run = spawn_in(
        &dir,
        &strs(&run_args(&v, "realtime", "2", &["controller:kill@1s"])),
    );
    wait_for_lines(&dir.join("trajectory.csv"), 100, Duration::from_secs(20));
    std::fs::create_dir(dir.join("faults.json")).unwrap();
    let out = run.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(3), "{}", stderr_of(&out));
    let s = summary(&dir);
    assert_eq!(s["exit_status"], 3, "{s}");
    assert!(
        s["exit_reason"]
            .as_str()
            .is_some_and(|r| r.contains("faults.json")),
        "{s}"
    );
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}
