//! `auv bench`, scaled down to about a second a step (the hidden `--seconds`): every row
//! and column of its table is there, the markdown goes to `--out`, and `--json` holds the
//! numbers. No timing is asserted: the numbers of so short a run mean nothing.

mod common;

use common::{auv, tmp};

/// The rows every bench run has, whatever the host permits (a refused step says why in
/// its row).
const ROWS: &[&str] = &[
    "in-process `paper`",
    "floor: probe normal (",
    "floor: probe normal+pmqos0 (",
    "floor: probe fifo80 (",
    "floor: probe fifo80+pmqos0 (",
    "floor: cyclictest normal",
    "floor: cyclictest fifo80+pmqos0",
    "iceoryx2 ring, 3 processes, PM QoS 0",
    "iceoryx2 ring, 3 processes, PM QoS off",
    "lockstep, 1 s simulated, PM QoS 0 (the default)",
    "lockstep / ring, PM QoS 0",
    "lockstep, 1 s simulated, `--no-pm-qos`",
];

const VARIANTS: &[&str] = &[
    "normal",
    "normal+bridge",
    "normal+pmqos0+bridge",
    "fifo80+pmqos0",
    "fifo80+pmqos0+bridge",
    "normal+bridge+ros2",
];

const VARIANT_ROWS: &[&str] = &[
    ": floor beside it (probe ",
    ": lateness p50 / p99 / p99.9 / max (us)",
    ": plant p99 / floor p99",
    ": stale commands",
    ": CPU (% of one core), peak RSS",
];

/// Cells of a markdown table line (its `\|` are not separators).
fn cells(line: &str) -> Vec<String> {
    let inner = line
        .trim()
        .strip_prefix('|')
        .and_then(|l| l.strip_suffix('|'))
        .unwrap_or_else(|| panic!("not a table line: {line}"));
    inner
        .replace("\\|", "\u{0}")
        .split('|')
        .map(|c| c.trim().replace('\u{0}', "|"))
        .collect()
}

fn number(v: &serde_json::Value, path: &str) -> f64 {
    let mut cur = v;
    for key in path.split('/') {
        cur = match key.parse::<usize>() {
            Ok(i) => &cur[i],
            Err(_) => &cur[key],
        };
    }
    let n = cur
        .as_f64()
        .unwrap_or_else(|| panic!("{path}: not a number: {cur}"));
    assert!(n.is_finite(), "{path}: {n}");
    n
}

#[test]
fn a_scaled_bench_has_every_row_column_and_number() {
    let dir = tmp("bench");
    std::fs::create_dir_all(&dir).unwrap();
    let md_path = dir.join("sub").join("bench.md");
    let o = auv()
        .args(["bench", "--seconds", "1", "--json", "--out"])
        .arg(&md_path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    // A progress line per step on stderr.
    assert!(stderr.contains("auv bench [1/27] host checks"), "{stderr}");
    assert!(
        stderr.contains("[24/27] realtime normal+bridge+ros2"),
        "{stderr}"
    );
    assert!(
        stderr.contains("[26/27] vehicle link: auv run --vehicle-link against auv sitl"),
        "{stderr}"
    );
    assert!(
        stderr.contains("[27/27] vehicle link: the same on a signed link"),
        "{stderr}"
    );

    let md = std::fs::read_to_string(&md_path).unwrap();
    // The doctor's check lines above the table.
    for check in [
        "preemption",
        "cpuidle_driver",
        "pm_qos",
        "sched_fifo",
        "cores",
    ] {
        assert!(
            md.lines().any(|l| l.starts_with(&format!("| {check} |"))),
            "{check}:\n{md}"
        );
    }
    let header = "| what | result | ratio | target | met |";
    let table: Vec<&str> = md
        .lines()
        .skip_while(|l| *l != header)
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert!(table.len() > 2, "{md}");
    let rows: Vec<Vec<String>> = table[2..].iter().map(|l| cells(l)).collect();
    for r in &rows {
        assert_eq!(r.len(), 5, "{r:?}");
        assert!(!r[1].is_empty(), "a row without a result: {r:?}");
        // A target has its mark; no target, no mark.
        assert_eq!(r[3].is_empty(), r[4].is_empty(), "{r:?}");
        if !r[4].is_empty() {
            assert!(["pass", "FAIL", "n/a"].contains(&r[4].as_str()), "{r:?}");
        }
    }
    let has = |prefix: &str| rows.iter().any(|r| r[0].starts_with(prefix));
    for want in ROWS {
        assert!(has(want), "no row {want:?}:\n{md}");
    }
    for v in VARIANTS {
        for suffix in VARIANT_ROWS {
            let what = format!("realtime {v}{suffix}");
            let with_secs = format!("realtime 1 s, {v}{suffix}");
            assert!(has(&what) || has(&with_secs), "no row {what:?}:\n{md}");
        }
    }
    // The targets: lockstep (2), then per variant the plant's p99 and the stale
    // commands, the stack's CPU with the bridge (4 variants), the ROS 2 gateway's
    // variant against the same without it, and the vehicle link's two ages.
    let targets: Vec<&Vec<String>> = rows.iter().filter(|r| !r[3].is_empty()).collect();
    assert_eq!(targets.len(), 2 + 2 * VARIANTS.len() + 4 + 1 + 2, "{md}");
    assert!(has("vehicle link: command age"), "{md}");
    assert!(has("vehicle link: state age"), "{md}");
    assert!(has("vehicle link, signed: command age"), "{md}");
    assert!(targets.iter().any(|r| r[3] == "<= 2000us"), "{md}");
    assert!(
        has("realtime normal+bridge+ros2: ROS 2 samples received by a subscriber"),
        "{md}"
    );
    assert!(
        has("realtime normal+bridge+ros2 vs normal+bridge: plant p99"),
        "{md}"
    );
    assert!(targets.iter().any(|r| r[3] == ">= 20k ticks/s"), "{md}");
    assert!(targets.iter().any(|r| r[3] == ">= 0.8x"), "{md}");
    assert!(targets.iter().any(|r| r[3] == "<= 1.3x"), "{md}");
    assert!(targets.iter().any(|r| r[3] == "<= 1.5x"), "{md}");
    assert!(targets.iter().any(|r| r[3] == "<= 15%"), "{md}");

    // The JSON: the same rows and targets, and the numbers behind them.
    let v: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)));
    assert_eq!(v["rows"].as_array().unwrap().len(), rows.len());
    assert_eq!(v["targets"].as_array().unwrap().len(), targets.len());
    let r = &v["report"];
    assert_eq!(r["plan"]["mode"], "scaled");
    assert!(number(r, "sim/ticks_per_s") > 0.0);
    assert_eq!(number(r, "sim/ticks"), 1000.0);
    assert_eq!(r["floor"].as_array().unwrap().len(), 4);
    assert_eq!(r["floor"][0]["status"], "ok", "{}", r["floor"][0]);
    number(r, "floor/0/p99_us");
    number(r, "floor/0/late_900us_fraction");
    for i in 0..2 {
        assert_eq!(
            r["ring"][i]["status"]
                .as_str()
                .map(|s| s == "ok" || s.starts_with("not permitted")),
            Some(true)
        );
        assert_eq!(r["lockstep"][i]["status"], "ok", "{}", r["lockstep"][i]);
        assert_eq!(number(r, &format!("lockstep/{i}/ticks")), 1000.0);
        assert!(number(r, &format!("lockstep/{i}/ticks_per_s")) > 0.0);
    }
    assert_eq!(r["ring"][1]["status"], "ok", "{}", r["ring"][1]);
    assert!(number(r, "ring/1/cycles_per_s") > 0.0);
    assert_eq!(r["vehicle"]["status"], "ok", "{}", r["vehicle"]);
    assert!(number(r, "vehicle/link/command_age/p99_us") > 0.0);
    assert!(number(r, "vehicle/link/state_age/p99_us") > 0.0);
    // The signed run beside it: signed, and nothing refused on loopback.
    assert_eq!(r["vehicle"]["signed"]["signed"], true, "{}", r["vehicle"]);
    assert_eq!(r["vehicle"]["signed"]["bad_signature"], 0);
    assert!(number(r, "vehicle/signed/command_age/p99_us") > 0.0);
    let realtime = r["realtime"].as_array().unwrap();
    assert_eq!(realtime.len(), VARIANTS.len());
    for (i, rt) in realtime.iter().enumerate() {
        assert_eq!(rt["variant"], VARIANTS[i]);
        assert_eq!(rt["status"], "ok", "{rt}");
        let services = rt["run"]["services"].as_object().unwrap();
        let want = if VARIANTS[i].contains("bridge") { 5 } else { 4 };
        assert_eq!(services.len(), want, "{rt}");
        for (name, st) in services {
            for k in [
                "lateness_p50_us",
                "lateness_p99_us",
                "lateness_p999_us",
                "cpu_pct",
            ] {
                number(st, k);
            }
            assert!(number(st, "max_rss_kib") > 0.0, "{name}: {st}");
        }
        number(&rt["run"], "stale_fraction");
        assert!(number(&rt["run"], "stack_cpu_pct") > 0.0);
        assert_eq!(number(&rt["run"], "ticks"), 1000.0);
        if VARIANTS[i].ends_with("ros2") {
            // The gateway published to the bench's stand-in router, and it received.
            assert!(number(&rt["run"], "ros2_samples") > 0.0, "{rt}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
