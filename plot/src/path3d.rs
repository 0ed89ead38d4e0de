//! `path3d.png`: the path in space against the reference, as the paper's Fig. 2 (NED
//! coordinates as recorded: z is depth, drawn upwards as the paper does).

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::figures::legend;
use super::font::FAMILY;
use super::grid::{err, header, tick};
use super::run::{titled, PlotRun};
use super::style::{run_colour, GRID, REFERENCE, SIZE};

/// Points per path: a 3-D line has no pixel columns to decimate to, and a few thousand
/// points draw any curve of a 60 s run smoothly.
const POINTS: usize = 3000;

fn thin<T: Copy>(v: &[T]) -> impl Iterator<Item = T> + Clone + '_ {
    let step = (v.len() / POINTS).max(1);
    v.iter().step_by(step).copied().chain(v.last().copied())
}

fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(0.05);
    (lo - pad)..(hi + pad)
}

pub fn draw(runs: &[PlotRun], path: &Path) -> Result<()> {
    super::font::register();
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let entries = legend(runs, true);
    let (top, body) = root.split_vertically(super::grid::header_height(&entries));
    header(
        &top,
        &titled(
            runs,
            "Path in space against the reference (NED, m; z is depth, drawn upwards as in the paper)",
        ),
        &entries,
    )?;
    let all = || runs.iter().flat_map(|r| r.rows.iter());
    let xr = range(all().flat_map(|w| [w.eta[0], w.eta_ref[0]]));
    let yr = range(all().flat_map(|w| [w.eta[1], w.eta_ref[1]]));
    let zr = range(all().flat_map(|w| [w.eta[2], w.eta_ref[2]]));
    // plotters' vertical 3-D axis is its second one: (x, z, y).
    let mut chart = ChartBuilder::on(&body)
        .margin(20)
        .build_cartesian_3d(xr, zr, yr)
        .map_err(err)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.45;
        p.yaw = 0.75;
        p.scale = 0.8;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .light_grid_style(GRID)
        .max_light_lines(4)
        .label_style((FAMILY, 13))
        .x_formatter(&|v| format!("x {}", tick(*v)))
        .y_formatter(&|v| format!("depth z {}", tick(*v)))
        .z_formatter(&|v| format!("y {}", tick(*v)))
        .draw()
        .map_err(err)?;
    for (i, r) in runs.iter().enumerate() {
        let c = run_colour(i);
        let pts = thin(&r.rows).map(|w| (w.eta[0], w.eta[2], w.eta[1]));
        chart
            .draw_series(LineSeries::new(pts, ShapeStyle::from(&c).stroke_width(1)))
            .map_err(err)?;
        if let Some(w) = r.rows.first() {
            // The start: a filled dot.
            chart
                .draw_series(std::iter::once(Circle::new(
                    (w.eta[0], w.eta[2], w.eta[1]),
                    5,
                    c.filled(),
                )))
                .map_err(err)?;
        }
    }
    // The reference last, dashed over the paths: where it is hidden, it is not tracked.
    if let Some(first) = runs.first() {
        chart
            .draw_series(DashedLineSeries::new(
                thin(&first.rows).map(|w| (w.eta_ref[0], w.eta_ref[2], w.eta_ref[1])),
                7,
                5,
                ShapeStyle::from(&REFERENCE).stroke_width(2),
            ))
            .map_err(err)?;
    }
    let note = (FAMILY, 14).into_font().color(&RGBColor(80, 80, 80));
    body.draw_text(
        "dot: start; z is depth (NED)",
        &note,
        (16, SIZE.1 as i32 - 90),
    )
    .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
