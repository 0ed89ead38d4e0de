//! ArduSub's estimate as the plant state `x = (eta, nu)` (sheet sec. 2, eq. 1).
//!
//! - `ATTITUDE`: `phi, theta, psi` (rad) and the body rates `p, q, r` (rad/s). ArduSub
//!   sends yaw in (-pi, pi]; `psi` here is continuous (unwrapped from the last one), as the
//!   reference and the controller expect.
//! - `LOCAL_POSITION_NED`: `x, y, z` (m, NED, from the EKF origin) and the NED velocity,
//!   turned into the body frame, `(u, v, w) = R(Theta)^T v_ned` (eq. 2's `J_1` inverted).
//!   Only with a position source (a DVL or an underwater GPS): without one ArduSub has
//!   the depth sensor's depth alone (`GLOBAL_POSITION_INT.relative_alt` and `vz`; not
//!   `VFR_HUD.alt`, which is 0 without an EKF origin), and `x, y` and the horizontal
//!   velocity are not known: `x, y` are held, the velocity is `R^T (0, 0, w_ned)`.

use auv_shared::model::kinematics::rotation;
use auv_shared::{State, Vector6};
use nalgebra::Vector3;

/// An estimate older than this is stale (ns): ArduSub streams at 50-400 Hz.
pub const STALE_NS: u64 = 100_000_000;

#[derive(Clone, Copy, Debug, Default)]
pub struct Estimate {
    /// `(received_ns, [phi, theta, psi], [p, q, r])`.
    pub attitude: Option<(u64, [f64; 3], [f64; 3])>,
    /// `(received_ns, [x, y, z], [vx, vy, vz])`, NED.
    pub position: Option<(u64, [f64; 3], [f64; 3])>,
    /// `(received_ns, depth, its rate)` from `GLOBAL_POSITION_INT` (m, m/s, down), when
    /// there is no position.
    pub depth: Option<(u64, f64, f64)>,
    /// The last `psi` published (for unwrapping).
    psi: Option<f64>,
}

/// What the estimate knows, as [`auv_shared::messages::input_status`]-like flags.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Known {
    pub attitude: bool,
    pub position: bool,
    pub depth: bool,
    /// The newest of the parts used (ns, CLOCK_MONOTONIC at receipt).
    pub received_ns: u64,
    /// The oldest of the parts used.
    pub oldest_ns: u64,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// An attitude the estimate takes: finite, `|phi| <= 4`, `|theta| <= 2` rad. The receiver
/// keeps no other (a refused one is not fresh: nothing is flown on it).
pub fn attitude_ok(rpy: &[f64; 3], rates: &[f64; 3]) -> bool {
    finite(rpy) && finite(rates) && rpy[0].abs() <= 4.0 && rpy[1].abs() <= 2.0
}

/// `a - b` wrapped to (-pi, pi].
fn wrap(d: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let w = d.rem_euclid(tau);
    if w > std::f64::consts::PI {
        w - tau
    } else {
        w
    }
}

impl Estimate {
    /// `ATTITUDE` received at `now_ns`; non-finite values are refused.
    pub fn attitude(&mut self, now_ns: u64, rpy: [f64; 3], rates: [f64; 3]) -> bool {
        if !attitude_ok(&rpy, &rates) {
            return false;
        }
        self.attitude = Some((now_ns, rpy, rates));
        true
    }

    pub fn position(&mut self, now_ns: u64, xyz: [f64; 3], v_ned: [f64; 3]) -> bool {
        if !finite(&xyz) || !finite(&v_ned) {
            return false;
        }
        self.position = Some((now_ns, xyz, v_ned));
        true
    }

    pub fn depth(&mut self, now_ns: u64, depth: f64, rate: f64) -> bool {
        if !depth.is_finite() || !rate.is_finite() {
            return false;
        }
        self.depth = Some((now_ns, depth, rate));
        true
    }

    /// The state from the newest parts; `last` fills what is not known (held). `None`
    /// before the first attitude.
    pub fn state(&mut self, last: &State) -> Option<(State, Known)> {
        let (t_att, rpy, pqr) = self.attitude?;
        // Unwrapped against the last one, the first against `last` (the scenario's
        // initial heading, or the run's on a rejoin): never a jump of 2 pi.
        let prev = self.psi.unwrap_or(last.eta[5]);
        let psi = prev + wrap(rpy[2] - prev);
        self.psi = Some(psi);
        let mut eta = last.eta;
        let mut nu = last.nu;
        eta[3] = rpy[0];
        eta[4] = rpy[1];
        eta[5] = psi;
        nu[3] = pqr[0];
        nu[4] = pqr[1];
        nu[5] = pqr[2];
        let mut known = Known {
            attitude: true,
            received_ns: t_att,
            oldest_ns: t_att,
            ..Known::default()
        };
        if let Some((t, xyz, v)) = self.position {
            let r = rotation(rpy[0], rpy[1], rpy[2]);
            let body = r.transpose() * Vector3::new(v[0], v[1], v[2]);
            eta[0] = xyz[0];
            eta[1] = xyz[1];
            eta[2] = xyz[2];
            nu[0] = body[0];
            nu[1] = body[1];
            nu[2] = body[2];
            known.position = true;
            known.depth = true;
            known.received_ns = known.received_ns.max(t);
            known.oldest_ns = known.oldest_ns.min(t);
        } else if let Some((t, z, w)) = self.depth {
            eta[2] = z;
            let r = rotation(rpy[0], rpy[1], rpy[2]);
            let body = r.transpose() * Vector3::new(0.0, 0.0, w);
            nu[0] = body[0];
            nu[1] = body[1];
            nu[2] = body[2];
            known.depth = true;
            known.received_ns = known.received_ns.max(t);
            known.oldest_ns = known.oldest_ns.min(t);
        }
        Some((State::new(Vector6::from(eta), Vector6::from(nu)), known))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_body_velocity_is_the_ned_velocity_turned_by_the_attitude() {
        let mut e = Estimate::default();
        // Heading east (psi = pi/2), moving east at 1 m/s: surge 1.
        e.attitude(1, [0.0, 0.0, std::f64::consts::FRAC_PI_2], [0.0; 3]);
        e.position(1, [1.0, 2.0, 3.0], [0.0, 1.0, 0.0]);
        let (x, k) = e.state(&State::default()).unwrap();
        assert!(
            (x.nu[0] - 1.0).abs() < 1e-12 && x.nu[1].abs() < 1e-12,
            "{:?}",
            x.nu
        );
        assert_eq!((x.eta[0], x.eta[1], x.eta[2]), (1.0, 2.0, 3.0));
        assert!(k.position && k.attitude);
    }

    #[test]
    fn yaw_is_unwrapped_across_pi() {
        let mut e = Estimate::default();
        let pi = std::f64::consts::PI;
        let mut last = State::default();
        let mut psis = Vec::new();
        for yaw in [pi - 0.1, pi - 0.01, -pi + 0.01, -pi + 0.1] {
            e.attitude(1, [0.0, 0.0, yaw], [0.0; 3]);
            last = e.state(&last).unwrap().0;
            psis.push(last.eta[5]);
        }
        assert!((psis[3] - (pi + 0.1)).abs() < 1e-12, "{psis:?}");
    }

    #[test]
    fn without_a_position_source_x_and_y_are_held_and_depth_is_used() {
        let mut e = Estimate::default();
        e.attitude(5, [0.1, 0.0, 0.0], [0.0; 3]);
        e.depth(7, 2.5, 0.0);
        let mut last = State::default();
        last.eta[0] = 4.0;
        let (x, k) = e.state(&last).unwrap();
        assert_eq!((x.eta[0], x.eta[2]), (4.0, 2.5));
        assert!(!k.position && k.depth);
        assert_eq!((k.oldest_ns, k.received_ns), (5, 7));
    }

    #[test]
    fn the_first_yaw_is_unwrapped_against_the_last_state() {
        let mut e = Estimate::default();
        let mut last = State::default();
        last.eta[5] = 2.0 * std::f64::consts::PI + 0.1;
        e.attitude(1, [0.0, 0.0, 0.1], [0.0; 3]);
        let (x, _) = e.state(&last).unwrap();
        assert!((x.eta[5] - last.eta[5]).abs() < 1e-12, "{}", x.eta[5]);
    }

    #[test]
    fn non_finite_or_absurd_estimates_are_refused() {
        let mut e = Estimate::default();
        assert!(!e.attitude(1, [f64::NAN, 0.0, 0.0], [0.0; 3]));
        assert!(!e.attitude(1, [0.0, 3.0, 0.0], [0.0; 3]));
        assert!(!e.position(1, [0.0, f64::INFINITY, 0.0], [0.0; 3]));
        assert!(!e.depth(1, f64::NAN, 0.0));
        assert!(!e.depth(1, 1.0, f64::INFINITY));
        assert!(e.state(&State::default()).is_none());
    }
}
