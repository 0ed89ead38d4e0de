//! Per-topic forwarding rates: forward tick k when the count of `rate * t` steps changes,
//! so 50 Hz forwards every 20th tick and 1000 Hz forwards every tick.

pub use auv_shared::scenario::BridgeRates as Rates;

/// Whether the sample of tick `k` is forwarded at `rate_hz` (1 kHz ticks).
pub fn forward(k: u64, rate_hz: f64) -> bool {
    if rate_hz >= 1000.0 {
        return true;
    }
    if rate_hz <= 0.0 {
        return false;
    }
    let step = |k: u64| ((k as f64) * rate_hz / 1000.0).floor() as u64;
    k == 0 || step(k) != step(k - 1)
}

#[cfg(test)]
mod tests {
    use super::forward;

    #[test]
    fn rates_forward_the_right_share() {
        for (rate, expect) in [(1000.0, 1000), (50.0, 50), (1.0, 1), (333.0, 333), (0.0, 0)] {
            let n = (1..=1000).filter(|k| forward(*k, rate)).count();
            assert_eq!(n, expect, "{rate} Hz");
        }
    }
}
