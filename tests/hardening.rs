//! The defects of the adversarial pass, each tried the way it was found: a second process on
//! the same run directory or the same service, two runs at once, a faulting or stalled
//! controller, a recorder killed mid-run.

use std::time::Duration;

mod common;
use common::*;

fn realtime(v: &str, seconds: &str) -> Vec<String> {
    [
        "run",
        "--no-bridge",
        "--clock",
        "realtime",
        "--duration",
        seconds,
        "--vehicle",
        v,
    ]
    .map(String::from)
    .to_vec()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn a_running_recording_cannot_be_clobbered() {
    let _serial = serial();
    let v = vehicle("clobber");
    let dir = tmp("clobber");
    let run = spawn_in(&dir, &strs(&realtime(&v, "4")));
    wait_for_lines(&dir.join("trajectory.csv"), 500, Duration::from_secs(20));

    // auv sim into the same directory: refused while the run writes, naming its owner.
    let sim = output_in(&dir, &["sim", "--duration", "0.01"]);
    assert_eq!(sim.status.code(), Some(1), "{}", stderr_of(&sim));
    assert!(
        stderr_of(&sim).contains("another run is writing into this directory (pid"),
        "{}",
        stderr_of(&sim)
    );
    // --overwrite does not take a directory in use either.
    let sim = output_in(&dir, &["sim", "--duration", "0.01", "--overwrite"]);
    assert_eq!(sim.status.code(), Some(1), "{}", stderr_of(&sim));
    // A recorder of another vehicle given the same directory: refused too.
    let other = vehicle("clobber-other");
    let rec = output_in(
        &dir,
        &[
            "service",
            "recorder",
            "--vehicle",
            &other,
            "--wait-start",
            "1",
        ],
    );
    assert_eq!(rec.status.code(), Some(1), "{}", stderr_of(&rec));
    assert!(
        stderr_of(&rec).contains("another run is writing"),
        "{}",
        stderr_of(&rec)
    );

    let out = run.wait_with_output().unwrap();
    assert_completed(&out);
    let bytes = std::fs::read(dir.join("trajectory.csv")).unwrap();
    assert!(
        !bytes.contains(&0),
        "no NUL bytes: the file was never truncated"
    );
    let rows = csv_lines(&dir.join("trajectory.csv"));
    assert_eq!(rows.len(), 4000, "the first run's recording is whole");
    for (k, row) in rows.iter().enumerate() {
        let t: f64 = row.split(',').next().unwrap().parse().unwrap();
        assert_eq!(t, k as f64 * 1e-3, "row {k}");
    }

    // Afterwards the directory holds a run: refused without --overwrite, taken with it.
    let sim = output_in(&dir, &["sim", "--duration", "0.01"]);
    assert_eq!(sim.status.code(), Some(1));
    assert!(
        stderr_of(&sim).contains("holds the files of an earlier run"),
        "{}",
        stderr_of(&sim)
    );
    assert_eq!(csv_lines(&dir.join("trajectory.csv")).len(), 4000);
    assert_ok(&output_in(
        &dir,
        &["sim", "--duration", "0.01", "--overwrite"],
    ));
    assert_eq!(csv_lines(&dir.join("trajectory.csv")).len(), 10);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_symlink_in_the_run_directory_is_never_followed() {
    let _serial = serial();
    let dir = tmp("symlink");
    std::fs::create_dir_all(&dir).unwrap();
    let precious = tmp("symlink-target.txt");
    std::fs::write(&precious, "keep me").unwrap();
    std::os::unix::fs::symlink(&precious, dir.join("trajectory.csv")).unwrap();
    for extra in [&[][..], &["--overwrite"][..]] {
        let mut args = vec!["sim", "--duration", "0.01"];
        args.extend_from_slice(extra);
        let sim = output_in(&dir, &args);
        assert_eq!(sim.status.code(), Some(1), "{}", stderr_of(&sim));
        assert!(
            stderr_of(&sim).contains("trajectory.csv is a symbolic link"),
            "{}",
            stderr_of(&sim)
        );
    }
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "keep me");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&precious);
}

#[test]
fn a_second_instance_of_any_service_is_refused_with_the_pid_of_the_first() {
    let _serial = serial();
    let v = vehicle("second");
    let dir = tmp("second");
    let port = free_port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let run = spawn_in(
        &dir,
        &[
            "run",
            "--clock",
            "realtime",
            "--duration",
            "6",
            "--vehicle",
            &v,
            "--zenoh-listen",
            &listen,
        ],
    );
    wait_for_lines(&dir.join("trajectory.csv"), 200, Duration::from_secs(20));
    let other_dir = tmp("second-intruder");
    for name in ["recorder", "bridge", "plant", "controller", "disturbance"] {
        let first = wait_for_pid(&v, name, Duration::from_secs(10));
        let intruder = output_in(
            &other_dir,
            &[
                "service",
                name,
                "--vehicle",
                &v,
                "--wait-start",
                "1",
                "--zenoh-listen",
                &format!("tcp/127.0.0.1:{}", free_port()),
            ],
        );
        assert_eq!(intruder.status.code(), Some(1), "{name}");
        let err = stderr_of(&intruder);
        assert!(
            err.contains(&format!(
                "vehicle {v}: the {name} service is already running: pid {first}"
            )),
            "{name}: {err}"
        );
        assert_eq!(err.lines().count(), 1, "one line: {err}");
    }
    // The run was not disturbed: it ends well, with every tick.
    let out = run.wait_with_output().unwrap();
    assert_completed(&out);
    assert_eq!(summary(&dir)["ticks"], 6000);
    assert!(!other_dir.join("trajectory.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&other_dir);
}

#[test]
fn of_two_runs_started_at_once_exactly_one_runs() {
    let _serial = serial();
    let v = vehicle("twice");
    let (d1, d2) = (tmp("twice-1"), tmp("twice-2"));
    let args = realtime(&v, "2");
    let a = spawn_in(&d1, &strs(&args));
    let b = spawn_in(&d2, &strs(&args));
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    // The winner completes (0, or 4 if the host stalled it: see assert_completed).
    let codes = [a.status.code(), b.status.code()].map(|c| if c == Some(4) { Some(0) } else { c });
    assert!(
        codes == [Some(0), Some(1)] || codes == [Some(1), Some(0)],
        "{codes:?}\n{}\n{}",
        stderr_of(&a),
        stderr_of(&b)
    );
    let (winner_dir, loser) = if codes[0] == Some(0) {
        (&d1, &b)
    } else {
        (&d2, &a)
    };
    assert!(
        stderr_of(loser).contains(&format!("vehicle {v}: a run is already running: pid")),
        "{}",
        stderr_of(loser)
    );
    assert_eq!(summary(winner_dir)["ticks"], 2000);
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&d1);
    let _ = std::fs::remove_dir_all(&d2);
}

/// A 3 s realtime run whose controller is stopped (SIGSTOP) for 300 ms after 1 s.
fn run_with_a_stalled_controller(
    v: &str,
    dir: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let mut args = realtime(v, "3");
    args.extend(extra.iter().map(|a| a.to_string()));
    let run = spawn_in(dir, &strs(&args));
    let pid = wait_for_pid(v, "controller", Duration::from_secs(10));
    wait_for_lines(&dir.join("trajectory.csv"), 1000, Duration::from_secs(20));
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(300));
    signal(pid, libc::SIGCONT);
    run.wait_with_output().unwrap()
}

/// A 300 ms controller stall: failsafe ticks are reported (when, how many), and a run
/// whose limit they exceed does not exit 0.
#[test]
fn a_stalled_controller_is_reported_and_can_fail_the_run() {
    let _serial = serial();
    let v = vehicle("stall");
    let dir = tmp("stall");
    let out = run_with_a_stalled_controller(&v, &dir, &["--max-no-command", "0.2"]);
    let err = stderr_of(&out);
    let s = summary(&dir);
    let failsafe = s["inputs"]["failsafe"]["ticks"].as_u64().unwrap();
    assert!(
        (150..=600).contains(&failsafe),
        "about 300 - 20 failsafe ticks: {failsafe}"
    );
    let line = err
        .lines()
        .find(|l| l.starts_with("auv: warning: failsafe"))
        .unwrap_or_else(|| panic!("a failsafe warning: {err}"));
    assert!(
        line.contains(&format!("on {failsafe} of 3000 ticks")) && line.contains("from t = "),
        "{line}"
    );
    // Under the limit of 20%: a warning, exit 0.
    assert_eq!(out.status.code(), Some(0), "{err}");

    // The same stall against a limit of 1% (the default): exit 4.
    let dir2 = tmp("stall-strict");
    let out = run_with_a_stalled_controller(&v, &dir2, &[]);
    assert_eq!(out.status.code(), Some(4), "{}", stderr_of(&out));
    assert!(
        stderr_of(&out).contains("no admitted command on"),
        "{}",
        stderr_of(&out)
    );
    // summary.json says how the run ended, and `auv compare` shows it, not "ok".
    assert_eq!(s["exit_status"], 0, "{s}");
    let s2 = summary(&dir2);
    assert_eq!(s2["exit_status"], 4, "{s2}");
    assert!(
        s2["exit_reason"]
            .as_str()
            .is_some_and(|r| r.contains("no admitted command on")),
        "{s2}"
    );
    let cmp = auv().arg("compare").arg(&dir).arg(&dir2).output().unwrap();
    let text = String::from_utf8_lossy(&cmp.stdout);
    let row = text
        .lines()
        .find(|l| l.starts_with("status"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(
        row.contains(" ok") && row.contains("exit 4: no command over the limit"),
        "{row}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}

/// The supervisor's "at t = X s" of a death, from its stderr.
fn death_time(stderr: &str, name: &str) -> f64 {
    let line = stderr
        .lines()
        .find(|l| l.contains(&format!("the {name} service")) && l.contains(" at t = "))
        .unwrap_or_else(|| panic!("no death of the {name} reported: {stderr}"));
    let t = line.split(" at t = ").nth(1).unwrap();
    t.split(' ').next().unwrap().parse().unwrap()
}

/// A 6 s realtime run whose `name` service is killed 1.73 s after 500 rows are on disk: a
/// moment that has nothing to do with when the recorder last wrote. Also returns the
/// time from the kill to the end of `auv run`.
fn run_and_kill(v: &str, dir: &std::path::Path, name: &str) -> (std::process::Output, Duration) {
    // Without restarts (tests/faults.rs has them): what a death does to the run.
    let mut args = realtime(v, "6");
    args.extend(["--restart".to_string(), "never".to_string()]);
    let run = spawn_in(dir, &strs(&args));
    let pid = wait_for_pid(v, name, Duration::from_secs(10));
    wait_for_lines(&dir.join("trajectory.csv"), 500, Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(1730));
    signal(pid, libc::SIGKILL);
    let killed = std::time::Instant::now();
    let out = run.wait_with_output().unwrap();
    (out, killed.elapsed())
}

#[test]
fn a_killed_recorder_loses_at_most_100_ms_and_the_run_still_has_a_summary() {
    let _serial = serial();
    let v = vehicle("reckill");
    let dir = tmp("reckill");
    let (out, _) = run_and_kill(&v, &dir, "recorder");
    let (err, stdout) = (stderr_of(&out), String::from_utf8_lossy(&out.stdout));
    assert_eq!(out.status.code(), Some(3), "{err}");
    // Seen by the supervisor within 10 ms of the kill, so this bounds the loss from above.
    let t_kill = death_time(&err, "recorder");
    let rows = csv_lines(&dir.join("trajectory.csv")).len();
    let lost_ms = t_kill * 1e3 - rows as f64;
    assert!(
        lost_ms <= 100.0,
        "{rows} rows on disk, killed at t = {t_kill} s: {lost_ms} ms lost"
    );
    let s = summary(&dir);
    assert_eq!(s["complete"], false);
    assert!(
        s["incomplete_reason"].as_str().unwrap().contains("SIGKILL"),
        "{s}"
    );
    assert_eq!(s["ticks"].as_u64().unwrap() as usize, rows);
    assert!(s["rms_error"].is_array() && s["services"]["plant"]["ticks"].as_u64().unwrap() > 0);
    assert!(stdout.contains("INCOMPLETE"), "{stdout}");
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_plant_dying_stops_the_rest_at_once() {
    let _serial = serial();
    let v = vehicle("plantkill");
    let dir = tmp("plantkill");
    let (out, stopped_after) = run_and_kill(&v, &dir, "plant");
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("the plant service"), "{err}");
    // From the kill to the end of `auv run`: the failsafe wait (20 + 50 ms), then the
    // others stop together (measured: README). Before, the controller and the
    // disturbance lingered 2 s each for the recorder, one after the other: more than 4 s.
    // The bound is loose because CI is noisy.
    assert!(
        stopped_after < Duration::from_millis(2500),
        "auv run ended {stopped_after:?} after the plant's death"
    );
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A stopped recorder is seen by its own heartbeats (matched by pid), not covered by
/// anyone else's: the supervisor names it, kills it, and still leaves a summary.
#[test]
fn a_stopped_recorder_is_detected() {
    let _serial = serial();
    let v = vehicle("recstop");
    let dir = tmp("recstop");
    let mut args = realtime(&v, "10");
    args.extend(["--restart".to_string(), "never".to_string()]);
    let run = spawn_in(&dir, &strs(&args));
    let pid = wait_for_pid(&v, "recorder", Duration::from_secs(10));
    wait_for_lines(&dir.join("trajectory.csv"), 500, Duration::from_secs(20));
    signal(pid, libc::SIGSTOP);
    let out = run.wait_with_output().unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains(&format!("the recorder service (pid {pid}) stopped ticking")),
        "{err}"
    );
    let s = summary(&dir);
    assert_eq!(s["complete"], false, "{s}");
    assert!(s["ticks"].as_u64().unwrap() >= 500);
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_bridge_options_are_refused_before_anything_starts() {
    let _serial = serial();
    let v = vehicle("badbridge");
    let lockstep = [
        "run",
        "--clock",
        "lockstep",
        "--duration",
        "1",
        "--vehicle",
        &v,
    ];
    for (opt, value, says) in [
        ("--bridge-rate", "5000", "--bridge-rate 5000: 0 to 1000 Hz"),
        ("--zenoh-listen", "garbage", "not a Zenoh endpoint"),
        ("--zenoh-config", "/nonexistent.json5", "no such file"),
    ] {
        let dir = tmp("badbridge");
        let mut args = lockstep.to_vec();
        args.extend([opt, value]);
        let out = output_in(&dir, &args);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(1), "{opt}: {err}");
        assert!(
            err.contains(says) && err.lines().count() == 1,
            "{opt}: {err}"
        );
        assert!(!dir.exists(), "{opt}: nothing was started or written");
    }

    // A port another process holds: the bridge cannot listen, the run does not start, and
    // the directory is left as it was (the same --out works next time).
    let holder = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let held = format!("tcp/127.0.0.1:{}", holder.local_addr().unwrap().port());
    let dir = tmp("badbridge-port");
    let mut args = lockstep.to_vec();
    args.extend(["--zenoh-listen", &held]);
    let out = output_in(&dir, &args);
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("Address already in use") && err.contains("the run was not started"),
        "{err}"
    );
    assert!(!dir.join("trajectory.csv").exists());
    assert_no_leftovers(&v);

    // Not required: a warning, and the run goes on without it.
    let scenario = tmp("badbridge.toml");
    let paper = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/scenarios/paper.toml"
    ))
    .unwrap();
    std::fs::write(&scenario, format!("{paper}\n[bridge]\nrequired = false\n")).unwrap();
    let scenario = scenario.display().to_string();
    let mut args = lockstep.to_vec();
    args.extend(["--scenario", &scenario, "--zenoh-listen", &held]);
    let out = output_in(&dir, &args);
    let err = stderr_of(&out);
    assert_ok(&out);
    assert!(
        err.contains("warning") && err.contains("bridge.required = false"),
        "{err}"
    );
    assert_eq!(summary(&dir)["ticks"], 1000);
    drop(holder);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&scenario);
}

/// A run refused before it starts leaves nothing behind in the working directory, and a
/// directory error is one line.
#[test]
fn a_refused_run_leaves_no_litter() {
    let _serial = serial();
    let cwd = tmp("litter");
    std::fs::create_dir_all(&cwd).unwrap();
    let v = vehicle("litter");
    let out = auv()
        .current_dir(&cwd)
        .args([
            "run",
            "--bridge-rate",
            "5000",
            "--duration",
            "1",
            "--vehicle",
            &v,
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", stderr_of(&out));
    let left: Vec<_> = std::fs::read_dir(&cwd)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    // Successful runs keep their default directory.
    let ok = auv()
        .current_dir(&cwd)
        .args(["sim", "--duration", "0.01", "--record", "csv"])
        .output()
        .unwrap();
    assert_ok(&ok);
    assert_eq!(std::fs::read_dir(cwd.join("runs")).unwrap().count(), 1);

    let sim = output_in(
        std::path::Path::new("/dev/null"),
        &["sim", "--duration", "0.01"],
    );
    let err = stderr_of(&sim);
    assert_eq!(sim.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert_eq!(err.matches("os error").count(), 1, "the cause once: {err}");
    let _ = std::fs::remove_dir_all(&cwd);
}
