//! Reference trajectories: `eta_ref(t)` with analytic first and second derivatives.

use crate::types::Vector6;

/// The reference at one instant: `eta_ref`, `eta_ref_dot`, `eta_ref_ddot` (NED frame).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RefSample {
    pub eta: Vector6,
    pub eta_dot: Vector6,
    pub eta_ddot: Vector6,
}

/// A reference trajectory is a pure function of time.
pub trait Reference {
    fn sample(&self, t: f64) -> RefSample;
}

/// The paper's trajectory (eq. 34): `x = 6 sin(0.2t) + 5`, `y = 5 sin(0.2t + pi/2) + 5`,
/// `z = 2 sin(0.6t) + 5`, `phi = theta = psi = 0.4`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PaperTrajectory;

impl Reference for PaperTrajectory {
    fn sample(&self, t: f64) -> RefSample {
        let (sx, cx) = (0.2 * t).sin_cos();
        let (sy, cy) = (0.2 * t + std::f64::consts::FRAC_PI_2).sin_cos();
        let (sz, cz) = (0.6 * t).sin_cos();
        RefSample {
            eta: Vector6::new(
                6.0 * sx + 5.0,
                5.0 * sy + 5.0,
                2.0 * sz + 5.0,
                0.4,
                0.4,
                0.4,
            ),
            eta_dot: Vector6::new(1.2 * cx, 1.0 * cy, 1.2 * cz, 0.0, 0.0, 0.0),
            eta_ddot: Vector6::new(-0.24 * sx, -0.2 * sy, -0.72 * sz, 0.0, 0.0, 0.0),
        }
    }
}

/// Hold a fixed pose (station keeping).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hold {
    pub eta: Vector6,
}

impl Reference for Hold {
    fn sample(&self, _t: f64) -> RefSample {
        RefSample {
            eta: self.eta,
            ..RefSample::default()
        }
    }
}

/// The quintic `sigma(s) = 10 s^3 - 15 s^4 + 6 s^5` on `[0, 1]` and its first two
/// derivatives: from 0 to 1 with zero velocity and acceleration at both ends.
fn smoothstep(s: f64) -> (f64, f64, f64) {
    let s = s.clamp(0.0, 1.0);
    let (s2, s3) = (s * s, s * s * s);
    (
        s3 * (10.0 - 15.0 * s + 6.0 * s2),
        30.0 * s2 * (1.0 - s) * (1.0 - s),
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )
}

/// A smooth move from `from` to `to` starting at `t0` and lasting `over_s` (instant for
/// `over_s` 0), sampled at `t`.
fn blend(from: &Vector6, to: &Vector6, t0: f64, over_s: f64, t: f64) -> RefSample {
    if over_s <= 0.0 || t >= t0 + over_s {
        return RefSample {
            eta: *to,
            ..RefSample::default()
        };
    }
    let (sg, d1, d2) = smoothstep((t - t0) / over_s);
    let d = to - from;
    RefSample {
        eta: from + d * sg,
        eta_dot: d * (d1 / over_s),
        eta_ddot: d * (d2 / (over_s * over_s)),
    }
}

/// The most steps a `steps` reference holds (fixed size: no heap on the tick).
pub const MAX_STEPS: usize = 16;

/// Hold `eta`, then at each step's time move to its pose over `over_s` (a quintic: no
/// jump in velocity or acceleration): a first dive's small depth and heading steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Steps {
    pub eta: Vector6,
    /// `(at_s, pose)`, in time order; the first `n` are used.
    pub steps: [(f64, Vector6); MAX_STEPS],
    pub n: usize,
    pub over_s: f64,
}

impl Reference for Steps {
    fn sample(&self, t: f64) -> RefSample {
        let mut from = self.eta;
        let mut out = RefSample {
            eta: self.eta,
            ..RefSample::default()
        };
        for (at, to) in &self.steps[..self.n.min(MAX_STEPS)] {
            if t < *at {
                break;
            }
            out = blend(&from, to, *at, self.over_s, t);
            from = *to;
        }
        out
    }
}

/// Into a reference from where the vehicle starts: `eta_r(t) = from + sigma(t / T)
/// (eta_ref(t) - from)` for `t < T` (the quintic [`smoothstep`]), the reference itself
/// after. With its derivatives by the product rule. `T = 0`: no ramp.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ramp {
    pub from: Vector6,
    pub over_s: f64,
}

impl Ramp {
    pub fn apply(&self, t: f64, r: RefSample) -> RefSample {
        if self.over_s <= 0.0 || t >= self.over_s {
            return r;
        }
        let big_t = self.over_s;
        let (sg, d1, d2) = smoothstep(t / big_t);
        let d = r.eta - self.from;
        RefSample {
            eta: self.from + d * sg,
            eta_dot: d * (d1 / big_t) + r.eta_dot * sg,
            eta_ddot: d * (d2 / (big_t * big_t)) + r.eta_dot * (2.0 * d1 / big_t) + r.eta_ddot * sg,
        }
    }
}

/// The paths a scenario can name; an enum, so that no tick goes through a vtable or a
/// box. New kinds (waypoints, lawnmower) slot in as variants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Path {
    Paper(PaperTrajectory),
    Hold(Hold),
    Steps(Steps),
}

/// A scenario's reference: its path, ramped into from the initial pose (`[reference]
/// ramp_s`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnyReference {
    pub path: Path,
    pub ramp: Ramp,
}

impl Reference for AnyReference {
    fn sample(&self, t: f64) -> RefSample {
        let r = match &self.path {
            Path::Paper(r) => r.sample(t),
            Path::Hold(r) => r.sample(t),
            Path::Steps(r) => r.sample(t),
        };
        self.ramp.apply(t, r)
    }
}

impl AnyReference {
    /// The paper's trajectory, no ramp.
    pub const fn paper() -> Self {
        AnyReference {
            path: Path::Paper(PaperTrajectory),
            ramp: Ramp {
                from: Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                over_s: 0.0,
            },
        }
    }

    /// The reference a scenario names.
    pub fn from_scenario(s: &crate::scenario::Scenario) -> Self {
        use crate::scenario::ReferenceKind;
        let eta = Vector6::from(s.reference.eta.unwrap_or_default());
        let over_s = s.reference.ramp_s;
        let path = match s.reference.kind {
            ReferenceKind::Paper => Path::Paper(PaperTrajectory),
            ReferenceKind::Hold => Path::Hold(Hold { eta }),
            ReferenceKind::Steps => {
                let given = s.reference.steps.as_deref().unwrap_or(&[]);
                let mut steps = [(0.0, Vector6::zeros()); MAX_STEPS];
                for (slot, st) in steps.iter_mut().zip(given) {
                    *slot = (st[0], Vector6::from_column_slice(&st[1..]));
                }
                Path::Steps(Steps {
                    eta,
                    steps,
                    n: given.len().min(MAX_STEPS),
                    over_s,
                })
            }
        };
        AnyReference {
            path,
            ramp: Ramp {
                from: Vector6::from(s.initial.eta),
                over_s,
            },
        }
    }
}

#[cfg(test)]
mod ramp_tests {
    use super::*;

    /// Central differences of `eta` and `eta_dot` against the analytic derivatives.
    fn derivatives_agree(r: &impl Reference, t: f64) {
        let h = 1e-5;
        let (a, b, c) = (r.sample(t - h), r.sample(t), r.sample(t + h));
        let d1 = (c.eta - a.eta) / (2.0 * h);
        let d2 = (c.eta_dot - a.eta_dot) / (2.0 * h);
        assert!(
            (d1 - b.eta_dot).amax() < 1e-5,
            "t {t}: {d1:?} vs {:?}",
            b.eta_dot
        );
        assert!(
            (d2 - b.eta_ddot).amax() < 1e-4,
            "t {t}: {d2:?} vs {:?}",
            b.eta_ddot
        );
    }

    fn ramped_paper(from: Vector6, over_s: f64) -> AnyReference {
        AnyReference {
            path: Path::Paper(PaperTrajectory),
            ramp: Ramp { from, over_s },
        }
    }

    #[test]
    fn a_ramp_starts_at_rest_where_the_vehicle_is_and_becomes_the_reference() {
        let from = Vector6::new(0.0, 0.0, 0.2, 0.0, 0.0, 0.1);
        let r = ramped_paper(from, 10.0);
        let s0 = r.sample(0.0);
        assert_eq!(s0.eta, from);
        assert_eq!(s0.eta_dot, Vector6::zeros());
        assert_eq!(s0.eta_ddot, Vector6::zeros());
        for t in [10.0, 12.5, 40.0] {
            assert_eq!(r.sample(t), PaperTrajectory.sample(t));
        }
        for t in [0.3, 2.0, 5.0, 7.7, 9.99] {
            derivatives_agree(&r, t);
        }
        // Monotone in between: never past the reference's start on the way.
        let x: Vec<f64> = (0..=100)
            .map(|k| r.sample(k as f64 * 0.01).eta[2])
            .collect();
        assert!(x.windows(2).all(|w| w[1] >= w[0] - 1e-12));
    }

    #[test]
    fn steps_hold_then_move_smoothly_to_each_pose() {
        let mut steps = [(0.0, Vector6::zeros()); MAX_STEPS];
        let a = Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
        let b = Vector6::new(0.0, 0.0, 1.5, 0.0, 0.0, 0.3);
        steps[0] = (10.0, b);
        steps[1] = (30.0, a);
        let r = Steps {
            eta: a,
            steps,
            n: 2,
            over_s: 5.0,
        };
        assert_eq!(r.sample(9.9).eta, a);
        assert_eq!(r.sample(15.0).eta, b);
        assert_eq!(r.sample(29.0).eta, b);
        assert_eq!(r.sample(40.0).eta, a);
        assert_eq!(r.sample(10.0).eta_dot, Vector6::zeros());
        let mid = r.sample(12.5);
        assert!((mid.eta - (a + b) / 2.0).amax() < 1e-12);
        for t in [10.5, 12.0, 14.5, 31.0, 33.3] {
            derivatives_agree(&r, t);
        }
    }
}
