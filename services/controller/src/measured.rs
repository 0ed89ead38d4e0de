//! What the controller does with what the vehicle does not measure.
//!
//! Without a position source (no GPS, no DVL: the vehicle service's
//! [`input_status::VEHICLE_NO_POSITION`]) ArduSub measures depth and attitude, not `x, y`
//! nor the horizontal velocity. An error between the reference and a held `x, y` is no
//! error the vehicle has: once the vehicle tilts it would reach heave and the moments
//! through `J(eta)` (eq. 2) and turn it over. So the unmeasured part is taken on the
//! reference: `x, y` and the NED horizontal velocity are the reference's, the vertical
//! velocity and the attitude stay as measured. Their errors are zero, and only what is
//! measured is controlled.

use auv_shared::messages::input_status;
use auv_shared::model::kinematics::rotation;
use auv_shared::reference::RefSample;
use auv_shared::{State, Vector6};
use nalgebra::Vector3;

/// The state the law is given: `x` as measured, with what the status says is not
/// measured taken on the reference `r`.
pub fn measured_only(x: &State, r: &RefSample, status: u32) -> State {
    if status & input_status::VEHICLE_NO_POSITION == 0 {
        return *x;
    }
    let (phi, theta, psi) = (x.eta[3], x.eta[4], x.eta[5]);
    let rot = rotation(phi, theta, psi);
    // `eta_dot_1 = R nu_1` (eq. 2): the measured vertical rate, the reference's
    // horizontal one, and back to the body frame.
    let v_ned = rot * Vector3::new(x.nu[0], x.nu[1], x.nu[2]);
    let v = rot.transpose() * Vector3::new(r.eta_dot[0], r.eta_dot[1], v_ned[2]);
    let mut eta = x.eta;
    eta[0] = r.eta[0];
    eta[1] = r.eta[1];
    let nu = Vector6::new(v[0], v[1], v[2], x.nu[3], x.nu[4], x.nu[5]);
    State::new(eta, nu)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> RefSample {
        RefSample {
            eta: Vector6::new(5.0, 10.0, 5.0, 0.4, 0.4, 0.0),
            eta_dot: Vector6::new(1.2, 0.0, 0.3, 0.0, 0.0, 0.0),
            eta_ddot: Vector6::zeros(),
        }
    }

    #[test]
    fn with_a_position_the_state_is_untouched() {
        let x = State::new(Vector6::repeat(0.3), Vector6::repeat(0.1));
        assert_eq!(measured_only(&x, &sample(), 0), x);
    }

    /// Tilted and turned, far from the reference's x, y: no horizontal error is left,
    /// in position or in NED velocity; depth, its rate and the attitude are as measured.
    #[test]
    fn without_a_position_x_y_have_no_error_and_the_rest_is_measured() {
        let eta = Vector6::new(0.0, 0.0, 2.0, 0.5, -0.3, 1.0);
        let nu = Vector6::new(0.4, -0.2, 0.1, 0.01, 0.02, 0.03);
        let x = State::new(eta, nu);
        let r = sample();
        let y = measured_only(&x, &r, input_status::VEHICLE_NO_POSITION);
        assert_eq!((y.eta[0], y.eta[1]), (r.eta[0], r.eta[1]));
        assert_eq!(y.eta.fixed_rows::<4>(2), eta.fixed_rows::<4>(2));
        assert_eq!(y.nu.fixed_rows::<3>(3), nu.fixed_rows::<3>(3));
        let rot = rotation(eta[3], eta[4], eta[5]);
        let before = rot * Vector3::new(nu[0], nu[1], nu[2]);
        let after = rot * Vector3::new(y.nu[0], y.nu[1], y.nu[2]);
        assert!((after[0] - r.eta_dot[0]).abs() < 1e-12);
        assert!((after[1] - r.eta_dot[1]).abs() < 1e-12);
        assert!(
            (after[2] - before[2]).abs() < 1e-12,
            "the vertical rate is measured"
        );
    }
}
