//! A sweep's files: `runs.csv` (one row per sample), `report.md` and `report.json` (the
//! distribution of each measure). Made from the spec and the records alone, so a merged
//! sweep and an unsharded one give the same bytes.
//!
//! Statistics are over the runs that did not diverge; a measure that is missing (never
//! settled) counts as +inf, so "worst" is "never" as soon as one run never settles.
//! Percentiles are nearest-rank: `p` is the `ceil(p n)`-th smallest value (always one of
//! the runs' values, no interpolation).

use auv_shared::AXES;
use serde::Serialize;

use super::sweep::{Record, Spec};

const MEASURES: [(&str, &str); 3] = [
    ("settling_time_s", "settling time (s)"),
    ("rms_error", "RMS error over the window"),
    ("max_error", "max error over the window"),
];

fn measure(r: &Record, m: usize) -> &[Option<f64>; 6] {
    match m {
        0 => &r.settling_time_s,
        1 => &r.rms_error,
        _ => &r.max_error,
    }
}

fn cell(x: Option<f64>) -> String {
    x.map(|v| v.to_string()).unwrap_or_default()
}

/// `runs.csv`: `sample`, the varied values, `diverged_at_s`, `cost`, then
/// `settling_time_s_x` ... `max_error_psi`; an empty cell is "none" (never settled, did not
/// diverge, diverged so no cost).
pub fn runs_csv(keys: &[String], records: &[Record]) -> String {
    let mut out = String::from("sample");
    for k in keys {
        out.push(',');
        out.push_str(k);
    }
    out.push_str(",diverged_at_s,cost");
    for (m, _) in MEASURES {
        for a in AXES {
            out.push_str(&format!(",{m}_{a}"));
        }
    }
    out.push('\n');
    for r in records {
        out.push_str(&r.sample.to_string());
        for v in &r.values {
            out.push_str(&format!(",{v}"));
        }
        out.push_str(&format!(",{},{}", cell(r.diverged_at_s), cell(r.cost)));
        for m in 0..MEASURES.len() {
            for x in measure(r, m) {
                out.push(',');
                out.push_str(&cell(*x));
            }
        }
        out.push('\n');
    }
    out
}

/// Median, p95 and worst of one measure on one axis.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stat {
    /// `null`: never (settling) or no value.
    pub median: Option<f64>,
    pub p95: Option<f64>,
    pub worst: Option<f64>,
    /// The sample of the worst value (the first, on a tie).
    pub worst_sample: Option<usize>,
    /// Runs without a value (never settled).
    pub missing: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AxisStat {
    pub axis: &'static str,
    #[serde(flatten)]
    pub stat: Stat,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeasureStats {
    pub measure: &'static str,
    pub axes: Vec<AxisStat>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WorstCase {
    pub sample: usize,
    /// `null`: diverged.
    pub cost: Option<f64>,
    pub diverged_at_s: Option<f64>,
    /// Key (with `*` for a factor) and value, in `--vary` order.
    pub parameters: Vec<(String, f64)>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub spec: Spec,
    pub runs: usize,
    pub diverged: usize,
    pub divergence_fraction: f64,
    pub measures: Vec<MeasureStats>,
    /// The run of highest cost (a diverged run first, the earliest to diverge).
    pub worst_case: Option<WorstCase>,
}

/// Nearest-rank percentile of sorted values.
fn rank(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    let i = ((p * n as f64).ceil() as usize).clamp(1, n) - 1;
    sorted[i]
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn stat(values: &[(usize, Option<f64>)]) -> Stat {
    let mut xs: Vec<f64> = values
        .iter()
        .map(|(_, x)| x.unwrap_or(f64::INFINITY))
        .collect();
    let missing = values.iter().filter(|(_, x)| x.is_none()).count();
    if xs.is_empty() {
        return Stat {
            median: None,
            p95: None,
            worst: None,
            worst_sample: None,
            missing,
        };
    }
    xs.sort_by(f64::total_cmp);
    let worst = *xs.last().expect("not empty");
    let worst_sample = values
        .iter()
        .find(|(_, x)| x.unwrap_or(f64::INFINITY) == worst)
        .map(|(k, _)| *k);
    Stat {
        median: finite(rank(&xs, 0.5)),
        p95: finite(rank(&xs, 0.95)),
        worst: finite(worst),
        worst_sample,
        missing,
    }
}

pub fn report(spec: &Spec, keys: &[String], records: &[Record]) -> Report {
    let held: Vec<&Record> = records
        .iter()
        .filter(|r| r.diverged_at_s.is_none())
        .collect();
    let diverged = records.len() - held.len();
    let measures = MEASURES
        .iter()
        .enumerate()
        .map(|(m, (name, _))| MeasureStats {
            measure: name,
            axes: AXES
                .iter()
                .enumerate()
                .map(|(a, axis)| AxisStat {
                    axis,
                    stat: stat(
                        &held
                            .iter()
                            .map(|r| (r.sample, measure(r, m)[a]))
                            .collect::<Vec<_>>(),
                    ),
                })
                .collect(),
        })
        .collect();
    // Diverged first (earliest), then the highest cost; the first sample on a tie.
    let badness = |r: &Record| match (r.diverged_at_s, r.cost) {
        (Some(t), _) => (1, -t),
        (None, c) => (0, c.unwrap_or(f64::INFINITY)),
    };
    let worst = records.iter().fold(None::<&Record>, |w, r| match w {
        Some(w)
            if {
                let (a, b) = (badness(r), badness(w));
                a.0 < b.0 || (a.0 == b.0 && a.1 <= b.1)
            } =>
        {
            Some(w)
        }
        _ => Some(r),
    });
    Report {
        spec: spec.clone(),
        runs: records.len(),
        diverged,
        divergence_fraction: if records.is_empty() {
            0.0
        } else {
            diverged as f64 / records.len() as f64
        },
        measures,
        worst_case: worst.map(|r| WorstCase {
            sample: r.sample,
            cost: r.cost,
            diverged_at_s: r.diverged_at_s,
            parameters: keys.iter().cloned().zip(r.values.iter().copied()).collect(),
        }),
    }
}

/// 4 significant digits, or "never" / "-".
pub fn num(x: Option<f64>, none: &str) -> String {
    match x {
        None => none.to_string(),
        Some(v) if v == 0.0 => "0".into(),
        Some(v) if (1e-3..1e5).contains(&v.abs()) => {
            let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
            format!("{v:.digits$}")
        }
        Some(v) => format!("{v:.3e}"),
    }
}

pub fn markdown(r: &Report) -> String {
    let s = &r.spec;
    let mut out = format!(
        "# Sweep of `{}` ({}), {} s simulated\n\n",
        s.scenario, s.controller, s.duration_s
    );
    out.push_str(&format!(
        "- design: {}{}, {} runs\n- varied: {}\n- the controller keeps the scenario's model; the plant takes the varied vehicle\n- diverged: {} of {} ({:.1}%)\n\n",
        s.design,
        s.seed.map(|x| format!(" (seed {x})")).unwrap_or_default(),
        r.runs,
        s.vary.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(", "),
        r.diverged,
        r.runs,
        100.0 * r.divergence_fraction
    ));
    out.push_str("Over the runs that did not diverge (nearest-rank percentiles):\n\n");
    out.push_str("| measure | axis | median | p95 | worst | worst sample | never |\n|---|---|---|---|---|---|---|\n");
    for (m, (_, label)) in r.measures.iter().zip(MEASURES) {
        for a in &m.axes {
            let st = &a.stat;
            let none = if st.missing > 0 { "never" } else { "-" };
            out.push_str(&format!(
                "| {label} | {} | {} | {} | {} | {} | {} |\n",
                a.axis,
                num(st.median, none),
                num(st.p95, none),
                num(st.worst, none),
                st.worst_sample.map(|k| k.to_string()).unwrap_or("-".into()),
                st.missing
            ));
        }
    }
    if let Some(w) = &r.worst_case {
        out.push_str(&format!(
            "\n## Worst case\n\nSample {}: {}; objective `{}`: {}\n\n| key | value |\n|---|---|\n",
            w.sample,
            match w.diverged_at_s {
                Some(t) => format!("diverged at t = {t} s"),
                None => "did not diverge".into(),
            },
            s.objective,
            num(w.cost, "inf"),
        ));
        for (k, v) in &w.parameters {
            out.push_str(&format!("| `{k}` | {v} |\n"));
        }
    }
    out
}

pub fn json(r: &Report) -> String {
    let mut s = serde_json::to_string_pretty(r).expect("a report always serialises");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(k: usize, settle: Option<f64>, diverged: bool, cost: f64) -> Record {
        Record {
            sample: k,
            values: vec![k as f64],
            diverged_at_s: diverged.then_some(1.0),
            settling_time_s: [settle; 6],
            rms_error: [Some(k as f64); 6],
            max_error: [Some(1.0); 6],
            cost: (!diverged).then_some(cost),
        }
    }

    fn spec() -> Spec {
        Spec {
            scenario: "t".into(),
            controller: "ctc".into(),
            duration_s: 1.0,
            vary: vec!["vehicle.m=1..2".into()],
            design: "grid".into(),
            seed: None,
            samples: 5,
            objective: "x".into(),
            digest: String::new(),
        }
    }

    #[test]
    fn percentiles_are_nearest_rank_and_never_is_the_worst() {
        let xs: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(rank(&xs, 0.5), 10.0);
        assert_eq!(rank(&xs, 0.95), 19.0);
        let recs = vec![
            rec(0, Some(3.0), false, 5.0),
            rec(1, Some(1.0), false, 9.0),
            rec(2, None, false, 7.0),
            rec(3, Some(2.0), true, 0.0),
        ];
        let r = report(&spec(), &["vehicle.m".into()], &recs);
        assert_eq!((r.runs, r.diverged), (4, 1));
        let st = &r.measures[0].axes[0].stat;
        assert_eq!(st.median, Some(3.0));
        assert_eq!((st.worst, st.worst_sample, st.missing), (None, Some(2), 1));
        // The diverged run is the worst case.
        assert_eq!(r.worst_case.as_ref().unwrap().sample, 3);
        let r = report(&spec(), &["vehicle.m".into()], &recs[..3]);
        assert_eq!(r.worst_case.unwrap().sample, 1);
    }

    #[test]
    fn csv_has_a_column_per_measure_and_axis() {
        let csv = runs_csv(&["vehicle.m".into()], &[rec(0, None, false, 1.0)]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0].split(',').count(), lines[1].split(',').count());
        assert_eq!(lines[0].split(',').count(), 1 + 1 + 2 + 18);
        assert!(lines[0].contains("settling_time_s_psi"));
    }
}
