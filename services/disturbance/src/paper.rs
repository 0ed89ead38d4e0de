//! The paper's disturbance (paper sec. 4; sheet sec. 3).

use auv_shared::{State, Vector6};

use crate::Disturbance;

/// `dX = 1.5u + sin(3x) + 1.5 sin(u)`, ..., `dN = -1.2r - 2 sin(psi) + 1.13 sin(r)`.
/// The `+1.5u` terms are negative damping: they pump energy in.
#[derive(Clone, Copy, Debug, Default)]
pub struct PaperDisturbance;

impl PaperDisturbance {
    pub fn at(x: &State) -> Vector6 {
        let (eta, nu) = (&x.eta, &x.nu);
        let lin = |i: usize, c: f64, a: f64, w: f64, b: f64| {
            c * nu[i] + a * (w * eta[i]).sin() + b * nu[i].sin()
        };
        Vector6::new(
            lin(0, 1.5, 1.0, 3.0, 1.5),
            lin(1, 1.5, -2.0, 2.0, 1.3),
            lin(2, -1.2, -2.0, 1.0, 1.13),
            lin(3, 1.5, 1.0, 3.0, 1.5),
            lin(4, 1.5, -2.0, 2.0, 1.3),
            lin(5, -1.2, -2.0, 1.0, 1.13),
        )
    }
}

impl Disturbance for PaperDisturbance {
    fn wrench(&mut self, _t: f64, x: &State) -> Vector6 {
        Self::at(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_sheet_term_by_term() {
        let x = State::new(
            Vector6::new(0.1, 0.2, 0.3, 0.4, 0.5, 0.6),
            Vector6::new(0.7, 0.8, 0.9, 1.0, 1.1, 1.2),
        );
        let d = PaperDisturbance::at(&x);
        let f = f64::sin;
        assert_eq!(d[0], 1.5 * 0.7 + f(3.0 * 0.1) + 1.5 * f(0.7));
        assert_eq!(d[1], 1.5 * 0.8 - 2.0 * f(2.0 * 0.2) + 1.3 * f(0.8));
        assert_eq!(d[2], -1.2 * 0.9 - 2.0 * f(0.3) + 1.13 * f(0.9));
        assert_eq!(d[3], 1.5 * 1.0 + f(3.0 * 0.4) + 1.5 * f(1.0));
        assert_eq!(d[4], 1.5 * 1.1 - 2.0 * f(2.0 * 0.5) + 1.3 * f(1.1));
        assert_eq!(d[5], -1.2 * 1.2 - 2.0 * f(0.6) + 1.13 * f(1.2));
        assert_eq!(PaperDisturbance::at(&State::default()), Vector6::zeros());
    }
}
