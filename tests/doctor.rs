//! `auv doctor --json`: every check is there, and the wake-up probe's numbers are
//! consistent (ordered percentiles, one wake a millisecond on every CPU). When `cyclictest`
//! (rt-tests) is installed its p99 is printed beside the probe's, for a human to compare;
//! timings are never asserted (CI is a noisy shared machine).

mod common;

use std::process::Command;

use serde_json::Value;

/// The checks the README documents; a check dropped or renamed fails here.
const CHECKS: [&str; 15] = [
    "preemption",
    "cpuidle_driver",
    "cpuidle_states",
    "pm_qos",
    "sched_fifo",
    "mlockall",
    "rlimit_rtprio",
    "rlimit_memlock",
    "cpufreq_governor",
    "isolcpus",
    "nohz_full",
    "cores",
    "timer_slack",
    "rt_throttling",
    "rt_tasks",
];

fn doctor(args: &[&str]) -> Value {
    let out = common::auv().arg("doctor").args(args).output().unwrap();
    assert!(
        out.status.success(),
        "auv doctor {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn variant<'a>(doc: &'a Value, name: &str) -> &'a Value {
    doc["probe"]["variants"]
        .as_array()
        .expect("probe.variants")
        .iter()
        .find(|v| v["variant"] == name)
        .unwrap_or_else(|| panic!("no {name} variant in {doc}"))
}

#[test]
fn doctor_reports_every_check_and_a_consistent_probe() {
    let doc = doctor(&["--json", "--probe-seconds", "1"]);
    let checks = doc["checks"].as_array().expect("checks");
    let names: Vec<&str> = checks.iter().filter_map(|c| c["name"].as_str()).collect();
    assert_eq!(names, CHECKS);
    for c in checks {
        for field in ["value", "meaning", "setting"] {
            let s = c[field].as_str().unwrap_or("");
            assert!(!s.is_empty(), "{} has no {field}: {c}", c["name"]);
        }
    }

    assert!(doc["probe"]["memory_locked"].is_boolean(), "{doc}");
    assert_eq!(doc["probe"]["interval_us"], 1000);
    let n = variant(&doc, "normal");
    assert_eq!(n["status"], "ok", "{n}");
    let p = |k: &str| n[k].as_f64().unwrap_or_else(|| panic!("{k} in {n}"));
    let (p50, p99, p999, max) = (p("p50_us"), p("p99_us"), p("p999_us"), p("max_us"));
    assert!(
        0.0 <= p50 && p50 <= p99 && p99 <= p999 && p999 <= max,
        "{n}"
    );
    let late = p("late_900us_fraction");
    assert!((0.0..=1.0).contains(&late), "{n}");
    let cpus = n["cpus"].as_array().unwrap().len();
    assert!(cpus >= 1);
    // Every period is either a measured wake or a missed one (skipped, as cyclictest
    // does): 1000 per CPU in 1 s at 1 ms.
    let list = |k: &str| -> Vec<u64> {
        n[k].as_array()
            .unwrap_or_else(|| panic!("{k} in {n}"))
            .iter()
            .map(|s| s.as_u64().unwrap())
            .collect()
    };
    let (samples, missed) = (list("samples_per_cpu"), list("missed_per_cpu"));
    assert_eq!(n["periods_per_cpu"], 1000, "{n}");
    assert_eq!(samples.len(), cpus, "{n}");
    for (s, m) in samples.iter().zip(&missed) {
        assert!(*s >= 1 && s + m == 1000, "{n}");
    }
    assert_eq!(n["samples"].as_u64().unwrap(), samples.iter().sum::<u64>());
    eprintln!(
        "probe (normal): {} wakes on {cpus} CPUs, {} periods missed",
        n["samples"], n["missed"]
    );

    // The other variants either ran, with ordered numbers, or say why not.
    for name in ["normal+pmqos0", "fifo80", "fifo80+pmqos0"] {
        let v = variant(&doc, name);
        let status = v["status"].as_str().unwrap();
        if status == "ok" {
            assert!(v["p50_us"].as_f64() <= v["max_us"].as_f64(), "{v}");
        } else {
            assert!(status.starts_with("not permitted: "), "{v}");
        }
    }

    compare_with_cyclictest(&doc);
}

#[test]
fn no_probe_gives_checks_only_and_bad_durations_are_refused() {
    let doc = doctor(&["--json", "--no-probe"]);
    assert!(doc["probe"].is_null(), "{doc}");
    assert_eq!(doc["checks"].as_array().unwrap().len(), CHECKS.len());

    for bad in ["0", "nan", "1e9"] {
        let out = common::auv()
            .args(["doctor", "--no-probe", "--probe-seconds", bad])
            .output()
            .unwrap();
        assert!(!out.status.success(), "--probe-seconds {bad} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--probe-seconds"), "{err}");
    }
}

/// The nearest-rank p99 (us) of a cyclictest `-h` histogram (`bucket count...` lines, one
/// count column per thread); `None` when the p99 lies in the overflow.
fn histogram_p99(text: &str) -> Option<u64> {
    let sum = |words: std::str::SplitWhitespace| -> u64 {
        words.filter_map(|c| c.parse::<u64>().ok()).sum()
    };
    let buckets: Vec<(u64, u64)> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            let us = w.next()?.parse().ok()?;
            Some((us, sum(w)))
        })
        .collect();
    let total: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("# Total:"))
        .map(|t| sum(t.split_whitespace()))
        .unwrap_or_else(|| buckets.iter().map(|b| b.1).sum());
    let rank = (total as f64 * 0.99).ceil() as u64;
    let mut seen = 0;
    for (us, count) in buckets {
        seen += count;
        if seen >= rank {
            return Some(us);
        }
    }
    None
}

#[test]
fn the_histogram_reader_finds_the_p99() {
    let h = "# Histogram\n000010 000990\n000500 000009\n000900 000001\n# Total: 000001000\n";
    assert_eq!(histogram_p99(h), Some(10));
    let h = "000010 000980\n000500 000010\n000900 000010\n# Total: 000001000\n";
    assert_eq!(histogram_p99(h), Some(500));
    assert_eq!(histogram_p99("000010 000900\n# Total: 000001000\n"), None);
    // Two threads: one column each.
    let h = "000010 000495 000495\n000700 000005 000005\n# Total: 000000500 000000500\n";
    assert_eq!(histogram_p99(h), Some(10));
    let h = "000010 000490 000490\n000700 000010 000010\n# Total: 000000500 000000500\n";
    assert_eq!(histogram_p99(h), Some(700));
}

/// Print the probe's p99 beside cyclictest's at the same scheduling (normal priority;
/// cyclictest holds PM QoS 0 unless `--laptop`). Never asserts a timing.
fn compare_with_cyclictest(doc: &Value) {
    let installed = Command::new("sh")
        .args(["-c", "command -v cyclictest"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !installed {
        eprintln!(
            "cyclictest is not installed (Debian: apt-get install rt-tests): comparison skipped"
        );
        return;
    }
    // The probe runs one thread per CPU; cyclictest -t1 one thread: the third line is
    // cyclictest the probe's way (-t<cpus> -a, one pinned thread per CPU).
    let cpus = variant(doc, "normal")["cpus"]
        .as_array()
        .map_or(1, Vec::len);
    let per_cpu = format!("-t{cpus}");
    let runs: [(&str, &[&str]); 3] = [
        ("normal", &["-t1", "--laptop"]),
        ("normal+pmqos0", &["-t1"]),
        ("normal", &[per_cpu.as_str(), "-a", "--laptop"]),
    ];
    for (probe_variant, extra) in runs {
        let mut c = Command::new("cyclictest");
        c.args(["-q", "-i1000", "-l", "1000", "-h", "20000"]);
        c.args(extra);
        let out = match c.output() {
            Ok(o) if o.status.success() => o,
            Ok(o) => {
                eprintln!(
                    "cyclictest {extra:?} failed: {}",
                    String::from_utf8_lossy(&o.stderr)
                );
                continue;
            }
            Err(e) => {
                eprintln!("cyclictest: {e}");
                continue;
            }
        };
        let ct = histogram_p99(&String::from_utf8_lossy(&out.stdout));
        let ours = variant(doc, probe_variant)["p99_us"].as_f64();
        eprintln!(
            "p99 at {probe_variant}: auv doctor probe {} us, cyclictest -i1000 {} {} us",
            ours.map_or("-".into(), |v| format!("{v:.1}")),
            extra.join(" "),
            ct.map_or("> 20000".into(), |v| v.to_string()),
        );
    }
}
