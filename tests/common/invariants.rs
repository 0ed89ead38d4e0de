//! What every `auv run` must say truthfully, whatever happened to it (issue 21): checked
//! after a run from its files and its exit status alone.

use std::collections::BTreeSet;
use std::path::Path;

/// The ticks of `trajectory.csv` (each as often as it is there).
pub fn row_ticks(dir: &Path) -> Vec<u64> {
    super::csv_lines(&dir.join("trajectory.csv"))
        .iter()
        .filter_map(|l| l.split(',').next()?.parse::<f64>().ok())
        .map(|t| (t * 1e3).round() as u64)
        .collect()
}

/// A JSON list of `[from, to)` ranges (absent: none).
fn ranges(v: &serde_json::Value) -> Vec<[u64; 2]> {
    v.as_array()
        .map(|a| {
            a.iter()
                .map(|r| [r[0].as_u64().unwrap(), r[1].as_u64().unwrap()])
                .collect()
        })
        .unwrap_or_default()
}

/// Half-open ranges of `0..planned` missing from `ticks`.
pub fn missing(ticks: &[u64], planned: u64) -> Vec<[u64; 2]> {
    let have: BTreeSet<u64> = ticks.iter().copied().collect();
    let mut out: Vec<[u64; 2]> = Vec::new();
    for k in (0..planned).filter(|k| !have.contains(k)) {
        match out.last_mut() {
            Some(r) if r[1] == k => r[1] = k + 1,
            _ => out.push([k, k + 1]),
        }
    }
    out
}

/// The invariants of a finished run in `dir` of `planned` ticks that exited with `code`:
/// - every tick of `trajectory.csv` once, or each missing range named in `summary.json`
///   (`lost`) and in `faults.json` (when there is one);
/// - `complete` false whenever anything was lost or the run was cut;
/// - the exit status as the README's table says: 0 or 4 only for a whole recording, 3
///   (or 2, diverged) for a loss.
///
/// Returns the lost ranges (for the caller's own checks). Panics with `what` on a breach.
pub fn check(dir: &Path, planned: u64, code: Option<i32>, what: &str) -> Vec<[u64; 2]> {
    let sum = super::summary(dir);
    let ticks = row_ticks(dir);
    let diverged = sum["diverged_at_s"].as_f64();
    let expected = sum["planned_ticks"].as_u64().unwrap_or(planned);
    if diverged.is_none() {
        assert_eq!(expected, planned, "{what}: planned_ticks");
    }
    let lost = missing(&ticks, expected);
    let named = ranges(&sum["lost"]);
    assert_eq!(named, lost, "{what}: summary.json names the loss exactly");
    let unique: BTreeSet<u64> = ticks.iter().copied().collect();
    let repeated = (ticks.len() - unique.len()) as u64;
    assert_eq!(
        sum["repeated"].as_u64().unwrap_or(0),
        repeated,
        "{what}: rows repeated"
    );
    let complete = sum["complete"].as_bool().unwrap();
    if !lost.is_empty() || repeated > 0 {
        assert!(!complete, "{what}: complete with {lost:?} lost");
        assert!(
            sum["incomplete_reason"].as_str().is_some(),
            "{what}: incomplete without a reason"
        );
    }
    if dir.join("faults.json").exists() {
        let text = std::fs::read_to_string(dir.join("faults.json")).unwrap();
        let f: serde_json::Value = serde_json::from_str(&text).unwrap();
        let in_faults = ranges(&f["lost"]);
        assert_eq!(in_faults, lost, "{what}: faults.json names the loss");
    }
    match code {
        Some(0) | Some(4) => {
            assert!(
                lost.is_empty() && repeated == 0,
                "{what}: exit {code:?} with {lost:?} lost"
            );
            assert!(complete, "{what}: exit {code:?} but not complete");
        }
        Some(2) => assert!(diverged.is_some(), "{what}: exit 2 without a divergence"),
        // A death nobody injected exits 3 with the recording still whole.
        Some(3) => {}
        other => panic!("{what}: exit status {other:?}"),
    }
    lost
}
