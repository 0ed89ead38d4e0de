//! Restoring forces `g(eta)` (eq. 13; Fossen's `gvect` with `r_g = (0,0,z_g)`, `r_b = 0`).

use crate::model::params::VehicleParams;
use crate::types::Vector6;

/// `g(eta)`: weight and buoyancy in the body frame, and the moment of the low centre of
/// gravity that rights the vehicle in roll and pitch.
pub fn restoring(p: &VehicleParams, eta: &Vector6) -> Vector6 {
    let (sphi, cphi) = eta[3].sin_cos();
    let (sth, cth) = eta[4].sin_cos();
    let wb = p.weight - p.buoyancy;
    let zw = p.z_g * p.weight;
    Vector6::new(
        wb * sth,
        -wb * cth * sphi,
        -wb * cth * cphi,
        zw * cth * sphi,
        zw * sth,
        0.0,
    )
}
