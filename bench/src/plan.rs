//! How long each step of `auv bench` runs, and the realtime variants of the stack: one
//! table, so a variant (e.g. the bridge with its ROS 2 gateway) is one more line.

use serde::Serialize;

/// The durations of one bench run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// `full`, `quick`, or `scaled` (the hidden `--seconds` of the tests).
    pub mode: &'static str,
    /// Simulated seconds of the in-process run.
    pub sim_s: f64,
    /// In-process runs (the median is reported).
    pub sim_repeats: usize,
    /// Each wake-up probe (s): the host floor, and the one beside each realtime variant.
    pub probe_s: f64,
    /// cyclictest's loops (1 ms each) per variant.
    pub cyclictest_loops: u64,
    /// Round trips of the iceoryx2 ring.
    pub ring_cycles: u64,
    /// Simulated seconds of each lockstep run.
    pub lockstep_s: f64,
    /// Seconds of each realtime run.
    pub realtime_s: f64,
}

impl Plan {
    /// The measurement the README's table comes from (about 6 minutes).
    pub fn full() -> Self {
        Self {
            mode: "full",
            sim_s: 60.0,
            sim_repeats: 3,
            probe_s: 5.0,
            cyclictest_loops: 5000,
            ring_cycles: 100_000,
            lockstep_s: 60.0,
            realtime_s: 60.0,
        }
    }

    /// `--quick`: the same steps, shorter (about 2 minutes).
    pub fn quick() -> Self {
        Self {
            mode: "quick",
            sim_s: 60.0,
            sim_repeats: 1,
            probe_s: 2.0,
            cyclictest_loops: 2000,
            ring_cycles: 20_000,
            lockstep_s: 20.0,
            realtime_s: 15.0,
        }
    }

    /// Every step scaled to about `s` seconds (the process test: every row, no meaning).
    pub fn scaled(s: f64) -> Self {
        Self {
            mode: "scaled",
            sim_s: s,
            sim_repeats: 1,
            probe_s: (s / 4.0).max(0.05),
            cyclictest_loops: ((s * 250.0) as u64).max(50),
            ring_cycles: ((s * 1000.0) as u64).max(100),
            lockstep_s: s,
            realtime_s: s,
        }
    }
}

/// One realtime run of the stack.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StackVariant {
    pub name: &'static str,
    /// SCHED_FIFO 80, mlockall and PM QoS 0 (scenario `[runtime]` keys); else normal
    /// priority, nothing held.
    pub fifo_pmqos: bool,
    /// PM QoS 0 only (`[runtime] cpu_dma_latency_us = 0`), at normal priority.
    pub pm_qos: bool,
    /// With the Zenoh bridge at its default rate.
    pub bridge: bool,
    /// The bridge's ROS 2 gateway too (`--ros2`), publishing to a Zenoh router that the
    /// bench opens in its own process, where a subscriber takes every sample (what
    /// rmw_zenohd and one ROS 2 subscriber would do).
    pub ros2: bool,
    /// More `auv run` arguments.
    pub extra_args: &'static [&'static str],
}

/// The realtime variants, run one after the other, each with its floor probe beside it.
pub const VARIANTS: &[StackVariant] = &[
    StackVariant {
        name: "normal",
        fifo_pmqos: false,
        pm_qos: false,
        bridge: false,
        ros2: false,
        extra_args: &[],
    },
    StackVariant {
        name: "normal+bridge",
        fifo_pmqos: false,
        pm_qos: false,
        bridge: true,
        ros2: false,
        extra_args: &[],
    },
    StackVariant {
        name: "normal+pmqos0+bridge",
        fifo_pmqos: false,
        pm_qos: true,
        bridge: true,
        ros2: false,
        extra_args: &[],
    },
    StackVariant {
        name: "fifo80+pmqos0",
        fifo_pmqos: true,
        pm_qos: false,
        bridge: false,
        ros2: false,
        extra_args: &[],
    },
    StackVariant {
        name: "fifo80+pmqos0+bridge",
        fifo_pmqos: true,
        pm_qos: false,
        bridge: true,
        ros2: false,
        extra_args: &[],
    },
    StackVariant {
        name: "normal+bridge+ros2",
        fifo_pmqos: false,
        pm_qos: false,
        bridge: true,
        ros2: true,
        extra_args: &[],
    },
];

impl StackVariant {
    /// The probe variant at the same scheduling.
    pub fn floor(&self) -> crate::host::probe::Variant {
        crate::host::probe::Variant {
            fifo: self.fifo_pmqos,
            pm_qos: self.fifo_pmqos || self.pm_qos,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variant_has_its_own_name_and_a_floor_at_its_scheduling() {
        let mut names: Vec<_> = VARIANTS.iter().map(|v| v.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), VARIANTS.len());
        for v in VARIANTS {
            assert!(v.name.starts_with(&v.floor().name()), "{}", v.name);
        }
    }

    #[test]
    fn quick_is_shorter_than_full() {
        let (f, q) = (Plan::full(), Plan::quick());
        assert!(q.realtime_s < f.realtime_s && q.lockstep_s < f.lockstep_s);
        assert_eq!((f.realtime_s, q.realtime_s), (60.0, 15.0));
    }
}
