//! `timing.png` (multi-process runs): what `status.csv` says per tick, the plant's stale
//! and failsafe ticks and the age of the command it applied, over time; and the services'
//! lateness, which a run keeps only as p50 / p99 / max in summary.json (no per-tick
//! lateness is recorded), drawn as bars.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::figures::t_span_of;
use super::font::FAMILY;
use super::grid::{err, header, panel, LegendEntry, Panel, Series};
use super::run::{titled, PlotRun};
use super::style::{lighter, run_colour, GRID, SIZE};

/// Ticks per bin of the counts (100 ms).
const BIN: usize = 100;

/// Whether `timing.png` has anything to draw.
pub fn applies(runs: &[PlotRun]) -> bool {
    runs.iter().any(|r| r.status.is_some())
}

fn counts(r: &PlotRun, f: impl Fn(&crate::run_dir::StatusTick) -> bool) -> Vec<(f64, f64)> {
    let Some(s) = &r.status else { return vec![] };
    s.chunks(BIN)
        .map(|c| (c[0].t, c.iter().filter(|x| f(x)).count() as f64))
        .collect()
}

pub fn draw(runs: &[PlotRun], path: &Path) -> Result<()> {
    super::font::register();
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let with: Vec<(usize, &PlotRun)> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.status.is_some())
        .collect();
    let legend: Vec<LegendEntry> = with
        .iter()
        .map(|(i, r)| LegendEntry {
            label: r.label.clone(),
            colour: run_colour(*i),
            dashed: false,
        })
        .collect();
    let only: Vec<&PlotRun> = with.iter().map(|(_, r)| *r).collect();
    let t = t_span_of(&only);
    let (top, body) = root.split_vertically(super::grid::header_height(&legend));
    header(
        &top,
        &titled(
            runs,
            "Timing of the multi-process run (status.csv, summary.json)",
        ),
        &legend,
    )?;
    let cells = body.split_evenly((2, 2));
    let per = |f: &dyn Fn(&PlotRun) -> Vec<(f64, f64)>| -> Vec<Series> {
        with.iter()
            .map(|(i, r)| Series::new(run_colour(*i), false, f(r), t))
            .collect()
    };
    let panels = [
        Panel {
            title: "ticks with a stale command (held), per 100 ms".into(),
            y_label: "ticks / 100".into(),
            series: per(&|r| counts(r, |x| x.stale_command)),
            log: false,
            hlines: vec![],
            at_least: Some((0.0, 1.0)),
        },
        Panel {
            title: "failsafe ticks (tau = 0), per 100 ms".into(),
            y_label: "ticks / 100".into(),
            series: per(&|r| counts(r, |x| x.failsafe)),
            log: false,
            hlines: vec![],
            at_least: Some((0.0, 1.0)),
        },
        Panel {
            title: "age of the applied command".into(),
            y_label: "ticks".into(),
            series: per(&|r| {
                r.status
                    .iter()
                    .flatten()
                    .filter_map(|x| x.command_age.map(|a| (x.t, a as f64)))
                    .collect()
            }),
            log: false,
            hlines: vec![],
            at_least: Some((0.0, 1.0)),
        },
    ];
    for (cell, p) in cells.iter().zip(&panels) {
        panel(cell, p, t, true)?;
    }
    lateness(&cells[3], &with)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Per service, one bar per run: max (lightest), p99, p50 (the run's colour), log scale.
fn lateness(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    runs: &[(usize, &PlotRun)],
) -> Result<()> {
    let mut names: Vec<String> = runs
        .iter()
        .flat_map(|(_, r)| r.summary.services.iter().flat_map(|s| s.keys().cloned()))
        .collect();
    names.sort();
    names.dedup();
    let values = runs.iter().flat_map(|(_, r)| {
        r.summary.services.iter().flat_map(|s| {
            s.values()
                .flat_map(|v| [v.lateness_p50_us, v.lateness_max_us])
        })
    });
    let (lo, hi) = values
        .filter(|v| *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() {
        (lo / 3.0, hi * 2.0)
    } else {
        (0.1, 10.0)
    };
    let n = names.len().max(1) as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "lateness per service (summary.json): p50 dark, p99 mid, max light",
            (FAMILY, 16),
        )
        .margin_left(8)
        .margin_right(18)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5..n - 0.5, (lo..hi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .light_line_style(WHITE)
        .bold_line_style(GRID)
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 14))
        .y_desc("us")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(err)?;
    let w = 0.8 / runs.len().max(1) as f64;
    for (s, name) in names.iter().enumerate() {
        for (j, (i, r)) in runs.iter().enumerate() {
            let Some(st) = r.summary.services.as_ref().and_then(|m| m.get(name)) else {
                continue;
            };
            let x0 = s as f64 - 0.4 + j as f64 * w;
            let c = run_colour(*i);
            for (v, shade) in [
                (st.lateness_max_us, 0.7),
                (st.lateness_p99_us, 0.4),
                (st.lateness_p50_us, 0.0),
            ] {
                if v > 0.0 {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x0 + 0.02, lo), (x0 + w - 0.02, v)],
                            lighter(c, shade).filled(),
                        )))
                        .map_err(err)?;
                }
            }
        }
        // The service's name under its bars, in the label area.
        let (px, py) = chart.backend_coord(&(s as f64, lo));
        let (bx, by) = area.get_base_pixel();
        let style =
            TextStyle::from((FAMILY, 14).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
        area.draw_text(name, &style, (px - bx, py - by + 6))
            .map_err(err)?;
    }
    Ok(())
}
