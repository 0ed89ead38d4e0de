//! `auv compare`: the numbers it shows are those of each run's summary.json.

mod common;

use std::path::{Path, PathBuf};

use common::{auv, summary, tmp};

const MEASURES: [&str; 8] = [
    "settling_time_s",
    "rms_error",
    "max_error",
    "overshoot",
    "peak_nu",
    "peak_tau",
    "rms_dtau",
    "tv_tau_per_s",
];

fn sim(scenario: &str, root: &Path) -> PathBuf {
    let dir = root.join(scenario);
    let out = auv()
        .args(["sim", "--scenario", scenario, "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir
}

fn compare(dirs: &[&Path], format: &str) -> String {
    let out = auv()
        .arg("compare")
        .args(dirs)
        .args(["--format", format])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn compare_shows_the_summary_numbers_of_paper_and_ctc() {
    let root = tmp("compare");
    let dirs = [sim("paper", &root), sim("ctc", &root)];
    let d: Vec<&Path> = dirs.iter().map(|p| p.as_path()).collect();
    let sums: Vec<serde_json::Value> = dirs.iter().map(|p| summary(p)).collect();

    // JSON: every measure exactly as in summary.json (null where it is null).
    let json: serde_json::Value = serde_json::from_str(&compare(&d, "json")).unwrap();
    assert_eq!(json.as_array().unwrap().len(), 2);
    for (run, sum) in json.as_array().unwrap().iter().zip(&sums) {
        assert_eq!(run["scenario"], sum["scenario"]);
        for m in MEASURES {
            assert_eq!(run[m], sum[m], "{m} of {}", sum["scenario"]);
        }
    }
    // The two runs differ (a comparison of equal numbers would show nothing).
    assert_ne!(json[0]["rms_error"], json[1]["rms_error"]);

    // CSV: one row per run and axis, the numbers parse back to the same f64.
    let csv = compare(&d, "csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[4..], &MEASURES);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 12);
    for row in &rows {
        let sum = sums.iter().find(|s| s["scenario"] == row[1]).unwrap();
        let axis = ["x", "y", "z", "phi", "theta", "psi"]
            .iter()
            .position(|a| *a == row[3])
            .unwrap();
        for (j, m) in MEASURES.iter().enumerate() {
            let want = sum[m][axis].as_f64();
            let got = (!row[4 + j].is_empty()).then(|| row[4 + j].parse::<f64>().unwrap());
            assert_eq!(got, want, "{m} {} of {}", row[3], row[1]);
        }
    }

    // Markdown and the terminal table: a column per scenario, the numbers to 4 digits.
    for format in ["markdown", "table"] {
        let text = compare(&d, format);
        let head = text.lines().next().unwrap();
        assert!(head.contains("paper") && head.contains("ctc"), "{head}");
        let line = text
            .lines()
            .find(|l| l.contains("RMS error x"))
            .unwrap_or_else(|| panic!("{text}"));
        let cells: Vec<f64> = line
            .split(|c: char| c == '|' || c.is_whitespace())
            .filter_map(|c| c.parse().ok())
            .collect();
        assert_eq!(cells.len(), 2, "{line}");
        for (got, sum) in cells.iter().zip(&sums) {
            let want = sum["rms_error"][0].as_f64().unwrap();
            assert!(
                ((got - want) / want).abs() < 1e-3,
                "{format}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn compare_refuses_a_directory_without_a_summary() {
    let dir = tmp("compare-empty");
    std::fs::create_dir_all(&dir).unwrap();
    let out = auv().arg("compare").arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("summary.json"), "{err}");
}
