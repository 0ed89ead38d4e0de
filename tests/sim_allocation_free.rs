//! The in-process tick loop (plant, controller, disturbance, metrics, CSV formatting) makes
//! no heap allocation per tick.

use std::io::{self, BufWriter};

use auv_shared::alloc_count::{count_allocations, CountingAllocator};
use auv_shared::scenario::{self, Evaluation};
use auv_shared::trajectory::{Extras, TrajectoryWriter};
use auv_sim::Simulation;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn a_counting_allocator_sees_allocations() {
    let (_, n) = count_allocations(|| std::hint::black_box(vec![1u8; 16]));
    assert!(
        n >= 1,
        "the counter must count, or the test below proves nothing"
    );
}

#[test]
fn simulation_ticks_allocate_nothing() {
    for (name, evaluation) in [
        ("paper", Evaluation::Tick),
        ("paper-exact", Evaluation::Stage),
        ("ctc", Evaluation::Tick),
        ("smc", Evaluation::Tick),
        // The Heavy: allocation, thruster lag, current, noisy sensors, the extra columns.
        ("heavy", Evaluation::Tick),
        ("heavy-current", Evaluation::Tick),
        ("heavy-noisy", Evaluation::Tick),
    ] {
        let mut s = scenario::load(name).unwrap();
        s.evaluation = evaluation;
        allocation_free(name, s);
    }
    // The lag-robust law: observer, filters, thrust estimate, the moments-first cut (its
    // bisection runs on the saturated ticks of the first seconds), the held-sample
    // prediction of the noisy sensors.
    for name in [
        "paper",
        "heavy",
        "heavy-current",
        "heavy-noisy",
        "heavy-slow",
    ] {
        let mut s = scenario::load(name).unwrap();
        s.controller.kind = scenario::ControllerKind::PidFtsmcRobust;
        allocation_free(&format!("{name} pid-ftsmc-robust"), s);
    }
}

fn allocation_free(name: &str, mut s: scenario::Scenario) {
    s.duration_s = 5.0;
    let extras = Extras::of(&s);
    let mut sim = Simulation::new(s).unwrap();
    let mut w = TrajectoryWriter::with_extras(BufWriter::new(io::sink()), extras).unwrap();
    let (out, n) = count_allocations(|| sim.run(|row| w.write(row).unwrap()));
    assert_eq!(out.ticks_run, 5000);
    assert_eq!(n, 0, "{name}: {n} allocations in 5000 ticks");
}
