//! Helpers of the process-level tests: the real `auv` binary, unique vehicle ids (so tests
//! running in parallel never share shared memory), and readers of a run directory.
#![allow(dead_code)]

pub mod invariants;
pub mod sitl;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

pub fn auv() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_auv"));
    c.env(
        "AUV_LOG",
        "warn,zenoh=error,zenoh_transport=error,zenoh_link_tcp=error",
    );
    // An armed vehicle run insists on real time (`--rt strict`); on a host that grants no
    // SCHED_FIFO (a container without CAP_SYS_NICE) the tests fly with `--rt warn`, and
    // `tests/preflight.rs` tests both ways where it can.
    if !fifo_granted() {
        c.env("AUV_RT", "warn");
    }
    c
}

/// Whether this host grants SCHED_FIFO to a process of ours (`chrt -f 1 true`).
pub fn fifo_granted() -> bool {
    static GRANTED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *GRANTED.get_or_init(|| {
        Command::new("chrt")
            .args(["-f", "1", "true"])
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

/// A vehicle id of its own for each test.
pub fn vehicle(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auv-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json"))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    serde_json::from_str(&text).unwrap()
}

pub fn csv_lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect()
}

/// The pid of `auv service <name> ... --vehicle <vehicle>`, found in /proc.
pub fn service_pid(vehicle: &str, name: &str) -> Option<i32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let has = |w: &str| args.iter().any(|a| a == w);
        if args.len() > 3 && args[1] == "service" && args[2] == name && has(vehicle) {
            return Some(pid);
        }
    }
    None
}

pub fn wait_for_pid(vehicle: &str, name: &str, timeout: Duration) -> i32 {
    let t0 = Instant::now();
    loop {
        if let Some(p) = service_pid(vehicle, name) {
            return p;
        }
        assert!(
            t0.elapsed() < timeout,
            "the {name} service of {vehicle} did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// No iceoryx2 service of this vehicle is left.
pub fn assert_no_leftovers(vehicle: &str) {
    let prefix = auv_shared::runtime::names::Topics::new(vehicle);
    let left = auv_shared::runtime::bus::services_with_prefix(prefix.prefix());
    assert!(left.is_empty(), "iceoryx2 services left behind: {left:?}");
    let nodes = auv_shared::runtime::bus::live_nodes(
        &auv_shared::runtime::names::Topics::node_name(vehicle, ""),
    );
    assert!(nodes.is_empty(), "nodes left: {nodes:?}");
}

/// `auv <args> --out <dir>`, run to the end.
pub fn output_in(dir: &Path, args: &[&str]) -> std::process::Output {
    auv().args(args).arg("--out").arg(dir).output().unwrap()
}

/// Fails unless a realtime `auv run` completed: exit 0, or 4 when the host stalled the
/// plant long enough for the failsafe to cover more than the limit of its ticks (a
/// 100 ms stall of a 4 s run on a loaded 2-core machine does that; what the run is held
/// to is tested in `tests/hardening.rs`, not by every realtime test).
pub fn assert_completed(out: &std::process::Output) {
    let degraded = out.status.code() == Some(4)
        && String::from_utf8_lossy(&out.stderr).contains("no admitted command on");
    if !degraded {
        assert_ok(out);
    }
}

/// Fails with the command's stdout and stderr unless it succeeded.
pub fn assert_ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `auv <args> --out <dir>` started in the background, its output piped.
pub fn spawn_in(dir: &Path, args: &[&str]) -> std::process::Child {
    auv()
        .args(args)
        .arg("--out")
        .arg(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait until `path` has at least `n` lines (a recording in progress).
pub fn wait_for_lines(path: &Path, n: usize, timeout: Duration) {
    let t0 = Instant::now();
    while std::fs::read(path)
        .map(|b| b.iter().filter(|c| **c == b'\n').count())
        .unwrap_or(0)
        < n
    {
        assert!(
            t0.elapsed() < timeout,
            "{} did not reach {n} lines",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A loopback TCP port that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A loopback UDP port that was free a moment ago.
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

pub fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Send `sig` to `pid` (a process of this test).
pub fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2) on a pid this test started or found; no memory is involved.
    assert_eq!(unsafe { libc::kill(pid, sig) }, 0, "kill({pid}, {sig})");
}

/// A Zenoh TCP endpoint on loopback.
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

pub fn json(line: &str) -> serde_json::Value {
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"))
}

/// Tests of one binary that measure a realtime stack run one at a time (each would be
/// measured by the others' load too).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// `&str`s of `v`.
pub fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// `auv run` of `v` without the bridge, on `clock`, for `seconds`, with `faults`.
pub fn run_args(v: &str, clock: &str, seconds: &str, faults: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "run",
        "--no-bridge",
        "--clock",
        clock,
        "--duration",
        seconds,
        "--vehicle",
        v,
    ]
    .map(String::from)
    .to_vec();
    for f in faults {
        a.extend(["--fault".to_string(), f.to_string()]);
    }
    a
}

/// Whether two files hold the same bytes (a file that cannot be read differs).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::read(a), std::fs::read(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// RMS position and attitude error of trajectory.csv over [from, to] s.
pub fn rms(dir: &Path, from: f64, to: f64) -> (f64, f64) {
    let (mut p, mut a, mut n) = (0.0, 0.0, 0.0);
    for line in csv_lines(&dir.join("trajectory.csv")) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        if v[0] < from || v[0] > to {
            continue;
        }
        p += (0..3).map(|i| (v[1 + i] - v[13 + i]).powi(2)).sum::<f64>();
        a += (3..6).map(|i| (v[1 + i] - v[13 + i]).powi(2)).sum::<f64>();
        n += 1.0;
    }
    ((p / n).sqrt(), (a / n).sqrt())
}

/// CLOCK_MONOTONIC (ns), the clock the services and `auv sitl --events` stamp with.
pub fn mono_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// `auv run` of `heavy-current` on the robust law, realtime, against the vehicle at
/// `link`, into `out`, with `extra` options.
pub fn vehicle_run(v: &str, link: &str, seconds: &str, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = run_args(v, "realtime", seconds, &[]);
    a.extend(
        [
            "--scenario",
            "heavy-current",
            "--controller",
            "pid-ftsmc-robust",
            "--vehicle-link",
            link,
            "--out",
        ]
        .map(String::from),
    );
    a.push(out.display().to_string());
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// The parameter lines of `deploy/ardusub/auv.parm` (`NAME VALUE`, comments dropped).
pub fn shipped_parameters() -> Vec<String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/ardusub/auv.parm");
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(String::from)
        .collect()
}

/// The verdict of check `name` in a preflight report (`preflight.json`, `--json`).
pub fn preflight_verdict<'a>(report: &'a serde_json::Value, name: &str) -> &'a str {
    report["checks"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["name"] == name))
        .and_then(|c| c["verdict"].as_str())
        .unwrap_or_else(|| panic!("no check {name}: {report}"))
}

/// A preflight of ArduSub's defaults (its own SITL's, or `auv sitl`'s): it passes with
/// warnings, the override time, the pilot timeout and the two stream rates among them,
/// and every check that is not a pass says the `param set` that fixes it.
pub fn assert_ardusub_defaults_named(report: &serde_json::Value) {
    assert_eq!(report["outcome"], "warnings", "{report}");
    for name in [
        "RC_OVERRIDE_TIME",
        "FS_PILOT_TIMEOUT",
        "MAV1_EXTRA1",
        "MAV1_POSITION",
    ] {
        assert_eq!(preflight_verdict(report, name), "warn", "{name}");
    }
    for c in report["checks"].as_array().unwrap() {
        if c["verdict"] != "pass" {
            assert!(c["fix"].as_str().unwrap().contains("param set"), "{c}");
        }
    }
}

/// A signing key file holding `key`, mode 600 (as a key file must be), in the tests'
/// scratch directory.
pub fn key_file(name: &str, key: &[u8]) -> PathBuf {
    use std::os::unix::fs::OpenOptionsExt;
    let path = tmp(&format!("{name}.key"));
    let _ = std::fs::remove_file(&path);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)
        .unwrap();
    std::io::Write::write_all(&mut f, key).unwrap();
    path
}

/// The count after `what` in `line` (the sitl's last line says what it ignored).
pub fn count_after(line: &str, what: &str) -> u64 {
    let at = line
        .find(what)
        .unwrap_or_else(|| panic!("no {what:?} in {line}"));
    line[at + what.len()..]
        .trim_start()
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count after {what:?} in {line}"))
}

/// Whether `pattern` is in `path` within `timeout` (polled).
pub fn wait_for_text(path: &Path, pattern: &str, timeout: Duration) -> bool {
    let until = Instant::now() + timeout;
    loop {
        if std::fs::read_to_string(path).is_ok_and(|t| t.contains(pattern)) {
            return true;
        }
        if Instant::now() >= until {
            return false;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}
