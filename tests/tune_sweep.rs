//! `auv tune` and `auv sweep` as a user runs them: the tuned scenario beats the paper's
//! gains and the bad gains when `auv sim` re-runs it, the same seed gives the same bytes
//! whatever `--jobs`, 1 shard and 3 merged shards give the same report, and bad input is
//! one line and exit status 1.

mod common;

use std::path::Path;

use auv_shared::metrics::AxisMetrics;
use auv_shared::DT;
use auv_studies::objective::{combine, Weights};
use common::{assert_ok, output_in, stderr_of, tmp};

/// The documented objective of an `auv sim` run, from its files alone.
fn objective_of_sim(dir: &Path) -> f64 {
    let summary = common::summary(dir);
    assert!(summary["diverged_at_s"].is_null(), "{}", dir.display());
    let m: AxisMetrics = serde_json::from_value(summary.clone()).unwrap();
    let mut ise = [0.0; 6];
    for line in common::csv_lines(&dir.join("trajectory.csv")) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        for (i, acc) in ise.iter_mut().enumerate() {
            let e = v[1 + i] - v[13 + i];
            *acc += e * e * DT;
        }
    }
    let duration = summary["duration_s"].as_f64().unwrap();
    combine(&Weights::default(), &m, &ise, duration, false).0
}

#[test]
fn tuned_gains_beat_the_paper_gains_and_the_bad_gains_when_auv_sim_reruns_them() {
    let d = tmp("tune-beats");
    let tuned = d.join("tune");
    let out = output_in(
        &tuned,
        &[
            "tune",
            "--scenario",
            "paper",
            "--duration",
            "15",
            "--budget",
            "60",
            "--seed",
            "1",
        ],
    );
    assert_ok(&out);
    for f in ["tuned.toml", "history.csv", "comparison.md"] {
        assert!(tuned.join(f).is_file(), "{f}");
    }
    let history = std::fs::read_to_string(tuned.join("history.csv")).unwrap();
    assert!(history.starts_with("iteration,evaluations,best_cost\n"));
    let tuned_toml = tuned.join("tuned.toml");
    // Loadable as is: its own duration, no --duration.
    let sim_tuned = d.join("sim-tuned");
    assert_ok(&output_in(
        &sim_tuned,
        &["sim", "--scenario", tuned_toml.to_str().unwrap()],
    ));
    assert_eq!(
        common::summary(&sim_tuned)["duration_s"].as_f64(),
        Some(15.0)
    );
    let j_tuned = objective_of_sim(&sim_tuned);
    for base in ["paper", "paper-bad-gains"] {
        let dir = d.join(base);
        assert_ok(&output_in(
            &dir,
            &["sim", "--scenario", base, "--duration", "15"],
        ));
        let j = objective_of_sim(&dir);
        assert!(j_tuned < j, "tuned J = {j_tuned}, {base} J = {j}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

fn files_equal(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn the_same_seed_gives_byte_identical_tune_files_with_one_or_two_threads() {
    let d = tmp("tune-determinism");
    let args = [
        "tune",
        "--scenario",
        "smc",
        "--duration",
        "4",
        "--budget",
        "25",
        "--seed",
        "9",
    ];
    for jobs in ["1", "2"] {
        let mut a = args.to_vec();
        a.extend(["--jobs", jobs]);
        assert_ok(&output_in(&d.join(jobs), &a));
    }
    files_equal(
        &d.join("1"),
        &d.join("2"),
        &["tuned.toml", "history.csv", "comparison.md"],
    );
    // Another seed searches elsewhere.
    let mut a = args.to_vec();
    let last = a.len() - 1;
    a[last] = "10";
    assert_ok(&output_in(&d.join("other"), &a));
    let h = |p: &str| std::fs::read_to_string(d.join(p).join("history.csv")).unwrap();
    assert_ne!(h("1"), h("other"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn one_shard_and_three_merged_shards_give_the_same_files() {
    let d = tmp("sweep-shards");
    let sweep = [
        "sweep",
        "--scenario",
        "ctc",
        "--duration",
        "3",
        "--vary",
        "vehicle.m*=0.7..1.3",
        "--vary",
        "vehicle.linear_damping*=0.7..1.3",
        "--samples",
        "7",
        "--seed",
        "3",
    ];
    let mut whole = sweep.to_vec();
    whole.extend(["--jobs", "2"]);
    assert_ok(&output_in(&d.join("whole"), &whole));
    let mut parts = Vec::new();
    for i in 1..=3 {
        let shard = format!("{i}/3");
        let mut a = sweep.to_vec();
        a.extend(["--jobs", "1", "--shard", &shard]);
        let p = d.join(format!("part{i}"));
        assert_ok(&output_in(&p, &a));
        assert!(
            !p.join("report.md").exists(),
            "a part has no report of its own"
        );
        parts.push(p.to_str().unwrap().to_string());
    }
    // Any order.
    let mut merge = vec!["sweep", "merge", &parts[2], &parts[0], &parts[1]];
    assert_ok(&output_in(&d.join("merged"), &merge));
    files_equal(
        &d.join("whole"),
        &d.join("merged"),
        &["runs.csv", "report.md", "report.json", "part.json"],
    );
    let runs = std::fs::read_to_string(d.join("whole/runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 8);
    assert!(runs.starts_with("sample,vehicle.m*,vehicle.linear_damping*,diverged_at_s,cost,"));
    // A missing part is an error, not a smaller report.
    merge.pop();
    let out = output_in(&d.join("short"), &merge);
    assert_eq!(out.status.code(), Some(1), "{}", stderr_of(&out));
    assert!(stderr_of(&out).contains("missing"), "{}", stderr_of(&out));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_input_is_one_line_and_exit_status_1_and_writes_nothing() {
    let d = tmp("study-bad-input");
    let sweep = |extra: &[&'static str]| {
        let mut a = vec!["sweep", "--scenario", "paper", "--duration", "1"];
        a.extend(extra);
        a
    };
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (sweep(&["--vary", "vehicle.mass=10..14"]), "unknown key"),
        (
            sweep(&["--vary", "controller.pid_ftsmc.kp=1..2"]),
            "unknown key",
        ),
        (sweep(&["--vary", "vehicle.m=5..5"]), "empty or reversed"),
        (sweep(&["--vary", "vehicle.m=5..1"]), "empty or reversed"),
        (sweep(&["--vary", "vehicle.m=10..14:0"]), "grid points"),
        (
            sweep(&["--vary", "vehicle.m=10..14", "--samples", "0"]),
            "--samples 0",
        ),
        (
            sweep(&["--vary", "vehicle.m=10..14", "--shard", "3/2"]),
            "--shard",
        ),
        (
            sweep(&["--vary", "vehicle.m=0..10:2"]),
            "not a valid scenario",
        ),
        (
            sweep(&["--vary", "vehicle.inertia*=0..1:2"]),
            "vehicle.inertia",
        ),
        (sweep(&[]), "nothing to vary"),
        (
            sweep(&["--vary", "vehicle.m=10..14", "--seed", "3"]),
            "--samples",
        ),
        (
            vec![
                "tune",
                "--scenario",
                "paper",
                "--duration",
                "1",
                "--budget",
                "0",
            ],
            "--budget 0",
        ),
        (
            vec![
                "tune",
                "--scenario",
                "paper",
                "--duration",
                "1",
                "--budget",
                "5",
            ],
            "--budget 5",
        ),
        (
            vec!["tune", "--scenario", "paper", "--objective", "speed=1"],
            "unknown term",
        ),
    ];
    for (i, (args, says)) in cases.iter().enumerate() {
        let dir = d.join(i.to_string());
        let out = output_in(&dir, args);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.starts_with("auv: ") && err.contains(says),
            "{args:?}: {err}"
        );
        let written = std::fs::read_dir(&dir)
            .map(|r| {
                r.flatten()
                    .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                    .count()
            })
            .unwrap_or(0);
        assert_eq!(written, 0, "{args:?} wrote files");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_scenario_file_can_hold_the_sweep_ranges_and_the_tune_bounds() {
    let d = tmp("study-section");
    std::fs::create_dir_all(&d).unwrap();
    let ctc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/scenarios/ctc.toml"
    ))
    .unwrap();
    let file = d.join("study.toml");
    std::fs::write(
        &file,
        format!(
            "{ctc}\n[study.sweep]\nvary = [\"vehicle.m*=0.8..1.2:2\"]\n\n[study.tune.bounds]\nkp = [2.0, 3.0]\nkd = [1.0, 1.5]\n"
        ),
    )
    .unwrap();
    let f = file.to_str().unwrap();
    assert_ok(&output_in(
        &d.join("sweep"),
        &["sweep", "--scenario", f, "--duration", "1"],
    ));
    let runs = std::fs::read_to_string(d.join("sweep/runs.csv")).unwrap();
    assert!(runs.starts_with("sample,vehicle.m*,"), "{runs}");
    assert_eq!(runs.lines().count(), 3);
    assert_ok(&output_in(
        &d.join("tune"),
        &["tune", "--scenario", f, "--duration", "2", "--budget", "9"],
    ));
    let tuned = auv_shared::scenario::load(d.join("tune/tuned.toml").to_str().unwrap()).unwrap();
    let g = tuned.controller.ctc.unwrap();
    assert!(g.kp.iter().all(|k| (2.0..=3.0).contains(k)), "{:?}", g.kp);
    assert!(g.kd.iter().all(|k| (1.0..=1.5).contains(k)), "{:?}", g.kd);
    let _ = std::fs::remove_dir_all(&d);
}

/// `auv tune --controller` tunes that controller (it was once shadowed by a second flag of
/// the same name and silently ignored), and `--robust N` costs the worst of N vehicles,
/// says so in both files, and refuses 0 and 1001.
#[test]
fn tune_takes_the_controller_asked_for_and_a_robust_objective() {
    let d = tmp("tune-robust");
    let out = output_in(
        &d,
        &[
            "tune",
            "--scenario",
            "heavy",
            "--controller",
            "pid-ftsmc-robust",
            "--duration",
            "2",
            "--budget",
            "9",
            "--population",
            "4",
            "--robust",
            "2",
        ],
    );
    assert_ok(&out);
    let md = std::fs::read_to_string(d.join("comparison.md")).unwrap();
    assert!(md.contains("heavy (pid-ftsmc-robust)"), "{md}");
    assert!(md.contains("the worst of 2 seeded vehicles"), "{md}");
    let toml = std::fs::read_to_string(d.join("tuned.toml")).unwrap();
    assert!(toml.contains("--controller pid-ftsmc-robust") && toml.contains("--robust 2"));
    let tuned = auv_shared::scenario::load(d.join("tuned.toml").to_str().unwrap()).unwrap();
    assert_eq!(
        tuned.controller.kind,
        auv_shared::scenario::ControllerKind::PidFtsmcRobust
    );
    for bad in [
        &["--robust", "0"][..],
        &["--robust", "1001"],
        &["--robust", "x"],
        &["--robust", "2", "--robust-quantile", "0"],
        &["--robust", "2", "--robust-quantile", "1.5"],
        &["--robust-quantile", "0.5"],
    ] {
        let mut args = vec!["tune", "--scenario", "heavy", "--budget", "9"];
        args.extend(bad);
        let out = output_in(&d.join("bad"), &args);
        assert!(!out.status.success(), "{bad:?} was taken");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--robust"), "{bad:?}: {err}");
        assert!(!d.join("bad/tuned.toml").exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}
