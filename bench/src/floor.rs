//! The host's floor: `auv doctor`'s wake-up probe at one scheduling, memory locked as
//! cyclictest does, and what it predicts for the stack.

use crate::host::probe::{self, Variant, VariantResult};

/// Wakes in the chain that each must come within the budget for a command to be fresh:
/// the plant's tick, then the controller's wake on the state event.
pub const CHAIN_WAKES: f64 = 2.0;

/// One probe variant for `seconds`, with the memory locked while it runs where permitted
/// (a page fault is not the host's wake-up latency).
pub fn probe(v: Variant, seconds: f64) -> VariantResult {
    // SAFETY: plain syscalls; munlockall undoes mlockall (the children spawned later do
    // not inherit either).
    let locked = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    let r = probe::run(v, seconds);
    if locked {
        unsafe { libc::munlockall() };
    }
    r
}

/// The stale-command fraction the floor predicts: the probe's share of periods without a
/// wake within the chain's budget, once per wake in the chain.
pub fn predicted_stale(floor: &VariantResult) -> Option<f64> {
    floor.late_900us_fraction.map(|f| f * CHAIN_WAKES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prediction_is_two_wakes_of_the_probe() {
        let r = VariantResult::from_samples(
            Variant::ALL[0],
            &[0],
            4,
            vec![(vec![1_000, 2_000, 3_000, 950_000], 0)],
        );
        assert_eq!(predicted_stale(&r), Some(0.5));
    }
}
