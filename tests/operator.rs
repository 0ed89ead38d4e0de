//! What the operator sees (issue 25): notes a person needs at the end of a run, and no
//! ANSI colour where nobody reads it in colour.

mod common;

use common::*;

/// The paper's law on the Heavy's lagging thrusters turns the vehicle over: the run says
/// so in one line, and names what flies it; a run that keeps its attitude says nothing.
#[test]
fn a_run_that_loses_its_attitude_says_so_and_one_that_keeps_it_does_not() {
    let dir = tmp("sim-attitude-lost");
    let out = output_in(
        &dir,
        &[
            "sim",
            "--scenario",
            "heavy-noisy",
            "--duration",
            "15",
            "--record",
            "csv",
        ],
    );
    assert_ok(&out);
    let err = stderr_of(&out);
    assert!(
        err.contains("lost its attitude") && err.contains("--controller pid-ftsmc-robust"),
        "{err}"
    );
    // The same from the stack (lockstep: the same numbers).
    let dir = tmp("run-attitude-lost");
    let v = vehicle("attitude");
    let out = output_in(
        &dir,
        &[
            "run",
            "--clock",
            "lockstep",
            "--no-bridge",
            "--vehicle",
            &v,
            "--scenario",
            "heavy-noisy",
            "--duration",
            "15",
        ],
    );
    assert_ok(&out);
    let err = stderr_of(&out);
    assert!(
        err.contains("lost its attitude") && err.contains("--controller pid-ftsmc-robust"),
        "{err}"
    );
    let dir = tmp("sim-attitude-kept");
    let out = output_in(
        &dir,
        &[
            "sim",
            "--scenario",
            "paper",
            "--duration",
            "15",
            "--record",
            "csv",
        ],
    );
    assert_ok(&out);
    assert!(!stderr_of(&out).contains("attitude"), "{}", stderr_of(&out));
}

/// No ANSI colour where stderr is not a terminal (a file, a pipe, a CI log), whatever
/// logs: the bridge's warning about its key is one (before: `ESC[33m WARN`).
#[test]
fn no_colour_off_a_terminal() {
    let dir = tmp("sim-no-colour");
    let v = vehicle("nocolour");
    let out = output_in(
        &dir,
        &[
            "run",
            "--clock",
            "lockstep",
            "--duration",
            "0.3",
            "--vehicle",
            &v,
        ],
    );
    assert_ok(&out);
    let err = stderr_of(&out);
    assert!(err.contains("WARN"), "a warning is logged: {err}");
    assert!(
        !err.contains('\u{1b}'),
        "ANSI escapes off a terminal: {err:?}"
    );
    assert_no_leftovers(&v);
}

/// The summary's tables say their units: the axis rows name theirs, a line says what
/// each column is in, and the bridge (no tick deadline) shows no column of zeros.
#[test]
fn the_summary_tables_say_their_units_and_the_bridge_no_false_zeros() {
    let dir = tmp("operator-units");
    let v = vehicle("units");
    let out = output_in(
        &dir,
        &[
            "run",
            "--clock",
            "lockstep",
            "--duration",
            "0.3",
            "--vehicle",
            &v,
        ],
    );
    assert_ok(&out);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    for axis in ["x [m]", "z [m]", "phi [rad]", "psi [rad]"] {
        assert!(text.lines().any(|l| l.starts_with(axis)), "{axis}: {text}");
    }
    assert!(text.contains("tau N m"), "{text}");
    let bridge = text
        .lines()
        .find(|l| l.starts_with("bridge "))
        .unwrap_or_else(|| panic!("no bridge row: {text}"));
    let cells: Vec<&str> = bridge.split_whitespace().collect();
    assert_eq!(&cells[2..6], ["-", "-", "-", "-"], "{bridge}");
    assert!(!bridge.contains("0.0us"), "{bridge}");
    assert_no_leftovers(&v);
}
