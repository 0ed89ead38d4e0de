//! `faults.json` for a person: one line per fault (`auv run` prints it at the end of a
//! run with faults, `auv faults` takes its cells), and the numbers as they are shown.

use super::{FaultEntry, FaultReport};

/// `service:action@at` as the fault was written (`controller:stop@2s+300ms`).
pub fn label(e: &FaultEntry) -> String {
    let mut s = format!("{}:{}@{}s", e.service, e.action, round3(e.at_s));
    if let Some(d) = e.duration_s {
        s.push_str(&format!("+{}ms", round3(d * 1e3)));
    }
    if !e.planned {
        s.push_str(" (unplanned)");
    }
    s
}

pub(crate) fn round3(x: f64) -> f64 {
    (x * 1e3).round() / 1e3
}

/// A number or `-` for none.
pub fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.decimals$}"))
}

/// The largest peak error of the position axes (m) and of the attitude axes (rad).
pub fn peak_pos_att(e: &FaultEntry) -> (f64, f64) {
    let max = |a: &[f64]| a.iter().copied().fold(0.0f64, f64::max);
    (max(&e.peak_error[..3]), max(&e.peak_error[3..]))
}

/// One line per fault, for the end of `auv run`.
pub fn table(report: &FaultReport) -> String {
    let mut out = format!(
        "{:<30} {:>22} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>5} {:>7}\n",
        "fault",
        "detected after ms, by",
        "held ms",
        "zero ms",
        "restart",
        "recov s",
        "peak m",
        "peak rad",
        "lost",
        "refused"
    );
    for e in &report.faults {
        let (pos, att) = peak_pos_att(e);
        let detected = match &e.detected_by {
            Some(by) => format!("{} {by}", opt(e.detected_after_ms, 0)),
            None => "not detected".into(),
        };
        out.push_str(&format!(
            "{:<30} {:>22} {:>9} {:>9} {:>9} {:>9} {:>10.3e} {:>10.3e} {:>5} {:>7}\n",
            label(e),
            detected,
            opt(e.failsafe_after_ms, 0),
            opt(e.zeroed_after_ms, 0),
            opt(e.restarted_after_ms, 0),
            opt(e.recovered_after_s, 3),
            pos,
            att,
            e.rows_lost,
            e.refused
        ));
    }
    if !report.restarts.is_empty() {
        let r: Vec<String> = report
            .restarts
            .iter()
            .map(|(s, n)| format!("{s} {n}"))
            .collect();
        out.push_str(&format!("restarts: {}\n", r.join(", ")));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_a_line_per_fault_with_units_in_its_header() {
        let report = FaultReport {
            scenario: "paper".into(),
            clock: "realtime".into(),
            faults: vec![
                FaultEntry {
                    service: "controller".into(),
                    action: "stop".into(),
                    at_s: 2.0,
                    duration_s: Some(0.3),
                    planned: true,
                    detected_after_ms: Some(1.0),
                    detected_by: Some("plant failsafe".into()),
                    failsafe_after_ms: Some(1.0),
                    zeroed_after_ms: Some(21.0),
                    recovered_after_s: Some(1.25),
                    peak_error: [0.5, 0.0, 0.0, 0.0, 0.03, 0.0],
                    ..Default::default()
                },
                FaultEntry {
                    service: "plant".into(),
                    action: "died".into(),
                    at_s: 3.5,
                    ..Default::default()
                },
            ],
            restarts: [("controller".to_string(), 1)].into(),
            ..Default::default()
        };
        let t = table(&report);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 4, "{t}");
        assert!(
            lines[0].contains("ms") && lines[0].contains("peak m"),
            "{t}"
        );
        assert!(lines[1].starts_with("controller:stop@2s+300ms"), "{t}");
        assert!(
            lines[1].contains("1 plant failsafe") && lines[1].contains("1.250"),
            "{t}"
        );
        assert!(
            lines[1].contains("5.000e-1") && lines[1].contains("3.000e-2"),
            "{t}"
        );
        assert!(
            lines[2].contains("(unplanned)") && lines[2].contains("not detected"),
            "{t}"
        );
        assert_eq!(lines[3], "restarts: controller 1");
    }
}
