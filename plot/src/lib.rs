//! The figures of one or more runs (`auv plot`, `auv paper`): PNGs drawn in pure Rust
//! (plotters' bitmap backend, an embedded font), several runs overlaid and labelled by
//! scenario. Long series are decimated to min/max per pixel column so peaks stay visible.
//!
//! The crate: figures, and reading a finished run directory back ([`run_dir`]: `auv
//! compare`, `auv plot`, `auv bench`). It may use `shared` only; it never writes into a
//! run directory (its figures go where the caller says).

pub mod decimate;
pub mod figures;
pub mod font;
pub mod grid;
pub mod path3d;
pub mod run;
pub mod run_dir;
pub mod style;
pub mod timing;
pub mod versus;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

pub use run::{Limits, PlotRun};

/// The figures of every run: the six-panel ones and the path always, `thrusters.png` when
/// a run has the Heavy's thrusters, `timing.png` when a run has a `status.csv`. Returns the files written.
pub fn write_all(runs: &[PlotRun], out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("{}", out.display()))?;
    type Figure = fn(&[PlotRun], &Path) -> Result<()>;
    let mut figures: Vec<(&str, Figure)> = vec![
        ("path3d.png", path3d::draw),
        ("pose.png", figures::pose),
        ("error.png", figures::error),
        ("velocity.png", figures::velocity),
        ("thrust.png", figures::thrust),
        ("disturbance.png", figures::disturbance),
    ];
    if figures::has_thrusters(runs) {
        figures.push(("thrusters.png", figures::thrusters));
    }
    if timing::applies(runs) {
        figures.push(("timing.png", timing::draw));
    }
    let mut written = Vec::with_capacity(figures.len());
    for (name, draw) in figures {
        let path = out.join(name);
        draw(runs, &path).with_context(|| format!("{}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}
