//! Numbers echoed in messages. Rust's `{}` prints an f64 in full positional form, so a
//! user's `1e308` comes back as 309 digits; [`num`] keeps `{}` for ordinary magnitudes (the
//! messages read as before: `5 s`, `0.25`) and switches to the shortest round-trip
//! exponent form (`1e308`, `1.5e-9`) outside them.

/// `x` as a message shows it: the shortest text that reads back as `x`, never longer
/// than about 25 characters.
pub fn num(x: f64) -> String {
    let a = x.abs();
    if !x.is_finite() || a == 0.0 || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn huge_and_tiny_numbers_are_short_and_exact() {
        assert_eq!(num(1e308), "1e308");
        assert_eq!(num(-1e300), "-1e300");
        assert_eq!(num(1.5e-9), "1.5e-9");
        assert_eq!(num(f64::MAX).parse::<f64>().unwrap(), f64::MAX);
        assert!(num(f64::MIN_POSITIVE).len() < 30);
        assert_eq!(num(5.0), "5");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(f64::INFINITY), "inf");
    }
}
