//! `auv run --clock lockstep`: four processes, the numbers of `auv sim` to the byte.

mod common;
use common::*;

fn sim_vs_lockstep(scenario: &str, duration: &str) {
    sim_vs_lockstep_with(scenario, duration, &[]);
}

/// As [`sim_vs_lockstep`], with `extra` arguments given to both (`--controller X`).
fn sim_vs_lockstep_with(scenario: &str, duration: &str, extra: &[&str]) {
    let tag = format!("{scenario}{}", extra.join("-"));
    // A vehicle name that is no other test's prefix (the leftover check matches prefixes).
    let v = vehicle(&format!("ls{}-{scenario}", extra.len()));
    let (sim_dir, run_dir) = (tmp(&format!("sim-{tag}")), tmp(&format!("ls-{tag}")));
    let mut sim_args = vec!["sim", "--scenario", scenario, "--duration", duration];
    sim_args.extend(extra);
    let sim = output_in(&sim_dir, &sim_args);
    assert_ok(&sim);
    let mut run_args = vec![
        "run",
        "--no-bridge",
        "--clock",
        "lockstep",
        "--scenario",
        scenario,
        "--duration",
        duration,
        "--vehicle",
        &v,
    ];
    run_args.extend(extra);
    let run = output_in(&run_dir, &run_args);
    assert_ok(&run);
    let a = std::fs::read(sim_dir.join("trajectory.csv")).unwrap();
    let b = std::fs::read(run_dir.join("trajectory.csv")).unwrap();
    assert!(a.len() > 1000);
    assert!(
        a == b,
        "{scenario}: the lockstep trajectory differs from auv sim"
    );

    let s = summary(&run_dir);
    let services = s["services"].as_object().expect("services in the summary");
    let pids: std::collections::BTreeSet<u64> = ["plant", "controller", "disturbance", "recorder"]
        .iter()
        .map(|n| services[*n]["pid"].as_u64().unwrap())
        .collect();
    assert_eq!(pids.len(), 4, "four distinct processes");
    for topic in ["state", "command", "disturbance", "telemetry"] {
        assert_eq!(s["recording"][topic]["gaps"], 0, "{topic}");
    }
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.contains("settle_s") && stdout.contains("late_p99"),
        "{stdout}"
    );
    assert_no_leftovers(&v);
    let _ = std::fs::remove_dir_all(&sim_dir);
    let _ = std::fs::remove_dir_all(&run_dir);
}

#[test]
fn lockstep_paper_is_byte_identical_to_sim() {
    sim_vs_lockstep("paper", "4");
}

/// The Heavy in a current with noisy sensors: thrusters, measured state and the extra
/// columns cross the processes unchanged.
#[test]
fn lockstep_heavy_noisy_is_byte_identical_to_sim() {
    sim_vs_lockstep("heavy-noisy", "2");
}

/// The lag-robust law: its observer, filters and thrust estimate live in the controller
/// process and give the numbers of the in-process run.
#[test]
fn lockstep_robust_law_on_the_heavy_is_byte_identical_to_sim() {
    sim_vs_lockstep_with("heavy-noisy", "2", &["--controller", "pid-ftsmc-robust"]);
}

#[test]
fn lockstep_ctc_is_byte_identical_to_sim() {
    sim_vs_lockstep("ctc", "2");
}

#[test]
fn lockstep_tick_loops_allocate_only_what_iceoryx2_loans_do() {
    let v = vehicle("alloc");
    let dir = tmp("alloc");
    let run = output_in(
        &dir,
        &[
            "run",
            "--no-bridge",
            "--clock",
            "lockstep",
            "--duration",
            "3",
            "--vehicle",
            &v,
        ],
    );
    assert_ok(&run);
    let s = summary(&dir);
    // Publishes per tick: plant 1 (state), controller 2 (command, telemetry), disturbance 1,
    // plus one heartbeat every 100 ticks. iceoryx2 0.10 allocates one Rc per loaned sample
    // (see shared/tests/ipc_allocation.rs); the loops themselves must add nothing.
    for (name, publishes_per_tick) in [("plant", 1.0), ("controller", 2.0), ("disturbance", 1.0)] {
        let st = &s["services"][name];
        let ticks = st["ticks"].as_f64().unwrap();
        let allocs = st["tick_allocations"].as_f64().unwrap();
        let bound = ticks * (publishes_per_tick + 0.01) + 10.0;
        assert!(ticks >= 2990.0, "{name}: {ticks} ticks");
        assert!(
            allocs <= bound,
            "{name}: {allocs} allocations in {ticks} ticks (bound {bound})"
        );
    }
    // Every publish is counted if it fails; in a lockstep run on a healthy stack none does.
    for name in ["plant", "controller", "disturbance", "recorder"] {
        assert_eq!(
            s["services"][name]["publish_failures"], 0,
            "{name}: publish failures"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_stage_scheme_is_refused_on_the_stack() {
    let out = auv()
        .args([
            "run",
            "--no-bridge",
            "--clock",
            "lockstep",
            "--scenario",
            "paper-exact",
            "--vehicle",
            &vehicle("stage"),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("auv sim"));
}
