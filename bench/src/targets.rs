//! The targets of issue 13, each a bound on a number of one bench run (most of them a
//! ratio to the floor or the ring measured in the same run), and the ratios themselves.

use serde::Serialize;

/// Lockstep on an idle machine, ticks per second.
pub const LOCKSTEP_TICKS_PER_S: f64 = 20_000.0;
/// Lockstep ticks/s over the ring's cycles/s.
pub const LOCKSTEP_OVER_RING: f64 = 0.8;
/// The plant's lateness p99 over the floor's p99 at the same scheduling.
pub const PLANT_P99_OVER_FLOOR: f64 = 1.3;
/// Stale commands over what the floor predicts.
pub const STALE_OVER_PREDICTION: f64 = 1.5;
/// The whole stack's CPU, % of one core.
pub const STACK_CPU_PCT: f64 = 15.0;

/// Hops on the critical path of one lockstep tick: the plant's state wakes the controller
/// and the disturbance (in parallel), their outputs wake the plant. The recorder is off
/// the path (the plant waits for it only 1024 ticks behind).
pub const LOCKSTEP_HOPS_PER_TICK: f64 = 2.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Bound {
    #[serde(rename = ">=")]
    AtLeast,
    #[serde(rename = "<=")]
    AtMost,
}

/// One target: the measured value, its bound, and whether it was met (`None`: nothing
/// measured).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Target {
    pub what: String,
    pub value: Option<f64>,
    pub bound: Bound,
    pub limit: f64,
    pub met: Option<bool>,
}

impl Target {
    pub fn new(what: impl Into<String>, value: Option<f64>, bound: Bound, limit: f64) -> Self {
        let met = value.map(|v| match bound {
            Bound::AtLeast => v >= limit,
            Bound::AtMost => v <= limit,
        });
        Self {
            what: what.into(),
            value,
            bound,
            limit,
            met,
        }
    }

    /// Stale commands against the floor's prediction. A floor that predicts none (a
    /// short probe with no late wake) leaves the ratio undefined: a run with no stale
    /// command meets it, and one with some has no verdict (`n/a`): a ratio to zero is not a
    /// failure, only a probe too short to compare with.
    pub fn stale(what: impl Into<String>, stale: f64, predicted: Option<f64>) -> Self {
        let mut t = Self::new(
            what,
            predicted.and_then(|p| ratio(stale, p)),
            Bound::AtMost,
            STALE_OVER_PREDICTION,
        );
        if t.value.is_none() && predicted == Some(0.0) {
            t.met = (stale == 0.0).then_some(true);
        }
        t
    }

    /// The bound as the table shows it, e.g. `<= 1.3x`.
    pub fn bound_text(&self, unit: &str) -> String {
        let op = match self.bound {
            Bound::AtLeast => ">=",
            Bound::AtMost => "<=",
        };
        format!("{op} {}{unit}", crate::num::num(self.limit))
    }
}

/// `a / b` when both are finite and `b > 0`.
pub fn ratio(a: f64, b: f64) -> Option<f64> {
    (a.is_finite() && b.is_finite() && b > 0.0).then(|| a / b)
}

/// Lockstep against the ring per hop: its hops per second (ticks/s times the hops of a
/// tick's critical path) over the ring's (cycles/s times its hops per cycle).
pub fn per_hop(ticks_per_s: f64, ring_cycles_per_s: f64, ring_hops: u32) -> Option<f64> {
    ratio(
        ticks_per_s * LOCKSTEP_HOPS_PER_TICK,
        ring_cycles_per_s * ring_hops as f64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bound_is_met_at_its_limit_and_unknown_without_a_value() {
        let t = Target::new("x", Some(1.3), Bound::AtMost, PLANT_P99_OVER_FLOOR);
        assert_eq!(t.met, Some(true));
        assert_eq!(
            Target::new("x", Some(1.31), Bound::AtMost, 1.3).met,
            Some(false)
        );
        assert_eq!(
            Target::new("x", Some(19_999.0), Bound::AtLeast, 20_000.0).met,
            Some(false)
        );
        assert_eq!(Target::new("x", None, Bound::AtLeast, 1.0).met, None);
        assert_eq!(t.bound_text("x"), "<= 1.3x");
    }

    #[test]
    fn ratios_need_a_positive_finite_divisor() {
        assert_eq!(ratio(3.0, 2.0), Some(1.5));
        assert_eq!(ratio(3.0, 0.0), None);
        assert_eq!(ratio(f64::NAN, 2.0), None);
        assert_eq!(ratio(1.0, f64::INFINITY), None);
        // 10k ticks/s = 20k hops/s against a 10k cycles/s ring = 30k hops/s.
        assert_eq!(per_hop(10_000.0, 10_000.0, 3), Some(2.0 / 3.0));
    }

    #[test]
    fn stale_commands_against_the_prediction() {
        let t = Target::stale("s", 0.003, Some(0.002));
        assert_eq!(t.value, Some(1.5));
        assert_eq!(t.met, Some(true));
        assert_eq!(Target::stale("s", 0.004, Some(0.002)).met, Some(false));
        // A floor that predicts none: no stale command meets it; some is no verdict.
        assert_eq!(Target::stale("s", 0.0, Some(0.0)).met, Some(true));
        let t = Target::stale("s", 0.001, Some(0.0));
        assert_eq!((t.value, t.met), (None, None));
        // No floor at all (refused): unknown.
        assert_eq!(Target::stale("s", 0.001, None).met, None);
    }
}
