//! Kinematics: `eta_dot = J(eta) nu` (eq. 1, 2), with Fossen's zyx Euler angles.

use crate::model::coriolis::skew;
use crate::types::{Matrix3, Matrix6, Vector6};

/// The Euler-angle singularity: `T(phi, theta)` does not exist at theta = +-pi/2.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("attitude singularity: theta = {theta} rad is at +-pi/2, where T(phi, theta) (eq. 4) does not exist")]
pub struct Singularity {
    pub theta: f64,
}

/// `|cos(theta)|` below this is treated as the Euler singularity theta = +-pi/2.
pub const GIMBAL_EPS: f64 = 1e-6;

/// `R(phi, theta, psi) = Rz(psi) Ry(theta) Rx(phi)`, body to NED (Handbook eq. 2.18; the
/// paper's eq. 3 garbles the (2,3) entry).
pub fn rotation(phi: f64, theta: f64, psi: f64) -> Matrix3 {
    let (sphi, cphi) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    let (spsi, cpsi) = psi.sin_cos();
    Matrix3::new(
        cpsi * cth,
        -spsi * cphi + cpsi * sth * sphi,
        spsi * sphi + cpsi * cphi * sth,
        spsi * cth,
        cpsi * cphi + sphi * sth * spsi,
        -cpsi * sphi + sth * spsi * cphi,
        -sth,
        cth * sphi,
        cth * cphi,
    )
}

/// `T(phi, theta)`, body rates to Euler-angle rates (Handbook eq. 2.29; the paper's eq. 4
/// has a spurious fourth row). Singular at theta = +-pi/2: reported, never divided through.
pub fn attitude_transform(phi: f64, theta: f64) -> Result<Matrix3, Singularity> {
    let (sphi, cphi) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    if cth.abs() < GIMBAL_EPS || !cth.is_finite() {
        return Err(Singularity { theta });
    }
    let tth = sth / cth;
    Ok(Matrix3::new(
        1.0,
        sphi * tth,
        cphi * tth,
        0.0,
        cphi,
        -sphi,
        0.0,
        sphi / cth,
        cphi / cth,
    ))
}

/// `T(phi, theta)^-1` (Handbook eq. 2.30): defined everywhere, singular at theta = +-pi/2.
pub fn attitude_transform_inv(phi: f64, theta: f64) -> Matrix3 {
    let (sphi, cphi) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    Matrix3::new(
        1.0,
        0.0,
        -sth,
        0.0,
        cphi,
        cth * sphi,
        0.0,
        -sphi,
        cth * cphi,
    )
}

/// `J(eta) = blockdiag(R, T)` (eq. 2).
pub fn jacobian(eta: &Vector6) -> Result<Matrix6, Singularity> {
    let t = attitude_transform(eta[3], eta[4])?;
    let mut j = Matrix6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&rotation(eta[3], eta[4], eta[5]));
    j.fixed_view_mut::<3, 3>(3, 3).copy_from(&t);
    Ok(j)
}

/// `J(eta)^-1 = blockdiag(R^T, T^-1)`. Only meaningful where [`jacobian`] is.
pub fn jacobian_inv(eta: &Vector6) -> Matrix6 {
    let mut j = Matrix6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&rotation(eta[3], eta[4], eta[5]).transpose());
    j.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&attitude_transform_inv(eta[3], eta[4]));
    j
}

/// Analytic `J_dot(eta, nu)`: `R_dot = R S(omega)` with `omega = (p, q, r)`, and
/// `T_dot = dT/dphi phi_dot + dT/dtheta theta_dot` with `(phi_dot, theta_dot) ` from `T omega`.
pub fn jacobian_dot(eta: &Vector6, nu: &Vector6) -> Result<Matrix6, Singularity> {
    let (phi, theta, psi) = (eta[3], eta[4], eta[5]);
    let t = attitude_transform(phi, theta)?;
    let omega = nu.fixed_rows::<3>(3).into_owned();
    let euler_rate = t * omega;
    let (phi_dot, theta_dot) = (euler_rate[0], euler_rate[1]);
    let (sphi, cphi) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    let tth = sth / cth;
    let sec2 = 1.0 / (cth * cth);
    let dt_dphi = Matrix3::new(
        0.0,
        cphi * tth,
        -sphi * tth,
        0.0,
        -sphi,
        -cphi,
        0.0,
        cphi / cth,
        -sphi / cth,
    );
    let dt_dtheta = Matrix3::new(
        0.0,
        sphi * sec2,
        cphi * sec2,
        0.0,
        0.0,
        0.0,
        0.0,
        sphi * tth / cth,
        cphi * tth / cth,
    );
    let r_dot = rotation(phi, theta, psi) * skew(&omega);
    let t_dot = dt_dphi * phi_dot + dt_dtheta * theta_dot;
    let mut j = Matrix6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&r_dot);
    j.fixed_view_mut::<3, 3>(3, 3).copy_from(&t_dot);
    Ok(j)
}
