//! The analytic checks any correct plant passes (sheet sec. 2).

use auv_shared::integrator::rk4;
use auv_shared::limits::{admit_wrench, ActuatorLimits};
use auv_shared::model::kinematics::{
    attitude_transform, attitude_transform_inv, jacobian, jacobian_dot,
};
use auv_shared::model::{
    coriolis, damping, mass_matrix, restoring, rotation, Model, VehicleParams,
};
use auv_shared::{Matrix3, Matrix6, State, Vector6, DT};

/// A small deterministic generator (no external randomness in tests).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn vec6(&mut self, scale: f64) -> Vector6 {
        Vector6::from_fn(|_, _| self.next() * scale)
    }
}

fn model() -> Model {
    Model::new(VehicleParams::default()).unwrap()
}

#[test]
fn rotation_is_orthonormal_with_unit_determinant() {
    let mut rng = Lcg(1);
    for _ in 0..200 {
        let (phi, theta, psi) = (rng.next() * 3.1, rng.next() * 1.5, rng.next() * 3.1);
        let r = rotation(phi, theta, psi);
        assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-14);
        assert!((r.determinant() - 1.0).abs() < 1e-14);
    }
}

#[test]
fn rotation_is_rz_ry_rx() {
    let (phi, theta, psi) = (0.3, -0.7, 1.9);
    let rx = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), phi);
    let ry = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), theta);
    let rz = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), psi);
    let expected = (rz * ry * rx).into_inner();
    assert!((rotation(phi, theta, psi) - expected).amax() < 1e-14);
}

#[test]
fn attitude_transform_inverts_and_reports_the_singularity() {
    let t = attitude_transform(0.4, 0.9).unwrap();
    assert!((t * attitude_transform_inv(0.4, 0.9) - Matrix3::identity()).amax() < 1e-13);
    let err = attitude_transform(0.1, std::f64::consts::FRAC_PI_2).unwrap_err();
    assert!(err.to_string().contains("singularity"), "{err}");
    assert!(jacobian(&Vector6::new(
        0.0,
        0.0,
        0.0,
        0.0,
        -std::f64::consts::FRAC_PI_2,
        0.0
    ))
    .is_err());
}

#[test]
fn analytic_j_dot_matches_a_finite_difference() {
    let mut rng = Lcg(2);
    for _ in 0..100 {
        let mut eta = rng.vec6(1.0);
        eta[4] *= 1.2; // theta within +-1.2 rad, away from the singularity
        let nu = rng.vec6(2.0);
        let eta_dot = jacobian(&eta).unwrap() * nu;
        let h = 1e-6;
        let fd = (jacobian(&(eta + eta_dot * h)).unwrap()
            - jacobian(&(eta - eta_dot * h)).unwrap())
            / (2.0 * h);
        let analytic = jacobian_dot(&eta, &nu).unwrap();
        assert!(
            (analytic - fd).amax() < 1e-6 * (1.0 + fd.amax()),
            "J_dot off by {}",
            (analytic - fd).amax()
        );
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_with_the_cg_coupling() {
    let p = VehicleParams::default();
    let m = mass_matrix(&p);
    assert_eq!(m, m.transpose());
    assert!(m.cholesky().is_some());
    assert_eq!(m[(0, 0)], 11.5 + 5.5);
    assert_eq!(m[(3, 3)], 0.16 + 0.12);
    assert!((m[(0, 4)] - 11.5 * 0.02).abs() < 1e-15 && (m[(1, 3)] + 11.5 * 0.02).abs() < 1e-15);
}

#[test]
fn coriolis_is_skew_symmetric_and_does_no_work() {
    let m = mass_matrix(&VehicleParams::default());
    let mut rng = Lcg(3);
    for _ in 0..200 {
        let nu = rng.vec6(3.0);
        let c = coriolis(&m, &nu);
        assert!((c + c.transpose()).amax() < 1e-12);
        assert!(nu.dot(&(c * nu)).abs() < 1e-10);
    }
}

#[test]
fn damping_is_positive_and_grows_with_speed() {
    let p = VehicleParams::default();
    let d_slow = damping(&p, &Vector6::from_element(0.1));
    let d_fast = damping(&p, &Vector6::from_element(-1.0));
    for i in 0..6 {
        assert!(d_slow[(i, i)] > 0.0 && d_fast[(i, i)] > d_slow[(i, i)]);
    }
    assert_eq!(d_fast[(2, 2)], 5.18 + 36.99);
    assert_eq!(
        damping(&p, &Vector6::zeros())
            - Matrix6::from_diagonal(&Vector6::new(4.03, 6.22, 5.18, 0.07, 0.07, 0.07)),
        Matrix6::zeros()
    );
}

#[test]
fn restoring_is_fossen_gvect() {
    let p = VehicleParams::default();
    assert_eq!(
        restoring(&p, &Vector6::zeros()),
        Vector6::new(0.0, 0.0, 2.0, 0.0, 0.0, 0.0)
    );
    let (phi, theta) = (0.2, -0.3);
    let g = restoring(&p, &Vector6::new(1.0, 2.0, 3.0, phi, theta, 0.7));
    let (wb, zw) = (112.8 - 114.8, 0.02 * 112.8);
    let expected = Vector6::new(
        wb * theta.sin(),
        -wb * theta.cos() * phi.sin(),
        -wb * theta.cos() * phi.cos(),
        zw * theta.cos() * phi.sin(),
        zw * theta.sin(),
        0.0,
    );
    assert!((g - expected).amax() < 1e-14);
}

fn free_run(x0: State, seconds: f64, mut each: impl FnMut(&State)) -> State {
    let m = model();
    let zero = ActuatorLimits::UNLIMITED.admit(&Vector6::zeros()).unwrap();
    let d = admit_wrench(&Vector6::zeros()).unwrap();
    let mut x = x0;
    let mut t = 0.0;
    for _ in 0..(seconds / DT) as usize {
        x = rk4(&x, t, DT, |_, _, s| m.state_rate(s, zero.get(), d.get())).unwrap();
        t += DT;
        each(&x);
    }
    x
}

#[test]
fn energy_never_increases_without_thrust_or_disturbance() {
    let m = model();
    let x0 = State::new(
        Vector6::new(0.0, 0.0, 2.0, 0.5, -0.4, 0.3),
        Vector6::new(1.0, -0.8, 0.5, 1.5, -1.2, 2.0),
    );
    let mut last = m.energy(&x0);
    let mut steps = 0;
    free_run(x0, 20.0, |x| {
        let e = m.energy(x);
        assert!(
            e <= last + 1e-12 * last.abs().max(1.0),
            "energy rose from {last} to {e}"
        );
        last = e;
        steps += 1;
    });
    assert!(
        last < m.energy(&x0) - 1.0,
        "the vehicle should have lost energy"
    );
    assert_eq!(steps, 20_000);
}

#[test]
fn a_free_vehicle_rises_at_the_heave_terminal_speed() {
    // -(Z_w + Z_|w|w |w|) |w| = B - W, with w < 0 (rising in NED).
    let (zw, zww, bw) = (-5.18_f64, -36.99_f64, 114.8 - 112.8);
    let w_terminal = (zw + (zw * zw - 4.0 * zww * bw).sqrt()) / (2.0 * zww);
    assert!(w_terminal < 0.0);
    let x = free_run(State::default(), 30.0, |_| {});
    assert!(
        (x.nu[2] - w_terminal).abs() < 1e-6,
        "w = {}, expected {w_terminal}",
        x.nu[2]
    );
    assert!(
        x.eta[2] < -4.0,
        "the vehicle must rise (z decreasing), z = {}",
        x.eta[2]
    );
    assert!(x
        .nu
        .iter()
        .enumerate()
        .all(|(i, v)| i == 2 || v.abs() < 1e-9));
}

#[test]
fn roll_and_pitch_return_to_zero() {
    for (phi0, theta0) in [(0.1, 0.0), (0.0, -0.1), (0.08, 0.06), (-0.05, -0.07)] {
        let x0 = State::new(
            Vector6::new(0.0, 0.0, 0.0, phi0, theta0, 0.0),
            Vector6::zeros(),
        );
        let mut peak_late = 0.0_f64;
        let mut t = 0.0;
        let x = free_run(x0, 60.0, |x| {
            t += DT;
            if t > 40.0 {
                peak_late = peak_late.max(x.eta[3].abs()).max(x.eta[4].abs());
            }
        });
        assert!(
            peak_late < 0.02 * phi0.abs().max(theta0.abs()),
            "phi, theta = {}, {}",
            x.eta[3],
            x.eta[4]
        );
    }
}
