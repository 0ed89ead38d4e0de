//! The six-panel figures, built from the runs' rows: what is drawn on each panel.

use std::path::Path;

use anyhow::Result;
use auv_shared::trajectory::TrajectoryRow;
use auv_shared::Vector6;
use plotters::style::RGBColor;

use super::grid::{draw, LegendEntry, Panel, Series};
use super::run::{titled, Limits, PlotRun};
use super::style::{run_colour, LIMIT, REFERENCE};

const POSE: [(&str, &str); 6] = [
    ("x", "x (m)"),
    ("y", "y (m)"),
    ("z", "z (m)"),
    ("phi", "phi (rad)"),
    ("theta", "theta (rad)"),
    ("psi", "psi (rad)"),
];
const VELOCITY: [&str; 6] = [
    "u (m/s)",
    "v (m/s)",
    "w (m/s)",
    "p (rad/s)",
    "q (rad/s)",
    "r (rad/s)",
];
const WRENCH: [&str; 6] = ["X (N)", "Y (N)", "Z (N)", "K (N m)", "M (N m)", "N (N m)"];

/// The span of time all runs cover.
pub fn t_span(runs: &[PlotRun]) -> (f64, f64) {
    t_span_of(&runs.iter().collect::<Vec<_>>())
}

/// The span of time the given runs cover.
pub fn t_span_of(runs: &[&PlotRun]) -> (f64, f64) {
    let (a, b) = runs
        .iter()
        .map(|r| r.t_range())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (x, y)| {
            (a.min(x), b.max(y))
        });
    // Row k holds the inputs over [t_k, t_k + dt): the run ends one tick after its last row.
    if a.is_finite() && b > a {
        (a, b + auv_shared::DT)
    } else {
        (0.0, 1.0)
    }
}

pub fn legend(runs: &[PlotRun], reference: bool) -> Vec<LegendEntry> {
    let mut l: Vec<LegendEntry> = runs
        .iter()
        .enumerate()
        .map(|(i, r)| LegendEntry {
            label: format!("{} ({})", r.label, r.summary.controller),
            colour: run_colour(i),
            dashed: false,
        })
        .collect();
    if reference {
        l.push(LegendEntry {
            label: "reference".into(),
            colour: REFERENCE,
            dashed: true,
        });
    }
    l
}

/// One series per run of `f(row)[axis]`.
fn per_run(
    runs: &[PlotRun],
    t: (f64, f64),
    axis: usize,
    f: impl Fn(&TrajectoryRow) -> Vector6,
) -> Vec<Series> {
    runs.iter()
        .enumerate()
        .map(|(i, r)| {
            Series::new(
                run_colour(i),
                false,
                r.rows.iter().map(|w| (w.t, f(w)[axis])),
                t,
            )
        })
        .collect()
}

/// The reference of the first run, and of any run whose reference differs from it.
fn references(runs: &[PlotRun], t: (f64, f64), axis: usize) -> Vec<Series> {
    let mut out: Vec<Series> = Vec::new();
    let first = runs.first();
    for (i, r) in runs.iter().enumerate() {
        let same = i > 0
            && first.is_some_and(|f| {
                f.rows
                    .iter()
                    .zip(&r.rows)
                    .step_by(97)
                    .all(|(a, b)| a.eta_ref == b.eta_ref)
            });
        if same {
            continue;
        }
        let colour = if i == 0 { REFERENCE } else { run_colour(i) };
        out.push(Series::new(
            colour,
            true,
            r.rows.iter().map(|w| (w.t, w.eta_ref[axis])),
            t,
        ));
    }
    out
}

fn six(f: impl Fn(usize) -> Panel) -> Vec<Panel> {
    (0..6).map(f).collect()
}

pub fn pose(runs: &[PlotRun], path: &Path) -> Result<()> {
    let t = t_span(runs);
    let panels = six(|a| {
        let mut series = references(runs, t, a);
        series.extend(per_run(runs, t, a, |w| w.eta));
        Panel {
            title: format!("{} and its reference", POSE[a].0),
            y_label: POSE[a].1.into(),
            series,
            log: false,
            hlines: vec![],
            at_least: None,
        }
    });
    draw(
        path,
        &titled(runs, "Pose eta against the reference eta_ref"),
        &legend(runs, true),
        &panels,
        t,
    )
}

pub fn error(runs: &[PlotRun], path: &Path) -> Result<()> {
    let t = t_span(runs);
    let panels = six(|a| Panel {
        title: format!("|{0} - {0}_ref|", POSE[a].0),
        y_label: POSE[a].1.replace(POSE[a].0, "|e|"),
        series: per_run(runs, t, a, |w| (w.eta - w.eta_ref).abs()),
        log: true,
        hlines: vec![],
        at_least: None,
    });
    draw(
        path,
        &titled(runs, "Tracking error |eta - eta_ref| (log scale)"),
        &legend(runs, false),
        &panels,
        t,
    )
}

pub fn velocity(runs: &[PlotRun], path: &Path) -> Result<()> {
    let t = t_span(runs);
    let panels = six(|a| Panel {
        title: VELOCITY[a].split(' ').next().unwrap_or("").to_string(),
        y_label: VELOCITY[a].into(),
        series: per_run(runs, t, a, |w| w.nu),
        log: false,
        hlines: vec![],
        at_least: None,
    });
    draw(
        path,
        &titled(runs, "Body velocity nu"),
        &legend(runs, false),
        &panels,
        t,
    )
}

/// The commanded thrust; the actuator box as dashed lines where the runs have one (one
/// pair of lines per distinct box).
pub fn thrust(runs: &[PlotRun], path: &Path) -> Result<()> {
    let t = t_span(runs);
    let mut boxes: Vec<[f64; 6]> = Vec::new();
    for r in runs {
        if let Limits::Box(m) = r.limits {
            if !boxes.contains(&m) {
                boxes.push(m);
            }
        }
    }
    let panels = six(|a| Panel {
        title: format!("tau_{}", WRENCH[a].split(' ').next().unwrap_or("")),
        y_label: format!("tau_{}", WRENCH[a]),
        series: per_run(runs, t, a, |w| w.tau),
        log: false,
        hlines: boxes
            .iter()
            .flat_map(|m| [(m[a], LIMIT), (-m[a], LIMIT)])
            .collect(),
        at_least: None,
    });
    let mut legend = legend(runs, false);
    if !boxes.is_empty() {
        legend.push(LegendEntry {
            label: "actuator limit".into(),
            colour: LIMIT,
            dashed: true,
        });
    }
    draw(
        path,
        &titled(
            runs,
            "Control input tau (applied: after the actuator box, or B f of the thrusters)",
        ),
        &legend,
        &panels,
        t,
    )
}

pub fn disturbance(runs: &[PlotRun], path: &Path) -> Result<()> {
    let t = t_span(runs);
    let panels = six(|a| Panel {
        title: format!("d_{}", WRENCH[a].split(' ').next().unwrap_or("")),
        y_label: format!("d_{}", WRENCH[a]),
        series: per_run(runs, t, a, |w| w.d),
        log: false,
        hlines: vec![],
        at_least: None,
    });
    draw(
        path,
        &titled(runs, "Disturbance wrench d"),
        &legend(runs, false),
        &panels,
        t,
    )
}

/// A colour's use in a figure (tests look for it).
pub fn colours(n: usize) -> Vec<RGBColor> {
    (0..n).map(run_colour).collect()
}

/// The Heavy's eight thrusts against their limits (runs with `Limits::Thrusters` only).
pub fn thrusters(runs: &[PlotRun], path: &Path) -> Result<()> {
    let t = t_span(runs);
    let mut limits: Vec<(f64, f64)> = Vec::new();
    for r in runs {
        if let Limits::Thrusters { forward, reverse } = r.limits {
            if !limits.contains(&(forward, reverse)) {
                limits.push((forward, reverse));
            }
        }
    }
    let panels: Vec<Panel> = (0..8)
        .map(|i| Panel {
            title: format!(
                "T{} ({})",
                i + 1,
                if i < 4 { "horizontal" } else { "vertical" }
            ),
            y_label: format!("f_{} (N)", i + 1),
            series: runs
                .iter()
                .enumerate()
                .map(|(j, r)| {
                    Series::new(
                        run_colour(j),
                        false,
                        r.rows.iter().map(|w| (w.t, w.thrust[i])),
                        t,
                    )
                })
                .collect(),
            log: false,
            hlines: limits
                .iter()
                .flat_map(|(f, r)| [(*f, LIMIT), (-*r, LIMIT)])
                .collect(),
            at_least: None,
        })
        .collect();
    let mut legend = legend(runs, false);
    legend.push(LegendEntry {
        label: "thrust limits (forward, reverse)".into(),
        colour: LIMIT,
        dashed: true,
    });
    draw(
        path,
        &titled(
            runs,
            "Thrusts of the eight T200 (what they made, after allocation and lag)",
        ),
        &legend,
        &panels,
        t,
    )
}

/// Whether any run has the Heavy's thrusters.
pub fn has_thrusters(runs: &[PlotRun]) -> bool {
    runs.iter()
        .any(|r| matches!(r.limits, Limits::Thrusters { .. }))
}
