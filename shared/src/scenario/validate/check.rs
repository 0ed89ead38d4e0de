//! The checks every rule is made of. A failed check is `(key, message)`; the loader turns
//! it into `file:line: key ...` with the line of the key.
//!
//! Every comparison is written so that NaN fails it (`!(lo <= x && x <= hi)`): TOML
//! accepts `nan` and `inf` literals.

use crate::fmt::num;

pub(super) type Check = Result<(), (String, String)>;

pub(super) fn fail(key: &str, message: impl Into<String>) -> Check {
    Err((key.to_string(), message.into()))
}

/// Every entry finite and within `[lo, hi]`; `what` says what the range means.
pub(super) fn within(key: &str, v: &[f64], lo: f64, hi: f64, what: &str) -> Check {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return fail(
                key,
                entry(v, i, format!("{} is not a finite number", num(*x))),
            );
        }
        if !(lo <= *x && *x <= hi) {
            return fail(key, entry(v, i, format!("{}: expected {what}", num(*x))));
        }
    }
    Ok(())
}

/// Every entry finite and strictly positive, at most `hi`.
pub(super) fn positive(key: &str, v: &[f64], hi: f64, what: &str) -> Check {
    within(key, v, 0.0, hi, what)?;
    match v.iter().position(|x| *x <= 0.0) {
        Some(i) => fail(key, entry(v, i, format!("{}: expected {what}", num(v[i])))),
        None => Ok(()),
    }
}

/// "entry 2 is ..." for a vector, the bare message for a scalar.
fn entry(v: &[f64], i: usize, message: String) -> String {
    if v.len() == 1 {
        message
    } else {
        format!("entry {i}: {message}")
    }
}
