//! Fixed-size algebra types and the plant state: nothing here touches the heap.

use nalgebra::{SMatrix, SVector};

pub type Vector3 = SVector<f64, 3>;
pub type Vector6 = SVector<f64, 6>;
pub type Matrix3 = SMatrix<f64, 3, 3>;
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// The tick period: 1 ms (sheet sec. 1).
pub const DT: f64 = 1e-3;

/// Axis names in the order of `eta` (sheet sec. 1).
pub const AXES: [&str; 6] = ["x", "y", "z", "phi", "theta", "psi"];

/// The plant state `xi = (eta, nu)`: pose in NED with zyx Euler angles, body velocities.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct State {
    pub eta: Vector6,
    pub nu: Vector6,
}

impl State {
    pub fn new(eta: Vector6, nu: Vector6) -> Self {
        Self { eta, nu }
    }

    /// `self + h * rate`, the RK4 stage combination.
    pub fn advanced(&self, h: f64, rate: &State) -> State {
        State {
            eta: self.eta + rate.eta * h,
            nu: self.nu + rate.nu * h,
        }
    }

    pub fn is_finite(&self) -> bool {
        self.eta.iter().chain(self.nu.iter()).all(|v| v.is_finite())
    }
}
