//! `[vehicle]`: finite, physical numbers, and a mass matrix the model can invert.

use nalgebra::Cholesky;

use super::check::{fail, positive, within, Check};
use crate::model::{mass_matrix, Model, VehicleParams};

pub(super) fn vehicle(v: &VehicleParams) -> Check {
    positive("vehicle.m", &[v.m], 1e4, "0 < m <= 1e4 kg")?;
    positive("vehicle.W", &[v.weight], 1e6, "0 < W <= 1e6 N")?;
    positive("vehicle.B", &[v.buoyancy], 1e6, "0 < B <= 1e6 N")?;
    positive(
        "vehicle.inertia",
        &v.inertia,
        1e4,
        "0 < I <= 1e4 kg m^2 per axis",
    )?;
    within("vehicle.z_g", &[v.z_g], -10.0, 10.0, "|z_g| <= 10 m")?;
    within(
        "vehicle.added_mass",
        &v.added_mass,
        -1e5,
        1e5,
        "|added mass| <= 1e5 (kg, kg m^2)",
    )?;
    // SNAME signs: D(nu) = -diag(X_u + X_|u|u |u|, ...) is >= 0 only with coefficients <= 0.
    within(
        "vehicle.linear_damping",
        &v.linear_damping,
        -1e5,
        0.0,
        "-1e5 <= coefficient <= 0 (SNAME sign: damping dissipates)",
    )?;
    within(
        "vehicle.quadratic_damping",
        &v.quadratic_damping,
        -1e5,
        0.0,
        "-1e5 <= coefficient <= 0 (SNAME sign: damping dissipates)",
    )?;
    mass(v)
}

/// `M = M_RB + M_A` symmetric positive definite (Cholesky). When `M_RB` alone fails, the
/// key is `z_g` (`M_RB` is positive definite iff `I_x, I_y > m z_g^2`); otherwise the
/// added mass is to blame.
fn mass(v: &VehicleParams) -> Check {
    let rigid = VehicleParams {
        added_mass: [0.0; 6],
        ..v.clone()
    };
    if Cholesky::new(mass_matrix(&rigid)).is_none() {
        return fail(
            "vehicle.z_g",
            format!(
                "M_RB is not positive definite: I_x and I_y must exceed m z_g^2 = {}",
                crate::fmt::num(v.m * v.z_g * v.z_g)
            ),
        );
    }
    let m = mass_matrix(v);
    if m != m.transpose() || Cholesky::new(m).is_none() {
        return fail(
            "vehicle.added_mass",
            "M = M_RB + M_A is not symmetric positive definite: each m - X_udot, I - K_pdot, ... must stay > 0",
        );
    }
    if Model::new(v.clone()).is_err() {
        return fail(
            "vehicle.added_mass",
            "M = M_RB + M_A is too close to singular to invert",
        );
    }
    Ok(())
}
