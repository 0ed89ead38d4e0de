//! The bench's markdown: one row per measurement (what, result, ratio, target, met), and
//! the doctor's check lines of the host above it.

use serde::Serialize;

use super::targets::Target;
use crate::host::checks::Check;
pub use crate::num::num;

/// The table's columns.
pub const COLUMNS: [&str; 5] = ["what", "result", "ratio", "target", "met"];

/// One row of the table.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub what: String,
    pub result: String,
    /// A ratio to the floor or the ring, with its definition.
    pub ratio: String,
    pub target: Option<Target>,
    /// The target's unit as shown (`x`, `%`, ` ticks/s`).
    #[serde(skip)]
    pub unit: &'static str,
}

impl Row {
    pub fn new(what: impl Into<String>, result: impl Into<String>) -> Self {
        Self {
            what: what.into(),
            result: result.into(),
            ratio: String::new(),
            target: None,
            unit: "",
        }
    }

    pub fn ratio(mut self, r: impl Into<String>) -> Self {
        self.ratio = r.into();
        self
    }

    pub fn target(mut self, t: Target, unit: &'static str) -> Self {
        self.target = Some(t);
        self.unit = unit;
        self
    }
}

/// `pass`, `FAIL`, `n/a` (a target with nothing measured), or empty (no target).
pub fn mark(t: Option<&Target>) -> &'static str {
    match t.map(|t| t.met) {
        None => "",
        Some(None) => "n/a",
        Some(Some(true)) => "pass",
        Some(Some(false)) => "FAIL",
    }
}

/// A cell: no line breaks, and a `|` escaped.
fn cell(s: &str) -> String {
    s.replace('\n', " ").replace('|', "\\|")
}

/// The markdown table of `rows`.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = format!("| {} |\n", COLUMNS.join(" | "));
    s.push_str(&format!("|{}\n", "---|".repeat(COLUMNS.len())));
    for r in rows {
        let target = r
            .target
            .as_ref()
            .map_or(String::new(), |t| t.bound_text(r.unit));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            cell(&r.what),
            cell(&r.result),
            cell(&r.ratio),
            cell(&target),
            mark(r.target.as_ref())
        ));
    }
    s
}

/// The host's checks (`auv doctor`'s lines) as a markdown table.
pub fn checks_markdown(checks: &[Check]) -> String {
    let mut s = String::from("| check | value | meaning | what changes it |\n|---|---|---|---|\n");
    for c in checks {
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            c.name,
            cell(&c.value),
            cell(&c.meaning),
            cell(c.setting)
        ));
    }
    s
}

/// An optional number, `-` when absent.
pub fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), num)
}

/// A ratio as `1.3x`, `-` when absent.
pub fn times(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{}x", num(v)))
}

/// A fraction (0..1) as a percentage with three decimals: `0.042%`.
pub fn pct(f: f64) -> String {
    format!("{:.3}%", f * 100.0)
}

#[cfg(test)]
mod tests {
    use super::super::targets::{Bound, Target};
    use super::*;

    #[test]
    fn numbers_keep_three_significant_digits() {
        assert_eq!(num(28_300.0), "28.3k");
        assert_eq!(num(20_000.0), "20k");
        assert_eq!(num(490_123.0), "490.1k");
        assert_eq!(num(1_250_000.0), "1.25M");
        assert_eq!(num(443.4), "443");
        assert_eq!(num(44.34), "44.3");
        assert_eq!(num(1.3), "1.3");
        assert_eq!(num(0.8), "0.8");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(f64::NAN), "-");
        assert_eq!(opt(None), "-");
        assert_eq!(
            (times(Some(1.25)), times(None)),
            ("1.25x".into(), "-".into())
        );
        assert_eq!(pct(0.00042), "0.042%");
    }

    #[test]
    fn a_row_per_measurement_with_its_mark() {
        let rows = vec![
            Row::new("in-process", "490k ticks/s"),
            Row::new("plant p99 | floor", "44 us")
                .ratio("1.1x")
                .target(Target::new("p", Some(1.1), Bound::AtMost, 1.3), "x"),
            Row::new("lockstep", "9k ticks/s")
                .target(Target::new("l", Some(9e3), Bound::AtLeast, 2e4), " ticks/s"),
            Row::new("stale", "-").target(Target::new("s", None, Bound::AtMost, 1.5), "x"),
        ];
        let md = markdown(&rows);
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines[0], "| what | result | ratio | target | met |");
        assert_eq!(lines[1], "|---|---|---|---|---|");
        assert_eq!(lines[2], "| in-process | 490k ticks/s |  |  |  |");
        assert_eq!(
            lines[3],
            "| plant p99 \\| floor | 44 us | 1.1x | <= 1.3x | pass |"
        );
        assert_eq!(
            lines[4],
            "| lockstep | 9k ticks/s |  | >= 20k ticks/s | FAIL |"
        );
        assert_eq!(lines[5], "| stale | - |  | <= 1.5x | n/a |");
        assert_eq!(lines.len(), 6);
    }
}
