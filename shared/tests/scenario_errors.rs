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

/// `GOOD` with `extra` appended, and the 1-based line of the first line of `src` that
/// starts with `needle`.
fn with(extra: &str) -> String {
    format!("{GOOD}\n{extra}\n")
}

fn line_starting(src: &str, needle: &str) -> usize {
    src.lines()
        .position(|l| l.starts_with(needle))
        .unwrap_or_else(|| panic!("{needle:?} not in the source"))
        + 1
}

/// The error names the line that starts with `needle` and exactly the key `key`.
fn assert_rejected(src: &str, needle: &str, key: &str) -> String {
    let (file, line, k, message) = err(src);
    assert_eq!(
        (file.as_str(), line, k.as_str()),
        ("x.toml", line_starting(src, needle), key),
        "{message}"
    );
    let text = scenario::parse(src, "x.toml", "x").unwrap_err().to_string();
    assert!(
        text.starts_with(&format!("scenario x.toml:{line}: key {key}: ")) && !text.contains('\n'),
        "{text}"
    );
    message
}

#[test]
fn vehicle_numbers_must_be_finite_and_physical() {
    for (section, needle, key) in [
        ("[vehicle]\nm = inf", "m =", "vehicle.m"),
        ("[vehicle]\nm = nan", "m =", "vehicle.m"),
        ("[vehicle]\nm = 0.0", "m =", "vehicle.m"),
        ("[vehicle]\nm = 2e4", "m =", "vehicle.m"),
        ("[vehicle]\nz_g = nan", "z_g", "vehicle.z_g"),
        ("[vehicle]\nz_g = -inf", "z_g", "vehicle.z_g"),
        ("[vehicle]\nW = -1.0", "W =", "vehicle.W"),
        ("[vehicle]\nB = nan", "B =", "vehicle.B"),
        (
            "[vehicle]\ninertia = [0.16, 0.0, 0.16]",
            "inertia",
            "vehicle.inertia",
        ),
        (
            "[vehicle]\ninertia = [0.16, inf, 0.16]",
            "inertia",
            "vehicle.inertia",
        ),
        (
            "[vehicle]\nadded_mass = [-5.5, -12.7, nan, -0.12, -0.12, -0.12]",
            "added_mass",
            "vehicle.added_mass",
        ),
        (
            "[vehicle]\nlinear_damping = [-4.03, 6.22, -5.18, -0.07, -0.07, -0.07]",
            "linear_damping",
            "vehicle.linear_damping",
        ),
        (
            "[vehicle]\nquadratic_damping = [-18.18, -21.66, -inf, -1.55, -1.55, -1.55]",
            "quadratic_damping",
            "vehicle.quadratic_damping",
        ),
    ] {
        assert_rejected(&with(section), needle, key);
    }
    // Inside the ranges: accepted.
    scenario::parse(
        &with(
            "[vehicle]\nm = 12.0\nz_g = -0.0\nlinear_damping = [0.0, -0.0, -5.0, -0.1, -0.1, -0.1]",
        ),
        "x.toml",
        "x",
    )
    .unwrap();
}

#[test]
fn the_mass_matrix_must_be_symmetric_positive_definite() {
    // m - Z_wdot = 11.5 - 20 < 0: M has a negative eigenvalue.
    let message = assert_rejected(
        &with("[vehicle]\nadded_mass = [-5.5, -12.7, 20.0, -0.12, -0.12, -0.12]"),
        "added_mass",
        "vehicle.added_mass",
    );
    assert!(message.contains("positive definite"), "{message}");
    // M_RB itself fails when m z_g^2 >= I_x: the key is z_g.
    let message = assert_rejected(&with("[vehicle]\nz_g = 1.0"), "z_g", "vehicle.z_g");
    assert!(message.contains("positive definite"), "{message}");
    // A positive added mass that M still carries is accepted.
    scenario::parse(
        &with("[vehicle]\nadded_mass = [1.0, -12.7, -14.57, -0.12, -0.12, -0.12]"),
        "x.toml",
        "x",
    )
    .unwrap();
}

#[test]
fn the_cpu_must_be_one_of_this_machine() {
    let message = assert_rejected(&with("[runtime]\ncpu = 1024"), "cpu", "runtime.cpu");
    assert!(message.contains("1024"), "{message}");
    let n = std::thread::available_parallelism().unwrap().get();
    assert_rejected(
        &with(&format!("[runtime]\ncpu = {}", 4096 + n)),
        "cpu",
        "runtime.cpu",
    );
    scenario::parse(&with("[runtime]\ncpu = 0"), "x.toml", "x").unwrap();
}

#[test]
fn runtime_numbers_are_bounded() {
    for (section, needle, key) in [
        (
            "[runtime]\nstart_timeout_s = 1e300",
            "start_timeout_s",
            "runtime.start_timeout_s",
        ),
        (
            "[runtime]\nstart_timeout_s = nan",
            "start_timeout_s",
            "runtime.start_timeout_s",
        ),
        (
            "[runtime]\ncommand_timeout_ms = nan",
            "command_timeout_ms",
            "runtime.command_timeout_ms",
        ),
        (
            "[runtime]\nstate_timeout_ms = inf",
            "state_timeout_ms",
            "runtime.state_timeout_ms",
        ),
        (
            "[runtime]\nfifo_priority = 100",
            "fifo_priority",
            "runtime.fifo_priority",
        ),
        (
            "[runtime.phase_us]\nrecorder = 1000",
            "recorder",
            "runtime.phase_us.recorder",
        ),
    ] {
        assert_rejected(&with(section), needle, key);
    }
}

#[test]
fn the_initial_state_is_finite_bounded_and_off_the_singularity() {
    for eta in [
        "[0.0, 0.0, 0.0, 0.0, 1.5707963267948966, 0.0]",
        "[0.0, 0.0, 0.0, 0.0, -1.5707963267948966, 0.0]",
        "[0.0, 0.0, 0.0, 0.0, 2.0, 0.0]",
        "[0.0, 0.0, 0.0, 0.0, nan, 0.0]",
        "[1e9, 0.0, 0.0, 0.0, 0.0, 0.0]",
        "[0.0, 0.0, 0.0, inf, 0.0, 0.0]",
    ] {
        assert_rejected(
            &with(&format!("[initial]\neta = {eta}")),
            "eta",
            "initial.eta",
        );
    }
    for nu in [
        "[nan, 0.0, 0.0, 0.0, 0.0, 0.0]",
        "[0.0, 0.0, 0.0, 0.0, 0.0, 1e3]",
    ] {
        assert_rejected(&with(&format!("[initial]\nnu = {nu}")), "nu", "initial.nu");
    }
    scenario::parse(
        &with("[initial]\neta = [1.0, -2.0, 3.0, 0.5, 1.5, -3.0]\nnu = [1.0, 0.0, 0.0, 0.0, 0.0, -1.0]"),
        "x.toml",
        "x",
    )
    .unwrap();
}

#[test]
fn reference_actuator_disturbance_and_metrics_values_are_bounded() {
    for (section, needle, key) in [
        (
            "[reference]\nkind = \"hold\"\neta = [0.0, 0.0, 0.0, 0.0, 1.6, 0.0]",
            "eta",
            "reference.eta",
        ),
        (
            "[reference]\nkind = \"hold\"\neta = [inf, 0.0, 0.0, 0.0, 0.0, 0.0]",
            "eta",
            "reference.eta",
        ),
        (
            "[reference]\nkind = \"paper\"\nramp_s = -1.0",
            "ramp_s",
            "reference.ramp_s",
        ),
        (
            "[reference]\nkind = \"paper\"\nsteps = [[1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]]",
            "steps",
            "reference.steps",
        ),
        (
            // The second step starts inside the first one's ramp.
            "[reference]\nkind = \"steps\"\neta = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]\nramp_s = 5.0\nsteps = [[10.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0], [12.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]]",
            "steps",
            "reference.steps",
        ),
        (
            "[reference]\nkind = \"steps\"\neta = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]\nsteps = [[10.0, 0.0, 0.0, 1.5, 0.0, 1.6, 0.0]]",
            "steps",
            "reference.steps",
        ),
        (
            "[actuator]\ntau_max = [113.0, 113.0, 1e300, 30.0, 30.0, 30.0]",
            "tau_max",
            "actuator.tau_max",
        ),
        (
            "[disturbance]\nkind = \"constant\"\nwrench = [1e300, 0.0, 0.0, 0.0, 0.0, 0.0]",
            "wrench",
            "disturbance.wrench",
        ),
        (
            "[metrics]\nsettle_band = inf",
            "settle_band",
            "metrics.settle_band",
        ),
        (
            "[metrics]\nwindow_s = [0.0, 1e300]",
            "window_s",
            "metrics.window_s",
        ),
    ] {
        assert_rejected(&with(section), needle, key);
    }
}

#[test]
fn controller_gains_are_finite_and_bounded() {
    let src = GOOD.replace("kp = [275.0,", "kp = [1e300,");
    assert_rejected(&src, "kp", "controller.pid_ftsmc.kp");
    assert_rejected(
        &format!("{GOOD}eps = nan\n"),
        "eps",
        "controller.pid_ftsmc.eps",
    );
    assert_rejected(
        &format!("{GOOD}eps = 2.0\n"),
        "eps",
        "controller.pid_ftsmc.eps",
    );
    assert_rejected(
        &format!("{GOOD}alpha = 50.0\n"),
        "alpha",
        "controller.pid_ftsmc.alpha",
    );
    assert_rejected(
        &format!("{GOOD}gamma = nan\n"),
        "gamma",
        "controller.pid_ftsmc.gamma",
    );
}

#[test]
fn the_duration_is_at_least_one_tick() {
    let message = assert_rejected(
        &GOOD.replace("duration_s = 5.0", "duration_s = 0.0004"),
        "duration_s",
        "duration_s",
    );
    assert!(message.contains("tick"), "{message}");
    let one = scenario::parse(
        &GOOD.replace("duration_s = 5.0", "duration_s = 0.001"),
        "x.toml",
        "x",
    )
    .unwrap();
    assert_eq!(one.duration_s, 0.001);
    assert!(scenario::check_duration(0.0004).is_err());
    assert!(scenario::check_duration(f64::NAN).is_err());
    assert!(scenario::check_duration(0.001).is_ok());
}

#[test]
fn the_name_cannot_leave_the_runs_directory() {
    // TOML strings, as written in the file.
    for name in [
        r#""../../etc""#,
        r#""a/b""#,
        r#"'..'"#,
        r#""bad\u001b[31mname""#,
        r#""""#,
    ] {
        let src = format!("name = {name}\n{GOOD}");
        if name == r#""""# {
            // An empty name is the file's stem.
            assert_eq!(scenario::parse(&src, "x.toml", "x").unwrap().name, "x");
            continue;
        }
        assert_rejected(&src, "name", "name");
    }
}

#[test]
fn an_error_about_a_strange_key_is_still_one_line() {
    let src = GOOD.replace("kp = ", "\"k\\np\\u001b[2J\" = ");
    let text = scenario::parse(&src, "x.toml", "x")
        .unwrap_err()
        .to_string();
    assert!(text.starts_with("scenario x.toml:7: key "), "{text}");
    assert!(!text.chars().any(char::is_control), "{text:?}");
}

#[test]
fn a_multi_line_toml_message_is_joined_on_one_line() {
    let src = format!("{GOOD}\n[controller.pid_ftsmc]\nalpha = 2.0\n");
    let text = scenario::parse(&src, "x.toml", "x")
        .unwrap_err()
        .to_string();
    assert!(text.starts_with("scenario x.toml:"), "{text}");
    assert!(!text.chars().any(char::is_control), "{text:?}");
    assert!(text.contains("duplicate key"), "{text}");
}

#[test]
fn recording_formats_are_csv_and_or_one_mcap() {
    for src in [
        "[recording]\nformats = []",
        "[recording]\nformats = [\"csv\", \"png\"]",
        "[recording]\nformats = [\"mcap\", \"mcap-json\"]",
    ] {
        let message = assert_rejected(&with(src), "formats", "recording.formats");
        assert!(
            message.contains("\"csv\" and/or one of \"mcap\", \"mcap-json\""),
            "{message}"
        );
    }
    let s = scenario::parse(
        &with("[recording]\nformats = [\"mcap-json\"]"),
        "x.toml",
        "x",
    )
    .unwrap();
    assert!(s.recording.wants("mcap-json") && !s.recording.wants("mcap"));
    let s = scenario::parse(&with("[recording]\nformats = [\"mcap\"]"), "x.toml", "x").unwrap();
    assert!(s.recording.wants("mcap") && !s.recording.wants("csv"));
    let s = scenario::parse(GOOD, "x.toml", "x").unwrap();
    assert!(s.recording.wants("mcap") && s.recording.wants("csv"));
}

#[test]
fn ros2_values_are_bounded_and_named() {
    for (section, needle, key) in [
        ("[bridge.ros2]\nrate = nan", "rate", "bridge.ros2.rate"),
        ("[bridge.ros2]\nrate = 0.0", "rate", "bridge.ros2.rate"),
        ("[bridge.ros2]\nrate = 1e9", "rate", "bridge.ros2.rate"),
        (
            "[bridge.ros2]\ndomain_id = 233",
            "domain_id",
            "bridge.ros2.domain_id",
        ),
        (
            "[bridge.ros2]\ndiagnostics_rate = inf",
            "diagnostics_rate",
            "bridge.ros2.diagnostics_rate",
        ),
        (
            "[bridge.ros2]\nconnect = \"nowhere\"",
            "connect",
            "bridge.ros2.connect",
        ),
        (
            "[bridge.ros2]\nconnect = \"tcp/a\\\"b:1\"",
            "connect",
            "bridge.ros2.connect",
        ),
        (
            "[bridge.ros2]\nrouter = \"tcp/x:1\"",
            "router",
            "bridge.ros2.router",
        ),
        (
            "[bridge.ros2]\ndomain_id = -1",
            "domain_id",
            "bridge.ros2.domain_id",
        ),
    ] {
        assert_rejected(&with(section), needle, key);
    }
    // And the defaults pass: the gateway is off, domain 0, 50 Hz.
    let s = scenario::parse(&with("[bridge.ros2]\nenabled = true"), "x.toml", "x").unwrap();
    assert!(s.bridge.ros2.enabled);
    assert_eq!((s.bridge.ros2.domain_id, s.bridge.ros2.rate), (0, 50.0));
}

#[test]
fn the_heavy_the_current_and_the_sensors_name_their_key() {
    let heavy = "[actuator]\nmodel = \"heavy-t200\"\n";
    for (section, needle, key) in [
        ("[actuator]\nmodel = \"heavy\"", "model", "actuator.model"),
        (
            &format!("{heavy}forward_max_n = 0.0") as &str,
            "forward_max_n",
            "actuator.forward_max_n",
        ),
        (
            &format!("{heavy}reverse_max_n = nan"),
            "reverse_max_n",
            "actuator.reverse_max_n",
        ),
        (
            &format!("{heavy}time_constant_s = -0.1"),
            "time_constant_s",
            "actuator.time_constant_s",
        ),
        (
            &format!("{heavy}deadband_n = 45.0"),
            "deadband_n",
            "actuator.deadband_n",
        ),
        (
            &format!("{heavy}rate_max_n_per_s = 0.0"),
            "rate_max_n_per_s",
            "actuator.rate_max_n_per_s",
        ),
        (&format!("{heavy}limit = false"), "limit", "actuator.limit"),
        (
            "[current]\nvelocity = [0.2, inf, 0.0]",
            "velocity",
            "current.velocity",
        ),
        (
            "[current]\nvelocity = [11.0, 0.0, 0.0]",
            "velocity",
            "current.velocity",
        ),
        (
            "[current]\namplitude = [0.1, 0.0]",
            "amplitude",
            "current.amplitude",
        ),
        ("[current]\nperiod_s = 0.0", "period_s", "current.period_s"),
        (
            "[sensors]\neta_noise_std = [0.1, 0.1, 0.1, 0.1, 0.1, -0.1]",
            "eta_noise_std",
            "sensors.eta_noise_std",
        ),
        (
            "[sensors]\nnu_bias = [0.0, 0.0, 0.0, 0.0, 0.0, nan]",
            "nu_bias",
            "sensors.nu_bias",
        ),
        (
            "[sensors]\nnu_rate_hz = [10.0, 10.0, 10.0, 2000.0, 1000.0, 1000.0]",
            "nu_rate_hz",
            "sensors.nu_rate_hz",
        ),
        (
            "[sensors]\neta_rate_hz = [0.0, 10.0, 10.0, 10.0, 10.0, 10.0]",
            "eta_rate_hz",
            "sensors.eta_rate_hz",
        ),
        ("[sensors]\nseed = -1", "seed", "sensors.seed"),
        ("[sensors]\ngps = true", "gps", "sensors.gps"),
    ] {
        assert_rejected(&with(section), needle, key);
    }
    // The Heavy and noisy sensors respond once per tick: not with the stage scheme.
    let stage = |section: &str| format!("evaluation = \"stage\"\n{}", with(section));
    assert_rejected(&stage(heavy), "model", "actuator.model");
    assert_rejected(
        &stage("[sensors]\neta_noise_std = [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]"),
        "[sensors]",
        "sensors",
    );
}

/// The lag-robust law's section, complete and valid.
const ROBUST: &str = r#"
[controller.pid_ftsmc_robust]
kp = [3.0, 3.0, 3.0, 6.0, 6.0, 6.0]
ki = [1.0, 1.0, 1.0, 10.0, 10.0, 10.0]
k1 = [0.5, 0.5, 0.5, 1.0, 1.0, 1.0]
k2 = [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
k3 = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
a = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
e0 = [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
v_max = [2.0, 2.0, 2.0, 1.0, 1.0, 1.0]
phi = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
observer = [5.0, 5.0, 5.0, 20.0, 20.0, 20.0]
s_dot_filter_s = 0.02
lead_filter_s = 0.01
"#;

#[test]
fn the_robust_law_and_the_t200_dynamics_name_their_key() {
    let good = format!(
        "{}{ROBUST}",
        GOOD.replace("kind = \"pid-ftsmc\"", "kind = \"pid-ftsmc-robust\"")
    );
    scenario::parse(&good, "x.toml", "x").unwrap();
    // `key = value` in the robust section (added where it has none).
    let set = |key: &str, value: &str| {
        let mut done = false;
        let mut inside = false;
        let s: Vec<String> = good
            .lines()
            .map(|l| {
                if l.starts_with('[') {
                    inside = l == "[controller.pid_ftsmc_robust]";
                }
                if inside
                    && !done
                    && l.split('=').next().map(str::trim) == Some(key)
                    && l.contains('=')
                {
                    done = true;
                    format!("{key} = {value}")
                } else {
                    l.to_string()
                }
            })
            .collect();
        let mut s = s.join("\n");
        if !done {
            s = s.replace(
                "[controller.pid_ftsmc_robust]\n",
                &format!("[controller.pid_ftsmc_robust]\n{key} = {value}\n"),
            );
        }
        s
    };
    for (key, value) in [
        ("kp", "[3.0, 3.0, 3.0, 6.0, 6.0, -1.0]"),
        ("ki", "[1.0, 1.0, nan, 1.0, 1.0, 1.0]"),
        ("k2", "[1.0, 1.0, 1.0, 1.0, 1.0, inf]"),
        ("e0", "[0.05, 0.0, 0.05, 0.05, 0.05, 0.05]"),
        ("v_max", "[2.0, 2.0, 2.0, 1.0, 1.0, -1.0]"),
        ("phi", "[1.0, 1.0, 1.0, 0.0, 1.0, 1.0]"),
        ("observer", "[5.0, 5.0, 5.0, 20.0, 20.0, 600.0]"),
        ("s_dot_filter_s", "-0.01"),
        ("lead_filter_s", "0.0"),
        ("lead_s", "2.0"),
        ("lead_s", "nan"),
        ("alpha", "1.0"),
        ("alpha", "2.5"),
        ("gamma", "1.0"),
    ] {
        let src = set(key, value);
        // The line of `key` in the robust section (the paper's section has a `kp` too).
        let lines: Vec<&str> = src.lines().collect();
        let header = lines
            .iter()
            .position(|l| *l == "[controller.pid_ftsmc_robust]")
            .unwrap();
        let line = header
            + lines[header..]
                .iter()
                .position(|l| l.starts_with(&format!("{key} =")))
                .unwrap()
            + 1;
        let (file, at, k, message) = err(&src);
        assert_eq!(
            (file.as_str(), at, k.as_str()),
            (
                "x.toml",
                line,
                format!("controller.pid_ftsmc_robust.{key}").as_str()
            ),
            "{message}"
        );
    }
    // An unknown key, a vector too short.
    let src = good.replace("phi = [1.0", "phii = [1.0");
    let (_, _, k, _) = err(&src);
    assert!(k.starts_with("controller.pid_ftsmc_robust"), "{k}");
    let (_, _, k, message) = err(&set("k3", "[1.0, 1.0]"));
    assert_eq!(k, "controller.pid_ftsmc_robust.k3", "{message}");
    // A section of another law is checked too: `--controller` may switch to it.
    let bad_other = good.replacen("kp = [275.0", "kp = [-275.0", 1);
    let (_, _, k, message) = err(&bad_other);
    assert_eq!(k, "controller.pid_ftsmc.kp", "{message}");
    // Without its section, the law names it.
    let missing = GOOD.replace("kind = \"pid-ftsmc\"", "kind = \"pid-ftsmc-robust\"");
    let (_, _, k, message) = err(&missing);
    assert_eq!(k, "controller.pid_ftsmc_robust", "{message}");
    // The thrusters' dynamics.
    let heavy = "[actuator]\nmodel = \"heavy-t200\"\n";
    for (section, needle, key) in [
        (
            format!("{heavy}dynamics = \"third-order\""),
            "dynamics",
            "actuator.dynamics",
        ),
        (
            format!("{heavy}time_scale = 0.0"),
            "time_scale",
            "actuator.time_scale",
        ),
        (
            format!("{heavy}time_scale = 1e-9"),
            "time_scale",
            "actuator.time_scale",
        ),
        (
            format!("{heavy}time_scale = inf"),
            "time_scale",
            "actuator.time_scale",
        ),
        (
            format!("{heavy}time_scale = 101.0"),
            "time_scale",
            "actuator.time_scale",
        ),
    ] {
        assert_rejected(&with(&section), needle, key);
    }
    let s = scenario::parse(&with(&format!("{heavy}dynamics = \"t200\"")), "x.toml", "x").unwrap();
    assert_eq!(
        s.actuator.dynamics,
        auv_shared::actuator::model::ThrusterDynamics::T200
    );
}
