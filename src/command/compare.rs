//! `auv compare RUN...`: the comparison measures (docs/src/model-and-controller.md) of several runs side by side, from each
//! run's `summary.json` (`auv sim` and `auv run` directories alike).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use auv_shared::summary::RunSummary;
use auv_shared::AXES;
use clap::{Args, ValueEnum};

use auv_plot::run_dir::{labels, read_summaries};

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Run directories (each with a summary.json).
    #[arg(required = true, value_name = "RUN")]
    pub runs: Vec<PathBuf>,
    /// Output format: an aligned table, a Markdown table, CSV, or JSON (exact numbers).
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Table,
    Markdown,
    Csv,
    Json,
}

/// The measures, in the book's order: the summary.json key and what the table calls it.
pub const MEASURES: [(&str, &str); 8] = [
    ("settling_time_s", "settling (s)"),
    ("rms_error", "RMS error"),
    ("max_error", "max error"),
    ("overshoot", "overshoot"),
    ("peak_nu", "peak |nu|"),
    ("peak_tau", "peak |tau|"),
    ("rms_dtau", "RMS dtau"),
    ("tv_tau_per_s", "TV tau (/s)"),
];

pub fn run(args: CompareArgs) -> anyhow::Result<ExitCode> {
    let runs = read_summaries(&args.runs)?;
    print!("{}", render(&runs, args.format));
    Ok(ExitCode::SUCCESS)
}

/// The comparison of `runs` (directory, summary) in `format`.
pub fn render(runs: &[(PathBuf, RunSummary)], format: Format) -> String {
    let labels = labels(runs);
    let summaries: Vec<&RunSummary> = runs.iter().map(|(_, s)| s).collect();
    match format {
        Format::Table => table(&labels, &summaries),
        Format::Markdown => markdown(&labels, &summaries),
        Format::Csv => csv(&labels, &summaries),
        Format::Json => json(runs, &labels),
    }
}

/// The value of measure `key` on `axis`; `None` where the summary has null (never settled,
/// or an empty window).
pub fn value(s: &RunSummary, key: &str, axis: usize) -> Option<f64> {
    let m = &s.metrics;
    match key {
        "settling_time_s" => m.settling_time_s[axis],
        "rms_error" => m.rms_error[axis],
        "max_error" => m.max_error[axis],
        "overshoot" => Some(m.overshoot[axis]),
        "peak_nu" => Some(m.peak_nu[axis]),
        "peak_tau" => Some(m.peak_tau[axis]),
        "rms_dtau" => m.rms_dtau[axis],
        "tv_tau_per_s" => m.tv_tau_per_s[axis],
        _ => None,
    }
}

/// Four significant digits; what a null means for the measure.
fn short(key: &str, v: Option<f64>) -> String {
    match v {
        None if key == "settling_time_s" => "never".into(),
        None => "-".into(),
        Some(x) if x == 0.0 => "0".into(),
        Some(x) if (1e-2..1e4).contains(&x.abs()) => {
            let decimals = (3 - x.abs().log10().floor() as i32).max(0) as usize;
            format!("{x:.decimals$}")
        }
        Some(x) => format!("{x:.3e}"),
    }
}

/// Per run: what it is and how it ended, the rows above the measures.
fn header_rows(summaries: &[&RunSummary]) -> Vec<(String, Vec<String>)> {
    let status = |s: &RunSummary| {
        let base = match (s.diverged_at_s, s.complete) {
            (Some(t), _) => format!("diverged {t:.3} s"),
            (None, false) if !s.lost.is_empty() => format!(
                "incomplete, {} ticks lost",
                s.lost.iter().map(|[a, b]| b - a).sum::<u64>()
            ),
            (None, false) => "incomplete".into(),
            // A summary that names a loss is not whole, whatever else it says.
            (None, true) if !s.lost.is_empty() => "incomplete".into(),
            (None, true) => "ok".into(),
        };
        // And what the run's exit said: a run over its no-command limit (4) is no "ok".
        match s.exit_status {
            None | Some(0) => base,
            Some(4) if base == "ok" => "exit 4: no command over the limit".into(),
            Some(c) if base == "ok" => format!("exit {c}: failed"),
            Some(c) => format!("exit {c}: {base}"),
        }
    };
    let kind = |s: &RunSummary| {
        if s.services.is_some() {
            "processes"
        } else {
            "in process"
        }
    };
    vec![
        (
            "controller".into(),
            summaries.iter().map(|s| s.controller.clone()).collect(),
        ),
        (
            "evaluation".into(),
            summaries.iter().map(|s| s.evaluation.clone()).collect(),
        ),
        (
            "run".into(),
            summaries.iter().map(|s| kind(s).to_string()).collect(),
        ),
        (
            "duration (s)".into(),
            summaries
                .iter()
                .map(|s| format!("{:.3}", s.duration_s))
                .collect(),
        ),
        (
            "status".into(),
            summaries.iter().map(|s| status(s)).collect(),
        ),
    ]
}

/// The measure rows: `measure axis`, one formatted cell per run.
fn measure_rows(summaries: &[&RunSummary]) -> Vec<(String, Vec<String>)> {
    let mut rows = Vec::with_capacity(48);
    for (key, name) in MEASURES {
        for (i, axis) in AXES.iter().enumerate() {
            rows.push((
                format!("{name} {axis}"),
                summaries
                    .iter()
                    .map(|s| short(key, value(s, key, i)))
                    .collect(),
            ));
        }
    }
    rows
}

/// The Heavy's thrusters, where any run has them: the peak thrust and the RMS thrust rate
/// of T1..T8 (`-` for a run without them).
fn thruster_rows(summaries: &[&RunSummary]) -> Vec<(String, Vec<String>)> {
    if summaries.iter().all(|s| s.metrics.thrusters.is_none()) {
        return Vec::new();
    }
    let mut rows = Vec::with_capacity(16);
    for (name, rate) in [("peak thrust (N)", false), ("RMS thrust rate (N/s)", true)] {
        for i in 0..8 {
            rows.push((
                format!("{name} T{}", i + 1),
                summaries
                    .iter()
                    .map(|s| {
                        let v = s.metrics.thrusters.as_ref().and_then(|t| {
                            if rate {
                                t.rms_thrust_rate[i]
                            } else {
                                Some(t.peak_thrust[i])
                            }
                        });
                        short("thrust", v)
                    })
                    .collect(),
            ));
        }
    }
    rows
}

fn table(labels: &[String], summaries: &[&RunSummary]) -> String {
    let mut rows = header_rows(summaries);
    rows.extend(measure_rows(summaries));
    let axis_rows = rows.len();
    rows.extend(thruster_rows(summaries));
    let first = rows.iter().map(|(n, _)| n.len()).max().unwrap_or(0).max(7);
    let widths: Vec<usize> = (0..labels.len())
        .map(|j| {
            rows.iter()
                .map(|(_, c)| c[j].len())
                .chain([labels[j].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut s = String::new();
    let line = |s: &mut String, name: &str, cells: &[String]| {
        let _ = write!(s, "{name:<first$}");
        for (c, w) in cells.iter().zip(&widths) {
            let _ = write!(s, "  {c:>w$}");
        }
        s.push('\n');
    };
    line(&mut s, "measure", labels);
    for (i, (name, cells)) in rows.iter().enumerate() {
        // A blank line between the run rows and each measure's six axes (eight thrusters).
        if (i >= 5 && i < axis_rows && (i - 5) % 6 == 0)
            || (i >= axis_rows && (i - axis_rows) % 8 == 0)
        {
            s.push('\n');
        }
        line(&mut s, name, cells);
    }
    s
}

fn markdown(labels: &[String], summaries: &[&RunSummary]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| measure | {} |", labels.join(" | "));
    let _ = writeln!(s, "|---|{}", "---:|".repeat(labels.len()));
    for (name, cells) in header_rows(summaries)
        .into_iter()
        .chain(measure_rows(summaries))
        .chain(thruster_rows(summaries))
    {
        let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
    }
    s
}

/// One row per run, axis and measure, with the numbers exactly as in summary.json (Rust's
/// shortest round-trip form); an empty cell for null.
fn csv(labels: &[String], summaries: &[&RunSummary]) -> String {
    let mut s = String::from("run,scenario,controller,axis");
    for (key, _) in MEASURES {
        let _ = write!(s, ",{key}");
    }
    s.push('\n');
    for (label, sum) in labels.iter().zip(summaries) {
        for (i, axis) in AXES.iter().enumerate() {
            let _ = write!(
                s,
                "{},{},{},{axis}",
                csv_field(label),
                csv_field(&sum.scenario),
                csv_field(&sum.controller)
            );
            for (key, _) in MEASURES {
                match value(sum, key, i) {
                    Some(v) if v == 0.0 || (1e-3..1e7).contains(&v.abs()) => {
                        let _ = write!(s, ",{v}");
                    }
                    Some(v) => {
                        let _ = write!(s, ",{v:e}");
                    }
                    None => s.push(','),
                }
            }
            s.push('\n');
        }
    }
    s
}

fn csv_field(v: &str) -> String {
    if v.contains([',', '"', '\n']) {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_string()
    }
}

/// `[{"run", "label", "scenario", "controller", "evaluation", "complete", "diverged_at_s",
/// <measure>: [6 numbers or null]}]`, numbers exactly as in summary.json.
fn json(runs: &[(PathBuf, RunSummary)], labels: &[String]) -> String {
    let list: Vec<serde_json::Value> = runs
        .iter()
        .zip(labels)
        .map(|((dir, s), label)| {
            let mut o = serde_json::json!({
                "run": dir.display().to_string(),
                "label": label,
                "scenario": s.scenario,
                "controller": s.controller,
                "evaluation": s.evaluation,
                "ticks": s.ticks,
                "complete": s.complete,
                "diverged_at_s": s.diverged_at_s,
            });
            for (key, _) in MEASURES {
                let v: Vec<Option<f64>> = (0..6).map(|i| value(s, key, i)).collect();
                o[key] = serde_json::json!(v);
            }
            o
        })
        .collect();
    let mut s = serde_json::to_string_pretty(&list).expect("numbers and strings serialise");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::short;

    #[test]
    fn four_significant_digits() {
        assert_eq!(short("rms_error", Some(2.3456e-6)), "2.346e-6");
        assert_eq!(short("peak_tau", Some(113.0)), "113.0");
        assert_eq!(short("peak_tau", Some(0.1234)), "0.1234");
        assert_eq!(short("settling_time_s", None), "never");
        assert_eq!(short("rms_error", None), "-");
        assert_eq!(short("overshoot", Some(0.0)), "0");
    }
}
