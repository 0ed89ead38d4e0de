//! Hydrodynamic damping `D(nu)` (sheet sec. 2, Table 2 read correctly).

use crate::model::params::VehicleParams;
use crate::types::{Matrix6, Vector6};

/// `D(nu) = -diag(X_u + X_|u|u |u|, ..., N_r + N_|r|r |r|)`: positive definite.
pub fn damping(p: &VehicleParams, nu: &Vector6) -> Matrix6 {
    Matrix6::from_fn(|i, j| {
        if i == j {
            -(p.linear_damping[i] + p.quadratic_damping[i] * nu[i].abs())
        } else {
            0.0
        }
    })
}
