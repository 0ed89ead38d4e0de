//! What the vehicle service measured of its link, written to `vehicle-link.json` in the
//! run directory at its end: the frames and what was ignored, the command age at the send
//! (from the controller's publish to the datagram) and the state age at the publish (from
//! the receipt of ArduSub's estimate to the plant state), as percentiles.

use hdrhistogram::Histogram;
use serde::Serialize;

/// Ages from 1 us to an hour at 3 significant figures (hdrhistogram): true quantiles over
/// the whole range, allocated once and filled on the tick path without allocating. An
/// age beyond an hour is counted at an hour.
pub struct AgeHistogram {
    h: Histogram<u64>,
}

/// The largest age recorded as itself (us).
const MAX_US: u64 = 3_600_000_000;

impl Default for AgeHistogram {
    fn default() -> Self {
        Self {
            // Bounds that are valid by construction: 1 <= 2 * 1, 3 significant figures.
            h: Histogram::new_with_bounds(1, MAX_US, 3).expect("valid histogram bounds"),
        }
    }
}

#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Ages {
    pub n: u64,
    pub p50_us: Option<f64>,
    pub p99_us: Option<f64>,
    pub max_us: Option<f64>,
}

impl AgeHistogram {
    pub fn record(&mut self, age_ns: u64) {
        self.h.saturating_record((age_ns / 1000).clamp(1, MAX_US));
    }

    pub fn ages(&self) -> Ages {
        let n = self.h.len();
        let q = |q: f64| (n > 0).then(|| self.h.value_at_quantile(q) as f64);
        Ages {
            n,
            p50_us: q(0.5),
            p99_us: q(0.99),
            max_us: (n > 0).then(|| self.h.max() as f64),
        }
    }
}

/// The `RC_CHANNELS_OVERRIDE` frames that went on the wire, by what they said (counted
/// where they are sent, by their channels: what a capture of the link counts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Overrides {
    /// Channels 1-6 all at 1500 us: no thrust.
    pub neutral: u64,
    /// Channels 1-6 all 0: released to the pilot.
    pub released: u64,
    /// Anything else: a command flown.
    pub commanded: u64,
}

impl Overrides {
    pub fn count(&mut self, channels: &[u16]) {
        let six = &channels[..6.min(channels.len())];
        if six.iter().all(|c| *c == 1500) {
            self.neutral += 1;
        } else if six.iter().all(|c| *c == 0) {
            self.released += 1;
        } else {
            self.commanded += 1;
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct LinkReport {
    pub link: String,
    pub frames: u64,
    pub ignored: u64,
    pub bad_crc: u64,
    pub unknown: u64,
    pub unsupported: u64,
    pub other_systems: u64,
    /// Frames from before the vehicle's first heartbeat (its system not known yet).
    pub before_heartbeat: u64,
    /// The vehicle's `ATTITUDE`s refused (non-finite or absurd): never flown on.
    pub state_refused: u64,
    pub flood: u64,
    /// UDP datagrams from another address than the vehicle's (never read).
    pub forged_datagrams: u64,
    pub garbage_bytes: u64,
    /// MAVLink 2 signing on the link (`--vehicle-link-key`): every frame we sent was
    /// signed, and these were refused, never acted on.
    pub signed: bool,
    pub unsigned: u64,
    pub bad_signature: u64,
    pub replayed: u64,
    pub sent: u64,
    /// The overrides sent, by kind.
    pub overrides: Overrides,
    /// ArduSub's motor outputs read back against what we commanded: the events of
    /// someone else flying the vehicle.
    pub readback: super::readback::ReadbackReport,
    /// From the controller's publish to the `RC_CHANNELS_OVERRIDE` datagram.
    pub command_age: Ages,
    /// From the receipt of ArduSub's newest estimate to the plant state's publish.
    pub state_age: Ages,
    /// The link broke during the run (why).
    pub error: Option<String>,
    /// Each stream asked of ArduSub: the rate asked last, what it answered, and the rate
    /// that came over the last second of the run.
    pub streams: Vec<StreamReport>,
    /// `SET_MESSAGE_INTERVAL`s ArduSub answered DENIED (each then asked at half the rate).
    pub intervals_denied: u32,
    /// Our arm commands ArduSub refused, and the last reason it gave.
    pub arm_refused: u32,
    pub arm_refusal: Option<String>,
    /// The run's frame: where the vehicle was (NED) when the run started, and the
    /// scenario's initial pose it stands for.
    pub frame: Option<crate::frame::RunFrame>,
}

#[derive(Clone, Debug, Serialize)]
pub struct StreamReport {
    pub message: &'static str,
    pub asked_hz: f64,
    /// `granted`, `refused`, `unanswered` or `pending`.
    pub answer: &'static str,
    pub measured_hz: f64,
}

/// The streams as the report has them.
pub fn stream_reports(
    s: &super::streams::Streams,
    measured: impl Fn(usize) -> f64,
) -> Vec<StreamReport> {
    use super::streams::{Ask, WANTED};
    WANTED
        .iter()
        .enumerate()
        .map(|(i, w)| StreamReport {
            message: w.name,
            asked_hz: 1e6 / f64::from(s.asks[i].0),
            answer: match s.asks[i].1 {
                Ask::Granted => "granted",
                Ask::Refused => "refused",
                Ask::Unanswered => "unanswered",
                Ask::Todo | Ask::Sent { .. } => "pending",
            },
            measured_hz: measured(i),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Quantiles over the whole range: the old histogram stopped at 40.96 ms and gave the
    /// maximum for every quantile past it (p50 = p99 = max = 338 ms).
    #[test]
    fn quantiles_are_true_beyond_tens_of_milliseconds() {
        let mut h = AgeHistogram::default();
        assert_eq!(h.ages().p50_us, None);
        for _ in 0..60 {
            h.record(120_000_000);
        }
        for _ in 0..39 {
            h.record(200_000_000);
        }
        h.record(338_000_000);
        let a = h.ages();
        assert_eq!(a.n, 100);
        let near = |v: Option<f64>, want: f64| (v.unwrap() - want).abs() <= want * 1e-3;
        assert!(near(a.p50_us, 120_000.0), "{a:?}");
        assert!(near(a.p99_us, 200_000.0), "{a:?}");
        assert!(near(a.max_us, 338_000.0), "{a:?}");
        // Small ones to the microsecond, and absurd ones counted, not lost.
        let mut h = AgeHistogram::default();
        h.record(1_234_000);
        h.record(u64::MAX);
        assert_eq!(h.ages().n, 2);
        assert!(near(h.ages().p50_us, 1234.0));
    }
}
