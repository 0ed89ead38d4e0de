//! `auv sim` as a user runs it: files, formats, exit status.

use std::path::{Path, PathBuf};
use std::process::Command;

use auv_shared::trajectory::{parse_row, HEADER};

fn auv() -> Command {
    Command::new(env!("CARGO_BIN_EXE_auv"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auv-cli-sim-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn sim_writes_the_trajectory_and_summary() {
    let dir = tmp("paper");
    let out = auv()
        .args(["sim", "--scenario", "paper", "--duration", "2", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("settle_s") && stdout.contains("theta"),
        "{stdout}"
    );

    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(HEADER));
    let rows: Vec<_> = lines
        .map(|l| parse_row(l).unwrap_or_else(|| panic!("bad row {l}")))
        .collect();
    assert_eq!(rows.len(), 2000);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.t, k as f64 * 1e-3);
    }
    // Shortest round-trip form: printing a parsed row gives the same text back.
    let line2 = csv.lines().nth(2).unwrap();
    let reprinted: Vec<String> = line2
        .split(',')
        .map(|f| {
            ryu::Buffer::new()
                .format(f.parse::<f64>().unwrap())
                .to_string()
        })
        .collect();
    assert_eq!(reprinted.join(","), line2);
    assert_eq!(rows[0].eta_ref[1], 10.0);

    let s = summary(&dir);
    assert_eq!(s["scenario"], "paper");
    assert_eq!(s["evaluation"], "tick");
    assert_eq!(s["ticks"], 2000);
    assert_eq!(s["diverged_at_s"], serde_json::Value::Null);
    assert_eq!(
        s["axes"],
        serde_json::json!(["x", "y", "z", "phi", "theta", "psi"])
    );
    for key in [
        "settling_time_s",
        "rms_error",
        "max_error",
        "overshoot",
        "peak_nu",
        "peak_tau",
        "rms_dtau",
        "tv_tau_per_s",
    ] {
        assert_eq!(s[key].as_array().map(|a| a.len()), Some(6), "{key}");
    }
    assert!(s["wall_s"].as_f64().unwrap() > 0.0 && s["ticks_per_s"].as_f64().unwrap() > 0.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn divergence_is_a_result_with_a_nonzero_exit() {
    let dir = tmp("diverge");
    let out = auv()
        .args([
            "sim",
            "--scenario",
            "paper-exact",
            "--evaluation",
            "tick",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "one-line explanation: {stderr}");
    assert!(stderr.contains("diverged at t = "), "{stderr}");
    let s = summary(&dir);
    let t = s["diverged_at_s"].as_f64().expect("diverged_at_s is set");
    let rows = std::fs::read_to_string(dir.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(rows as u64, s["ticks"].as_u64().unwrap());
    assert!(
        (t - rows as f64 * 1e-3).abs() < 1e-12,
        "the CSV holds the ticks up to t = {t}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_scenario_file_is_one_clear_error() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/scenarios/paper.toml"
    ))
    .unwrap();
    std::fs::write(&path, src.replace("kp = ", "kP = ")).unwrap();
    let out = auv()
        .arg("sim")
        .arg("--scenario")
        .arg(&path)
        .arg("--out")
        .arg(dir.join("run"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!(
            "{}:17: key controller.pid_ftsmc.kP",
            path.display()
        )),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"));
    assert!(
        !dir.join("run").exists(),
        "nothing written for a scenario that does not load"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
