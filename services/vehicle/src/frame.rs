//! The run's frame on a real vehicle: where the vehicle is when the run starts (just
//! after arming) is the scenario's `[initial] eta` in `x, y` and heading. ArduSub's
//! estimate is NED from its EKF origin (wherever the vehicle booted, or a GPS fix); a
//! scenario's reference is written from its own start. So the horizontal plane is turned
//! by `dpsi = psi_0 - psi_v` and moved so that the vehicle's `(x_v, y_v)` lands on
//! `(x_0, y_0)`:
//!
//! `(x, y) = (x_0, y_0) + Rz(dpsi) ((x, y)_ned - (x_v, y_v))`, `psi = psi_ned + dpsi`,
//! `z` as measured (the depth sensor's depth is absolute: the surface is where it is),
//! roll and pitch as measured (gravity says what level is). The body velocities `nu` are
//! the same in both frames (`Rz(dpsi) R(phi, theta, psi) = R(phi, theta, psi + dpsi)`,
//! eq. 2).

use auv_shared::{State, Vector6};
use serde::{Deserialize, Serialize};

/// A rigid move of the horizontal plane and the heading.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunFrame {
    /// The vehicle's NED `x, y` and heading when the run started.
    pub vehicle_xy: [f64; 2],
    pub vehicle_psi: f64,
    /// Where that is in the run's frame: the scenario's initial `x, y`, heading.
    pub initial_xy: [f64; 2],
    pub initial_psi: f64,
}

impl RunFrame {
    /// The frame that puts `vehicle` (NED) at `initial` (the scenario's).
    pub fn at_start(vehicle: &State, initial: &Vector6) -> Self {
        Self {
            vehicle_xy: [vehicle.eta[0], vehicle.eta[1]],
            vehicle_psi: vehicle.eta[5],
            initial_xy: [initial[0], initial[1]],
            initial_psi: initial[5],
        }
    }

    /// `dpsi`: the turn from NED to the run's frame.
    pub fn dpsi(&self) -> f64 {
        self.initial_psi - self.vehicle_psi
    }

    /// A NED state in the run's frame.
    pub fn apply(&self, x: &State) -> State {
        let (s, c) = self.dpsi().sin_cos();
        let dx = x.eta[0] - self.vehicle_xy[0];
        let dy = x.eta[1] - self.vehicle_xy[1];
        let mut eta = x.eta;
        eta[0] = self.initial_xy[0] + c * dx - s * dy;
        eta[1] = self.initial_xy[1] + s * dx + c * dy;
        eta[5] = x.eta[5] + self.dpsi();
        State::new(eta, x.nu)
    }

    /// A pose of the run's frame in NED: `(x, y, psi)` (the inverse of [`Self::apply`]
    /// in the plane; depth is the same in both). What a position target to ArduSub is.
    pub fn to_ned(&self, eta: &Vector6) -> (f64, f64, f64) {
        let (s, c) = self.dpsi().sin_cos();
        let dx = eta[0] - self.initial_xy[0];
        let dy = eta[1] - self.initial_xy[1];
        (
            self.vehicle_xy[0] + c * dx + s * dy,
            self.vehicle_xy[1] - s * dx + c * dy,
            eta[5] - self.dpsi(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_shared::model::kinematics::rotation;
    use nalgebra::Vector3;

    /// `to_ned` undoes `apply`: a target in the run's frame is where ArduSub must go.
    #[test]
    fn to_ned_is_the_inverse_of_apply() {
        let start = State::new(
            Vector6::new(12.0, -3.0, 0.4, 0.0, 0.0, 1.0),
            Vector6::zeros(),
        );
        let f = RunFrame::at_start(&start, &Vector6::new(2.0, 1.0, 0.0, 0.0, 0.0, -0.5));
        let ned = State::new(
            Vector6::new(14.5, 0.25, 3.0, 0.0, 0.0, 2.2),
            Vector6::zeros(),
        );
        let run = f.apply(&ned);
        let (x, y, psi) = f.to_ned(&run.eta);
        assert!(
            (x - 14.5).abs() < 1e-12 && (y - 0.25).abs() < 1e-12,
            "{x} {y}"
        );
        assert!((psi - 2.2).abs() < 1e-12, "{psi}");
    }

    #[test]
    fn the_start_lands_on_the_initial_pose_and_motion_keeps_its_shape() {
        let start = State::new(
            Vector6::new(12.0, -3.0, 0.4, 0.05, -0.02, 1.0),
            Vector6::new(0.3, 0.1, 0.0, 0.0, 0.0, 0.02),
        );
        let initial = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let f = RunFrame::at_start(&start, &initial);
        let at = f.apply(&start);
        assert!((at.eta[0]).abs() < 1e-12 && (at.eta[1]).abs() < 1e-12);
        assert!(at.eta[5].abs() < 1e-12);
        // Depth, roll, pitch and the body velocities as measured.
        assert_eq!((at.eta[2], at.eta[3], at.eta[4]), (0.4, 0.05, -0.02));
        assert_eq!(at.nu, start.nu);
        // One metre ahead of the vehicle (along its heading) is one metre along the run's
        // heading: surge is surge in both frames.
        let ahead_ned = Vector3::new(1.0f64.cos(), 1.0f64.sin(), 0.0);
        let mut moved = start;
        moved.eta[0] += ahead_ned[0];
        moved.eta[1] += ahead_ned[1];
        let m = f.apply(&moved);
        assert!(
            (m.eta[0] - 1.0).abs() < 1e-12 && m.eta[1].abs() < 1e-12,
            "{m:?}"
        );
        // The NED velocity of the body velocities, turned: eq. 2 in the run's frame.
        let r_ned = rotation(start.eta[3], start.eta[4], start.eta[5]);
        let r_run = rotation(at.eta[3], at.eta[4], at.eta[5]);
        let v = Vector3::new(start.nu[0], start.nu[1], start.nu[2]);
        let (s, c) = f.dpsi().sin_cos();
        let vn = r_ned * v;
        let turned = Vector3::new(c * vn[0] - s * vn[1], s * vn[0] + c * vn[1], vn[2]);
        assert!((r_run * v - turned).amax() < 1e-12);
    }
}
