//! In-process speed of the `paper` scenario and of the Heavy ones (allocation, thruster lag,
//! current, noisy sensors, their extra CSV columns): ticks per second, median of repeated
//! 60 s runs: without output, with the CSV formatted on the tick thread, and with the CSV
//! formatted on a writer thread as `auv sim` does (rows spooled in batches).
//!
//! Then the controllers' own cost per tick, `pid-ftsmc` and `pid-ftsmc-robust` on the same
//! inputs: the measured states and references of a recorded run, each law stepped over
//! them alone (median ns per tick), and the whole in-process run with each law.
//!
//! `cargo bench --bench sim_throughput`

use std::io::{self, BufWriter};

use std::time::Instant;

use auv_controller::{AnyController, Controller};
use auv_shared::model::Model;
use auv_shared::reference::{AnyReference, Reference};
use auv_shared::scenario::{self, ControllerKind};
use auv_shared::spool::Spool;
use auv_shared::trajectory::{Extras, TrajectoryRow, TrajectoryWriter};
use auv_shared::{State, DT};
use auv_sim::Simulation;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let repeats = 7;
    for name in ["paper", "heavy", "heavy-current", "heavy-noisy"] {
        bench(name, repeats);
    }
    for name in [
        "paper",
        "heavy",
        "heavy-current",
        "heavy-noisy",
        "heavy-slow",
    ] {
        controllers(name, repeats);
    }
}

/// Each law's cost per tick on the inputs of its own recorded run (the measured states and
/// references it saw), and the whole run with it.
fn controllers(name: &str, repeats: usize) {
    for kind in [ControllerKind::PidFtsmc, ControllerKind::PidFtsmcRobust] {
        let mut s = scenario::load(name).unwrap();
        s.controller.kind = kind;
        let reference = AnyReference::from_scenario(&s);
        let mut inputs = Vec::new();
        let mut sim = Simulation::new(s.clone()).unwrap();
        sim.run(|row| {
            inputs.push((
                State::new(row.eta_meas, row.nu_meas),
                reference.sample(row.t),
            ))
        });
        let mut per_tick = Vec::new();
        let mut saturated = 0;
        for _ in 0..repeats {
            let mut c = AnyController::from_scenario(&s, Model::new(s.vehicle.clone()).unwrap());
            saturated = 0;
            let t0 = Instant::now();
            for (x, r) in &inputs {
                if let Ok(out) = std::hint::black_box(c.step(x, r)) {
                    saturated += out.saturated as usize;
                }
            }
            per_tick.push(t0.elapsed().as_secs_f64() / inputs.len() as f64 * 1e9);
        }
        let mut rates = Vec::new();
        for _ in 0..repeats {
            let mut sim = Simulation::new(s.clone()).unwrap();
            let out = sim.run(|row| {
                std::hint::black_box(row);
            });
            rates.push(out.ticks_run as f64 / out.wall_s);
        }
        println!(
            "{name:<13} {:<17}: controller median {:>6.0} ns/tick over {} ticks ({saturated} saturated); whole run median {:>9.0} ticks/s ({} runs, {} s simulated each)",
            kind.as_str(),
            median(per_tick),
            inputs.len(),
            median(rates),
            repeats,
            inputs.len() as f64 * DT
        );
    }
}

fn bench(name: &str, repeats: usize) {
    for (label, mode) in [("no output", 0), ("CSV inline", 1), ("CSV spooled", 2)] {
        let mut rates = Vec::new();
        let mut walls = Vec::new();
        for _ in 0..repeats {
            let s = scenario::load(name).unwrap();
            let extras = Extras::of(&s);
            let mut sim = Simulation::new(s).unwrap();
            let mut w = TrajectoryWriter::with_extras(BufWriter::new(io::sink()), extras).unwrap();
            let out = match mode {
                0 => sim.run(|row| {
                    std::hint::black_box(row);
                }),
                1 => sim.run(|row| w.write(row).unwrap()),
                _ => {
                    let mut spool =
                        Spool::start("csv", 4096, 8, move |rows: &[TrajectoryRow]| {
                            rows.iter().try_for_each(|r| w.write(r))
                        })
                        .unwrap();
                    let out = sim.run(|row| spool.push(*row));
                    spool.finish().unwrap();
                    out
                }
            };
            assert!(out.diverged.is_none());
            rates.push(out.ticks_run as f64 / out.wall_s);
            walls.push(out.wall_s);
        }
        println!(
            "{name:<13} 60 s, {label:<13}: median {:>9.0} ticks/s, median wall {:.3} s ({} runs)",
            median(rates),
            median(walls),
            repeats
        );
    }
}
