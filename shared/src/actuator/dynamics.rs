//! `[actuator] dynamics`: how one thruster's thrust follows its command, as a linear
//! system discretised exactly for a command held over one tick.
//!
//! - `first-order`: `T f_dot = f_cmd - f`, so `f_k+1 = f_k + (1 - exp(-dt / T)) (f_cmd - f_k)`.
//! - `t200`: the T200's identified third-order model (von Benzon et al. 2022, "An
//!   Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater Robot", J. Mar. Sci.
//!   Eng. 10(12):1898; re-implemented as `ThrusterLag` in the public `bluerov2_dynamics`):
//!
//!   `K(s) = (6136 s + 108700) / (s^3 + 89 s^2 + 9258 s + 108700)`, unity DC gain,
//!
//!   with its time axis stretched by `time_scale` (`K(c s)`: 2 is half as fast). It is
//!   realised in observer canonical form, whose first state is the thrust:
//!   `x_dot = A x + b f_cmd`, `f = x_1`, `A = [[-a2, 1, 0], [-a1, 0, 1], [-a0, 0, 0]]`,
//!   `b = (0, b1, b0)`, and discretised by the matrix exponential of the augmented system,
//!   `exp([[A, b], [0, 0]] dt) = [[A_d, b_d], [0, 1]]`, so `x_k+1 = A_d x_k + b_d f_cmd,k`
//!   is the exact sample of the continuous response to a held command.

use nalgebra::{Matrix3, Matrix4, Vector3};

/// The identified T200 model: numerator `b1 s + b0`, denominator `s^3 + a2 s^2 + a1 s + a0`.
pub const T200_B1: f64 = 6136.0;
pub const T200_B0: f64 = 108_700.0;
pub const T200_A2: f64 = 89.0;
pub const T200_A1: f64 = 9258.0;
pub const T200_A0: f64 = 108_700.0;
/// When the identified model's step response reaches 63 % (s): its equivalent first-order
/// time constant (the test `the_t200_rises_in_about_20_ms_...` measures it).
pub const T200_T63_S: f64 = 0.020;

/// A thruster's response, discretised for the tick `dt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dynamics {
    /// `alpha = 1 - exp(-dt / T)` (1: no lag).
    FirstOrder { alpha: f64 },
    /// `x_k+1 = a x_k + b u_k`, thrust `x_1`.
    ThirdOrder { a: Matrix3<f64>, b: Vector3<f64> },
}

impl Dynamics {
    /// `T f_dot = f_cmd - f` at the tick `dt` (`T = 0`: the thrust is the command).
    pub fn first_order(time_constant_s: f64, dt: f64) -> Self {
        let alpha = if time_constant_s > 0.0 {
            1.0 - (-dt / time_constant_s).exp()
        } else {
            1.0
        };
        Dynamics::FirstOrder { alpha }
    }

    /// The T200's `K(c s)` with `c = time_scale > 0`, at the tick `dt`.
    pub fn t200(time_scale: f64, dt: f64) -> Self {
        let (a, b) = t200_continuous(time_scale);
        let mut aug = Matrix4::<f64>::zeros();
        aug.fixed_view_mut::<3, 3>(0, 0).copy_from(&a);
        aug.fixed_view_mut::<3, 1>(0, 3).copy_from(&b);
        let e = (aug * dt).exp();
        Dynamics::ThirdOrder {
            a: e.fixed_view::<3, 3>(0, 0).into_owned(),
            b: e.fixed_view::<3, 1>(0, 3).into_owned(),
        }
    }

    /// One tick of one thruster from the state `x` (the thrust is `x[0]`) towards `u`.
    #[inline]
    pub fn step(&self, x: &mut Vector3<f64>, u: f64) {
        match self {
            Dynamics::FirstOrder { alpha } => x[0] += alpha * (u - x[0]),
            Dynamics::ThirdOrder { a, b } => *x = a * *x + b * u,
        }
    }

    /// How many of the three states carry the response (1 or 3).
    pub fn order(&self) -> usize {
        match self {
            Dynamics::FirstOrder { .. } => 1,
            Dynamics::ThirdOrder { .. } => 3,
        }
    }
}

/// The continuous `(A, b)` of `K(c s)` in observer canonical form.
pub fn t200_continuous(c: f64) -> (Matrix3<f64>, Vector3<f64>) {
    // K(c s) = (b1 c s + b0) / (c^3 s^3 + a2 c^2 s^2 + a1 c s + a0), made monic.
    let (c2, c3) = (c * c, c * c * c);
    let (a2, a1, a0) = (T200_A2 / c, T200_A1 / c2, T200_A0 / c3);
    let (b1, b0) = (T200_B1 / c2, T200_B0 / c3);
    let a = Matrix3::new(-a2, 1.0, 0.0, -a1, 0.0, 1.0, -a0, 0.0, 0.0);
    (a, Vector3::new(0.0, b1, b0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The continuous step response of `K(c s)` by RK4 at 1 us (a reference far finer
    /// than the tick), sampled every `dt`.
    fn fine_step_response(c: f64, dt: f64, n: usize) -> Vec<f64> {
        let (a, b) = t200_continuous(c);
        let h = 1e-6;
        let per = (dt / h).round() as usize;
        let f = |x: &Vector3<f64>| a * x + b;
        let mut x = Vector3::zeros();
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            for _ in 0..per {
                let k1 = f(&x);
                let k2 = f(&(x + k1 * (h / 2.0)));
                let k3 = f(&(x + k2 * (h / 2.0)));
                let k4 = f(&(x + k3 * h));
                x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            }
            out.push(x[0]);
        }
        out
    }

    #[test]
    fn the_t200_step_is_the_continuous_response_to_1e_6() {
        for c in [0.5, 1.0, 2.0] {
            let d = Dynamics::t200(c, 1e-3);
            let want = fine_step_response(c, 1e-3, 400);
            let mut x = Vector3::zeros();
            for (k, w) in want.iter().enumerate() {
                d.step(&mut x, 1.0);
                assert!((x[0] - w).abs() < 1e-6, "c {c} tick {k}: {} vs {w}", x[0]);
            }
        }
    }

    #[test]
    fn the_t200_has_unity_dc_gain() {
        for c in [0.5, 1.0, 2.0] {
            let d = Dynamics::t200(c, 1e-3);
            let mut x = Vector3::zeros();
            for _ in 0..10_000 {
                d.step(&mut x, 40.0);
            }
            assert!((x[0] - 40.0).abs() < 1e-9, "c {c}: {}", x[0]);
        }
    }

    /// The figures the README quotes, from the model itself: 10 %, 63 % and 90 % rise
    /// times, and the phase at 1, 2 and 5 Hz.
    #[test]
    fn the_t200_rises_in_about_20_ms_and_lags_little_at_low_frequency() {
        let d = Dynamics::t200(1.0, 1e-3);
        let mut x = Vector3::zeros();
        let mut first = [None; 3];
        for k in 1..=1000 {
            d.step(&mut x, 1.0);
            for (i, level) in [0.1, 0.632, 0.9].iter().enumerate() {
                if first[i].is_none() && x[0] >= *level {
                    first[i] = Some(k);
                }
            }
        }
        let [t10, t63, t90] = first.map(|k| k.expect("rises"));
        let phase = |hz: f64| {
            let w = 2.0 * std::f64::consts::PI * hz;
            let num = (T200_B0, T200_B1 * w);
            let den = (T200_A0 - T200_A2 * w * w, T200_A1 * w - w * w * w);
            (num.1.atan2(num.0) - den.1.atan2(den.0)).to_degrees()
        };
        let (p1, p2, p5) = (phase(1.0), phase(2.0), phase(5.0));
        println!(
            "t200: t10 {t10} ms, t63 {t63} ms, t90 {t90} ms; phase {p1:.1} deg at 1 Hz, {p2:.1} at 2 Hz, {p5:.1} at 5 Hz"
        );
        assert!((5..=8).contains(&t10), "t10 {t10}");
        assert!((18..=23).contains(&t63), "t63 {t63}");
        assert!((26..=33).contains(&t90), "t90 {t90}");
        assert!((-11.0..-7.0).contains(&p1), "{p1}");
        assert!((-18.0..-12.0).contains(&p2), "{p2}");
        assert!((-29.0..-21.0).contains(&p5), "{p5}");
    }

    #[test]
    fn the_first_order_step_is_exact() {
        let d = Dynamics::first_order(0.1, 1e-3);
        let mut x = Vector3::zeros();
        for n in 1..=300 {
            d.step(&mut x, 2.0);
            let want = 2.0 * (1.0 - (-(n as f64) * 1e-3 / 0.1).exp());
            assert!((x[0] - want).abs() < 1e-12);
        }
        assert_eq!(d.order(), 1);
    }
}
