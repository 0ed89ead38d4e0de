//! The model terms every model-based controller needs at the measured state.

use auv_shared::model::kinematics::{jacobian, jacobian_dot, jacobian_inv};
use auv_shared::model::{Model, Singularity};
use auv_shared::{Matrix6, State, Vector6};

/// `J`, `J^-1`, `J_dot nu` and `C nu + D nu + g` at one state.
pub struct Terms {
    pub j: Matrix6,
    pub j_inv: Matrix6,
    pub j_dot_nu: Vector6,
    pub bias: Vector6,
}

impl Terms {
    pub fn at(model: &Model, x: &State) -> Result<Self, Singularity> {
        Ok(Self {
            j: jacobian(&x.eta)?,
            j_inv: jacobian_inv(&x.eta),
            j_dot_nu: jacobian_dot(&x.eta, &x.nu)? * x.nu,
            bias: model.bias(&x.eta, &x.nu),
        })
    }

    /// `Sigma = J_dot nu - Delta (C nu + D nu + g)` with `Delta = J M^-1` (eqs. 18, 19).
    pub fn sigma(&self, model: &Model) -> Vector6 {
        self.j_dot_nu - self.j * (model.m_inv * self.bias)
    }

    /// `Delta^-1 v = M J^-1 v` (eq. 25).
    pub fn delta_inv(&self, model: &Model, v: &Vector6) -> Vector6 {
        model.m * (self.j_inv * v)
    }
}
