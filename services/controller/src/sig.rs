//! `sig(e)^a = |e|^a sign(e)`, with `sign(0) = 0` (sheet sec. 5).

use auv_shared::metrics::sign;

pub fn sig(e: f64, a: f64) -> f64 {
    e.abs().powf(a) * sign(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odd_and_zero_at_zero() {
        for e in [0.3, 2.0, 1e-6] {
            assert_eq!(sig(-e, 0.8), -sig(e, 0.8));
            assert!((sig(e, 1.5) - e.powf(1.5)).abs() < 1e-15);
        }
        assert_eq!(sig(0.0, 0.8), 0.0);
        assert_eq!(sig(0.0, 1.5), 0.0);
    }
}
