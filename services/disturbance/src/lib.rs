//! Disturbance profiles: body-frame wrenches `d` as pure functions of time and state.
//!
//! [`AnyDisturbance`] is what a scenario names; a new profile (current, waves, seeded
//! noise) is a new type implementing [`Disturbance`] and a new variant.

pub mod paper;
pub mod service;

use auv_shared::scenario::{DisturbanceKind, Scenario};
use auv_shared::{State, Vector6};

pub use paper::PaperDisturbance;

pub trait Disturbance {
    /// The wrench `d` (N, N m, body frame) at time `t` and state `x` (eq. 5).
    fn wrench(&mut self, t: f64, x: &State) -> Vector6;
}

/// No disturbance.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoDisturbance;

impl Disturbance for NoDisturbance {
    fn wrench(&mut self, _t: f64, _x: &State) -> Vector6 {
        Vector6::zeros()
    }
}

/// A constant body-frame wrench.
#[derive(Clone, Copy, Debug)]
pub struct Constant(pub Vector6);

impl Disturbance for Constant {
    fn wrench(&mut self, _t: f64, _x: &State) -> Vector6 {
        self.0
    }
}

#[derive(Clone, Debug)]
pub enum AnyDisturbance {
    None(NoDisturbance),
    Paper(PaperDisturbance),
    Constant(Constant),
}

impl AnyDisturbance {
    pub fn from_scenario(s: &Scenario) -> Self {
        match s.disturbance.kind {
            DisturbanceKind::None => AnyDisturbance::None(NoDisturbance),
            DisturbanceKind::Paper => AnyDisturbance::Paper(PaperDisturbance),
            DisturbanceKind::Constant => AnyDisturbance::Constant(Constant(Vector6::from(
                s.disturbance.wrench.unwrap_or_default(),
            ))),
        }
    }
}

impl Disturbance for AnyDisturbance {
    fn wrench(&mut self, t: f64, x: &State) -> Vector6 {
        match self {
            AnyDisturbance::None(d) => d.wrench(t, x),
            AnyDisturbance::Paper(d) => d.wrench(t, x),
            AnyDisturbance::Constant(d) => d.wrench(t, x),
        }
    }
}
