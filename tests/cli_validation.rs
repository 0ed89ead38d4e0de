//! A scenario that would crash or mislead a run is refused by `auv sim` and `auv run`
//! before anything starts: exit status 1, one line naming `file:line` and the key, no
//! backtrace, no run directory. Usage errors exit 64; `--help` exits 0.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{auv, tmp, vehicle};

const PAPER: &str = include_str!("../deploy/scenarios/paper.toml");

/// paper.toml with `extra` appended.
fn paper_with(extra: &str) -> String {
    format!("{PAPER}\n{extra}\n")
}

/// A directory of its own holding `bad.toml` (`src`), and the line of `bad.toml` that
/// starts with `needle`.
fn scenario_file(test: &str, src: &str, needle: &str) -> (PathBuf, PathBuf, usize) {
    let dir = tmp(&format!("validation-{test}"));
    std::fs::create_dir_all(&dir).unwrap();
    let line = src
        .lines()
        .position(|l| l.starts_with(needle))
        .unwrap_or_else(|| panic!("{needle:?} not in the scenario"))
        + 1;
    let path = dir.join("bad.toml");
    std::fs::write(&path, src).unwrap();
    (dir, path, line)
}

/// `auv <args>` run in `dir` (so a default `runs/` would land there) with `--out
/// dir/out`.
fn run_in(dir: &Path, args: &[&str]) -> Output {
    auv()
        .current_dir(dir)
        .args(args)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap()
}

/// Exit 1, one line on stderr containing `expected`, no panic, and nothing created in
/// `dir` but the scenario file.
fn assert_refused(dir: &Path, out: &Output, expected: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    assert!(stderr.starts_with("auv: "), "{stderr}");
    assert!(
        stderr.contains(expected),
        "expected {expected:?} in: {stderr}"
    );
    assert!(
        !stderr.contains("panicked") && !stderr.contains("backtrace"),
        "{stderr}"
    );
    let mut made: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "bad.toml")
        .collect();
    made.sort();
    assert!(made.is_empty(), "created before refusing: {made:?}");
}

/// Both `auv sim` and `auv run --clock lockstep --no-bridge` refuse the scenario `src`
/// at the line starting with `needle`, naming `key`.
fn both_refuse(test: &str, src: &str, needle: &str, key: &str) {
    let (dir, path, line) = scenario_file(test, src, needle);
    let path_s = path.to_str().unwrap();
    let expected = format!("{path_s}:{line}: key {key}: ");

    let out = run_in(&dir, &["sim", "--scenario", path_s]);
    assert_refused(&dir, &out, &expected);

    let v = vehicle(test);
    let out = run_in(
        &dir,
        &[
            "run",
            "--clock",
            "lockstep",
            "--no-bridge",
            "--vehicle",
            &v,
            "--scenario",
            path_s,
        ],
    );
    assert_refused(&dir, &out, &expected);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cpu_the_machine_does_not_have_is_refused() {
    both_refuse(
        "cpu",
        &paper_with("[runtime]\ncpu = 1024"),
        "cpu =",
        "runtime.cpu",
    );
}

/// The adversarial pass's controller that faulted on every tick (kp = 1e308 overflows to
/// inf): `auv run` reported it as a success; now it never starts.
#[test]
fn a_gain_that_overflows_the_controller_is_refused() {
    both_refuse(
        "kp-huge",
        &PAPER.replace(
            "kp = [275.0, 275.0, 275.0, 25.0, 25.0, 25.0]",
            "kp = [1e308, 275.0, 275.0, 25.0, 25.0, 25.0]",
        ),
        "kp = [1e308",
        "controller.pid_ftsmc.kp",
    );
}

#[test]
fn an_infinite_mass_is_refused() {
    both_refuse(
        "m-inf",
        &paper_with("[vehicle]\nm = inf"),
        "m =",
        "vehicle.m",
    );
}

#[test]
fn a_nan_centre_of_gravity_is_refused() {
    both_refuse(
        "zg-nan",
        &paper_with("[vehicle]\nz_g = nan"),
        "z_g =",
        "vehicle.z_g",
    );
}

#[test]
fn an_added_mass_that_makes_m_indefinite_is_refused() {
    both_refuse(
        "added-mass",
        &paper_with("[vehicle]\nadded_mass = [-5.5, -12.7, 20.0, -0.12, -0.12, -0.12]"),
        "added_mass",
        "vehicle.added_mass",
    );
}

#[test]
fn a_duration_shorter_than_a_tick_is_refused() {
    // In the file: its line and key.
    both_refuse(
        "duration-file",
        &PAPER.replace("duration_s = 60.0", "duration_s = 0.0004"),
        "duration_s",
        "duration_s",
    );
}

#[test]
fn a_duration_option_shorter_than_a_tick_is_refused() {
    let dir = tmp("validation-duration-option");
    std::fs::create_dir_all(&dir).unwrap();
    let expected = "--duration 0.0004: key duration_s: ";
    let out = run_in(&dir, &["sim", "--duration", "0.0004"]);
    assert_refused(&dir, &out, expected);
    let v = vehicle("duration-option");
    let out = run_in(
        &dir,
        &[
            "run",
            "--clock",
            "lockstep",
            "--no-bridge",
            "--vehicle",
            &v,
            "--duration",
            "0.0004",
        ],
    );
    assert_refused(&dir, &out, expected);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--ramp`, `--position-wait` and `auv sitl --ekf-delay` out of range or not finite:
/// one line naming the flag, nothing made.
#[test]
fn a_ramp_a_position_wait_or_an_ekf_delay_out_of_range_is_refused() {
    let dir = tmp("validation-ramp");
    std::fs::create_dir_all(&dir).unwrap();
    for bad in ["-1", "nan", "inf", "1e9"] {
        let out = run_in(&dir, &["sim", &format!("--ramp={bad}")]);
        assert_refused(&dir, &out, "key reference.ramp_s: ");
    }
    let v = vehicle("ramp-wait");
    for bad in ["-1", "nan", "1e9"] {
        let out = run_in(
            &dir,
            &[
                "run",
                "--no-bridge",
                "--vehicle",
                &v,
                "--scenario",
                "heavy",
                "--vehicle-link",
                "udpout:127.0.0.1:9",
                &format!("--position-wait={bad}"),
            ],
        );
        assert_refused(&dir, &out, "--position-wait");
    }
    for bad in ["-1", "nan", "1e9"] {
        let out = auv()
            .current_dir(&dir)
            .args(["sitl", "--scenario", "heavy", &format!("--ekf-delay={bad}")])
            .output()
            .unwrap();
        assert_refused(&dir, &out, "--ekf-delay");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn usage_errors_exit_64_and_help_exits_0() {
    for args in [&["sim", "--bogus"][..], &["run", "--clock", "never"]] {
        let out = auv().args(args).output().unwrap();
        assert_eq!(
            out.status.code(),
            Some(64),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.starts_with("error: "), "{stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    for args in [&["--help"][..], &["sim", "--help"], &["run", "--help"]] {
        let out = auv().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

/// `auv versus` on an instance whose ports another process holds (a second `auv versus`,
/// an ArduSub SITL started by hand) is refused before anything starts: its ground
/// station would fly someone else's vehicle. And without a SITL binary, one line.
#[test]
fn versus_refuses_taken_ports_and_a_missing_sitl() {
    let dir = tmp("versus-ports");
    std::fs::create_dir_all(&dir).unwrap();
    let bin = dir.join("ardusub");
    std::fs::write(&bin, "not run").unwrap();
    std::fs::write(dir.join("sub-6dof.parm"), "FRAME_CONFIG 2\n").unwrap();
    // Instance 85: SERIAL0 on 6610.
    let _held = std::net::TcpListener::bind(("127.0.0.1", 6610)).unwrap();
    let out = auv()
        .args(["versus", "--instance", "85", "--ardusub"])
        .arg(&bin)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("TCP port 6610 is taken"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    // An earlier run in --out: refused at once (not after three SITLs have booted).
    let earlier = dir.join("again/runs/auv");
    std::fs::create_dir_all(&earlier).unwrap();
    std::fs::write(earlier.join("summary.json"), "{}").unwrap();
    let out = auv()
        .args(["versus", "--instance", "86", "--ardusub"])
        .arg(&bin)
        .arg("--out")
        .arg(dir.join("again"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("--overwrite"), "{err}");
    let out = auv()
        .args(["versus", "--ardusub"])
        .arg(dir.join("nothing-here"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no such file"), "{err}");
}
