//! The assembled model: `M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau + d` (eq. 5).

use crate::model::kinematics::{rotation, Singularity};
use crate::model::{
    added_mass, coriolis, damping, jacobian, mass_matrix, restoring, rigid_body_mass, CurrentAt,
    VehicleParams,
};
use crate::types::{Matrix6, State, Vector3, Vector6};

/// The vehicle model with its constant mass matrix and inverse computed once.
#[derive(Clone, Debug)]
pub struct Model {
    pub params: VehicleParams,
    /// `M = M_RB + M_A` (eqs. 7, 8).
    pub m: Matrix6,
    /// `M^-1`.
    pub m_inv: Matrix6,
    /// `M_RB` and `M_A`, apart (a current acts on the added mass only).
    pub m_rb: Matrix6,
    pub m_a: Matrix6,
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
        Ok(Self {
            m_rb: rigid_body_mass(&params),
            m_a: added_mass(&params),
            params,
            m,
            m_inv,
        })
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

    /// `xi_dot` in a current (Fossen 2021, eq. 10.1; see [`crate::model::current`]):
    /// `M nu_dot = tau + d - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g + M_A nu_c_dot`.
    pub fn state_rate_in_current(
        &self,
        x: &State,
        tau: &Vector6,
        d: &Vector6,
        current: &CurrentAt,
    ) -> Result<State, Singularity> {
        let eta_dot = jacobian(&x.eta)? * x.nu;
        let (nu_c, nu_c_dot) = self.current_in_body(&x.eta, &x.nu, current);
        let nu_r = x.nu - nu_c;
        let hydro = coriolis(&self.m_a, &nu_r) * nu_r + damping(&self.params, &nu_r) * nu_r;
        let rigid = coriolis(&self.m_rb, &x.nu) * x.nu;
        let nu_dot = self.m_inv
            * (tau + d - rigid - hydro - restoring(&self.params, &x.eta) + self.m_a * nu_c_dot);
        Ok(State {
            eta: eta_dot,
            nu: nu_dot,
        })
    }

    /// `nu_c = (R^T v_c, 0)` and `nu_c_dot = (R^T v_c_dot - omega x R^T v_c, 0)`.
    pub fn current_in_body(
        &self,
        eta: &Vector6,
        nu: &Vector6,
        current: &CurrentAt,
    ) -> (Vector6, Vector6) {
        let rt = rotation(eta[3], eta[4], eta[5]).transpose();
        let v_b = rt * current.v_c;
        let omega = Vector3::new(nu[3], nu[4], nu[5]);
        let v_b_dot = rt * current.v_c_dot - omega.cross(&v_b);
        let lift = |v: Vector3| Vector6::new(v[0], v[1], v[2], 0.0, 0.0, 0.0);
        (lift(v_b), lift(v_b_dot))
    }

    /// Mechanical energy `0.5 nu' M nu + (B - W) z - W z_g cos(theta) cos(phi)` (sheet sec. 2):
    /// never increases with `tau = d = 0`.
    pub fn energy(&self, x: &State) -> f64 {
        let p = &self.params;
        0.5 * x.nu.dot(&(self.m * x.nu)) + (p.buoyancy - p.weight) * x.eta[2]
            - p.weight * p.z_g * x.eta[4].cos() * x.eta[3].cos()
    }
}
