//! What a thruster makes of its command: a dead band around zero, its dynamics
//! ([`Dynamics`]: a first-order lag or the T200's identified third-order model), and a
//! limit on how fast its thrust may change.
//!
//! The dynamics are discretised exactly for a command held over one tick (for the
//! first-order lag, `f_k+1 = f_k + (1 - exp(-dt / T)) (f_cmd - f_k)`, so after n ticks of a
//! step to `f_cmd` from rest, `f = f_cmd (1 - exp(-n dt / T))`). The thrust `f_k+1` is then
//! held over the step `[t_k, t_k+1)` the plant integrates. The rate limit bounds the change
//! of the thrust itself (the first state of either model) in one tick.

use nalgebra::Vector3;

use super::dynamics::Dynamics;
use super::{Vector8, N_THRUSTERS};

/// The states of the eight thrusters beyond their thrusts: the second and third state
/// of each (zero for the first-order lag), thruster by thruster.
pub type Hidden = [f64; 2 * N_THRUSTERS];

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrusterLag {
    dynamics: Dynamics,
    /// `|f_cmd| <= deadband` makes no thrust (N).
    deadband: f64,
    /// Largest change of one thrust in one tick (N); infinite for no limit.
    max_step: f64,
    /// Each thruster's state; its thrust is the first entry.
    x: [Vector3<f64>; N_THRUSTERS],
    /// The thrusts now (N): `x[i][0]`.
    f: Vector8,
    /// The most each thruster makes, reverse and forward (N): the T200 model's overshoot
    /// stops there, as a real thruster's does.
    lo: f64,
    hi: f64,
}

impl ThrusterLag {
    /// A first-order lag: `time_constant_s` >= 0, `deadband_n` >= 0, `rate_max_n_per_s` > 0
    /// or infinite, the tick `dt` (s).
    pub fn new(time_constant_s: f64, deadband_n: f64, rate_max_n_per_s: f64, dt: f64) -> Self {
        Self::with_dynamics(
            Dynamics::first_order(time_constant_s, dt),
            deadband_n,
            rate_max_n_per_s,
            dt,
        )
    }

    /// Thrusters of the given dynamics (already discretised at `dt`).
    pub fn with_dynamics(
        dynamics: Dynamics,
        deadband_n: f64,
        rate_max_n_per_s: f64,
        dt: f64,
    ) -> Self {
        Self {
            dynamics,
            deadband: deadband_n,
            max_step: rate_max_n_per_s * dt,
            x: [Vector3::zeros(); N_THRUSTERS],
            f: Vector8::zeros(),
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
        }
    }

    /// No thrust beyond `[lo, hi]` (N), whatever the dynamics would make.
    pub fn with_limits(mut self, lo: f64, hi: f64) -> Self {
        (self.lo, self.hi) = (lo, hi);
        self
    }

    /// The thrusts now.
    pub fn thrust(&self) -> &Vector8 {
        &self.f
    }

    /// The thrusters' states beyond their thrusts (what a restarted plant needs besides the
    /// thrusts to go on exactly).
    pub fn hidden(&self) -> Hidden {
        std::array::from_fn(|j| self.x[j / 2][1 + j % 2])
    }

    /// Set the thrusts and the hidden states (a restarted plant resumes its predecessor's).
    pub fn set(&mut self, f: &Vector8, hidden: &Hidden) {
        for i in 0..N_THRUSTERS {
            let (h1, h2) = if self.dynamics.order() > 1 {
                (hidden[2 * i], hidden[2 * i + 1])
            } else {
                (0.0, 0.0)
            };
            self.x[i] = Vector3::new(f[i], h1, h2);
        }
        self.f = *f;
    }

    /// One tick towards `f_cmd`: the thrusts over the coming step.
    pub fn step(&mut self, f_cmd: &Vector8) -> &Vector8 {
        for i in 0..N_THRUSTERS {
            let target = if f_cmd[i].abs() <= self.deadband {
                0.0
            } else {
                f_cmd[i]
            };
            let x = &mut self.x[i];
            match self.dynamics {
                // The first-order lag's own arithmetic, so its runs stay what they were.
                Dynamics::FirstOrder { alpha } => {
                    x[0] += (alpha * (target - x[0])).clamp(-self.max_step, self.max_step);
                }
                Dynamics::ThirdOrder { .. } => {
                    let before = x[0];
                    self.dynamics.step(x, target);
                    if (x[0] - before).abs() > self.max_step {
                        x[0] = before + (x[0] - before).clamp(-self.max_step, self.max_step);
                    }
                    x[0] = x[0].clamp(self.lo, self.hi);
                }
            }
            self.f[i] = x[0];
        }
        &self.f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_step_response_is_first_order() {
        let (t, dt) = (0.1, 1e-3);
        let mut lag = ThrusterLag::new(t, 0.0, f64::INFINITY, dt);
        let cmd = Vector8::repeat(40.0);
        for n in 1..=500u32 {
            lag.step(&cmd);
            let expect = 40.0 * (1.0 - (-(n as f64) * dt / t).exp());
            assert!((lag.thrust()[0] - expect).abs() < 1e-9, "tick {n}");
        }
        // One time constant: 63.2 %.
        let mut lag = ThrusterLag::new(t, 0.0, f64::INFINITY, dt);
        for _ in 0..100 {
            lag.step(&cmd);
        }
        assert!((lag.thrust()[3] / 40.0 - 0.632_120_558_8).abs() < 1e-9);
    }

    #[test]
    fn the_t200_lags_and_a_lag_set_from_another_goes_on_exactly() {
        let d = Dynamics::t200(1.0, 1e-3);
        let mut a = ThrusterLag::with_dynamics(d, 0.0, f64::INFINITY, 1e-3);
        let cmd = Vector8::from_fn(|i, _| 5.0 * i as f64 - 12.0);
        a.step(&cmd);
        // The lag shows on the first tick, and the identified model is no first-order lag.
        assert!(a.thrust()[7].abs() < 0.2 * cmd[7].abs());
        for _ in 0..30 {
            a.step(&cmd);
        }
        assert!(a.hidden().iter().any(|h| *h != 0.0));
        let mut b = ThrusterLag::with_dynamics(d, 0.0, f64::INFINITY, 1e-3);
        b.set(a.thrust(), &a.hidden());
        for _ in 0..50 {
            assert_eq!(a.step(&cmd), b.step(&cmd));
        }
        // The thrust alone is not enough: the hidden states carry the response.
        let mut c = ThrusterLag::with_dynamics(d, 0.0, f64::INFINITY, 1e-3);
        c.set(a.thrust(), &[0.0; 16]);
        assert_ne!(a.step(&cmd), c.step(&cmd));
    }

    /// The T200 model's impulse response dips below zero, so a command that switches
    /// between the limits at the wrong moments drives the linear model past them (as
    /// PID-FTSMC's bang-bang does on `heavy`); the thrust stops at the limit.
    #[test]
    fn the_t200_overshoots_no_limit() {
        let d = Dynamics::t200(1.0, 1e-3);
        let (lo, hi) = (-40.21, 51.48);
        let mut overshot = false;
        for half_period in 5..80 {
            let mut free = ThrusterLag::with_dynamics(d, 0.0, f64::INFINITY, 1e-3);
            let mut held = free.with_limits(lo, hi);
            for k in 0..600 {
                let u = if (k / half_period) % 2 == 0 { hi } else { lo };
                let f = free.step(&Vector8::repeat(u))[0];
                let g = held.step(&Vector8::repeat(u))[0];
                overshot |= f > hi + 1e-6 || f < lo - 1e-6;
                assert!(
                    (lo..=hi).contains(&g),
                    "half period {half_period} tick {k}: {g}"
                );
            }
        }
        assert!(
            overshot,
            "some switching drives the linear model past a limit"
        );
    }

    #[test]
    fn the_rate_limit_bounds_the_t200_too() {
        let d = Dynamics::t200(1.0, 1e-3);
        let mut lag = ThrusterLag::with_dynamics(d, 0.0, 100.0, 1e-3);
        let mut before = 0.0;
        for _ in 0..100 {
            let f = lag.step(&Vector8::repeat(40.0))[2];
            assert!((f - before).abs() <= 0.1 + 1e-12);
            before = f;
        }
        assert!(before > 5.0);
    }

    #[test]
    fn no_lag_follows_at_once_and_the_dead_band_makes_nothing() {
        let mut lag = ThrusterLag::new(0.0, 0.5, f64::INFINITY, 1e-3);
        let mut cmd = Vector8::repeat(10.0);
        cmd[1] = 0.4;
        cmd[2] = -0.5;
        cmd[3] = -0.6;
        let f = *lag.step(&cmd);
        assert_eq!(f[0], 10.0);
        assert_eq!(f[1], 0.0);
        assert_eq!(f[2], 0.0);
        assert_eq!(f[3], -0.6);
    }

    #[test]
    fn the_rate_limit_bounds_each_tick() {
        let mut lag = ThrusterLag::new(0.0, 0.0, 100.0, 1e-3);
        let cmd = Vector8::repeat(-40.0);
        for n in 1..=10 {
            let f = lag.step(&cmd)[5];
            assert!((f + 0.1 * n as f64).abs() < 1e-12);
        }
    }
}
