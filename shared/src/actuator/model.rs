//! `[actuator] model`: what stands between the controller's `tau` and the vehicle.
//!
//! - `box`: the per-axis box `|tau_i| <= tau_max_i` (or none: the paper's ideal actuator).
//! - `heavy-t200`: eight T200 thrusters of the Heavy frame. The controller allocates its
//!   `tau` to thrusts and commands what they can make (`B f`), saturated when the
//!   allocation had to scale the command down; the plant (the vehicle) allocates the
//!   command it receives to its thrusters, which respond through [`ThrusterLag`], and
//!   integrates `tau = B f` of the thrusts they actually make.

use super::heavy::{configuration_matrix, THRUSTERS};
use super::{Allocator, Dynamics, ThrusterLag, Vector8};
use crate::limits::ActuatorLimits;
use crate::types::{Vector6, DT};

/// The Heavy's thrusters: the allocator and how they respond.
#[derive(Clone, Debug, PartialEq)]
pub struct Heavy {
    pub allocator: Allocator,
    /// How each thrust follows its command.
    pub dynamics: ThrusterDynamics,
    /// `first-order`: its time constant (s).
    pub time_constant_s: f64,
    /// `t200`: the identified model's time axis stretched by this factor (1: as identified).
    pub time_scale: f64,
    pub deadband_n: f64,
    /// N/s; infinite: no limit.
    pub rate_max_n_per_s: f64,
}

impl Heavy {
    /// The Heavy frame with every thruster within `[-f_reverse_max, f_forward_max]`.
    pub fn new(
        f_forward_max: f64,
        f_reverse_max: f64,
        dynamics: ThrusterDynamics,
        time_constant_s: f64,
        time_scale: f64,
        deadband_n: f64,
        rate_max_n_per_s: f64,
    ) -> Result<Self, super::allocate::AllocatorError> {
        Ok(Self {
            allocator: Allocator::new(
                configuration_matrix(&THRUSTERS),
                Vector8::repeat(-f_reverse_max),
                Vector8::repeat(f_forward_max),
            )?,
            dynamics,
            time_constant_s,
            time_scale,
            deadband_n,
            rate_max_n_per_s,
        })
    }

    /// One thruster's response, discretised at the tick.
    pub fn discrete_dynamics(&self) -> Dynamics {
        match self.dynamics {
            ThrusterDynamics::FirstOrder => Dynamics::first_order(self.time_constant_s, DT),
            ThrusterDynamics::T200 => Dynamics::t200(self.time_scale, DT),
        }
    }

    pub fn lag(&self) -> ThrusterLag {
        ThrusterLag::with_dynamics(
            self.discrete_dynamics(),
            self.deadband_n,
            self.rate_max_n_per_s,
            DT,
        )
        .with_limits(self.allocator.lower()[0], self.allocator.upper()[0])
    }

    /// The first-order time constant that stands for the dynamics (s): `time_constant_s`,
    /// or for the T200 the time its step response takes to reach 63 % (about 20 ms as
    /// identified, times `time_scale`).
    pub fn equivalent_time_constant_s(&self) -> f64 {
        match self.dynamics {
            ThrusterDynamics::FirstOrder => self.time_constant_s,
            ThrusterDynamics::T200 => super::dynamics::T200_T63_S * self.time_scale,
        }
    }
}

/// `[actuator] dynamics`: how a T200's thrust follows its command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThrusterDynamics {
    /// `T f_dot = f_cmd - f`, `T = time_constant_s`.
    #[default]
    FirstOrder,
    /// The identified third-order model of von Benzon et al. 2022 ([`super::dynamics`]).
    T200,
}

impl ThrusterDynamics {
    pub fn as_str(&self) -> &'static str {
        match self {
            ThrusterDynamics::FirstOrder => "first-order",
            ThrusterDynamics::T200 => "t200",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Actuator {
    Box(ActuatorLimits),
    Heavy(Box<Heavy>),
}

impl Actuator {
    /// What the controller may command for `tau_raw` (finite): `(tau, saturated)`. The box
    /// clips per axis; the Heavy allocates and commands `B f`.
    pub fn command(&self, tau_raw: &Vector6) -> (Vector6, bool) {
        match self {
            Actuator::Box(limits) => limits.clip(tau_raw),
            Actuator::Heavy(h) => {
                let a = h.allocator.allocate(tau_raw);
                (a.tau, a.saturated)
            }
        }
    }

    /// As [`command`](Self::command), but where the Heavy cannot make the whole wrench the
    /// moments come first: the forces are scaled by the largest `lambda` in [0, 1] (to
    /// 1/4096 by bisection) with which `(lambda F, M)` is attainable; then
    /// each force in turn (X, Y, Z) is given back as much as still fits, in `[lambda, 1]`
    /// (the Heavy's horizontal and vertical thrusters are separate sets: a heave the
    /// vertical ones cannot make need not cost surge and sway). Only when the moments alone
    /// are not attainable is the whole command cut in its direction. An attitude kept is a
    /// vehicle kept; a position lost for a moment comes back. The box clips each axis on
    /// its own already. At most 50 allocations (the whole, the moments alone, then four
    /// bisections of 12), on saturated ticks only; a force that would fit whole is still
    /// cut by up to 1/4096.
    pub fn command_moments_first(&self, tau_raw: &Vector6) -> (Vector6, bool) {
        let Actuator::Heavy(h) = self else {
            return self.command(tau_raw);
        };
        let whole = h.allocator.allocate(tau_raw);
        if !whole.saturated {
            return (whole.tau, false);
        }
        let with = |scale: &[f64; 3]| {
            let mut t = *tau_raw;
            for i in 0..3 {
                t[i] *= scale[i];
            }
            h.allocator.allocate(&t)
        };
        let moments = with(&[0.0; 3]);
        if moments.saturated {
            return (whole.tau, true);
        }
        // The largest attainable factor of `axes` (the others held at `scale`) in
        // [lo, 1], by bisection; `best` is attainable at `lo`.
        let widen = |scale: &mut [f64; 3], axes: &[usize], mut lo: f64, mut best| {
            let mut hi = 1.0;
            for _ in 0..12 {
                let mid = 0.5 * (lo + hi);
                let mut trial = *scale;
                for &i in axes {
                    trial[i] = mid;
                }
                let a = with(&trial);
                if a.saturated {
                    hi = mid;
                } else {
                    (lo, best) = (mid, a);
                }
            }
            for &i in axes {
                scale[i] = lo;
            }
            best
        };
        let mut scale = [0.0; 3];
        let mut best = widen(&mut scale, &[0, 1, 2], 0.0, moments);
        for axis in 0..3 {
            let lo = scale[axis];
            best = widen(&mut scale, &[axis], lo, best);
        }
        (best.tau, true)
    }

    /// The box a command must be in to be admitted by the plant's gate (clipped into it):
    /// the box itself, or for the Heavy a box around every wrench its thrusters can make
    /// (the allocation then decides).
    pub fn admission(&self) -> ActuatorLimits {
        match self {
            Actuator::Box(limits) => *limits,
            Actuator::Heavy(h) => ActuatorLimits {
                tau_max: Some(h.allocator.bound()),
            },
        }
    }

    pub fn heavy(&self) -> Option<&Heavy> {
        match self {
            Actuator::Heavy(h) => Some(h),
            Actuator::Box(_) => None,
        }
    }
}

impl From<ActuatorLimits> for Actuator {
    fn from(limits: ActuatorLimits) -> Self {
        Actuator::Box(limits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn heavy() -> Actuator {
        Actuator::Heavy(Box::new(
            Heavy::new(
                51.48,
                40.21,
                ThrusterDynamics::T200,
                0.1,
                1.0,
                0.0,
                f64::INFINITY,
            )
            .unwrap(),
        ))
    }

    /// Where the whole wrench cannot be made, the moments are made whole and the forces
    /// cut to the most that leaves room for them; the plain allocation cuts both.
    #[test]
    fn moments_come_first_when_the_thrusters_saturate() {
        let a = heavy();
        let want = Vector6::new(300.0, -50.0, 250.0, 3.0, -6.0, 4.0);
        let (plain, sat) = a.command(&want);
        assert!(sat);
        let (first, sat) = a.command_moments_first(&want);
        assert!(sat);
        for i in 3..6 {
            assert!(
                (first[i] - want[i]).abs() < 1e-9,
                "moment {i}: {}",
                first[i]
            );
            assert!(
                plain[i].abs() < want[i].abs() * 0.9,
                "the plain cut scales moments"
            );
        }
        // Each force keeps its sign and is cut to a factor in (0, 1]; no force can be
        // given more of itself and still be made.
        for i in 0..3 {
            let f = first[i] / want[i];
            assert!(f > 0.0 && f <= 1.0 + 1e-12, "force {i}: {f}");
            if f < 1.0 - 1e-9 {
                let mut more = first;
                more[i] = want[i] * (f + 2.0 / 4096.0);
                assert!(a.command(&more).1, "force {i} could be larger");
            }
        }
        assert!(
            (0..3).any(|i| first[i] / want[i] < 0.999),
            "something was cut"
        );
        // Attainable: unchanged. Moments alone unattainable: the plain cut.
        let small = Vector6::new(10.0, 5.0, -20.0, 0.5, 0.2, -0.3);
        assert_eq!(a.command_moments_first(&small), a.command(&small));
        let huge = Vector6::new(10.0, 0.0, 0.0, 500.0, 0.0, 0.0);
        assert_eq!(a.command_moments_first(&huge), a.command(&huge));
    }

    /// A heave the vertical thrusters cannot make need not cost as much surge and sway:
    /// after the common cut each force gets back what still fits, so none is below the
    /// common factor and the sway, here, gets all of itself back.
    #[test]
    fn a_heave_out_of_reach_costs_less_sway_than_a_common_cut() {
        let a = heavy();
        let want = Vector6::new(40.0, 10.0, -200.0, 0.5, -8.0, 1.0);
        let (first, sat) = a.command_moments_first(&want);
        assert!(sat);
        // The common factor, by the same bisection on (lambda F, M).
        let fits = |l: f64| {
            let t = Vector6::new(
                l * want[0],
                l * want[1],
                l * want[2],
                want[3],
                want[4],
                want[5],
            );
            !a.command(&t).1
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if fits(mid) {
                lo = mid
            } else {
                hi = mid
            }
        }
        let factors: Vec<f64> = (0..3).map(|i| first[i] / want[i]).collect();
        assert!(
            factors.iter().all(|f| *f >= lo - 1e-3),
            "{factors:?} against {lo}"
        );
        assert!(
            factors.iter().any(|f| *f > lo + 0.05),
            "a force gets more back: {factors:?}, {lo}"
        );
        for i in 3..6 {
            assert!((first[i] - want[i]).abs() < 1e-9);
        }
    }
}
