//! Per-tick statistics kept without allocating: a preallocated lateness histogram and
//! counters, summarised into heartbeats.

use hdrhistogram::Histogram;

use crate::messages::Heartbeat;
#[cfg(doc)]
use crate::runtime::clock::TICK_NS;
use crate::runtime::clock::{now_ns, process_cpu_ns, sleep_until_ns};

pub struct TickStats {
    lateness: Histogram<u64>,
    loop_latency: Histogram<u64>,
    pub ticks: u64,
    pub deadline_misses: u64,
    pub rejected: u64,
    pub gaps: u64,
    /// Publishes that failed (see [`crate::runtime::output`]).
    pub publish_failures: u64,
    pub tick: u64,
    pub status: u32,
}

impl TickStats {
    pub fn new() -> Self {
        Self {
            // 1 ns to 10 s at 3 significant digits: allocated once here.
            lateness: Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid bounds"),
            loop_latency: Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid bounds"),
            ticks: 0,
            deadline_misses: 0,
            rejected: 0,
            gaps: 0,
            publish_failures: 0,
            tick: 0,
            status: 0,
        }
    }

    /// Record one tick's lateness (wake time minus scheduled time), saturating at the bounds.
    #[inline]
    pub fn record_lateness(&mut self, ns: u64) {
        self.lateness.saturating_record(ns.max(1));
    }

    /// Realtime: sleep until the absolute time `due_ns` and record the lateness, which it
    /// returns (more than [`TICK_NS`]: the wake-up is past the next tick, a deadline miss
    /// for the caller to count). `None` when a signal woke the thread early (the caller
    /// looks at its stop flag and tries again).
    pub fn sleep_to_tick(&mut self, due_ns: u64) -> Option<u64> {
        sleep_until_ns(due_ns);
        let now = now_ns();
        if now < due_ns {
            return None;
        }
        self.record_lateness(now - due_ns);
        Some(now - due_ns)
    }

    /// Record one state-to-command round trip (plant only).
    #[inline]
    pub fn record_loop_latency(&mut self, ns: u64) {
        self.loop_latency.saturating_record(ns.max(1));
    }

    pub fn lateness_us(&self) -> (f64, f64, f64) {
        if self.lateness.is_empty() {
            return (0.0, 0.0, 0.0);
        }
        (
            self.lateness.value_at_quantile(0.5) as f64 / 1e3,
            self.lateness.value_at_quantile(0.99) as f64 / 1e3,
            self.lateness.max() as f64 / 1e3,
        )
    }

    /// Fill the statistics of a heartbeat (no allocation: walks the histogram's buckets).
    pub fn heartbeat(&self, service: u32, phase: u32, tick_allocations: u64) -> Heartbeat {
        let (p50, p99, p999, max) = if self.lateness.is_empty() {
            (0, 0, 0, 0)
        } else {
            (
                self.lateness.value_at_quantile(0.5),
                self.lateness.value_at_quantile(0.99),
                self.lateness.value_at_quantile(0.999),
                self.lateness.max(),
            )
        };
        Heartbeat {
            service,
            phase,
            status: self.status,
            pid: std::process::id(),
            tick: self.tick,
            ticks: self.ticks,
            deadline_misses: self.deadline_misses,
            rejected: self.rejected,
            gaps: self.gaps,
            publish_failures: self.publish_failures,
            tick_allocations,
            lateness_p50_ns: p50,
            lateness_p99_ns: p99,
            lateness_p999_ns: p999,
            lateness_max_ns: max,
            cpu_ns: process_cpu_ns(),
            loop_latency_p50_ns: quantile(&self.loop_latency, 0.5),
            loop_latency_p99_ns: quantile(&self.loop_latency, 0.99),
        }
    }
}

fn quantile(h: &Histogram<u64>, q: f64) -> u64 {
    if h.is_empty() {
        0
    } else {
        h.value_at_quantile(q)
    }
}

impl Default for TickStats {
    fn default() -> Self {
        Self::new()
    }
}
