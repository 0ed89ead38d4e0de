//! How long a study will take, said before it starts: measured here and now, on this
//! machine as loaded as it is, from one run of the study's own scenario at its own
//! duration (the cost per tick is not constant: a 1 s paper run makes 750 000 ticks/s, a
//! 20 s one 110 000, so a short run scaled up would promise a quarter of the time).
//! Runs longer than [`MEASURED_S`] are measured at that length and scaled: a lower bound.

use std::time::{Duration, Instant};

use auv_shared::scenario::Scenario;

use super::objective::{evaluate, Weights};

/// The longest run measured (s of simulated time).
const MEASURED_S: f64 = 60.0;

/// The wall time of one run of `s`: one run of at most [`MEASURED_S`], scaled to its
/// duration; and the length and wall time of the run measured.
pub fn per_run(s: &Scenario, w: &Weights) -> (Duration, f64, Duration) {
    let mut short = s.clone();
    short.duration_s = s.duration_s.min(MEASURED_S);
    // A fault past the short run's end would refuse it; the faults cost nothing to time.
    short.faults.clear();
    let t0 = Instant::now();
    let _ = evaluate(short.clone(), None, w);
    let measured = t0.elapsed();
    let scale = s.duration_s / short.duration_s;
    (measured.mul_f64(scale), short.duration_s, measured)
}

/// "estimated 5h 20m on 2 threads (a 1 s run took 4.1 ms here)": `n` runs of `s`.
pub fn of_runs(s: &Scenario, w: &Weights, n: usize, threads: usize) -> String {
    let (one, short_s, measured) = per_run(s, w);
    let total = one.as_secs_f64() * n as f64 / threads.max(1) as f64;
    let total = match total {
        t if t < 60.0 => format!("{t:.1} s"),
        // Whole seconds (humantime would print nanoseconds).
        t => humantime::format_duration(Duration::from_secs_f64(t.min(1e15).ceil())).to_string(),
    };
    format!(
        "estimated {total} on {threads} threads (a {} s run took {:.1} ms here)",
        auv_shared::fmt::num(short_s),
        measured.as_secs_f64() * 1e3
    )
}
