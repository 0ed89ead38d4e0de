//! In-process speed of the `paper` scenario: ticks per second, median of repeated 60 s runs,
//! with the CSV formatted into a sink and without any output.
//!
//! `cargo bench --bench sim_throughput`

use std::io::{self, BufWriter};

use auv::sim::Simulation;
use auv_shared::scenario;
use auv_shared::trajectory::TrajectoryWriter;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let repeats = 7;
    for (label, csv) in [("no output", false), ("CSV formatted", true)] {
        let mut rates = Vec::new();
        let mut walls = Vec::new();
        for _ in 0..repeats {
            let mut sim = Simulation::new(scenario::load("paper").unwrap()).unwrap();
            let mut w = TrajectoryWriter::new(BufWriter::new(io::sink())).unwrap();
            let out = if csv {
                sim.run(|row| w.write(row).unwrap())
            } else {
                sim.run(|row| {
                    std::hint::black_box(row);
                })
            };
            assert!(out.diverged.is_none());
            rates.push(out.ticks_run as f64 / out.wall_s);
            walls.push(out.wall_s);
        }
        println!(
            "paper 60 s, {label:<13}: median {:>9.0} ticks/s, median wall {:.3} s ({} runs)",
            median(rates),
            median(walls),
            repeats
        );
    }
}
