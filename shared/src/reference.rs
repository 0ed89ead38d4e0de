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

/// The references a scenario can name; an enum, so that no tick goes through a vtable or
/// a box. New kinds (waypoints, lawnmower) slot in as variants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyReference {
    Paper(PaperTrajectory),
    Hold(Hold),
}

impl Reference for AnyReference {
    fn sample(&self, t: f64) -> RefSample {
        match self {
            AnyReference::Paper(r) => r.sample(t),
            AnyReference::Hold(r) => r.sample(t),
        }
    }
}

impl AnyReference {
    /// The reference a scenario names.
    pub fn from_scenario(s: &crate::scenario::Scenario) -> Self {
        use crate::scenario::ReferenceKind;
        match s.reference.kind {
            ReferenceKind::Paper => AnyReference::Paper(PaperTrajectory),
            ReferenceKind::Hold => AnyReference::Hold(Hold {
                eta: Vector6::from(s.reference.eta.unwrap_or_default()),
            }),
        }
    }
}
