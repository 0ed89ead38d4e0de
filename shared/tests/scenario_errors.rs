//! A malformed scenario names the file, the line and the key.

use auv_shared::scenario::{self, builtin_names, ControllerKind, Evaluation, ScenarioError};

const GOOD: &str = r#"duration_s = 5.0

[controller]
kind = "pid-ftsmc"

[controller.pid_ftsmc]
kp = [275.0, 275.0, 275.0, 25.0, 25.0, 25.0]
ki = [0.5, 0.5, 0.5, 0.1, 0.1, 0.1]
k1 = [50.0, 50.0, 50.0, 10.0, 10.0, 10.0]
k2 = [12.0, 12.0, 12.0, 8.0, 8.0, 8.0]
k3 = [300.0, 300.0, 300.0, 88.0, 88.0, 88.0]
a = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
"#;

fn err(src: &str) -> (String, usize, String, String) {
    match scenario::parse(src, "x.toml", "x") {
        Err(ScenarioError::Invalid {
            file,
            line,
            key,
            message,
        }) => (file, line, key, message),
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

#[test]
fn every_builtin_loads_and_the_defaults_are_the_sheet() {
    for name in builtin_names() {
        let s = scenario::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, name);
    }
    let paper = scenario::load("paper").unwrap();
    assert_eq!(paper.evaluation, Evaluation::Tick);
    assert_eq!(
        paper.actuator.limits().tau_max,
        Some([113.0, 113.0, 160.0, 30.0, 30.0, 30.0])
    );
    assert_eq!(paper.controller.kind, ControllerKind::PidFtsmc);
    assert_eq!(paper.vehicle.z_g, 0.02);
    let exact = scenario::load("paper-exact").unwrap();
    assert_eq!(
        (exact.evaluation, exact.actuator.limits().tau_max),
        (Evaluation::Stage, None)
    );
}

#[test]
fn a_minimal_file_parses() {
    let s = scenario::parse(GOOD, "x.toml", "x").unwrap();
    assert_eq!(s.name, "x");
    assert_eq!(s.controller.pid_ftsmc.unwrap().alpha, 1.5);
}

#[test]
fn unknown_key_names_line_and_key() {
    let src = GOOD.replace("kp = ", "kP = ");
    let (file, line, key, message) = err(&src);
    assert_eq!((file.as_str(), line), ("x.toml", 7));
    assert!(key.contains("controller.pid_ftsmc"), "{key}");
    assert!(
        message.contains("kP") && message.contains("kp"),
        "{message}"
    );
}

#[test]
fn wrong_vector_length_names_line_and_key() {
    let src = GOOD.replace(
        "k2 = [12.0, 12.0, 12.0, 8.0, 8.0, 8.0]",
        "k2 = [12.0, 12.0, 8.0, 8.0, 8.0]",
    );
    let (_, line, key, message) = err(&src);
    assert_eq!(line, 10);
    assert_eq!(key, "controller.pid_ftsmc.k2");
    assert!(
        message.contains("length 5") || message.contains("5 elements"),
        "{message}"
    );
}

#[test]
fn missing_value_names_the_key() {
    let src = GOOD.replace("a = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n", "");
    let (_, line, key, message) = err(&src);
    assert!(message.contains("missing field `a`"), "{message}");
    assert!(key.contains("controller.pid_ftsmc"), "{key}");
    assert!(line >= 6, "line {line}");
}

#[test]
fn wrong_type_names_line_and_key() {
    let src = GOOD.replace("duration_s = 5.0", "duration_s = \"long\"");
    let (_, line, key, _) = err(&src);
    assert_eq!((line, key.as_str()), (1, "duration_s"));
}

#[test]
fn out_of_range_values_name_line_and_key() {
    let src = format!("{GOOD}alpha = 0.9\n");
    let (_, line, key, message) = err(&src);
    assert_eq!((line, key.as_str()), (13, "controller.pid_ftsmc.alpha"));
    assert!(message.contains("alpha > 1"), "{message}");

    let src = format!("{GOOD}\n[actuator]\ntau_max = [113.0, 113.0, -1.0, 30.0, 30.0, 30.0]\n");
    let (_, line, key, _) = err(&src);
    assert_eq!((line, key.as_str()), (15, "actuator.tau_max"));

    let src = GOOD.replace("kind = \"pid-ftsmc\"", "kind = \"ctc\"");
    let (_, line, key, message) = err(&src);
    assert_eq!((line, key.as_str()), (3, "controller"));
    assert!(message.contains("[controller.ctc]"), "{message}");
}

#[test]
fn unknown_kind_and_bad_syntax_are_errors_not_panics() {
    let (_, line, key, message) = err(&GOOD.replace("\"pid-ftsmc\"", "\"pid\""));
    assert_eq!((line, key.as_str()), (4, "controller.kind"));
    assert!(message.contains("pid-ftsmc"), "{message}");
    let (_, line, _, _) = err("duration_s = 5.0\n[controller\nkind = 1\n");
    assert_eq!(line, 2);
}

#[test]
fn a_missing_file_and_an_unknown_name_are_clear() {
    let e = scenario::load("no-such-scenario").unwrap_err().to_string();
    assert!(
        e.contains("no-such-scenario") && e.contains("paper-exact"),
        "{e}"
    );
    let e = scenario::load("/nonexistent/dir/x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/dir/x.toml"), "{e}");
}

#[test]
fn the_error_message_reads_file_line_key() {
    let e = scenario::parse(
        &GOOD.replace("kp = ", "kP = "),
        "deploy/scenarios/x.toml",
        "x",
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with("scenario deploy/scenarios/x.toml:7: key "),
        "{text}"
    );
}
