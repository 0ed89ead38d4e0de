//! Colours and sizes of the figures. Run colours are the Tableau 10 palette (distinct, and
//! readable by most colour-blind readers); tests look for them in the pixels.

use plotters::style::RGBColor;

/// The size of every figure (px).
pub const SIZE: (u32, u32) = (1200, 800);

/// The colour of run `i` (cycled).
pub fn run_colour(i: usize) -> RGBColor {
    const PALETTE: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    PALETTE[i % PALETTE.len()]
}

/// The reference trajectory: black, dashed.
pub const REFERENCE: RGBColor = RGBColor(0, 0, 0);
/// The actuator limits: dark grey, dashed.
pub const LIMIT: RGBColor = RGBColor(90, 90, 90);
/// Grid lines.
pub const GRID: RGBColor = RGBColor(225, 225, 225);

/// A colour mixed with white: `f = 0` the colour, `f = 1` white.
pub fn lighter(c: RGBColor, f: f64) -> RGBColor {
    let mix = |v: u8| (v as f64 + (255.0 - v as f64) * f).round() as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}
