//! `auv versus`'s figure: depth against the reference and |e_z| (log) down the left, the
//! horizontal errors down the right (the modes that hold x and y), every flight overlaid.
//! The flights come as plain samples ([`Flown`]): the study that flew them is not ours to
//! know.

use std::path::Path;

use anyhow::Result;

use crate::grid::{self, LegendEntry, Panel, Series};
use crate::style::{run_colour, REFERENCE};

/// One flight: who flew it, whether it holds x and y, and its samples `(t, eta, eta_ref)`.
pub struct Flown {
    pub who: String,
    pub holds_xy: bool,
    pub samples: Vec<Sample>,
}

/// One sample of a flight: run time (s), the pose and its reference.
pub struct Sample {
    pub t: f64,
    pub eta: [f64; 6],
    pub eta_ref: [f64; 6],
}

pub fn draw(flights: &[Flown], duration_s: f64, path: &Path) -> Result<()> {
    let t = (0.0, duration_s);
    let each = |f: &dyn Fn(&Sample) -> f64, only_xy: bool| -> Vec<Series> {
        flights
            .iter()
            .enumerate()
            .filter(|(_, fl)| !only_xy || fl.holds_xy)
            .map(|(i, fl)| {
                Series::new(
                    run_colour(i),
                    false,
                    fl.samples.iter().map(|s| (s.t, f(s))),
                    t,
                )
            })
            .collect()
    };
    let mut depth = each(&|s| s.eta[2], false);
    if let Some(first) = flights.first() {
        depth.push(Series::new(
            REFERENCE,
            true,
            first.samples.iter().map(|s| (s.t, s.eta_ref[2])),
            t,
        ));
    }
    let panel = |title: &str, y: &str, series: Vec<Series>, log: bool| Panel {
        title: title.into(),
        y_label: y.into(),
        series,
        log,
        hlines: vec![],
        at_least: None,
    };
    let panels = [
        panel("depth z and its reference", "z (m, down)", depth, false),
        panel(
            "|z - z_ref|",
            "|e_z| (m)",
            each(&|s| (s.eta[2] - s.eta_ref[2]).abs(), false),
            true,
        ),
        panel(
            "x - x_ref (modes that hold x)",
            "e_x (m)",
            each(&|s| s.eta[0] - s.eta_ref[0], true),
            false,
        ),
        panel(
            "y - y_ref (modes that hold y)",
            "e_y (m)",
            each(&|s| s.eta[1] - s.eta_ref[1], true),
            false,
        ),
    ];
    let mut legend: Vec<LegendEntry> = flights
        .iter()
        .enumerate()
        .map(|(i, f)| LegendEntry {
            label: f.who.clone(),
            colour: run_colour(i),
            dashed: false,
        })
        .collect();
    legend.push(LegendEntry {
        label: "reference".into(),
        colour: REFERENCE,
        dashed: true,
    });
    grid::draw(
        path,
        "On ArduSub's SITL: auv against ArduSub's own GUIDED and ALT_HOLD (ArduSub's estimate)",
        &legend,
        &panels,
        t,
    )
}
