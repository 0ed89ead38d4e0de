//! The plant's input gate: which command and disturbance the step `x_k-1 -> x_k` applies,
//! as pure logic (no bus, no clock), so that the process and the in-process simulator
//! apply the same rules.
//!
//! - An input belongs to a tick; for the step k-1 -> k only ticks below k can exist, so an
//!   input claiming tick k or later is refused, and one not newer than the last seen is
//!   old news.
//! - A command is admitted if it is finite and not flagged `FAULT`, then clipped to the
//!   actuator box (thrusters cannot do more); a disturbance if it is finite. Anything else
//!   is refused and never integrated.
//! - Fresh: the admitted input of tick k-1. Else the last admitted one is held
//!   (zero-order hold, `STALE_*`) for up to `timeout_ticks`; after that, zero (`FAILSAFE`
//!   for the command: tau = 0; `DISTURBANCE_TIMEOUT` for the disturbance).
//! - A refused input still counts as seen (it ends the lockstep wait for its tick) but is
//!   never fresh, so a controller that keeps faulting ends in failsafe.
//!
//! In `auv sim` every input is fresh, so the gate applies exactly what was computed.

use auv_shared::limits::{admit_wrench, ActuatorLimits, AdmittedTau, AdmittedWrench};
use auv_shared::messages::{command_status, input_status};
use auv_shared::{Vector6, DT};

/// What became of an offered input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Offer {
    /// The newest admitted input of its kind.
    Admitted,
    /// From the future, non-finite or flagged faulty: counted as rejected.
    Refused,
    /// Not newer than one already seen: ignored.
    Old,
    /// "Nothing this tick" (lockstep `silent`): seen, not applied, not refused.
    Withheld,
}

/// The inputs of one step and how they were obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Applied {
    pub tau: AdmittedTau,
    pub d: AdmittedWrench,
    /// [`input_status`] bits: `STALE_COMMAND`, `FAILSAFE`, `STALE_DISTURBANCE`,
    /// `DISTURBANCE_TIMEOUT`.
    pub status: u32,
    /// The tick of the command applied (held or fresh), `None` if none was ever admitted.
    pub command_tick: Option<u64>,
}

/// The latest admitted input of one kind and the tick it belongs to, and the tick of the
/// latest one seen at all (a refused one too).
#[derive(Clone, Copy, Debug)]
struct Latest<T> {
    value: T,
    tick: Option<u64>,
    seen: Option<u64>,
}

impl<T: Copy> Latest<T> {
    fn new(zero: T) -> Self {
        Self {
            value: zero,
            tick: None,
            seen: None,
        }
    }

    /// Whether an input of `tick` is news for the step k-1 -> k: newer than anything seen,
    /// and not from the future.
    fn is_news(&self, tick: u64, k: u64) -> bool {
        tick < k && self.seen.is_none_or(|t| tick > t)
    }

    /// The input for the step k-1 -> k: fresh if it belongs to tick k-1, else held, else
    /// (after the timeout) `zero`.
    fn select(&self, k: u64, timeout_ticks: u64, stale: u32, timed_out: u32, zero: T) -> (T, u32) {
        // Only ticks below k are kept, so `k - 1 - t` cannot underflow.
        match self.tick {
            Some(t) if t + 1 == k => (self.value, 0),
            Some(t) if (k - 1).saturating_sub(t) <= timeout_ticks => (self.value, stale),
            None if k <= timeout_ticks => (zero, stale),
            _ => (zero, stale | timed_out),
        }
    }
}

/// The gate of one plant.
#[derive(Clone, Debug)]
pub struct InputGate {
    limits: ActuatorLimits,
    timeout_ticks: u64,
    cmd: Latest<AdmittedTau>,
    dist: Latest<AdmittedWrench>,
}

/// The scenario's `command_timeout` in ticks.
pub fn timeout_ticks(command_timeout_ms: f64) -> u64 {
    (command_timeout_ms * 1e-3 / DT).round() as u64
}

impl InputGate {
    pub fn new(limits: ActuatorLimits, timeout_ticks: u64) -> Self {
        Self {
            limits,
            timeout_ticks,
            cmd: Latest::new(AdmittedTau::ZERO),
            dist: Latest::new(AdmittedWrench::ZERO),
        }
    }

    /// A command of `tick` (with its `command_status`) offered for the step k-1 -> k.
    /// A command flagged `WITHHELD` (a `silent` fault in lockstep) is seen and not
    /// admitted: the tick passes as if nothing had come.
    pub fn offer_command(&mut self, k: u64, tick: u64, tau: &Vector6, status: u32) -> Offer {
        if tick >= k {
            return Offer::Refused;
        }
        if !self.cmd.is_news(tick, k) {
            return Offer::Old;
        }
        self.cmd.seen = Some(tick);
        if status & command_status::WITHHELD != 0 {
            return Offer::Withheld;
        }
        match self.limits.admit(tau) {
            Ok(tau) if status & command_status::FAULT == 0 => {
                self.cmd.value = tau;
                self.cmd.tick = Some(tick);
                Offer::Admitted
            }
            _ => Offer::Refused,
        }
    }

    /// A disturbance of `tick` offered for the step k-1 -> k.
    pub fn offer_disturbance(&mut self, k: u64, tick: u64, wrench: &Vector6, status: u32) -> Offer {
        if !self.dist.is_news(tick, k) {
            return if tick >= k {
                Offer::Refused
            } else {
                Offer::Old
            };
        }
        self.dist.seen = Some(tick);
        if status & command_status::WITHHELD != 0 {
            return Offer::Withheld;
        }
        match admit_wrench(wrench) {
            Ok(w) => {
                self.dist.value = w;
                self.dist.tick = Some(tick);
                Offer::Admitted
            }
            Err(_) => Offer::Refused,
        }
    }

    /// A restarted plant at `x_k`: the inputs its predecessor applied over the step
    /// k-1 -> k (`command_tick`: the command's tick, `u64::MAX` for none), as if they had
    /// just been admitted. The next inputs are then news as they would have been.
    pub fn resume(&mut self, k: u64, command_tick: u64, tau: &Vector6, d: &Vector6, fresh_d: bool) {
        if let (Some(tick), Ok(tau)) = (
            (command_tick != u64::MAX).then_some(command_tick),
            self.limits.admit(tau),
        ) {
            self.cmd.value = tau;
            self.cmd.tick = Some(tick);
            self.cmd.seen = Some(tick);
        }
        if let (true, Some(tick), Ok(d)) = (fresh_d, k.checked_sub(1), admit_wrench(d)) {
            self.dist.value = d;
            self.dist.tick = Some(tick);
            self.dist.seen = Some(tick);
        }
    }

    /// Lockstep: the command and the disturbance of tick k-1 are in (admitted or not).
    pub fn has_inputs_for(&self, k: u64) -> bool {
        self.cmd.seen >= Some(k - 1) && self.dist.seen >= Some(k - 1)
    }

    /// The inputs of the step k-1 -> k.
    pub fn apply(&self, k: u64) -> Applied {
        let (tau, cs) = self.cmd.select(
            k,
            self.timeout_ticks,
            input_status::STALE_COMMAND,
            input_status::FAILSAFE,
            AdmittedTau::ZERO,
        );
        let (d, ds) = self.dist.select(
            k,
            self.timeout_ticks,
            input_status::STALE_DISTURBANCE,
            input_status::DISTURBANCE_TIMEOUT,
            AdmittedWrench::ZERO,
        );
        Applied {
            tau,
            d,
            status: cs | ds,
            command_tick: self.cmd.tick,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn latest(tick: Option<u64>, seen: Option<u64>) -> Latest<f64> {
        Latest {
            value: 7.0,
            tick,
            seen,
        }
    }

    fn pick(l: &Latest<f64>, k: u64) -> (f64, u32) {
        l.select(
            k,
            20,
            input_status::STALE_COMMAND,
            input_status::FAILSAFE,
            0.0,
        )
    }

    fn v(x: f64) -> Vector6 {
        Vector6::new(x, 0.0, 0.0, 0.0, 0.0, 0.0)
    }

    /// A withheld command lets the tick pass (lockstep) and is held like a missing one.
    #[test]
    fn a_withheld_command_is_neither_applied_nor_refused() {
        let mut g = InputGate::new(ActuatorLimits::UNLIMITED, 20);
        assert_eq!(g.offer_command(1, 0, &v(1.0), 0), Offer::Admitted);
        g.offer_disturbance(1, 0, &v(0.0), 0);
        assert_eq!(
            g.offer_command(2, 1, &v(9.0), command_status::WITHHELD),
            Offer::Withheld
        );
        g.offer_disturbance(2, 1, &v(0.0), 0);
        assert!(g.has_inputs_for(2));
        let a = g.apply(2);
        assert_eq!(a.tau.get()[0], 1.0);
        assert_eq!(
            a.status & input_status::STALE_COMMAND,
            input_status::STALE_COMMAND
        );
    }

    /// A resumed gate goes on as the one it replaces.
    #[test]
    fn a_resumed_gate_applies_what_the_old_one_would() {
        let mut a = InputGate::new(ActuatorLimits::UNLIMITED, 20);
        a.offer_command(5, 4, &v(2.0), 0);
        a.offer_disturbance(5, 4, &v(3.0), 0);
        let mut b = InputGate::new(ActuatorLimits::UNLIMITED, 20);
        b.resume(5, 4, &v(2.0), &v(3.0), true);
        for g in [&mut a, &mut b] {
            g.offer_command(6, 5, &v(7.0), 0);
            g.offer_disturbance(6, 5, &v(1.0), 0);
        }
        assert_eq!(a.apply(6), b.apply(6));
        assert_eq!(a.apply(7), b.apply(7));
    }

    #[test]
    fn fresh_held_then_failsafe() {
        assert_eq!(pick(&latest(Some(9), Some(9)), 10), (7.0, 0));
        assert_eq!(
            pick(&latest(Some(9), Some(9)), 15),
            (7.0, input_status::STALE_COMMAND)
        );
        assert_eq!(
            pick(&latest(Some(9), Some(9)), 30),
            (7.0, input_status::STALE_COMMAND)
        );
        assert_eq!(
            pick(&latest(Some(9), Some(9)), 31),
            (0.0, input_status::STALE_COMMAND | input_status::FAILSAFE)
        );
        assert_eq!(
            pick(&latest(None, None), 5),
            (0.0, input_status::STALE_COMMAND)
        );
    }

    #[test]
    fn refused_commands_are_never_fresh_so_a_faulting_controller_ends_in_failsafe() {
        // Commands of ticks 10..40 all refused: seen advances, the admitted tick stays at 9.
        let l = latest(Some(9), Some(40));
        assert_eq!(pick(&l, 11).1, input_status::STALE_COMMAND);
        assert_eq!(
            pick(&l, 41),
            (0.0, input_status::STALE_COMMAND | input_status::FAILSAFE)
        );

        let mut g = InputGate::new(ActuatorLimits::UNLIMITED, 20);
        assert_eq!(g.offer_command(10, 9, &v(1.0), 0), Offer::Admitted);
        for t in 10..=40 {
            assert_eq!(
                g.offer_command(t + 1, t, &v(2.0), command_status::FAULT),
                Offer::Refused
            );
            assert!(g.offer_disturbance(t + 1, t, &v(0.0), 0) == Offer::Admitted);
            assert!(g.has_inputs_for(t + 1), "a refused command ends the wait");
        }
        let a = g.apply(41);
        assert_eq!(a.tau, AdmittedTau::ZERO);
        assert_eq!(
            a.status,
            input_status::STALE_COMMAND | input_status::FAILSAFE
        );
        assert_eq!(a.command_tick, Some(9));
    }

    #[test]
    fn inputs_from_the_future_or_the_past_are_not_news() {
        let l = latest(Some(9), Some(9));
        assert!(l.is_news(10, 11));
        assert!(!l.is_news(11, 11), "a tick the plant has not published yet");
        assert!(!l.is_news(u64::MAX, 11));
        assert!(!l.is_news(9, 11) && !l.is_news(3, 11));

        let mut g = InputGate::new(ActuatorLimits::UNLIMITED, 20);
        assert_eq!(g.offer_command(11, 11, &v(1.0), 0), Offer::Refused);
        assert_eq!(g.offer_disturbance(11, 11, &v(1.0), 0), Offer::Refused);
        assert!(!g.has_inputs_for(11), "a future input is not seen");
        assert_eq!(g.offer_command(11, 10, &v(1.0), 0), Offer::Admitted);
        assert_eq!(g.offer_command(11, 10, &v(5.0), 0), Offer::Old);
        assert_eq!(g.offer_command(12, 9, &v(5.0), 0), Offer::Old);
    }

    #[test]
    fn fresh_inputs_pass_unchanged_but_clipped_and_nonfinite_ones_are_refused() {
        let limits = ActuatorLimits {
            tau_max: Some([1.0; 6]),
        };
        let mut g = InputGate::new(limits, 20);
        let tau = Vector6::new(0.5, -3.0, 0.25, 0.0, 1.0, -1.0);
        let d = Vector6::new(10.0, -20.0, 0.0, 0.1, 0.2, 0.3);
        assert_eq!(g.offer_command(1, 0, &tau, 0), Offer::Admitted);
        assert_eq!(g.offer_disturbance(1, 0, &d, 0), Offer::Admitted);
        let a = g.apply(1);
        assert_eq!(a.status, 0);
        assert_eq!(*a.tau.get(), Vector6::new(0.5, -1.0, 0.25, 0.0, 1.0, -1.0));
        assert_eq!(*a.d.get(), d);
        assert_eq!(a.command_tick, Some(0));

        // A non-finite pair at tick 1: both refused, the ones of tick 0 are held.
        assert_eq!(g.offer_command(2, 1, &v(f64::NAN), 0), Offer::Refused);
        assert_eq!(
            g.offer_disturbance(2, 1, &v(f64::INFINITY), 0),
            Offer::Refused
        );
        let held = g.apply(2);
        assert_eq!((held.tau, held.d), (a.tau, a.d));
        assert_eq!(
            held.status,
            input_status::STALE_COMMAND | input_status::STALE_DISTURBANCE
        );
    }

    #[test]
    fn a_silent_disturbance_times_out_to_zero() {
        let mut g = InputGate::new(ActuatorLimits::UNLIMITED, 3);
        g.offer_command(1, 0, &v(1.0), 0);
        g.offer_disturbance(1, 0, &v(4.0), 0);
        for k in 2..=4 {
            g.offer_command(k, k - 1, &v(1.0), 0);
            assert_eq!(g.apply(k).status, input_status::STALE_DISTURBANCE);
            assert_eq!(*g.apply(k).d.get(), v(4.0));
        }
        g.offer_command(5, 4, &v(1.0), 0);
        let a = g.apply(5);
        assert_eq!(
            a.status,
            input_status::STALE_DISTURBANCE | input_status::DISTURBANCE_TIMEOUT
        );
        assert_eq!(a.d, AdmittedWrench::ZERO);
    }
}
