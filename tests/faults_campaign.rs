//! `auv faults --clock lockstep`: the standard campaign, 20 real-stack runs, each judged
//! against the documented expectations (studies/src/campaign/mod.rs). In lockstep every kill
//! and stop must leave no trace. (The realtime campaign takes about 6 min: its table is in
//! the README, measured on an idle machine.)

mod common;

use common::*;

#[test]
fn the_lockstep_campaign_passes_every_case() {
    let dir = tmp("campaign");
    let out = auv()
        .args(["faults", "--clock", "lockstep", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let table = std::fs::read_to_string(dir.join("faults.md")).unwrap_or_default();
    assert!(out.status.success(), "{}\n{table}", stderr_of(&out));
    let cases = table.lines().filter(|l| l.starts_with("| `")).count();
    assert_eq!(cases, 20, "{table}");
    assert_eq!(table.matches("| pass |").count(), 20, "{table}");
    let all: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("faults.json")).unwrap()).unwrap();
    assert_eq!(all["passed"], 20, "{all}");
    assert_eq!(all["failed"], 0, "{all}");
    let _ = std::fs::remove_dir_all(&dir);
}
