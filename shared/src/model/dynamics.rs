//! The assembled model: `M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau + d` (eq. 5).

use crate::model::{coriolis, damping, jacobian, mass_matrix, restoring, VehicleParams};
use crate::types::{Matrix6, State, Vector6};

/// The Euler-angle singularity: `T(phi, theta)` does not exist at theta = +-pi/2.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("attitude singularity: theta = {theta} rad is at +-pi/2, where T(phi, theta) (eq. 4) does not exist")]
pub struct Singularity {
    pub theta: f64,
}

/// The vehicle model with its constant mass matrix and inverse computed once.
#[derive(Clone, Debug)]
pub struct Model {
    pub params: VehicleParams,
    /// `M = M_RB + M_A` (eqs. 7, 8).
    pub m: Matrix6,
    /// `M^-1`.
    pub m_inv: Matrix6,
}

/// The model cannot be built: the mass matrix is not invertible.
#[derive(Clone, Debug, thiserror::Error)]
#[error("the mass matrix M = M_RB + M_A is singular: check m, inertia and added_mass")]
pub struct SingularMass;

impl Model {
    pub fn new(params: VehicleParams) -> Result<Self, SingularMass> {
        let m = mass_matrix(&params);
        let m_inv = m.try_inverse().ok_or(SingularMass)?;
        if !m_inv.iter().all(|v| v.is_finite()) {
            return Err(SingularMass);
        }
        Ok(Self { params, m, m_inv })
    }

    /// `C(nu) nu + D(nu) nu + g(eta)`: every term of eq. 5 but `M nu_dot`.
    pub fn bias(&self, eta: &Vector6, nu: &Vector6) -> Vector6 {
        coriolis(&self.m, nu) * nu + damping(&self.params, nu) * nu + restoring(&self.params, eta)
    }

    /// `xi_dot = (J(eta) nu, M^-1 (tau + d - C nu - D nu - g))` (eqs. 1, 5).
    pub fn state_rate(&self, x: &State, tau: &Vector6, d: &Vector6) -> Result<State, Singularity> {
        let eta_dot = jacobian(&x.eta)? * x.nu;
        let nu_dot = self.m_inv * (tau + d - self.bias(&x.eta, &x.nu));
        Ok(State {
            eta: eta_dot,
            nu: nu_dot,
        })
    }

    /// Mechanical energy `0.5 nu' M nu + (B - W) z - W z_g cos(theta) cos(phi)` (sheet sec. 2):
    /// never increases with `tau = d = 0`.
    pub fn energy(&self, x: &State) -> f64 {
        let p = &self.params;
        0.5 * x.nu.dot(&(self.m * x.nu)) + (p.buoyancy - p.weight) * x.eta[2]
            - p.weight * p.z_g * x.eta[4].cos() * x.eta[3].cos()
    }
}
