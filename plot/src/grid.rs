//! The 3x2 figures (pose, error, velocity, thrust, disturbance): one panel per degree of
//! freedom, translations in the left column and rotations in the right, as in the paper,
//! under a common title and legend.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::decimate::min_max;
use super::font::FAMILY;
use super::style::{GRID, SIZE};

/// Columns a panel's series is decimated to: more than the panel has pixels.
const COLUMNS: usize = 700;

pub struct Series {
    pub colour: RGBColor,
    pub dashed: bool,
    /// (t, value), t ascending.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from all its points, decimated for drawing.
    pub fn new(
        colour: RGBColor,
        dashed: bool,
        points: impl IntoIterator<Item = (f64, f64)>,
        t: (f64, f64),
    ) -> Self {
        Self {
            colour,
            dashed,
            points: min_max(points, t, COLUMNS),
        }
    }
}

pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Log scale (the errors: values are drawn as given, so pass magnitudes).
    pub log: bool,
    /// Horizontal dashed lines (e.g. the actuator limits), and their colour.
    pub hlines: Vec<(f64, RGBColor)>,
    /// A value range that the data's own range is widened to (counts: from 0 to at least 1).
    pub at_least: Option<(f64, f64)>,
}

pub struct LegendEntry {
    pub label: String,
    pub colour: RGBColor,
    pub dashed: bool,
}

pub fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e}")
}

/// Draw a figure of panels in two columns into a PNG: six (in axis order x y z phi theta
/// psi, translation down the left) or eight (thrusters T1-T4 left, T5-T8 right).
pub fn draw(
    path: &Path,
    title: &str,
    legend: &[LegendEntry],
    panels: &[Panel],
    t: (f64, f64),
) -> Result<()> {
    super::font::register();
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(header_height(legend));
    header(&top, title, legend)?;
    let rows = panels.len().div_ceil(2).max(1);
    let cells = body.split_evenly((rows, 2));
    for (i, cell) in cells.iter().enumerate() {
        // Row r, column c holds panel rows c + r: x y z down the left, phi theta psi the right.
        let (r, c) = (i / 2, i % 2);
        if let Some(p) = panels.get(rows * c + r) {
            panel(cell, p, t, r + 1 == rows)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Pixels between two rows of the legend.
const LEGEND_ROW: u32 = 22;

/// Where each legend entry of label width `widths` goes, `(x, row)`: left to right, a new
/// row where the next one would run off a figure `width` wide.
pub fn legend_layout(widths: &[u32], width: u32) -> Vec<(i32, u32)> {
    let (mut x, mut row) = (16i32, 0u32);
    widths
        .iter()
        .map(|w| {
            let need = 38 + *w as i32;
            if x > 16 && x + need > width as i32 - 16 {
                x = 16;
                row += 1;
            }
            let at = (x, row);
            x += need + 28;
            at
        })
        .collect()
}

fn legend_font() -> FontDesc<'static> {
    (FAMILY, 16).into_font()
}

fn label_widths(legend: &[LegendEntry]) -> Vec<u32> {
    legend
        .iter()
        .map(|e| {
            legend_font()
                .box_size(&e.label)
                .map_or(9 * e.label.len() as u32, |(w, _)| w)
        })
        .collect()
}

/// The height of the title and the legend's rows.
pub fn header_height(legend: &[LegendEntry]) -> u32 {
    super::font::register();
    let rows = legend_layout(&label_widths(legend), SIZE.0)
        .iter()
        .map(|p| p.1)
        .max()
        .unwrap_or(0);
    58 + LEGEND_ROW * rows
}

/// The title, and the legend below it, wrapped into as many rows as it needs (the area
/// is [`header_height`] high).
pub fn header(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    legend: &[LegendEntry],
) -> Result<()> {
    area.draw_text(
        title,
        &(FAMILY, 22)
            .into_font()
            .style(FontStyle::Bold)
            .color(&BLACK),
        (14, 6),
    )
    .map_err(err)?;
    let font = legend_font().color(&BLACK);
    let at = legend_layout(&label_widths(legend), area.dim_in_pixel().0);
    for (e, (x, row)) in legend.iter().zip(at) {
        let y = 44 + (LEGEND_ROW * row) as i32;
        let style = ShapeStyle::from(&e.colour).stroke_width(3);
        if e.dashed {
            for k in 0..3 {
                area.draw(&PathElement::new(
                    vec![(x + 12 * k, y), (x + 12 * k + 7, y)],
                    style,
                ))
                .map_err(err)?;
            }
        } else {
            area.draw(&PathElement::new(vec![(x, y), (x + 31, y)], style))
                .map_err(err)?;
        }
        area.draw_text(&e.label, &font, (x + 38, y - 9))
            .map_err(err)?;
    }
    Ok(())
}

/// A tick label: short, whatever the magnitude.
pub fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The value range of the panel, padded; positive for a log panel.
fn y_range(p: &Panel) -> (f64, f64) {
    let (lo, hi) = data_range(p);
    match p.at_least {
        Some((a, b)) => (lo.min(a), hi.max(b)),
        None => (lo, hi),
    }
}

fn data_range(p: &Panel) -> (f64, f64) {
    let mut values: Vec<f64> = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q.1))
        .chain(p.hlines.iter().map(|h| h.0))
        .filter(|v| v.is_finite() && (!p.log || *v > 0.0))
        .collect();
    if values.is_empty() {
        return if p.log { (1e-9, 1.0) } else { (-1.0, 1.0) };
    }
    values.sort_by(f64::total_cmp);
    let (lo, hi) = (values[0], values[values.len() - 1]);
    if p.log {
        // Whole decades. The bottom is the 1st percentile: below it are the instants an
        // error crosses zero, which a log scale draws as spikes of no meaning.
        let p1 = values[values.len() / 100];
        let bottom = 10f64.powf(p1.log10().floor());
        let top = 10f64.powf(hi.log10().ceil());
        (bottom, if top > bottom { top } else { bottom * 10.0 })
    } else if hi - lo < 1e-12 * hi.abs().max(1.0) {
        let pad = (hi.abs() * 0.1).max(1e-3);
        (lo - pad, hi + pad)
    } else {
        let pad = (hi - lo) * 0.06;
        (lo - pad, hi + pad)
    }
}

/// The order of drawing: the roughest solid line first (a chattering run is a band that
/// would hide every line under it), the calmest last, then the dashed references on top.
fn draw_order(series: &[Series]) -> Vec<&Series> {
    let roughness =
        |s: &Series| -> f64 { s.points.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum() };
    let mut solid: Vec<(f64, &Series)> = series
        .iter()
        .filter(|s| !s.dashed)
        .map(|s| (roughness(s), s))
        .collect();
    solid.sort_by(|a, b| b.0.total_cmp(&a.0));
    solid
        .into_iter()
        .map(|(_, s)| s)
        .chain(series.iter().filter(|s| s.dashed))
        .collect()
}

macro_rules! fill_chart {
    ($chart:expr, $p:expr, $t:expr, $last_row:expr, $y0:expr, $ylabel_fmt:expr) => {{
        let chart = &mut $chart;
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(WHITE)
            .bold_line_style(GRID)
            .x_labels(7)
            .y_labels(6)
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 14))
            .y_desc($p.y_label.as_str())
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter($ylabel_fmt);
        if $last_row {
            mesh.x_desc("t (s)");
        }
        mesh.draw().map_err(err)?;
        for (v, colour) in &$p.hlines {
            chart
                .draw_series(DashedLineSeries::new(
                    [($t.0, *v), ($t.1, *v)],
                    8,
                    5,
                    ShapeStyle::from(colour).stroke_width(2),
                ))
                .map_err(err)?;
        }
        for s in draw_order(&$p.series) {
            let pts = s.points.iter().map(|q| (q.0, q.1.clamp($y0.0, $y0.1)));
            // Data lines are 1 px: plotters 0.3.7 draws a thick, near-vertical segment
            // past its ends (the spikes of min/max decimation reached below the axis).
            // Dashes are short, so the reference may be 2 px.
            let style = ShapeStyle::from(&s.colour).stroke_width(if s.dashed { 2 } else { 1 });
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 7, 5, style))
                    .map_err(err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(err)?;
            }
        }
    }};
}

pub fn panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    p: &Panel,
    t: (f64, f64),
    last_row: bool,
) -> Result<()> {
    let (y0, y1) = y_range(p);
    let mut b = ChartBuilder::on(area);
    b.caption(&p.title, (FAMILY, 16))
        .margin_left(8)
        .margin_right(18)
        .margin_top(6)
        .margin_bottom(2)
        .x_label_area_size(if last_row { 40 } else { 22 })
        .y_label_area_size(70);
    if p.log {
        let mut chart = b
            .build_cartesian_2d(t.0..t.1, (y0..y1).log_scale())
            .map_err(err)?;
        fill_chart!(chart, p, t, last_row, (y0, y1), &|v: &f64| format!(
            "{v:.0e}"
        ));
    } else {
        let mut chart = b.build_cartesian_2d(t.0..t.1, y0..y1).map_err(err)?;
        // A tick at 0 computed as 7e-18 is a 0.
        let zero = (y1 - y0).abs() * 1e-9;
        let label = move |v: &f64| tick(if v.abs() < zero { 0.0 } else { *v });
        fill_chart!(chart, p, t, last_row, (y0, y1), &label);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_legend_wraps_inside_the_figure() {
        // Eight runs of 200-pixel labels cannot stand in one row of 1200 pixels.
        let at = legend_layout(&[200; 8], 1200);
        assert_eq!(at[0], (16, 0));
        assert!(at.iter().any(|p| p.1 > 0), "{at:?}");
        for (x, _) in &at {
            assert!(*x + 38 + 200 <= 1200 - 16, "{at:?}");
        }
        // Rows fill left to right, and a short legend is one row.
        assert!(at.windows(2).all(|w| w[1].1 >= w[0].1));
        assert!(legend_layout(&[100; 3], 1200).iter().all(|p| p.1 == 0));
        // One label wider than the figure still gets a place (its own row).
        assert_eq!(legend_layout(&[5000, 10], 1200)[1], (16, 1));
    }
}
